"""Batch turntables: inputs, shards, fault isolation, resume, determinism across jobs, reports."""
import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from hierusd import InputError
from hierusd.batch.inputs import select_shard
from hierusd.batch.inputs import collect_stages, parse_shard

ROOT = Path(__file__).resolve().parent.parent

# ------------------------------------------------------------------------------ inputs and shards


def test_collect_stages_paths_globs_manifest(tmp_path):
    (tmp_path / "a").mkdir()
    for name in ("a/one.usda", "a/two.usda", "three.usdc", "notes.txt"):
        (tmp_path / name).write_text("#usda 1.0\n")
    man = tmp_path / "list.txt"
    man.write_text("# assets for CI\n\na/*.usda   # both\nthree.usdc\n")
    got = collect_stages([str(tmp_path / "a/one.usda"), str(tmp_path / "missing.usda")], [man])
    want = sorted(os.path.normpath(str(tmp_path / p)) for p in ("a/one.usda", "a/two.usda", "three.usdc",
                                                                  "missing.usda"))
    assert got == want  # de-duplicated, sorted; a plain missing path is kept (it fails alone later)
    (tmp_path / "a" / "one.turntable.usda").write_text("#usda 1.0\n")  # an earlier run's camera layer
    rec = collect_stages([str(tmp_path / "**/*.usd*")])
    assert [Path(p).name for p in rec] == ["one.usda", "two.usda", "three.usdc"]


def test_collect_stages_glob_without_match_names_the_manifest_line(tmp_path):
    man = tmp_path / "m.txt"
    man.write_text("ok.usda\n\nnothing/*.usda\n")
    with pytest.raises(InputError) as e:
        collect_stages([], [man])
    assert str(e.value) == f"{man}:3: {os.path.normpath(str(tmp_path / 'nothing/*.usda'))}: the pattern matches no file"
    with pytest.raises(InputError, match="no such manifest file"):
        collect_stages([], [tmp_path / "absent.txt"])
    with pytest.raises(InputError, match="matches no file"):
        collect_stages([str(tmp_path / "*.nothing")])


@pytest.mark.parametrize("text", ["", "3", "0/3", "4/3", "a/b", "1/0", "1/2/3", "-1/3"])
def test_parse_shard_rejects(text):
    with pytest.raises(InputError, match="--shard"):
        parse_shard(text)


def test_shards_partition_the_set():
    names = [f"asset{i:02d}" for i in range(17)]
    for n in (1, 2, 3, 5, 17, 20):
        shards = [select_shard(list(reversed(names)), (k, n)) for k in range(1, n + 1)]
        flat = [x for s in shards for x in s]
        assert sorted(flat) == sorted(names) and len(flat) == len(set(flat))  # union = all, no overlap
        assert max(map(len, shards)) - min(map(len, shards)) <= 1
        # deterministic whatever the input order
        assert shards == [select_shard(names, (k, n)) for k in range(1, n + 1)]
    assert parse_shard("2/3") == (2, 3)


# ------------------------------------------------------------------------------ end to end

from _stages import make_stage  # noqa: E402

SMALL = ("--frames", "4", "--size", "64x64")




