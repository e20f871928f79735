"""
Batch turntables: many stages, worker processes, shards, resume, reports. L4.

The work is a list of *units*, each a plain dict handled by :func:`run_unit` (a
top-level, picklable function of plain arguments, so the same units can be sent to
any process pool or cluster). A unit either renders some frames of one asset
(``"frames"``) or, once all of that asset's frames exist, assembles its GIF, contact
sheet, camera layer and record (``"finish"``). A unit never raises: it returns a dict
with ``ok`` and, on failure, the error's kind (``input``, ``internal``; the pool adds
``crash`` and ``timeout``).

With ``jobs > 1`` (or a ``timeout``) units run in :class:`hierusd.workers.WorkerPool`
processes started from a clean fork server; a worker that dies (segfault, SIGKILL, out
of memory) or overruns the timeout fails only the unit it was running, and a fresh
worker takes its place. With ``jobs == 1`` they run in this process.

The stage list and its shards come from :mod:`hierusd.batchinputs` (:func:`collect_stages`,
:func:`select_shard`); the outcome is a :class:`hierusd.batchreport.BatchReport`.
"""
from __future__ import annotations

import math
import os
import signal
import time as _time
import traceback
from collections import deque
from pathlib import Path
from typing import Callable, Sequence

from ._types import PathLike
from .batchinputs import collect_stages, parse_shard, select_shard  # noqa: F401  (public here too)
from .batchreport import AssetReport, BatchReport
from .errors import InputError
from .turntable import (check_golden, finish_turntable, camera_layer_bytes, prepare_turntable,  # noqa: F401
                        render_frames)
from .turntableplan import TurntableOptions, check_out_folder, plan_turntable

# ---------------------------------------------------------------------------------------------
# units


def _fault(stage: str, frames_done: int = 0, where: str = "unit") -> None:
    """Fault injection for tests: ``HIERUSD_FAULT=crash:NAME`` kills the worker on asset NAME,
    ``hang:NAME`` makes it hang there, ``exit-after:N`` kills the process after N frames,
    ``crash-prepare:NAME`` kills the process preparing NAME (opening and extracting it)."""
    spec = os.environ.get("HIERUSD_FAULT", "")
    if not spec:
        return
    kind, _, arg = spec.partition(":")
    if where == "prepare":
        if kind == "crash-prepare" and Path(stage).stem == arg:
            os.kill(os.getpid(), signal.SIGKILL)
        return
    if kind == "crash" and Path(stage).stem == arg:
        os.kill(os.getpid(), signal.SIGKILL)
    if kind == "hang" and Path(stage).stem == arg:
        _time.sleep(3600)
    if kind == "exit-after" and frames_done >= int(arg):
        os.kill(os.getpid(), signal.SIGKILL)


def run_unit(unit: dict, on_frame: Callable[[int, str], None] | None = None) -> dict:
    """
    Run one unit of batch work; never raises.

    Parameters
    ----------
    unit : dict
      Plain values: ``kind`` (``"frames"`` or ``"finish"``), ``asset``, ``stage``, ``out_dir``,
      ``options`` (:meth:`TurntableOptions.to_dict`), ``indices`` (frames), ``resume``,
      and for ``finish`` the frame units' results (``results``). Optionally ``prepared``
      (:func:`hierusd.turntable.prepare_turntable`, made by the sender): the unit then
      does not open the stage.
    on_frame : callable, optional
      ``on_frame(index, status)`` after each frame (in-process use; not sent to workers).

    Returns
    -------
    result : dict
      ``ok`` plus the step's plain outputs, or ``error``, ``kind`` (``"input"``/``"internal"``)
      and ``traceback``.
    """
    t0 = _time.perf_counter()
    try:
        options = TurntableOptions.from_dict(unit["options"])
        plan = plan_turntable(unit["stage"], unit["out_dir"], options, unit["asset"])
        _fault(unit["stage"])
        if unit["kind"] == "frames":
            done = [0]
            user_cb = on_frame

            def frame_cb(i, status):
                if status == "rendered":
                    done[0] += 1
                    _fault("", done[0])
                if user_cb:
                    user_cb(i, status)

            res = render_frames(unit["stage"], plan, options, unit["indices"], resume=unit.get("resume", False),
                                on_frame=frame_cb if (on_frame or os.environ.get("HIERUSD_FAULT")) else None,
                                prepared=unit.get("prepared"))
        elif unit["kind"] == "finish":
            res = {"outputs": finish_turntable(unit["stage"], plan, options, unit.get("results", []),
                                               prepared=unit.get("prepared"))}
        else:
            raise ValueError(f"unknown unit kind {unit['kind']!r}")
        res["ok"] = True
    except InputError as exc:
        res = {"ok": False, "kind": "input", "error": str(exc), "traceback": ""}
    except Exception as exc:  # a bug or an environment failure: keep the traceback
        res = {"ok": False, "kind": "internal", "error": f"{type(exc).__name__}: {exc}",
               "traceback": traceback.format_exc()}
    res["unit_seconds"] = _time.perf_counter() - t0
    res["pid"] = os.getpid()
    return res


