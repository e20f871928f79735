"""
Regenerate the committed turntable goldens (64x64, 4 frames) of the samples.

    .venv/bin/python tests/golden/turntable/make_goldens.py

Renders the humanoid (built from samples/models/humanoid.json) and
samples/stages/instancing.usda with ``hierusd turntable --update-golden`` into this
folder. tests/test_turntable.py::test_samples_match_committed_goldens renders the same
turntables through the same batch path and compares them with these files. Run this
only after a deliberate change to what the samples look like, and look at the new
frames before committing them.
"""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
# the goldens were made under the studio rig (hierusd's lighting before the camera-light default), whose
# shading tests/test_raster.py checks against the Lambert formula; they keep it
OPTIONS = ["--frames", "4", "--size", "64x64", "--elevation", "20", "--lights", "studio"]


def sample_stages(folder: Path) -> list[str]:
    """The stages the goldens show: the humanoid built into `folder`, and a committed sample stage."""
    sys.path.insert(0, str(ROOT / "samples"))
    try:
        from build_samples import build_samples
    finally:
        sys.path.pop(0)
    built = build_samples(folder, ["humanoid"], copies=False)
    return [str(built["humanoid"]), str(ROOT / "samples" / "stages" / "instancing.usda")]


def main() -> int:
    from hierusd.cli.main import main as hierusd

    with tempfile.TemporaryDirectory() as tmp:
        stages = sample_stages(Path(tmp))
        return hierusd(["turntable", *stages, "-o", str(Path(tmp) / "out"), *OPTIONS,
                        "--golden", str(HERE), "--update-golden"])


if __name__ == "__main__":
    sys.exit(main())
