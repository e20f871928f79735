"""
The golden images of the sample stages (tests/golden/*.png, 128 x 128).

Regenerate after a deliberate change to the rasteriser or the samples, then LOOK at
every image before committing it:

    .venv/bin/python tests/make_goldens.py

``test_render.py::test_golden_images`` renders the same views and compares them with
``hierusd.images.imageio.compare_images`` at `THRESHOLDS`.
"""
from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
STAGES = ROOT / "samples" / "stages"
GOLDEN = Path(__file__).resolve().parent / "golden"
SIZE = (128, 128)

# name -> (stage, camera prim or None for the automatic camera, time or None, extra options)
GOLDENS = {
    "gprims": ("gprims.usda", None, None, {}),
    "displaycolor": ("displaycolor.usda", "/World/Camera", None, {"background": (0, 0, 0, 0)}),
    "instancing": ("instancing.usda", None, None, {}),
    "instancing_cam": ("instancing.usda", "/World/Cam", 12.0, {"aa": 2}),
    "pointinstancer": ("pointinstancer.usda", None, 1.0, {}),
    "displaycolor_wire": ("displaycolor.usda", "/World/Camera", None, {"wireframe": True}),
    "gprims_side": ("gprims.usda", None, None, {"azimuth": -60.0, "elevation": 40.0, "fov": 30.0}),
}

# A pixel fails when a channel differs by more than 0.02 (about 5/255); the comparison
# fails when more than 0.5% of the pixels (82 of 16384) fail. Renders are deterministic,
# so on one machine the difference is exactly 0; the slack is for other numba/LLVM builds.
THRESHOLDS = {"fail": 0.02, "failpercent": 0.5, "warn": 0.004}


def render_golden(name: str, out: Path) -> None:
    from hierusd.render.stage import render_stage

    stage, camera, time, extra = GOLDENS[name]
    # the studio rig they were made with (hierusd's lighting before usdview's camera light became the
    # default), whose shading tests/test_raster.py checks against the Lambert formula
    render_stage(STAGES / stage, out, size=SIZE, camera=camera, time=time, **{"lights": "studio", **extra})


def main(argv=None) -> int:
    names = list(argv or sys.argv[1:]) or sorted(GOLDENS)
    GOLDEN.mkdir(exist_ok=True)
    for name in names:
        out = GOLDEN / f"{name}.png"
        render_golden(name, out)
        print(f"wrote {out.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
