"""``hierusd diff``: idiff semantics, checked against OpenImageIO's own idiff."""
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

IDIFF = shutil.which("idiff") or str(Path(sys.executable).parent / "idiff")
IDIFF_STATUS = {0: "PASS", 1: "WARNING", 2: "FAILURE", 3: "FAILURE"}  # idiff: 0 ok, 1 warn, 2 fail, 3 size


def _png(path, a):
    from hierusd.images.imageio import write_image

    write_image(path, np.ascontiguousarray(a, dtype=np.uint8))
    return path


@pytest.fixture(scope="module")
def pairs(tmp_path_factory):
    d = tmp_path_factory.mktemp("diff")
    rng = np.random.default_rng(7)
    base = rng.integers(0, 256, (40, 50, 4), dtype=np.int64)
    out = {"base": _png(d / "base.png", base)}
    few = base.copy()
    few[3, 4, 0] = (few[3, 4, 0] + 40) % 256  # one pixel, big
    out["one_pixel"] = _png(d / "one_pixel.png", few)
    small = np.clip(base + rng.integers(-3, 4, base.shape), 0, 255)  # everywhere, tiny (<= 3/255)
    out["noise"] = _png(d / "noise.png", small)
    spots = base.copy()
    idx = rng.choice(40 * 50, 30, replace=False)  # 30 of 2000 pixels = 1.5 %, by 10/255
    spots.reshape(-1, 4)[idx, 1] = np.clip(spots.reshape(-1, 4)[idx, 1] + 10, 0, 255)
    out["spots"] = _png(d / "spots.png", spots)
    out["other_size"] = _png(d / "other_size.png", base[:30])
    return out


CASES = [
    ("base", []),
    ("one_pixel", []),
    ("one_pixel", ["--failpercent", "0.1"]),
    ("one_pixel", ["--failpercent", "0.1", "--hardfail", "0.1"]),
    ("noise", []),
    ("noise", ["--fail", "0.02"]),
    ("noise", ["--fail", "0.02", "--warn", "0.02"]),
    ("spots", ["--fail", "0.02"]),
    ("spots", ["--fail", "0.03", "--warn", "0.03"]),
    ("spots", ["--fail", "0.01", "--failpercent", "1"]),
    ("spots", ["--fail", "0.01", "--failpercent", "2"]),
    ("spots", ["--fail", "0.01", "--allowfailures", "30"]),
    ("other_size", []),
]


@pytest.mark.parametrize("which, opts", CASES, ids=[f"{w}{''.join(o)}" for w, o in CASES])
def test_diff_agrees_with_idiff(cli, pairs, which, opts, tmp_path):
    a, b = pairs["base"], pairs[which]
    code, out, err = cli("diff", a, b, *opts, "--json", "-o", tmp_path / "d.png")
    doc = json.loads(out)
    r = subprocess.run([IDIFF, "-q"] + [o if not o.startswith("--") else o[1:] for o in opts] + [str(a), str(b)],
                       capture_output=True, text=True)
    assert doc["status"] == IDIFF_STATUS[r.returncode], (r.stdout, r.stderr)
    assert code == (1 if doc["status"] == "FAILURE" else 0)
    assert (tmp_path / "d.png").exists() == (doc["status"] == "FAILURE" and which != "other_size")


def test_diff_image_is_the_absolute_difference(cli, pairs, tmp_path):
    from hierusd.images.imageio import read_image

    d = tmp_path / "diff.png"
    code, out, err = cli("diff", pairs["base"], pairs["one_pixel"], "-o", d)
    assert code == 1 and out.splitlines()[-1] == "FAILURE"
    assert err == f"difference image: {d}\n"
    img = np.round(read_image(d) * 255).astype(int)
    want = np.abs(np.round(read_image(pairs["base"]) * 255).astype(int)
                  - np.round(read_image(pairs["one_pixel"]) * 255).astype(int))
    assert img.shape == (40, 50, 3)  # opaque RGB, whatever the inputs' alpha
    # alpha differences are folded into the colour; every other pixel is exactly 0
    assert np.array_equal(img, np.maximum(want[..., :3], want[..., 3:]))
    assert np.count_nonzero(img.sum(axis=2)) == 1 and img[3, 4, 0] > 0


def test_diff_text_output_and_errors(cli, pairs, tmp_path):
    code, out, err = cli("diff", pairs["base"], pairs["base"])
    assert code == 0 and err == ""
    assert out.splitlines()[0] == f"Comparing {pairs['base']} and {pairs['base']}"
    assert out.splitlines()[-1] == "PASS"
    code, out, err = cli("diff", pairs["base"], pairs["other_size"])
    assert code == 1 and "size/channels differ: 50x40x4 vs 50x30x4" in out
    code, out, err = cli("diff", pairs["base"], tmp_path / "nope.png")
    assert code == 2 and out == "" and err == f"hierusd diff: error: {tmp_path / 'nope.png'}: no such file\n"
    junk = tmp_path / "junk.png"
    junk.write_bytes(b"not a png")
    code, out, err = cli("diff", pairs["base"], junk)
    assert code == 2 and err.startswith(f"hierusd diff: error: {junk}: cannot read image")
    code, out, err = cli("diff", pairs["base"], pairs["base"], "--fail", "-1")
    assert code == 2 and "must be >= 0" in err


def test_diff_help_and_output_spelling(cli, pairs, tmp_path):
    code, out, err = cli("diff", "--help")
    assert code == 0 and "%%" not in out
    assert "FAIL when more than --failpercent % of the pixels" in " ".join(out.split())
    # argparse spells it "-o DIFF, --output DIFF" before Python 3.13, "-o, --output DIFF" since
    assert ("-o DIFF, --output DIFF" in out or "-o, --output DIFF" in out) and "--out " not in out
    for flag in ("--output", "--out"):  # --out: the old spelling, hidden
        d = tmp_path / f"d{flag}.png"
        code, out, err = cli("diff", pairs["base"], pairs["one_pixel"], flag, d)
        assert (code, err) == (1, f"difference image: {d}\n") and d.exists()


import os  # noqa: E402

from _perm import unreadable_folder  # noqa: E402



def test_diff_unreadable_inputs_are_one_line(cli, pairs, tmp_path):
    garbage = tmp_path / "garbage.csv"
    garbage.write_text("a,b\n1,2\n")
    code, out, err = cli("diff", garbage, garbage)
    assert (code, out) == (2, "")
    assert err == (f'hierusd diff: error: {garbage}: cannot read image: OpenImageIO could not find a format reader '
                   f'for "{garbage}". Is it a file format that OpenImageIO doesn\'t know about?\n')
    code, out, err = cli("diff", pairs["base"], tmp_path)
    assert (code, out, err) == (2, "", f"hierusd diff: error: {tmp_path}: is a folder, not an image file\n")
    junk = tmp_path / "junk.png"
    junk.write_bytes(b"not a png")
    code, out, err = cli("diff", junk, pairs["base"])
    assert (code, out) == (2, "") and err.count("\n") == 1 and err.startswith(f"hierusd diff: error: {junk}: ")
    with unreadable_folder() as (folder, drop):
        locked, ok = folder / "locked.png", folder / "ok.png"
        shutil.copyfile(pairs["base"], locked)
        shutil.copyfile(pairs["base"], ok)
        os.chmod(locked, 0)
        d = folder / "d.png"
        drop()
        code, out, err = cli("diff", ok, locked, "-o", d)
        written = d.exists()
    assert (code, out) == (2, "") and err == f"hierusd diff: error: {locked}: cannot read: permission denied\n"
    assert not written
