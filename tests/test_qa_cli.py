"""QA pass: user mistakes found by hand, each one line on stderr, exit 2, nothing written."""
import os

import pytest

from conftest import SAMPLES

OK_CSV = "symbol,sx,sy,sz,ux,uy,uz,dx,dy,dz\nbox,1,1,1,0,0,0,0,0,0\n"


def _outputs(tmp_path, blocker):
    return [
        ("convert", [tmp_path / "t.csv", "-o", blocker / "x.usda"]),
        ("table", [SAMPLES / "stages" / "gprims.usda", "-o", blocker / "x.csv"]),
        ("flatten", [SAMPLES / "stages" / "gprims.usda", "-o", blocker / "x.usda"]),
        ("build", [SAMPLES / "models" / "robot_arm.json", "-o", blocker / "x.usda"]),
    ]


@pytest.mark.parametrize("i", range(4), ids=["convert", "table", "flatten", "build"])
def test_output_under_a_file_is_one_line(cli, tmp_path, i):
    (tmp_path / "t.csv").write_text(OK_CSV)
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    name, argv = _outputs(tmp_path, blocker)[i]
    code, out, err = cli(name, *argv)
    target = argv[-1]
    assert (code, out) == (2, "")
    assert err == f"hierusd {name}: error: {target}: cannot write: {blocker} is a file, not a folder\n"
    assert sorted(os.listdir(tmp_path)) == ["afile", "t.csv"]


def test_output_that_is_a_folder_is_one_line(cli, tmp_path):
    (tmp_path / "t.csv").write_text(OK_CSV)
    folder = tmp_path / "x.usda"
    folder.mkdir()
    code, out, err = cli("convert", tmp_path / "t.csv", "-o", folder)
    assert (code, out, err) == (2, "", f"hierusd convert: error: {folder}: is a folder; give a file name\n")
    assert os.listdir(folder) == []
