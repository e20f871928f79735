"""
Geometry in the one matrix convention: matrices, arrays of clones, meshes and the 3ds Max primitives,
tessellation, cameras, and the DrawList the rasteriser takes. L1: numpy only (trimesh for mesh files).

This face imports nothing; the package face ``hierusd`` is the public API.
"""
