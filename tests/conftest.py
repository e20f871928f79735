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
