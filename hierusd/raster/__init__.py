"""
The software rasteriser. L2: numpy and numba only; never imports pxr.

``render(drawlist, camera, width, height, ...) -> Frame``: z-buffered, near-clipped,
tile-binned and parallel over tiles, byte-identical for any thread count.
"""
import os

# GNU OpenMP (numba's default threading layer here) spin-waits between parallel
# regions; on a shared, oversubscribed machine that made a 15 ms frame take 90 ms.
# Passive waiting costs nothing measurable when the machine is idle. Set before the
# OpenMP runtime loads (at the first parallel kernel); an explicit setting wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from .framebuffer import DEFAULT_BACKGROUND, Frame  # noqa: E402
from .pipeline import AOVS, render  # noqa: E402
from .shading import Lights  # noqa: E402
from .vertex import set_serial  # noqa: E402
from . import _jitcache, framebuffer, kernels, pipeline, shading, vertex  # noqa: E402

# before any kernel is loaded: cached kernels made from another version of any of these files go
_jitcache.check([framebuffer, kernels, pipeline, shading, vertex])

#: ``hierusd.rasterize``: the same function under an unambiguous top-level name.
rasterize = render

__all__ = ["render", "rasterize", "Frame", "Lights", "DEFAULT_BACKGROUND", "AOVS", "set_serial"]
