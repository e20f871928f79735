"""
Batch turntables: many stages, worker processes, shards, resume, reports. L4.

:func:`batch_turntables` makes the batch's units (:mod:`hierusd.batch.units`) and hands
them to an executor. With ``jobs > 1`` (or a ``timeout``) units run in
:class:`hierusd.batch.workers.WorkerPool` processes started from a clean fork server; a
worker that dies (segfault, SIGKILL, out of memory) or overruns the timeout fails only the
unit it was running, and a fresh worker takes its place. With ``jobs == 1`` they run in this
process; with a ``scheduler``, on a Dask cluster (:mod:`hierusd.batch.distributed`).

The stage list and its shards come from :mod:`hierusd.batch.inputs` (:func:`collect_stages`,
:func:`select_shard`); the outcome is a :class:`hierusd.batch.report.BatchReport`.
"""
from __future__ import annotations

import math
import os
import time as _time
from collections import deque
from pathlib import Path
from typing import Callable, Sequence

from .._types import PathLike
from ..errors import InputError
from ..turntable.golden import golden_assets
from ..turntable.plan import TurntableOptions, check_asset_name, check_out_folder
from ..turntable.render import clear_scene_cache
from .discover import THRESHOLD_OPTIONS, Asset, qualified_names
from .inputs import select_shard
from .report import AssetReport, BatchReport
from .units import Preparer, run_unit