def _bytes(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _frames(folder: Path) -> dict:
    return {k: v for k, v in _bytes(folder).items() if k.endswith(".png")}


def test_same_turntable_twice_and_jobs_1_vs_2_identical_bytes(cli, assets, tmp_path):
    runs = {}
    for tag, jobs in (("first", "1"), ("again", "1"), ("two_jobs", "2")):
        code, out, err = cli("turntable", str(assets / "*.usda"), "-o", tmp_path / tag, *SMALL, "--jobs", jobs,
                             "--gif", "--sheet")
        assert code == 0, err
        runs[tag] = _bytes(tmp_path / tag)
    names = sorted(runs["first"])
    assert len([n for n in names if n.endswith(".png") and ".sheet" not in n]) == 12
    for tag in ("again", "two_jobs"):
        assert sorted(runs[tag]) == names
        for n in names:
            if n.endswith(".json"):  # the records name their own output folder
                continue
            assert runs[tag][n] == runs["first"][n], f"{tag}: {n} differs"
    # frames of different views differ (the orbit really turns)
    f = runs["first"]
    assert len({f[f"apple/apple.000{i}.png"] for i in range(1, 5)}) == 4


def test_shards_union_is_the_full_set_without_overlap(cli, assets, tmp_path):
    make_stage(assets / "drum.usda", "Y", offset=(0.0, 0.0, 0.0))
    make_stage(assets / "easel.usda", "Z")
    seen = []
    for k in (1, 2, 3):
        code, out, err = cli("turntable", str(assets / "*.usda"), "-o", tmp_path / "out", "--frames", "2",
                             "--size", "32x32", "--shard", f"{k}/3", "--json")
        assert code == 0, err
        doc = json.loads(out)
        assert doc["shard"] == f"{k}/3"
        mine = [a["name"] for a in doc["assets"]]
        assert doc["summary"]["skipped_by_shard"] == 5 - len(mine)
        seen.append(mine)
    flat = [n for s in seen for n in s]
    assert sorted(flat) == ["apple", "bolt", "crate", "drum", "easel"] and len(set(flat)) == len(flat)
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted(flat)


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_broken_stage_fails_alone(cli, assets, tmp_path, jobs):
    (assets / "broken.usda").write_text('#usda 1.0\ndef Xform "W" {\n  bad bad\n')
    junit = tmp_path / "report.xml"
    code, out, err = cli("turntable", str(assets / "*.usda"), str(assets / "missing.usda"), "-o", tmp_path / "o",
                         *SMALL, "--jobs", jobs, "--junit", junit, "--json")
    assert code == 2  # bad input, the good inputs finished first
    doc = json.loads(out)
    status = {a["name"]: (a["status"], a["error_kind"]) for a in doc["assets"]}
    assert status == {"apple": ("ok", None), "bolt": ("ok", None), "crate": ("ok", None),
                      "broken": ("failed", "input"), "missing": ("failed", "input")}
    assert doc["summary"] == {"assets": 5, "ok": 3, "failed": 2, "frames": 20, "rendered": 12, "kept": 0,
                              "golden_checks": 0, "golden_failed": 0, "skipped_by_shard": 0,
                              "skipped": 0, "stale_goldens": 0}
    assert f"hierusd turntable: error: {assets / 'missing.usda'}: no such file\n" in err
    assert f"hierusd turntable: error: {assets / 'broken.usda'}:" in err and ": cannot open as USD: " in err
    assert "Traceback" not in err
    for n in ("apple", "bolt", "crate"):
        assert len(list((tmp_path / "o" / n).glob(f"{n}.*.png"))) == 4
    assert not list((tmp_path / "o").glob("broken/*.png"))
    suite = ET.parse(junit).getroot().find("testsuite")
    assert (suite.get("tests"), suite.get("failures"), suite.get("errors")) == ("5", "2", "0")
    failed = {c.get("classname") for c in suite.iter("testcase") if c.find("failure") is not None}
    assert failed == {"hierusd.turntable.broken", "hierusd.turntable.missing"}


def test_crashing_worker_fails_only_its_asset(cli, assets, tmp_path, monkeypatch):
    monkeypatch.setenv("HIERUSD_FAULT", "crash:bolt")  # the worker SIGKILLs itself on bolt
    code, out, err = cli("turntable", str(assets / "*.usda"), "-o", tmp_path / "o", *SMALL, "--jobs", "2",
                         "--json")
    assert code == 1
    doc = json.loads(out)
    by = {a["name"]: a for a in doc["assets"]}
    assert by["bolt"]["status"] == "failed" and by["bolt"]["error_kind"] == "crash"
    assert by["bolt"]["error"].startswith("the worker process died (signal 9)")
    assert by["apple"]["status"] == by["crate"]["status"] == "ok"
    assert by["apple"]["rendered"] == by["crate"]["rendered"] == 4
    # the failed asset got no camera layer (the parent prepared it, the finishing step never ran), and
    # nothing hidden is left behind
    assert not (tmp_path / "o" / "bolt" / "bolt.turntable.usda").exists()
    assert (tmp_path / "o" / "apple" / "apple.turntable.usda").exists()
    assert not list((tmp_path / "o").rglob(".*"))


def test_a_stage_that_crashes_its_preparation_costs_only_the_preparation(assets, tmp_path):
    """With --jobs, the parent opens and extracts each stage in a child process (the CLI has no USD
    loaded): a stage that kills that process (as a USD crash would) is opened by its worker instead,
    and the batch goes on; then, crashing in the worker too, it fails alone."""
    def run(fault):
        env = dict(os.environ, HIERUSD_FAULT=fault, CI="1")
        env.pop("PXR_PLUGINPATH_NAME", None)
        cmd = [sys.executable, "-m", "hierusd.cli.main", "turntable", str(assets / "*.usda"), "-o",
               str(tmp_path / fault), *SMALL, "--jobs", "2", "--json"]
        r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
        return r.returncode, {a["name"]: a for a in json.loads(r.stdout)["assets"]}, r.stderr

    code, by, err = run("crash-prepare:bolt")
    assert code == 0, err
    assert {n: (a["status"], a["rendered"]) for n, a in by.items()} == \
        {"apple": ("ok", 4), "bolt": ("ok", 4), "crate": ("ok", 4)}
    assert run("none")[0] == 0
    assert _frames(tmp_path / "crash-prepare:bolt") == _frames(tmp_path / "none")  # the same frames
    code, by, err = run("crash:bolt")
    assert code == 1 and by["bolt"]["error_kind"] == "crash" and by["apple"]["status"] == by["crate"]["status"] == "ok"


def test_resume_renders_only_what_is_missing(cli, assets, tmp_path):
    out = tmp_path / "o"
    args = ("turntable", str(assets / "*.usda"), "-o", out, *SMALL, "--json")
    code, so, se = cli(*args)
    assert code == 0, se
    full = _frames(out)
    for victim in ("apple/apple.0002.png", "bolt/bolt.0004.png", "bolt/bolt.0001.png"):
        (out / victim).unlink()
    code, so, se = cli(*args, "--resume", "--jobs", "2")
    doc = json.loads(so)
    assert code == 0 and doc["summary"]["rendered"] == 3 and doc["summary"]["kept"] == 9
    assert _frames(out) == full  # the re-rendered frames are the same bytes
    code, so, se = cli(*args, "--resume")
    assert json.loads(so)["summary"]["rendered"] == 0
    # an edited layer, or a changed option, invalidates only what it changes
    make_stage(assets / "apple.usda", "Y", offset=(0.0, 2.0, 0.0))
    doc = json.loads(cli(*args, "--resume")[1])
    assert {a["name"]: a["rendered"] for a in doc["assets"]} == {"apple": 4, "bolt": 0, "crate": 0}
    doc = json.loads(cli(*args, "--resume", "--elevation", "30")[1])
    assert doc["summary"]["rendered"] == 12
    # without --resume everything renders again
    assert json.loads(cli(*args)[1])["summary"]["rendered"] == 12


def test_killed_run_resumes_with_only_the_missing_frames(assets, tmp_path):
    out = tmp_path / "o"
    cmd = [sys.executable, "-m", "hierusd.cli.main", "turntable", str(assets / "apple.usda"), "-o", str(out),
           "--frames", "8", "--size", "48x48"]
    env = dict(os.environ, HIERUSD_FAULT="exit-after:3", CI="1")
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == -9, r.stderr  # killed midway, like a CI runner losing its machine
    assert sorted(p.name for p in (out / "apple").glob("*.png")) == [f"apple.000{i}.png" for i in (1, 2, 3)]
    assert not list((out / "apple").glob(".*"))  # no half-written temporary files
    env.pop("HIERUSD_FAULT")
    r = subprocess.run(cmd + ["--resume", "--json"], env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert (doc["assets"][0]["rendered"], doc["assets"][0]["kept"]) == (5, 3)
    assert "turntable 1/1 ok apple: 8 frames (5 rendered, 3 kept)\n" in r.stderr


# the CI workflow's own command lines are run by tests/test_ci.py (read from the YAML, against a studio layout)


def test_run_unit_is_a_plain_picklable_function_that_never_raises(tmp_path):
    import pickle

    from hierusd.batch.units import run_unit
    from hierusd.turntable.plan import TurntableOptions

    make_stage(tmp_path / "cup.usda")
    unit = {"kind": "frames", "asset": "cup", "stage": str(tmp_path / "cup.usda"), "out_dir": str(tmp_path / "o"),
            "options": TurntableOptions(frames=2, size=(16, 16)).to_dict(), "indices": [1], "resume": False}
    assert pickle.loads(pickle.dumps(run_unit)) is run_unit
    res = pickle.loads(pickle.dumps(run_unit(pickle.loads(pickle.dumps(unit)))))
    assert res["ok"] and res["rendered"] == [1] and (tmp_path / "o" / "cup.0002.png").exists()
    assert not (tmp_path / "o" / "cup.0001.png").exists()  # only its own frames
    bad = run_unit(dict(unit, stage=str(tmp_path / "nope.usda")))
    assert (bad["ok"], bad["kind"], bad["error"]) == (False, "input", f"{tmp_path / 'nope.usda'}: no such file")
    bug = run_unit(dict(unit, kind="bogus"))
    assert (bug["ok"], bug["kind"]) == (False, "internal") and "Traceback" in bug["traceback"]


def test_manifest_on_the_command_line(cli, assets, tmp_path):
    man = tmp_path / "assets.txt"
    man.write_text("# the CI set\nassets/apple.usda\nassets/b*.usda  # globs too\nassets/gone.usda\n")
    code, out, err = cli("turntable", "--manifest", man, "-o", tmp_path / "o", "--frames", "1", "--size", "16x16")
    assert code == 2
    assert out.splitlines() == [f"apple\tok\t{tmp_path / 'o' / 'apple'}", f"bolt\tok\t{tmp_path / 'o' / 'bolt'}",
                                f"gone\tfailed\t{tmp_path / 'o' / 'gone'}"]
    assert f"hierusd turntable: error: {tmp_path / 'assets' / 'gone.usda'}: no such file\n" in err
    assert f"turntable 3/3 FAILED gone: {tmp_path / 'assets' / 'gone.usda'}: no such file\n" in err


def test_timeout_stops_a_hung_asset_only(cli, assets, tmp_path, monkeypatch):
    import time

    monkeypatch.setenv("HIERUSD_FAULT", "hang:crate")  # its worker never finishes
    t0 = time.monotonic()
    code, out, err = cli("turntable", str(assets / "*.usda"), "-o", tmp_path / "o", *SMALL, "--jobs", "2",
                         "--timeout", "6", "--json")
    assert time.monotonic() - t0 < 60
    assert code == 1
    by = {a["name"]: a for a in json.loads(out)["assets"]}
    assert by["crate"]["status"] == "failed" and by["crate"]["error_kind"] == "timeout"
    assert by["crate"]["error"].startswith("stopped after --timeout 6 s")
    assert by["apple"]["status"] == by["bolt"]["status"] == "ok"
    code, out, err = cli("turntable", str(assets / "*.usda"), "-o", tmp_path / "o", "--timeout", "0")
    assert code == 2 and "--timeout: timeout must be a number of seconds > 0" in err


def test_unreadable_inputs_are_one_line_and_write_nothing(cli, tmp_path):
    import shutil

    from _perm import unreadable_folder

    out = tmp_path / "out"
    binary = tmp_path / "bin.txt"
    binary.write_bytes(b"ok.usda\n\x89PNG\r\n\x1a\n")
    code, so, se = cli("turntable", "--manifest", binary, "-o", out)
    assert (code, so) == (2, "")
    assert se == (f"hierusd turntable: error: {binary}: not a text manifest (byte 0x89 at offset 8 is not UTF-8 "
                  f"text); a manifest lists one stage path or glob per line\n")
    empty = tmp_path / "empty.txt"
    empty.write_text("# nothing yet\n\n")
    code, so, se = cli("turntable", "--manifest", empty, "-o", out)
    assert (code, so) == (2, "")
    assert se == (f"hierusd turntable: error: {empty}: the manifest lists no stages (one stage path or glob per "
                  f"line; # starts a comment)\n")
    code, so, se = cli("turntable", "--manifest", tmp_path, "-o", out)
    assert (code, se) == (2, f"hierusd turntable: error: {tmp_path}: is a folder, not a manifest file\n")
    folder_stage = tmp_path / "assets.usda"
    folder_stage.mkdir()
    code, so, se = cli("turntable", folder_stage, "-o", out, "-q")
    assert (code, se) == (2, f"hierusd turntable: error: {folder_stage}: is a folder, not a USD file\n")
    with unreadable_folder() as (folder, drop):
        stage = make_stage(folder / "locked.usda")
        os.chmod(stage, 0)
        man = folder / "locked.txt"
        man.write_text("locked.usda\n")
        os.chmod(man, 0)
        dest = folder / "out"
        drop()
        r1 = cli("turntable", stage, "-o", dest, "--frames", "1", "--size", "16x16", "-q")
        r2 = cli("turntable", "--manifest", man, "-o", dest)
        written = sorted(p.name for p in folder.rglob("*"))
    assert r1 == (2, f"locked\tfailed\t{dest / 'locked'}\n",
                  f"hierusd turntable: error: {stage}: permission denied\n")
    assert r2 == (2, "", f"hierusd turntable: error: {man}: cannot read the manifest: permission denied\n")
    assert written == ["locked.txt", "locked.usda"]
    assert not out.exists()
    shutil.rmtree(folder_stage)


def test_a_resumed_asset_with_every_frame_kept_is_not_extracted(cli, assets, tmp_path, monkeypatch):
    """--resume that keeps every frame of an asset never extracts its scene (in this process: --jobs 1),
    and the outputs are the same; an asset missing one frame is extracted again."""
    from hierusd.render import extract
    from hierusd.turntable import render as turntable
    out = tmp_path / "o"
    args = ("turntable", str(assets / "*.usda"), "-o", out, *SMALL, "--json")
    assert cli(*args)[0] == 0
    full = _frames(out)
    (out / "bolt/bolt.0003.png").unlink()
    seen = []
    real = extract.extract_scene

    def counting(stage, *a, **k):
        seen.append(stage.GetRootLayer().identifier)
        return real(stage, *a, **k)

    monkeypatch.setattr(extract, "extract_scene", counting)
    turntable.clear_scene_cache()
    code, so, se = cli(*args, "--resume")
    assert code == 0, se
    doc = json.loads(so)
    assert {a["name"]: (a["rendered"], a["kept"]) for a in doc["assets"]} == \
        {"apple": (0, 4), "bolt": (1, 3), "crate": (0, 4)}
    assert [Path(p).name for p in seen] == ["bolt.usda"]
    assert _frames(out) == full
