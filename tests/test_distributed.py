"""Turntable batches on a real Dask cluster (LocalCluster, worker processes on 127.0.0.1).

One cluster of 2 single-threaded worker processes serves the module; every batch is
compared byte for byte with the same batch rendered locally.
"""
import json
import os
import signal
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

pytest.importorskip("distributed", reason="dask[distributed] is not installed (pip install hierusd[dask])")

from _stages import make_stage  # noqa: E402

SMALL = ("--frames", "4", "--size", "64x64")
LIMIT_S = 120  # no test of this module may hang: SIGALRM fails it


@pytest.fixture(autouse=True)
def _bounded():
    def stop(signum, frame):
        raise TimeoutError(f"test_distributed: over {LIMIT_S} s")

    old = signal.signal(signal.SIGALRM, stop)
    signal.alarm(LIMIT_S)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, old)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """2 worker processes x 1 thread; faults armed for the assets anvil, doomed, flaky, sour."""
    import dask
    from distributed import LocalCluster

    from hierusd.batch.distributed import close_clients

    marks = tmp_path_factory.mktemp("faults")
    old_env = os.environ.get("HIERUSD_FAULT")
    # workers (and the ones a nanny restarts) inherit this environment
    os.environ["HIERUSD_FAULT"] = (f"crash-once:anvil:{marks / 'anvil'},crash:doomed,"
                                   f"error-once:flaky:{marks / 'flaky'},error:sour")
    old_alarm = signal.signal(signal.SIGALRM, lambda *a: (_ for _ in ()).throw(TimeoutError("cluster start")))
    signal.alarm(60)
    try:
        with dask.config.set({"distributed.scheduler.allowed-failures": 2}):
            lc = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                              dashboard_address=None, silence_logs=50,
                              scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})  # no fixed 8787
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old_alarm)
    lc.fault_marks = marks
    try:
        yield lc
    finally:
        close_clients()
        lc.close(timeout=20)
        if old_env is None:
            os.environ.pop("HIERUSD_FAULT", None)
        else:
            os.environ["HIERUSD_FAULT"] = old_env


def _bytes(folder: Path, skip_json=True) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and not (skip_json and p.suffix == ".json")}


def _doc(out: str) -> dict:
    doc = json.loads(out)
    doc.pop("seconds")
    for a in doc["assets"]:
        a.pop("seconds")
    return doc


def _steps(err: str) -> tuple:
    """The per-asset progress lines: the counters, and the statuses (completion order differs between runs)."""
    lines = [line.split(" ", 2) for line in err.splitlines() if line.startswith("turntable ")]
    return [c for _, c, _ in lines], sorted(rest for _, _, rest in lines)


def _junit(path: Path) -> list:
    root = ET.parse(path).getroot()
    return sorted((c.get("classname"), c.get("name"), [ch.tag for ch in c]) for c in root.iter("testcase"))


# ------------------------------------------------------------------------------ without a cluster