def _asset_options(options: TurntableOptions, asset: Asset) -> TurntableOptions:
    """The batch's options with the asset's own (a manifest's ``options``) over them; InputError naming it."""
    if not asset.options:
        return options
    d = options.to_dict()
    own = dict(asset.options)
    th = dict(d["thresholds"])
    for k in THRESHOLD_OPTIONS:
        if k in own:
            th[k] = own.pop(k)
    d["thresholds"] = th
    if isinstance(own.get("size"), str):
        w, _, h = own["size"].lower().partition("x")
        own["size"] = (w, h or w)
    if own.get("time") == "default":
        own["time"] = None
    d.update(own)
    try:
        d["size"] = tuple(int(v) for v in d["size"])
        return TurntableOptions.from_dict(d)
    except (InputError, TypeError, ValueError) as exc:
        msg = exc.message if isinstance(exc, InputError) else str(exc)
        raise InputError(asset.source or asset.stage, None, f"options of {asset.stage}: {msg}") from None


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
    stages : sequence of path or Asset
      Stage files, or :class:`hierusd.batch.discover.Asset` values with a name and options of
      their own (:func:`hierusd.batch.discover.find_assets` makes them from globs and
      manifests). A stage without a name is named by its file stem, qualified by folders where
      stems collide (``a/model``, ``b/model``); names must be unique.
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
      (:func:`hierusd.batch.distributed.run_units`); `jobs` then defaults to the cluster's threads.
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
    items = [s if isinstance(s, Asset) else Asset(os.fspath(s)) for s in stages]
    if not items:
        raise InputError(None, None, "no stages to render")
    auto = qualified_names([a.stage for a in items if a.name is None])
    by_name: dict[str, str] = {}
    assets: dict[str, Asset] = {}
    for a in items:
        n = check_asset_name(a.name, a.source or a.stage, None) if a.name else auto[a.stage]
        if n in by_name:
            if os.path.abspath(by_name[n]) == os.path.abspath(a.stage):
                continue
            raise InputError(a.source or a.stage, None, f"asset name {n!r} is also the name of {by_name[n]}; "
                                                        f"outputs would collide in {Path(out_dir) / n} "
                                                        f"(name one of them in a manifest)")
        by_name[n] = a.stage
        assets[n] = a
    per_asset = {n: _asset_options(options, a) for n, a in assets.items()}  # every asset's options checked first
    check_out_folder(out_dir)
    if options.golden:
        if options.update_golden:
            check_out_folder(options.golden)
        elif Path(options.golden).exists() and not Path(options.golden).is_dir():
            raise InputError(options.golden, None, "the golden folder is a file, not a folder")
    if collect and scheduler is None:
        raise InputError(None, "--collect", "--collect needs --scheduler (it brings frames back from Dask workers)")
    if scheduler is not None and jobs == 1:
        from .distributed import cluster_slots  # start-up: the Dask side only with --scheduler

        jobs = cluster_slots(scheduler)  # frame chunks planned for the cluster's slots, as for a local pool
    chosen = set(select_shard(list(by_name), shard))
    skipped = sorted(by_name[n] for n in by_name if n not in chosen)
    names = sorted(chosen)
    out_dir = Path(out_dir)
    stale = []
    if options.golden and not options.update_golden and (shard is None or shard[0] == 1):
        stale = [g for g in golden_assets(options.golden) if g not in by_name]  # said by one shard only

    reports: dict[str, AssetReport] = {}
    remaining: dict[str, int] = {}
    results: dict[str, list] = {}
    units: list[dict] = []
    for n in names:
        stage = by_name[n]
        adir = out_dir / n
        o = per_asset[n].to_dict()
        if options.golden:
            o["golden"] = str(Path(options.golden) / n)
        reports[n] = AssetReport(name=n, stage=stage, out_dir=str(adir), frames=per_asset[n].frames,
                                 options=assets[n].options)
        chunks = _chunks(per_asset[n].frames, len(names), jobs)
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
        rep.status = "skipped" if result.get("kind") == "empty" else "failed"  # nothing to draw: said, not failed
        rep.error = result.get("error", "failed")
        rep.error_kind = result.get("kind", "internal")
        rep.traceback = result.get("traceback", "")

    frames_total = sum(per_asset[n].frames for n in names)
    frames_done = [0]

    def frame_tick(n: int):
        frames_done[0] += n
        if frame_progress:
            frame_progress(frames_done[0], frames_total)

    def on_done(unit: dict, result: dict) -> list:
        rep = reports[unit["asset"]]
        rep.seconds += float(result.get("unit_seconds", 0.0))
        for line in result.get("usd_diagnostics", ()):
            if line not in rep.usd_diagnostics:
                rep.usd_diagnostics.append(line)
        if unit["kind"] == "frames":
            remaining[rep.name] -= 1
            if not unit.get("_ticked"):
                frame_tick(len(unit["indices"]))
            if result.get("ok"):
                results[rep.name].append(result)
                rep.rendered += len(result["rendered"])
                rep.kept += len(result["kept"])
                rep.checks.extend(result["checks"])
                for change in result.get("option_changes", ()):
                    if change not in rep.option_changes:
                        rep.option_changes.append(change)
                rep.warnings.extend(result.get("warnings", ()))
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
        from .distributed import run_units  # start-up: the Dask side only with --scheduler

        run_units(units, on_done, scheduler=scheduler, collect=collect, retries=retries, threads=threads)
    elif jobs == 1 and timeout is None:
        queue = deque(units)
        # each asset opened and extracted once for its frames and its finishing step (as for a pool)
        preparer = Preparer(in_process=True)
        while queue:
            u = queue.popleft()
            preparer(u)
            if u["kind"] == "frames" and frame_progress:
                u["_ticked"] = True  # in this process the frames report one by one
                res = run_unit(u, on_frame=lambda i, status: frame_tick(1))
            else:
                res = run_unit(u)
            queue.extendleft(reversed(on_done(u, res)))  # finish an asset before starting the next
        clear_scene_cache()  # the extracted scenes of this process are not needed after the batch
    else:
        from .workers import WorkerPool, default_threads  # start-up: multiprocessing only with --jobs > 1

        pool = WorkerPool(jobs, threads or default_threads(jobs), timeout, fn=run_unit)
        preparer = Preparer(timeout)
        try:
            pool.run(units, on_done, prepare=preparer)
        finally:
            preparer.close()
    return BatchReport(assets=[reports[n] for n in names], skipped=skipped, jobs=jobs, shard=shard,
                       seconds=_time.perf_counter() - t0, stale_goldens=stale, options=options.to_dict())
