"""
The software rasteriser. L2: numpy and numba only; never imports pxr.

``render(drawlist, camera, width, height, ...) -> Frame``: z-buffered, near-clipped,
tile-binned and parallel over tiles, byte-identical for any thread count.
"""
from .framebuffer import DEFAULT_BACKGROUND, Frame
from .pipeline import AOVS, render
from .shading import Lights

__all__ = ["render", "Frame", "Lights", "DEFAULT_BACKGROUND", "AOVS"]
