"""Batch workers: a warm, thread-free fork server; units prepared by the parent need no USD in the worker."""
import os
import sys
from pathlib import Path

import pytest

from hierusd.batch.units import Preparer as _Preparer, run_unit
from hierusd.turntable.plan import TurntableOptions
from hierusd.batch.workers import WorkerPool

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="reads /proc")


def _status(pid: int) -> dict:
    lines = Path(f"/proc/{pid}/status").read_text().splitlines()
    return dict(line.split(":\t", 1) for line in lines if ":\t" in line)


def report_worker(unit: dict) -> dict:
    """Runs in a worker: what it inherited from the fork server, before and after rendering a frame."""
    inherited = {"numba": "numba" in sys.modules, "usd": "pxr.Usd" in sys.modules,
                 "raster": "hierusd.raster" in sys.modules}  # before this function imports anything
    import numba.np.ufunc.parallel as par
    from numba.core.registry import CPUDispatcher

    loaded = sum(len(v.overloads) for name, mod in list(sys.modules.items()) if name.startswith("hierusd.raster")
                 for v in vars(mod).values() if isinstance(v, CPUDispatcher))
    import numba

    from hierusd.raster.vertex import serial_only

    out = {"ok": True, "inherited": inherited, "loaded_kernels": loaded, "serial": serial_only(),
           "numba_threads": numba.config.NUMBA_NUM_THREADS, "fault": os.environ.get("HIERUSD_FAULT")}
    if unit.get("unit"):
        out["result"] = run_unit(unit["unit"])
        out["usd_after"] = "pxr.Usd" in sys.modules
    out["pool_started"] = bool(par._is_initialized)
    return out


def _run(units, threads=1, jobs=1):
    here = str(Path(__file__).parent)
    if here not in sys.path:
        sys.path.insert(0, here)  # the workers import report_worker from this file
    import test_workers

    got = []
    WorkerPool(jobs, threads, fn=test_workers.report_worker).run(units, lambda u, r: got.append(r) or [])
    return got


def test_fork_server_is_loaded_warm_and_starts_no_thread(monkeypatch):
    from multiprocessing import forkserver

    monkeypatch.setenv("HIERUSD_FAULT", "none:x")  # the worker sees this process's environment, not the server's
    (r,) = _run([{}])
    assert r["inherited"] == {"numba": True, "usd": False, "raster": True}
    assert r["loaded_kernels"] > 0  # the kernels came loaded: the server rendered once
    assert r["serial"] and not r["pool_started"]  # a one-thread worker uses the serial twins, no thread pool
    assert r["fault"] == "none:x"
    st = _status(forkserver._forkserver._forkserver_pid)
    assert st["Threads"] == "1"  # no OpenBLAS, TBB, OpenMP or numba pool: forking it is safe
    assert int(st["SigIgn"], 16) & (1 << 1)  # Ctrl-C (SIGINT) is left to the parent


def test_threads_per_worker_reach_numba():
    (r,) = _run([{}], threads=3)  # another count than the server's: the server is started again
    assert r["numba_threads"] == 3 and not r["serial"]
    (r,) = _run([{}], threads=1)  # a one-thread worker takes any server
    assert r["serial"]


def test_prepared_units_render_the_same_bytes_without_usd_in_the_worker(tmp_path):
    from _stages import make_stage

    make_stage(tmp_path / "apple.usda", "Z")
    opts = TurntableOptions(frames=3, size=(40, 30), sheet=True).to_dict()

    def units(out):
        frames = {"kind": "frames", "asset": "apple", "stage": str(tmp_path / "apple.usda"), "out_dir": str(out),
                  "options": opts, "indices": [0, 1, 2], "resume": False}
        return frames, dict(frames, kind="finish", indices=[])

    # in this process, as --jobs 1 runs them: each unit opens the stage
    f, fin = units(tmp_path / "here")
    r = run_unit(f)
    assert r["ok"], r
    assert run_unit(dict(fin, results=[{"key": r["key"], "checks": []}]))["ok"]
    # prepared here, run in a worker
    prep = _Preparer()
    f, fin = units(tmp_path / "worker")
    prep(f)
    (w,) = _run([{"unit": f}])
    assert w["result"]["ok"], w
    assert not w["usd_after"]  # the worker never loaded USD
    fin = dict(fin, results=[{"key": w["result"]["key"], "checks": []}])
    prep(fin)
    assert fin["prepared"]["camera_layer"].startswith(b"#usda 1.0") and fin["prepared"]["scenes"] == {}
    assert prep.cache == {}  # the asset's data is let go once its last unit has it
    prep(fin)  # asked again before sending: unchanged, nothing opened again
    assert fin["prepared"]["for"] == "finish" and prep.cache == {}
    (w,) = _run([{"unit": fin}])
    assert w["result"]["ok"] and not w["usd_after"], w
    a = {p.name: p.read_bytes() for p in (tmp_path / "here").iterdir()}
    b = {p.name: p.read_bytes() for p in (tmp_path / "worker").iterdir()}
    assert sorted(a) == sorted(b) == ["apple.0001.png", "apple.0002.png", "apple.0003.png", "apple.sheet.png",
                                      "apple.turntable.json", "apple.turntable.usda"]  # and no hidden file
    for name in a:
        if name.endswith(".json"):  # names its own folder
            assert a[name].replace(b"/here", b"/worker") == b[name]
        else:
            assert a[name] == b[name], name


def test_a_stage_the_parent_cannot_prepare_is_sent_as_it_is(tmp_path):
    (tmp_path / "broken.usda").write_text('#usda 1.0\ndef Xform "W" {\n  bad bad\n')
    unit = {"kind": "frames", "asset": "broken", "stage": str(tmp_path / "broken.usda"), "out_dir": str(tmp_path),
            "options": TurntableOptions(frames=2).to_dict(), "indices": [0, 1]}
    _Preparer()(unit)
    assert "prepared" not in unit  # its worker opens it and reports the error, as without preparation
    r = run_unit(unit)
    assert not r["ok"] and r["kind"] == "input" and "cannot open as USD" in r["error"]


WARM_COVERAGE = """
import sys
from hierusd import extract_scene, open_stage, raster
from hierusd.batch import workers
from hierusd.geometry.camera import frame_bounds
from hierusd.raster import framebuffer, kernels, pipeline, vertex

workers.warm()
disp = [v for m in (framebuffer, kernels, pipeline, vertex) for v in vars(m).values() if hasattr(v, "overloads")]
before = {id(d): set(d.signatures) for d in disp}
dl = extract_scene(open_stage(sys.argv[1]))
cam = frame_bounds(dl.computed_bounds(), "Y", 30, 20, aspect=4 / 3)
raster.set_serial(True)  # as a one-thread worker renders
raster.render(dl, cam, 128, 96)
raster.render(dl, cam, 64, 48)
print(sum(len(set(d.signatures) - before[id(d)]) for d in disp))
"""


def test_the_servers_warm_up_loads_every_kernel_a_turntable_frame_calls():
    """A worker's first frame must not load kernels the fork server did not (about 15 ms each, per worker)."""
    import subprocess

    stage = Path(__file__).resolve().parent.parent / "samples" / "stages" / "gprims.usda"
    r = subprocess.run([sys.executable, "-c", WARM_COVERAGE, str(stage)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split()[-1] == "0"
