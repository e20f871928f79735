"""
The software rasteriser. L2: numpy and numba only; never imports pxr.

``render(drawlist, camera, width, height, ...) -> Frame``: z-buffered, near-clipped,
tile-binned and parallel over tiles, byte-identical for any thread count.
"""
import os

# GNU OpenMP (numba's default threading layer here) spin-waits between parallel
# regions, by default for so long that on a shared, oversubscribed machine the spinning
# threads take the cores from the work. Not spinning at all costs a thread wake-up at
# every kernel of a frame instead. A short spin covers the gaps between the kernels of
# one frame and gives the core back soon after; a longer one, covering the gap between
# two frames too, slowed renders that share the cores (benchmarks/bench_render.py).
# Set before the OpenMP runtime loads (at the first parallel kernel); an explicit
# OMP_WAIT_POLICY or GOMP_SPINCOUNT wins.
if "OMP_WAIT_POLICY" not in os.environ and "GOMP_SPINCOUNT" not in os.environ:
    os.environ["GOMP_SPINCOUNT"] = "3000"  # the default is 300000

from .framebuffer import DEFAULT_BACKGROUND, Frame  # noqa: E402
from .pipeline import render  # noqa: E402
from .shading import Lights  # noqa: E402
from .vertex import serial_only, set_serial  # noqa: E402
from . import _jitcache, encode, framebuffer, kernels, pipeline, shading, vertex  # noqa: E402
from .warm import warmup  # noqa: E402
from ..images import srgb as _srgb  # noqa: E402
from numba import config as _numba_config  # noqa: E402

# before any kernel is loaded: cached kernels made from another version of any of these files go
_jitcache.check([encode, framebuffer, kernels, pipeline, shading, vertex])
# 8-bit frames through the compiled loop (the same bytes as srgb's numpy path; with the JIT
# disabled the loop would run as Python, slower than numpy): from now on where it is cached, else
# once this process has drawn a few frames (a still pays no compile for a few ms of encoding)
if not _numba_config.DISABLE_JIT:
    _jitcache.when_worth_compiling(encode.encode8_pixels, encode.typical_args(), _srgb.use_kernel)

#: ``hierusd.rasterize``: the same function under an unambiguous top-level name.
rasterize = render
#: ``hierusd.warmup_kernels``: `warmup` under an unambiguous top-level name.
warmup_kernels = warmup

__all__ = ["render", "rasterize", "Frame", "Lights", "DEFAULT_BACKGROUND", "set_serial", "serial_only", "warmup",
           "warmup_kernels"]
