"""
The software rasteriser. L2: numpy and numba only; never imports pxr.

SKELETON: the rasteriser helper fills this package.
"""
