"""Turntables: frame names, orbit framing against USD, the camera overlay, outputs, determinism."""
import math
from pathlib import Path

import numpy as np
import pytest

from hierusd import InputError
from hierusd.turntable import TurntableOptions, frame_names

# ------------------------------------------------------------------------------ frame names


def test_frame_names():
    assert frame_names("{name}.####.png", "chair", 3) == ["chair.0001.png", "chair.0002.png", "chair.0003.png"]
    assert frame_names("tt_##.exr", "x", 2, start_frame=0) == ["tt_00.exr", "tt_01.exr"]
    assert frame_names("turntable.#.png", "x", 9)[-1] == "turntable.9.png"


@pytest.mark.parametrize("pattern, frames, message", [
    ("turntable.##.png", 100, "turntable.##.png: 2 '#' cannot number frame 100 of --frames 100 "
                              "(need 3: turntable.###.png)"),
    ("turntable.png", 4, "turntable.png: frame pattern needs exactly one run of '#' for the frame number, "
                         "e.g. turntable.####.png (found 0)"),
    ("t.##.#.png", 4, "t.##.#.png: frame pattern needs exactly one run of '#' for the frame number, "
                      "e.g. turntable.####.png (found 2)"),
    ("t.####.jpg", 4, "t.####.jpg: frames must be .png or .exr, got '.jpg'"),
    ("sub/t.####.png", 4, "sub/t.####.png: frame pattern must be a file name without a folder "
                          "(use -o DIR for the folder)"),
    ("{asset}.####.png", 4, "{asset}.####.png: the only placeholder allowed is {name}"),
])
def test_frame_names_rejects(pattern, frames, message):
    with pytest.raises(InputError) as e:
        frame_names(pattern, "x", frames)
    assert str(e.value) == f"--pattern: {message}"


def test_options_validate_before_rendering():
    with pytest.raises(InputError, match="cannot number frame 10"):
        TurntableOptions(frames=10, pattern="a.#.png")
    with pytest.raises(InputError, match="--elevation must be between -89 and 89"):
        TurntableOptions(elevation=90)
    with pytest.raises(InputError, match="--update-golden needs --golden"):
        TurntableOptions(update_golden=True)
    o = TurntableOptions(frames=4, size=(64, 32), fmt="exr")
    assert o.resolved_pattern == "{name}.####.exr"
    assert TurntableOptions.from_dict(o.to_dict()) == o


def test_cli_rejects_bad_pattern_before_rendering(cli, tmp_path):
    out = tmp_path / "out"
    code, so, se = cli("turntable", "nothing.usda", "-o", out, "--frames", "120", "--pattern", "t.##.png")
    assert code == 2 and so == ""
    assert se == ("hierusd turntable: error: --pattern: t.##.png: 2 '#' cannot number frame 120 of --frames 120 "
                  "(need 3: t.###.png)\n")
    assert not out.exists()
    code, so, se = cli("turntable", "nothing.usda", "-o", out, "--shard", "4/3")
    assert code == 2 and se == "hierusd turntable: error: --shard: shard K/N needs 1 <= K <= N, got '4/3'\n"
    code, so, se = cli("turntable", "-o", out)
    assert code == 2 and "no stages given" in se
    assert not out.exists()