class _Preparer:
    """
    The parent's share of a worker pool's work: each asset opened and extracted once, for the workers.

    ``prepare(unit)`` attaches the asset's :func:`~hierusd.turntable.prepare_turntable`
    to the unit (the scene for frame units; for the finishing unit, the camera layer's
    bytes), so that workers need no USD: the pool calls it for the first units while the
    workers' fork server is still loading, and for the next unit while the workers render.

    The opening happens in a child process forked from this one (which has not loaded USD,
    so it has no USD threads to fork), so that a stage that crashes or hangs USD costs only
    the preparation, as it cost only a worker before: an asset that cannot be prepared is
    sent as it is, and its worker opens it and reports why it fails (a crash, a timeout,
    the error). Where USD is loaded here already (a Python caller), or off Linux, the
    preparation runs in this process.
    """

    def __init__(self, timeout: float | None = None, in_process: bool = False):
        self.cache: dict[str, dict | None] = {}
        self.in_process = in_process  # jobs=1: the units run here too, so the preparation does
        self.finished: set[str] = set()  # assets whose finishing unit has its share (their data is let go)
        self.timeout = timeout
        self._child: tuple | None = None  # (pid, connection) of the preparing process

    def __call__(self, unit: dict) -> None:
        name, kind = unit["asset"], unit["kind"]
        if (unit.get("prepared") or {}).get("for") == kind or name in self.finished:
            return  # done already (the pool asks again before sending), or let go
        if name not in self.cache:
            self.cache[name] = self._prepare(unit)
        prepared = self.cache[name]
        unit.pop("prepared", None)  # a finishing unit starts as a copy of a frame unit
        if prepared is not None and kind in prepared:
            unit["prepared"] = prepared[kind]
        if kind == "finish":
            self.finished.add(name)
            self.cache.pop(name, None)

    def _prepare(self, unit: dict) -> dict | None:
        import sys

        job = {k: unit[k] for k in ("stage", "out_dir", "options", "asset")}
        job["resume"] = bool(unit.get("resume"))
        if self.in_process or "pxr" in sys.modules or not sys.platform.startswith("linux"):  # (macOS: fork)
            return _prepare_unit(job)
        if self._child is None:
            self._child = _fork_preparer()
        pid, conn = self._child
        try:
            _send(conn, job)
            if not conn.poll(self.timeout):
                raise TimeoutError
            return conn.recv()
        except (EOFError, OSError, TimeoutError):  # it died or hangs on this asset: the worker will say why
            self.close()
            return None

    def close(self) -> None:
        """Stop the preparing process (idempotent)."""
        if self._child is None:
            return
        pid, conn = self._child
        self._child = None
        try:
            _send(conn, None)
        except (BrokenPipeError, OSError):
            pass
        conn.close()
        deadline = _time.monotonic() + 2.0
        while True:
            done, _status = os.waitpid(pid, os.WNOHANG)
            if done:
                return
            if _time.monotonic() > deadline:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                return
            _time.sleep(0.005)


def _send(conn, obj) -> None:
    """`conn.send` that raises BrokenPipeError when the other end is gone (the CLI restores the
    default SIGPIPE, which would otherwise end this process)."""
    old = signal.signal(signal.SIGPIPE, signal.SIG_IGN)
    try:
        conn.send(obj)
    finally:
        signal.signal(signal.SIGPIPE, old)


def _prepare_unit(job: dict) -> dict | None:
    """An asset's prepared data for its frame and finishing units, or None when it cannot be read here."""
    _fault(job["stage"], where="prepare")  # wherever it runs: a crash here is what a USD crash would be
    try:
        options = TurntableOptions.from_dict(job["options"])
        plan = plan_turntable(job["stage"], job["out_dir"], options, job["asset"])
        # a resumed asset whose frames are all there is not extracted (its frames are kept)
        prepared = prepare_turntable(job["stage"], options, resume_plan=plan if job.get("resume") else None)
        layer = camera_layer_bytes(plan, options, prepared)
    except Exception:  # the worker meets the same problem and reports it
        return None
    return {"frames": dict(prepared, **{"for": "frames"}),
            "finish": dict(prepared, scenes={}, camera_layer=layer, **{"for": "finish"})}


