"""
The unit of batch work: what the executors (this process, worker processes, Dask) run. L4.

The work of a batch is a list of *units*, each a plain dict handled by :func:`run_unit` (a
top-level, picklable function of plain arguments, so the same units can be sent to
any process pool or cluster). A unit either renders some frames of one asset
(``"frames"``) or, once all of that asset's frames exist, assembles its GIF, contact
sheet, camera layer and record (``"finish"``). A unit never raises: it returns a dict
with ``ok`` and, on failure, the error's kind (``input``, ``internal``; the pool adds
``crash`` and ``timeout``). :class:`Preparer` opens and extracts each asset once for
its units. The orchestration that makes the units and calls the executors is
:mod:`hierusd.batch.run`.
"""
from __future__ import annotations

import os
import signal
import time as _time
import traceback
from pathlib import Path
from typing import Callable

from ..errors import InputError
from ..turntable.overlay import NothingToDraw
from ..turntable.plan import TurntableOptions, plan_turntable
from ..turntable.render import camera_layer_bytes, finish_turntable, prepare_turntable, render_frames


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
      (:func:`hierusd.turntable.render.prepare_turntable`, made by the sender): the unit then
      does not open the stage.
    on_frame : callable, optional
      ``on_frame(index, status)`` after each frame (in-process use; not sent to workers).

    Returns
    -------
    result : dict
      ``ok`` plus the step's plain outputs, or ``error``, ``kind`` (``"input"``, ``"internal"``, or
      ``"empty"``: nothing to draw) and ``traceback``; always ``usd_diagnostics`` (USD's own
      warnings of the unit, one line each).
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
    except NothingToDraw as exc:  # a camera-only or empty layer: skipped, not failed
        res = {"ok": False, "kind": "empty", "error": str(exc), "traceback": ""}
    except InputError as exc:
        res = {"ok": False, "kind": "input", "error": str(exc), "traceback": ""}
    except Exception as exc:  # a bug or an environment failure: keep the traceback
        res = {"ok": False, "kind": "internal", "error": f"{type(exc).__name__}: {exc}",
               "traceback": traceback.format_exc()}
    res["unit_seconds"] = _time.perf_counter() - t0
    res["pid"] = os.getpid()
    res["usd_diagnostics"] = list((unit.get("prepared") or {}).get("usd_diagnostics", [])) + _usd_diagnostics()
    return res


def _usd_diagnostics() -> list:
    """USD's own diagnostics said in this process since the last unit, one line each (none before USD loads)."""
    import sys

    if "hierusd.usd.diagnostics" not in sys.modules:
        return []
    from ..usd.diagnostics import take_usd_diagnostics  # loaded already: USD was used here

    return take_usd_diagnostics()


class Preparer:
    """
    The parent's share of a worker pool's work: each asset opened and extracted once, for the workers.

    ``prepare(unit)`` attaches the asset's :func:`~hierusd.turntable.render.prepare_turntable`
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
        prepared = prepare_turntable(job["stage"], options, resume_plan=plan if job.get("resume") else None,
                                     plan=plan)
        layer = camera_layer_bytes(plan, options, prepared)
    except Exception:  # the worker meets the same problem and reports it
        return None
    prepared["usd_diagnostics"] = _usd_diagnostics()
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
