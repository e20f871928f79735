import os

os.environ.setdefault("HIERUSD_STRICT", "1")

import io
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ROOT / "samples"


@pytest.fixture
def cli():
    """Run the CLI in-process: ``code, out, err = cli("convert", ...)``."""
    from hierusd.cli.main import main

    def run(*argv):
        out, err = io.StringIO(), io.StringIO()
        code = main([str(a) for a in argv], out=out, err=err)
        return code, out.getvalue(), err.getvalue()

    return run


@pytest.fixture
def samples() -> Path:
    return SAMPLES


@pytest.fixture
def assets(tmp_path):
    """Three small assets (two Y-up, one Z-up; one animated) in ``tmp_path/assets``: the batch tests' inputs."""
    from _stages import make_stage

    d = tmp_path / "assets"
    d.mkdir()
    make_stage(d / "apple.usda", "Y")
    make_stage(d / "bolt.usda", "Z", offset=(-1.0, 0.5, 2.0))
    make_stage(d / "crate.usda", "Y", animated=True)
    return d
