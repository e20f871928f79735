"""
Pixels and image files: sRGB encoding, OpenImageIO reading and writing (only here), comparisons,
animations, contact sheets, the WebP container. L2.

This face imports nothing; the package face ``hierusd`` is the public API.
"""