def test_without_scheduler_dask_is_never_imported(assets, tmp_path):
    code = (
        "import sys\n"
        "from hierusd.cli.main import main\n"
        "import hierusd.batch.distributed\n"  # the module itself imports no dask either
        f"rc = main(['turntable', {str(assets / 'apple.usda')!r}, '-o', {str(tmp_path / 'o')!r}, "
        "'--frames', '2', '--size', '32x32', '-q'])\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed'))\n"
        "print(rc, bad)\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("HIERUSD_SCHEDULER", "HIERUSD_FAULT")}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[-1] == "0 []"


def test_collect_without_scheduler_and_unreachable_scheduler_are_input_errors(cli, assets, tmp_path, monkeypatch):
    import hierusd.batch.distributed as hd

    monkeypatch.delenv("HIERUSD_SCHEDULER", raising=False)
    code, out, err = cli("turntable", assets / "apple.usda", "-o", tmp_path / "o", *SMALL, "--collect")
    assert (code, out) == (2, "")
    assert err == "hierusd turntable: error: --collect: --collect needs --scheduler (it brings frames back from " \
                  "Dask workers)\n"
    monkeypatch.setattr(hd, "CONNECT_TIMEOUT", 1.0)
    monkeypatch.setenv("HIERUSD_SCHEDULER", "tcp://127.0.0.1:9")  # the environment default
    code, out, err = cli("turntable", assets / "apple.usda", "-o", tmp_path / "o", *SMALL)
    assert (code, out) == (2, "")
    assert err.startswith("hierusd turntable: error: --scheduler: cannot reach the Dask scheduler at "
                          "tcp://127.0.0.1:9: ")
    assert "Traceback" not in err and not (tmp_path / "o").exists()


# ------------------------------------------------------------------------------ on the cluster


def test_cluster_batch_equals_local_bytes_reports_and_progress(cli, cluster, assets, tmp_path, monkeypatch):
    from distributed import get_task_stream

    from hierusd.batch.distributed import get_client

    monkeypatch.chdir(tmp_path)  # relative paths: workers get absolute ones, reports keep these
    monkeypatch.delenv("HIERUSD_SCHEDULER", raising=False)
    args = ("turntable", "assets/*.usda", *SMALL, "--gif", "--sheet", "--json")
    addr = cluster.scheduler_address
    runs = {}
    client = get_client(addr)
    with get_task_stream(client=client) as ts:
        for tag, extra in (("dask", ("--scheduler", addr)), ("collect", ("--scheduler", addr, "--collect")),
                           ("chunks", ("--scheduler", addr, "--jobs", "4"))):
            runs[tag] = cli(*args, "-o", tag, "--junit", f"{tag}.xml", *extra)
    monkeypatch.setenv("HIERUSD_SCHEDULER", "")  # empty: local
    runs["local"] = cli(*args, "-o", "local", "--junit", "local.xml")
    for tag, (code, out, err) in runs.items():
        assert code == 0, (tag, err)
    tasks = [t for t in ts.data if t["key"].startswith("remote_unit")]
    workers = set(cluster.scheduler.workers)
    # 3 assets on 2 slots: 2 frame chunks + 1 finish each; --collect finishes here; --jobs 4: 3 chunks
    assert len(tasks) == 9 + 6 + 12 and {t["worker"] for t in tasks} <= workers
    want = _bytes(tmp_path / "local")
    assert len([n for n in want if n.endswith(".png") and ".sheet" not in n]) == 12
    local_doc = _doc(runs["local"][1])
    for tag in ("dask", "collect", "chunks"):
        got = _bytes(tmp_path / tag)
        assert sorted(got) == sorted(want), tag
        for name in want:
            assert got[name] == want[name], f"{tag}: {name} differs from the local batch"
        doc = _doc(runs[tag][1])
        assert doc["jobs"] == (4 if tag == "chunks" else 2)
        doc["jobs"] = local_doc["jobs"]
        assert json.dumps(doc, sort_keys=True).replace(f'"{tag}/', '"local/') == json.dumps(local_doc, sort_keys=True)
        assert _steps(runs[tag][2]) == _steps(runs["local"][2])
        assert _junit(tmp_path / f"{tag}.xml") == _junit(tmp_path / "local.xml")
    assert "ok apple: 4 frames (4 rendered, 0 kept)" in runs["dask"][2]


def test_resume_across_cluster_runs_shared_and_collect(cli, cluster, assets, tmp_path):
    out = tmp_path / "o"
    base = ("turntable", assets / "*.usda", "-o", out, *SMALL, "--json", "--scheduler", cluster.scheduler_address)
    code, so, se = cli(*base)
    assert code == 0, se
    full = _bytes(out)
    for victim in ("apple/apple.0002.png", "bolt/bolt.0004.png", "bolt/bolt.0001.png"):
        (out / victim).unlink()
    for extra, rendered, kept in ((("--collect",), 3, 9), ((), 0, 12), (("--collect",), 0, 12)):
        code, so, se = cli(*base, "--resume", *extra)
        doc = json.loads(so)
        assert code == 0, se
        assert (doc["summary"]["rendered"], doc["summary"]["kept"]) == (rendered, kept), extra
        assert _bytes(out) == full  # the re-rendered frames are the same bytes
    (out / "crate/crate.0003.png").unlink()
    make_stage(assets / "apple.usda", "Y", offset=(0.0, 2.0, 0.0))  # an edit invalidates only its asset
    doc = json.loads(cli(*base, "--resume")[1])
    assert {a["name"]: (a["rendered"], a["kept"]) for a in doc["assets"]} == \
        {"apple": (4, 0), "bolt": (0, 4), "crate": (1, 3)}


def test_golden_checks_on_the_cluster_and_with_collect(cli, cluster, assets, tmp_path):
    gold = tmp_path / "gold"
    addr = cluster.scheduler_address
    code, so, se = cli("turntable", assets / "apple.usda", "-o", tmp_path / "a", *SMALL, "--golden", gold,
                       "--update-golden", "--scheduler", addr, "--collect")
    assert code == 0, se
    assert sorted(p.name for p in (gold / "apple").iterdir()) == \
        [f"apple.000{i}.png" for i in range(1, 5)] + ["apple.golden.json"]  # the frames and their options
    make_stage(assets / "apple.usda", "Z")  # the ball is now up +Z: the frames differ from the goldens
    docs, juni = {}, {}
    for tag, extra in (("local", ()), ("dask", ("--scheduler", addr)), ("collect", ("--scheduler", addr, "--collect"))):
        junit = tmp_path / f"{tag}.xml"
        code, so, se = cli("turntable", assets / "apple.usda", "-o", tmp_path / tag, *SMALL,
                           "--golden", gold, "--json", "--junit", junit, *extra)
        assert code == 1, se
        docs[tag] = json.loads(so)["assets"][0]
        juni[tag] = _junit(junit)
        assert docs[tag]["status"] == "golden-failed"
    checks = docs["local"]["golden"]
    assert sum(c["status"] == "fail" for c in checks) >= 2
    for tag in ("dask", "collect"):
        assert json.dumps(docs[tag]["golden"]).replace(f"/{tag}/", "/local/") == json.dumps(checks), tag
        assert juni[tag] == juni["local"]
        for c in checks:  # the difference images too, byte for byte
            if c["diff"]:
                assert Path(c["diff"].replace("/local/", f"/{tag}/")).read_bytes() == Path(c["diff"]).read_bytes()


def test_worker_killed_mid_batch_the_batch_still_completes(cli, cluster, assets, tmp_path):
    import psutil

    from hierusd.batch.distributed import get_client

    make_stage(assets / "anvil.usda", "Z", offset=(1.0, 1.0, 1.0))
    client = get_client(cluster.scheduler_address)
    client.wait_for_workers(2, timeout=60)
    before = set(client.run(os.getpid).values())
    assert len(before) == 2
    code, so, se = cli("turntable", assets / "*.usda", "-o", tmp_path / "o", *SMALL, "--json",
                       "--scheduler", cluster.scheduler_address)
    assert code == 0, se
    assert (cluster.fault_marks / "anvil").exists()  # the unit really started and killed its worker
    assert any(not psutil.pid_exists(p) for p in before)
    doc = json.loads(so)
    assert doc["summary"] == {"assets": 4, "ok": 4, "failed": 0, "frames": 16, "rendered": 16, "kept": 0,
                              "golden_checks": 0, "golden_failed": 0, "skipped_by_shard": 0, "skipped": 0,
                              "stale_goldens": 0}
    code, so, se = cli("turntable", assets / "*.usda", "-o", tmp_path / "local", *SMALL)
    assert code == 0, se
    assert _bytes(tmp_path / "o") == _bytes(tmp_path / "local")


def test_internal_failure_is_retried_per_dask_then_reported(cli, cluster, assets, tmp_path):
    make_stage(assets / "flaky.usda", "Y")  # fails once: the retry renders it
    make_stage(assets / "sour.usda", "Y")  # fails every time
    junit = tmp_path / "j.xml"
    code, so, se = cli("turntable", assets / "*.usda", "-o", tmp_path / "o", *SMALL, "--json", "--junit", junit,
                       "--scheduler", cluster.scheduler_address, "--retries", "1")
    assert code == 1
    assert (cluster.fault_marks / "flaky").exists()
    by = {a["name"]: a for a in json.loads(so)["assets"]}
    assert {n: a["status"] for n, a in by.items()} == {"apple": "ok", "bolt": "ok", "crate": "ok", "flaky": "ok",
                                                       "sour": "failed"}
    assert by["flaky"]["rendered"] == 4
    assert by["sour"]["error_kind"] == "internal"
    assert by["sour"]["error"] == "RuntimeError: injected fault (error) (failed 2 times on the Dask cluster)"
    assert f"hierusd turntable: error: {assets / 'sour.usda'}: RuntimeError: injected fault (error)" in se
    errors = [c.get("classname") for c in ET.parse(junit).getroot().iter("testcase") if c.find("error") is not None]
    assert errors == ["hierusd.turntable.sour"]


def test_bad_stage_fails_alone_with_the_local_message(cli, cluster, assets, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # messages name the stage as given, as a local batch does
    (assets / "broken.usda").write_text('#usda 1.0\ndef Xform "W" {\n  bad bad\n')
    runs = {}
    for tag, extra in (("local", ()), ("dask", ("--scheduler", cluster.scheduler_address))):
        code, so, se = cli("turntable", "assets/*.usda", "-o", tag, *SMALL, "--json", *extra)
        assert code == 2
        by = {a["name"]: (a["status"], a["error_kind"], a["error"]) for a in json.loads(so)["assets"]}
        runs[tag] = (by, [line for line in se.splitlines() if "error:" in line])
    by, errors = runs["dask"]
    assert {n: v[:2] for n, v in by.items()} == {"apple": ("ok", None), "bolt": ("ok", None),
                                                 "crate": ("ok", None), "broken": ("failed", "input")}
    assert errors[0].startswith("hierusd turntable: error: assets/broken.usda:") and "cannot open as USD" in errors[0]
    assert runs["dask"] == runs["local"]
    assert "Traceback" not in "".join(errors)


def test_worker_that_always_dies_is_reported_the_rest_finishes(cli, cluster, assets, tmp_path):
    from hierusd.batch.distributed import get_client

    get_client(cluster.scheduler_address).wait_for_workers(2, timeout=60)
    make_stage(assets / "doomed.usda", "Y")  # kills every worker it runs on (allowed-failures = 2)
    code, so, se = cli("turntable", assets / "*.usda", "-o", tmp_path / "o", *SMALL, "--json",
                       "--scheduler", cluster.scheduler_address)
    assert code == 1
    by = {a["name"]: a for a in json.loads(so)["assets"]}
    assert by["doomed"]["status"] == "failed" and by["doomed"]["error_kind"] == "crash"
    assert by["doomed"]["error"].startswith("the Dask worker process died while rendering this asset")
    assert all(by[n]["status"] == "ok" and by[n]["rendered"] == 4 for n in ("apple", "bolt", "crate"))
    assert not list((tmp_path / "o").glob("doomed/*.png"))


def test_workers_with_another_hierusd_version_are_refused(cli, cluster, assets, tmp_path, monkeypatch):
    from hierusd import _version
    from hierusd.batch.distributed import get_client

    # the test above killed workers: let the nannies bring them back before the client asks them
    get_client(cluster.scheduler_address).wait_for_workers(2, timeout=60)
    real = _version.__version__  # what the workers run
    monkeypatch.setattr(_version, "__version__", "9.9.9")  # this client "upgraded", the workers did not
    code, out, err = cli("turntable", assets / "apple.usda", "-o", tmp_path / "o", *SMALL,
                         "--scheduler", cluster.scheduler_address)
    assert (code, out) == (2, "")
    assert err.startswith("hierusd turntable: error: --scheduler: Dask worker tcp://127.0.0.1:")
    import re

    # (the workers a nanny is still restarting after the tests above are not asked)
    assert re.search(rf" runs hierusd {re.escape(real)}, this client runs hierusd 9\.9\.9 "
                     r"\(([12]) of \1 workers differ; install the same hierusd on every worker\)\n$", err), err
    assert not (tmp_path / "o").exists()