def _fork_preparer() -> tuple:
    """A child of this process that prepares the jobs it receives, one at a time, until None."""
    from multiprocessing import Pipe

    ours, theirs = Pipe()
    pid = os.fork()
    if pid == 0:  # the child: never returns into the caller's stack
        try:
            ours.close()
            signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
            while True:
                job = theirs.recv()
                if job is None:
                    break
                theirs.send(_prepare_unit(job))
        except BaseException:  # noqa: BLE001 - a child must not unwind into the parent's code
            pass
        finally:
            os._exit(0)
    theirs.close()
    return pid, ours


# ---------------------------------------------------------------------------------------------
# the batch


def _chunks(frames: int, n_assets: int, jobs: int) -> list[list[int]]:
    """Frame indices of each unit of one asset: one unit, or (few assets, many jobs) strided shares."""
    if jobs <= 1 or n_assets >= 2 * jobs:
        return [list(range(frames))]
    k = min(frames, math.ceil(2 * jobs / n_assets))
    return [list(range(frames))[j::k] for j in range(k)]


def batch_turntables(stages: Sequence[PathLike], out_dir: PathLike, *, options: TurntableOptions | None = None,
                     jobs: int = 1, shard: tuple[int, int] | None = None, resume: bool = False,
                     threads: int | None = None, progress: Callable[[AssetReport, int, int], None] | None = None,
                     frame_progress: Callable[[int, int], None] | None = None, timeout: float | None = None,
                     scheduler=None, collect: bool = False, retries: int = 1,
                     **option_kwargs) -> BatchReport:
    """
    Render the turntables of many stages, each into ``out_dir/NAME/``.

    Parameters
    ----------
    stages : sequence of path
      Stage files (see :func:`collect_stages` for globs and manifests). Names (file stems)
      must be unique.
    out_dir : path
      Output root; asset NAME goes to ``out_dir/NAME/``; goldens are looked up in
      ``golden/NAME/`` when `options.golden` is set.
    options : TurntableOptions, optional
      Shared by every asset; or give its fields as keyword arguments.
    jobs : int
      Worker processes (1: render in this process).
    shard : (K, N), optional
      Render only this shard's assets (see :func:`select_shard`).
    resume : bool
      Keep frames whose inputs (stage layers' content, options, hierusd version) are unchanged.
    threads : int, optional
      Rasteriser threads per worker process (default: cores // jobs).
    progress : callable, optional
      ``progress(asset_report, done, total)`` after each asset.
    timeout : float, optional
      Seconds a unit of work (a share of one asset's frames, or its finishing) may take
      in a worker before the worker is killed and the asset fails (``error_kind``
      ``"timeout"``); runs even ``jobs=1`` in a worker process.
    frame_progress : callable, optional
      ``frame_progress(frames_done, frames_total)`` as frames finish (per frame with
      ``jobs=1``, per unit of work otherwise).
    scheduler : str or distributed.Client, optional
      ``tcp://HOST:PORT`` of a Dask scheduler: the same units run on that cluster
      (:func:`hierusd.distributed.run_units`); `jobs` then defaults to the cluster's threads.
    collect : bool
      With `scheduler`: workers return the encoded frames and this process writes them.
    retries : int
      With `scheduler`: Dask ``retries=`` of a unit that fails with an internal error.

    Returns
    -------
    report : BatchReport
      One AssetReport per asset; a failing asset never stops the others.
    """
    t0 = _time.perf_counter()
    if options is None:
        options = TurntableOptions(**option_kwargs)
    elif option_kwargs:
        raise TypeError("give either options or option keyword arguments, not both")
    if timeout is not None and not (timeout > 0 and math.isfinite(timeout)):
        raise InputError(None, "--timeout", f"timeout must be a number of seconds > 0, got {timeout!r}")
    if not isinstance(jobs, int) or jobs < 1:
        raise InputError(None, "--jobs", f"jobs must be a whole number >= 1, got {jobs!r}")
    stages = [os.fspath(s) for s in stages]
    if not stages:
        raise InputError(None, None, "no stages to render")
    from .turntableplan import asset_name

    by_name: dict[str, str] = {}
    for s in stages:
        n = asset_name(s)
        if n in by_name and os.path.abspath(by_name[n]) != os.path.abspath(s):
            raise InputError(s, None, f"asset name {n!r} is also the name of {by_name[n]}; outputs would collide "
                                      f"in {Path(out_dir) / n} (rename one, or render them in separate runs)")
        by_name[n] = s
    check_out_folder(out_dir)
    if options.golden:
        if options.update_golden:
            check_out_folder(options.golden)
        elif Path(options.golden).exists() and not Path(options.golden).is_dir():
            raise InputError(options.golden, None, "the golden folder is a file, not a folder")
    if collect and scheduler is None:
        raise InputError(None, "--collect", "--collect needs --scheduler (it brings frames back from Dask workers)")
    if scheduler is not None and jobs == 1:
        from .distributed import cluster_slots

        jobs = cluster_slots(scheduler)  # frame chunks planned for the cluster's slots, as for a local pool
    chosen = set(select_shard(list(by_name), shard))
    skipped = sorted(by_name[n] for n in by_name if n not in chosen)
    names = sorted(chosen)
    out_dir = Path(out_dir)
    opt_dict = options.to_dict()

    reports: dict[str, AssetReport] = {}
    remaining: dict[str, int] = {}
    results: dict[str, list] = {}
    units: list[dict] = []
    for n in names:
        stage = by_name[n]
        adir = out_dir / n
        o = dict(opt_dict)
        if options.golden:
            o["golden"] = str(Path(options.golden) / n)
        reports[n] = AssetReport(name=n, stage=stage, out_dir=str(adir), frames=options.frames)
        chunks = _chunks(options.frames, len(names), jobs)
        remaining[n] = len(chunks)
        results[n] = []
        for idx in chunks:
            units.append({"kind": "frames", "asset": n, "stage": stage, "out_dir": str(adir), "options": o,
                          "indices": idx, "resume": bool(resume)})
    done_count = [0]

    def asset_done(rep: AssetReport):
        done_count[0] += 1
        if progress:
            progress(rep, done_count[0], len(names))

    def fail(rep: AssetReport, result: dict):
        if rep.error:
            return
        rep.status = "failed"
        rep.error = result.get("error", "failed")
        rep.error_kind = result.get("kind", "internal")
        rep.traceback = result.get("traceback", "")

    frames_total = options.frames * len(names)
    frames_done = [0]

    def frame_tick(n: int):
        frames_done[0] += n
        if frame_progress:
            frame_progress(frames_done[0], frames_total)

    def on_done(unit: dict, result: dict) -> list:
        rep = reports[unit["asset"]]
        rep.seconds += float(result.get("unit_seconds", 0.0))
        if unit["kind"] == "frames":
            remaining[rep.name] -= 1
            if not unit.get("_ticked"):
                frame_tick(len(unit["indices"]))
            if result.get("ok"):
                results[rep.name].append(result)
                rep.rendered += len(result["rendered"])
                rep.kept += len(result["kept"])
                rep.checks.extend(result["checks"])
            else:
                fail(rep, result)
            if remaining[rep.name] == 0:
                if rep.error:
                    asset_done(rep)
                    return []
                slim = [{"key": r["key"], "checks": r["checks"]} for r in results[rep.name]]
                return [dict(unit, kind="finish", indices=[], results=slim)]
            return []
        if result.get("ok"):
            rep.outputs = result["outputs"]
            rep.checks.sort(key=lambda c: c["frame"])
            if rep.failed_checks:
                rep.status = "golden-failed"
        else:
            fail(rep, result)
        asset_done(rep)
        return []

    if scheduler is not None:
        from .distributed import run_units

        run_units(units, on_done, scheduler=scheduler, collect=collect, retries=retries, threads=threads)
    elif jobs == 1 and timeout is None:
        queue = deque(units)
        # each asset opened and extracted once for its frames and its finishing step (as for a pool)
        preparer = _Preparer(in_process=True)
        while queue:
            u = queue.popleft()
            preparer(u)
            if u["kind"] == "frames" and frame_progress:
                u["_ticked"] = True  # in this process the frames report one by one
                res = run_unit(u, on_frame=lambda i, status: frame_tick(1))
            else:
                res = run_unit(u)
            queue.extendleft(reversed(on_done(u, res)))  # finish an asset before starting the next
        from .turntable import _SCENES

        _SCENES.clear()  # the extracted scenes of this process are not needed after the batch
    else:
        from .workers import WorkerPool, default_threads

        pool = WorkerPool(jobs, threads or default_threads(jobs), timeout, fn=run_unit)
        preparer = _Preparer(timeout)
        try:
            pool.run(units, on_done, prepare=preparer)
        finally:
            preparer.close()
    return BatchReport(assets=[reports[n] for n in names], skipped=skipped, jobs=jobs, shard=shard,
                       seconds=_time.perf_counter() - t0)


__all__ = ["AssetReport", "BatchReport", "batch_turntables", "check_golden", "check_out_folder", "collect_stages",
           "parse_shard",
           "run_unit", "select_shard"]
