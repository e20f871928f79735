"""
Batch turntables on a Dask distributed cluster. L4.

:func:`hierusd.batch.run.batch_turntables` builds a list of work units (plain dicts handled by
:func:`hierusd.batch.run.run_unit`) and an ``on_done(unit, result) -> follow-up units``
callback. Without a scheduler it runs them in this process or in its own worker pool;
with ``scheduler="tcp://HOST:PORT"`` it hands both to :func:`run_units`, which submits
the same units to a Dask cluster, calls ``on_done`` here, in the client, as results
arrive, and submits the follow-ups. So progress, reports and frame bytes are those of a
local batch.

Two ways to get the outputs back:

- shared storage (the default): workers read the stages and write the frames at the
  same absolute paths the client sees (an NFS/SMB/Lustre mount, or one machine);
- ``collect=True``: workers render into a private temporary folder and return the
  encoded files; the client writes them (atomically), runs the golden checks and
  assembles GIFs, contact sheets, camera layers and records itself. Workers still need to
  read the stages at the client's absolute paths (a read-only asset mount, a checkout).

Failures follow Dask's rules. A unit that fails with an internal error raises on the
worker and is retried ``retries`` times; bad input (a stage that cannot be read) is
reported at once, since it would fail the same way again. A worker that dies takes its
task with it; the scheduler runs the task again elsewhere until it has killed
``distributed.scheduler.allowed-failures`` workers (default 3), after which the unit is
reported as a crash. The other units always finish.

dask and distributed are optional (``pip install hierusd[dask]``): nothing here imports
them before a scheduler is used.
"""
from __future__ import annotations

import os
import re
import shutil
import signal
import sys
import tempfile
import threading
import time as _time
from collections import deque
from typing import Any, Callable, Iterable

from .. import _version  # read at each call: a worker reports the version it runs
from .._fs import write_bytes_atomic
from .._optional import require
from ..errors import InputError
from ..images.imageio import image_problem, read_metadata
from ..turntable.plan import TurntableOptions, plan_turntable
from ..turntable.render import KEY_ATTRIBUTE, render_frames, stage_key
from ..usd.stageio import open_stage
from .units import run_unit

HINT = "pip install hierusd[dask]"
#: Seconds to wait for a scheduler before the address counts as wrong.
CONNECT_TIMEOUT = 10.0

_CLIENTS: dict[str, Any] = {}
_LOCK = threading.Lock()


def _distributed():
    require("dask", hint=HINT)
    return require("distributed", hint=HINT)


# ---------------------------------------------------------------------------------------------
# the client side: connections


def get_client(scheduler: Any) -> Any:
    """
    A connected ``distributed.Client`` for `scheduler`, reused across batches.

    Parameters
    ----------
    scheduler : str or distributed.Client
      ``tcp://HOST:PORT`` (what ``dask scheduler`` prints), or a client to use as it is.

    Raises
    ------
    InputError
      The scheduler cannot be reached within :data:`CONNECT_TIMEOUT` seconds (``where`` is
      ``--scheduler``).
    MissingDependency
      dask/distributed are not installed (hint: ``pip install hierusd[dask]``).
    """
    dd = _distributed()
    if isinstance(scheduler, dd.Client):
        return scheduler
    address = str(scheduler).strip()
    if not address:
        raise InputError(None, "--scheduler", "the scheduler address is empty (expected tcp://HOST:PORT)")
    with _LOCK:
        client = _CLIENTS.get(address)
        if client is not None and client.status == "running":
            return client
        if client is not None:
            _close_quietly(client)
        try:
            client = dd.Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(None, "--scheduler", f"cannot reach the Dask scheduler at {address}: "
                                                  f"{exc or type(exc).__name__}") from None
        _CLIENTS[address] = client
        return client


def _close_quietly(client) -> None:
    try:
        client.close(timeout=5)
    except Exception:  # pragma: no cover - closing a client of a vanished scheduler
        pass


def close_clients() -> None:
    """Close the clients :func:`get_client` keeps open (call before stopping a cluster)."""
    with _LOCK:
        for client in _CLIENTS.values():
            _close_quietly(client)
        _CLIENTS.clear()


def _workers(client) -> dict:
    return client.scheduler_info(n_workers=-1).get("workers", {}) if _accepts_n_workers(client) \
        else client.scheduler_info().get("workers", {})


def _accepts_n_workers(client) -> bool:
    import inspect

    try:
        return "n_workers" in inspect.signature(client.scheduler_info).parameters
    except (TypeError, ValueError):  # pragma: no cover
        return False


def cluster_slots(scheduler: Any) -> int:
    """
    How many units the cluster runs at once: the sum of its workers' threads (>= 1).

    Batches split assets into frame chunks for this many slots, as ``jobs`` does locally.

    Raises
    ------
    InputError
      The scheduler cannot be reached, or it has no workers.
    """
    client = get_client(scheduler)
    workers = _workers(client)
    if not workers:
        raise InputError(None, "--scheduler", f"the Dask scheduler at {client.scheduler.address} has no workers "
                                              f"(start some with: dask worker {client.scheduler.address})")
    return _slots(workers)


def _slots(workers: dict) -> int:
    return max(1, sum(int(w.get("nthreads", 1)) for w in workers.values()))


def _host_slots(workers: dict) -> dict:
    """Threads the cluster runs per host: each worker's rasteriser gets cores // this."""
    out: dict[str, int] = {}
    for addr, w in workers.items():
        host = str(w.get("host") or _host_of(addr))
        out[host] = out.get(host, 0) + int(w.get("nthreads", 1))
    return out


def _host_of(address: str) -> str:
    rest = address.split("://", 1)[-1]
    return rest.rsplit(":", 1)[0] if ":" in rest else rest


# ---------------------------------------------------------------------------------------------
# the worker side


class UnitFailed(Exception):
    """Raised on a worker for a unit's internal failure, so that Dask's ``retries`` apply.

    Carries the unit's result dict (``args[0]``) back to the client."""

    @property
    def result(self) -> dict:
        return self.args[0]


def _fault(asset: str) -> dict | None:
    """
    Fault injection for tests, like :func:`hierusd.batch.run._fault` (``HIERUSD_FAULT``), as a
    comma-separated list read on the worker when a unit of asset NAME starts:

    - ``crash:NAME`` / ``crash-once:NAME:MARKER``: SIGKILL the worker process (always / the
      first time cluster-wide: the marker file is created exclusively);
    - ``error:NAME`` / ``error-once:NAME:MARKER``: the unit fails with an internal error.

    Returns the injected failure's result, or None.
    """
    spec = os.environ.get("HIERUSD_FAULT", "")
    for part in spec.split(","):
        kind, _, rest = part.partition(":")
        name, _, marker = rest.partition(":")
        if kind not in ("crash", "crash-once", "error", "error-once") or name != asset:
            continue
        if kind.endswith("-once"):
            try:
                os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
            except (FileExistsError, FileNotFoundError):
                continue
        if kind.startswith("crash"):
            os.kill(os.getpid(), signal.SIGKILL)
        return {"ok": False, "kind": "internal", "error": f"RuntimeError: injected fault ({kind})",
                "traceback": "RuntimeError: injected fault\n"}
    return None


def worker_version() -> str:
    """hierusd's version where this runs (the client compares its workers' with its own)."""

    return _version.__version__


def _set_threads(threads: int | None, host_slots: dict) -> None:
    """Rasteriser threads of this worker process, like the local pool's cores // jobs.

    Only possible before the rasteriser is first imported in the process; an explicit
    ``NUMBA_NUM_THREADS`` of the worker's environment wins over the default."""
    if "numba" in sys.modules:
        return
    if threads:
        os.environ["NUMBA_NUM_THREADS"] = str(int(threads))
        return
    if "NUMBA_NUM_THREADS" in os.environ:
        return
    try:
        from distributed import get_worker

        host = _host_of(get_worker().address)
    except Exception:  # not inside a Dask worker (called directly): leave numba's default
        return
    slots = host_slots.get(host) or 1
    os.environ["NUMBA_NUM_THREADS"] = str(max(1, (os.cpu_count() or 1) // slots))


def remote_unit(unit: dict, *, collect: bool = False, existing: dict | None = None, threads: int | None = None,
                host_slots: dict | None = None) -> dict:
    """
    Run one batch unit on a Dask worker.

    Parameters
    ----------
    unit : dict
      A unit of :func:`hierusd.batch.run.run_unit`, paths absolute.
    collect : bool
      Render into a private temporary folder and return the files' bytes in ``files``
      (frame index -> bytes) instead of leaving them on shared storage.
    existing : dict, optional
      With `collect`: frame index -> resume key of the frames the client already has;
      frames whose key equals this stage's key are reported as kept, not rendered.
    threads : int, optional
      Rasteriser threads (default: the host's cores // the cluster's threads on the host).
    host_slots : dict, optional
      Host -> threads the cluster runs there (for the default `threads`).

    Returns
    -------
    result : dict
      :func:`hierusd.batch.run.run_unit`'s result (plus ``files`` with `collect`).

    Raises
    ------
    UnitFailed
      For an internal failure, so that Dask retries the unit; bad input is returned.
    """

    _set_threads(threads, host_slots or {})
    res = _fault(unit.get("asset", ""))
    if res is not None:
        pass
    elif not collect:
        res = run_unit(unit)
    else:
        res = _collect_unit(unit, existing or {}, run_unit)
    if not res.get("ok") and res.get("kind") == "internal":
        raise UnitFailed(res)
    return res


def _collect_unit(unit: dict, existing: dict, run_unit) -> dict:

    indices = list(unit["indices"])
    kept: list[int] = []
    if existing:
        try:
            key = stage_key(open_stage(unit["stage"]), TurntableOptions.from_dict(unit["options"]))
        except Exception:  # let run_unit report it exactly as a local batch does
            key = None
        if key is not None:
            kept = [i for i in indices if existing.get(i) == key]
            indices = [i for i in indices if existing.get(i) != key]
    tmp = tempfile.mkdtemp(prefix="hierusd-collect-")
    try:
        res = run_unit(dict(unit, out_dir=tmp, indices=indices, resume=False))
        if res.get("ok"):
            plan = plan_turntable(unit["stage"], tmp, TurntableOptions.from_dict(unit["options"]), unit["asset"])
            res["files"] = {int(i): plan.frame_path(i).read_bytes() for i in res["rendered"]}
            res["kept"] = sorted(set(res["kept"]) | set(kept))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return res


# ---------------------------------------------------------------------------------------------
# the client side: paths, collect, the loop


def _absolute(unit: dict) -> tuple[dict, list[tuple[str, str]]]:
    """The unit with absolute paths for the workers, and (absolute, as given) pairs to map results back."""
    sent = dict(unit)
    back = []
    for key in ("stage", "out_dir"):
        a = os.path.abspath(unit[key])
        sent[key] = a
        back.append((a, str(unit[key])))
    golden = unit["options"].get("golden")
    if golden:
        a = os.path.abspath(golden)
        sent["options"] = dict(unit["options"], golden=a)
        back.append((a, str(golden)))
    back.sort(key=lambda p: -len(p[0]))
    return sent, back


def _relocate(obj, back):
    """Replace the absolute paths a unit was sent with the paths it was given, in result strings
    (paths and messages alike: ``/abs/a.usda: cannot open as USD`` -> ``a.usda: ...``)."""
    if isinstance(obj, str):
        for a, orig in back:
            if a != orig and a in obj:
                obj = re.sub(re.escape(a) + r"(?![\w.\-])", lambda m: orig, obj)
        return obj
    if isinstance(obj, dict):
        return {k: _relocate(v, back) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_relocate(v, back) for v in obj]
    return obj


def _existing_keys(unit: dict) -> dict:
    """Frame index -> resume key of the unit's frames already in the client's output folder."""

    plan = plan_turntable(unit["stage"], unit["out_dir"], TurntableOptions.from_dict(unit["options"]), unit["asset"])
    out = {}
    for i in unit["indices"]:
        path = plan.frame_path(i)
        if not path.exists() or image_problem(path) is not None:  # missing, truncated, corrupt: render it again
            continue
        try:
            value = read_metadata(path).get(KEY_ATTRIBUTE)
        except Exception:  # unreadable: render it again
            continue
        if value is not None:
            out[int(i)] = str(value)
    return out


def _for_collect(unit: dict) -> dict:
    """The unit as a collecting worker gets it: no golden work there (the client does it)."""
    return dict(unit, options=dict(unit["options"], golden=None, update_golden=False))


def _store(unit: dict, result: dict) -> dict:
    """
    Client side of `collect`: write the returned frames atomically, then run the golden checks here.

    The checks go through :func:`hierusd.turntable.render.render_frames` with ``resume``: every
    frame is now on disk with its key, so nothing renders and the checks are exactly a
    local batch's. A different key here means this machine's copy of the stage differs
    from the worker's: that is reported, not papered over.
    """

    files = result.pop("files", {}) or {}
    if not result.get("ok"):
        return result
    try:
        options = TurntableOptions.from_dict(unit["options"])
        plan = plan_turntable(unit["stage"], unit["out_dir"], options, unit["asset"])
        for i, data in sorted(files.items()):
            write_bytes_atomic(plan.frame_path(int(i)), data)
        if options.golden:
            here = render_frames(unit["stage"], plan, options, unit["indices"], resume=True)
            if here["key"] != result.get("key"):
                raise InputError(unit["stage"], None, "this machine's copy of the stage (or of a layer it uses) "
                                                      "differs from the Dask worker's; its frames were rendered "
                                                      "from the worker's copy")
            result["checks"] = here["checks"]
    except InputError as exc:
        return dict(result, ok=False, kind="input", error=str(exc), traceback="")
    except Exception as exc:
        import traceback

        return dict(result, ok=False, kind="internal", error=f"{type(exc).__name__}: {exc}",
                    traceback=traceback.format_exc())
    return result


def _check_versions(client) -> None:
    """Every worker must import hierusd, and the same version as this client (frames, resume keys)."""

    try:
        versions = client.run(worker_version, on_error="return")
    except Exception as exc:  # pragma: no cover - depends on the scheduler
        raise InputError(None, "--scheduler", f"cannot ask the Dask workers for their hierusd version: {exc}") from None
    bad = {w: v for w, v in versions.items() if v != _version.__version__}
    if bad:
        w, v = sorted(bad.items())[0]
        what = f"cannot import hierusd ({type(v).__name__}: {v})" if isinstance(v, BaseException) \
            else f"runs hierusd {v}"
        raise InputError(None, "--scheduler", f"Dask worker {w} {what}, this client runs hierusd {_version.__version__} "
                                              f"({len(bad)} of {len(versions)} workers differ; install the same "
                                              f"hierusd on every worker)")


def _failure(exc: BaseException, tries: int) -> dict:
    """A unit result for a task that raised on the cluster (after Dask's retries)."""
    if isinstance(exc, UnitFailed):
        res = dict(exc.result)
        if tries > 1:
            res["error"] = f"{res.get('error', 'failed')} (failed {tries} times on the Dask cluster)"
        return res
    name = type(exc).__name__
    if name == "KilledWorker":
        return {"ok": False, "kind": "crash", "traceback": "",
                "error": f"the Dask worker process died while rendering this asset, on every worker it was "
                         f"tried on (Dask gave up: {exc})"}
    if name in ("CancelledError", "FutureCancelledError"):
        return {"ok": False, "kind": "crash", "traceback": "", "error": f"the Dask task was cancelled ({exc})"}
    import traceback

    return {"ok": False, "kind": "internal", "error": f"on the Dask cluster: {name}: {exc}",
            "traceback": "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))}


def run_units(units: Iterable[dict], on_done: Callable[[dict, dict], list], *, scheduler: Any, collect: bool = False,
              retries: int = 1, threads: int | None = None) -> None:
    """
    Run batch units on a Dask cluster; ``on_done`` runs here, in the caller's thread.

    Parameters
    ----------
    units : iterable of dict
      Units of :func:`hierusd.batch.run.run_unit`.
    on_done : callable
      ``on_done(unit, result) -> list of units`` after each unit, in completion order; the
      units it returns are run too (a batch's per-asset "finish" step).
    scheduler : str or distributed.Client
      ``tcp://HOST:PORT`` of a running ``dask scheduler``, or a client.
    collect : bool
      Workers return the encoded frames and this process writes them; "finish" units
      (GIF, contact sheet, camera layer, record) then run here too.
    retries : int
      Dask ``retries=`` of each task: how often a unit that failed with an internal
      error is tried again. Bad input is never retried; a dying worker is handled by the
      scheduler's ``allowed-failures``.
    threads : int, optional
      Rasteriser threads per worker process (default: cores // the cluster's threads on
      that host).

    Raises
    ------
    InputError
      The scheduler cannot be reached or has no workers.
    """

    dd = _distributed()
    if not isinstance(retries, int) or retries < 0:
        raise InputError(None, "--retries", f"retries must be a whole number >= 0, got {retries!r}")
    client = get_client(scheduler)
    workers = _workers(client)
    if not workers:
        raise InputError(None, "--scheduler", f"the Dask scheduler at {client.scheduler.address} has no workers "
                                              f"(start some with: dask worker {client.scheduler.address})")
    _check_versions(client)
    state = {"host_slots": _host_slots(workers), "limit": _slots(workers), "at": _time.monotonic()}
    futures: dict = {}  # future -> (unit as given, path pairs)
    ac = dd.as_completed([], loop=client.loop, with_results=False)
    queue = deque(units)
    local: deque = deque()

    def refresh() -> None:
        # the cluster may grow or shrink while a batch runs: look again at most once a second
        if _time.monotonic() - state["at"] < 1.0:
            return
        state["at"] = _time.monotonic()
        try:
            now = _workers(client)
        except Exception:  # pragma: no cover - keep the last known size
            return
        if now:
            state["host_slots"], state["limit"] = _host_slots(now), _slots(now)

    def submit(unit: dict) -> None:
        sent, back = _absolute(unit)
        kwargs: dict[str, Any] = {"threads": threads, "host_slots": state["host_slots"]}
        if collect:
            sent = _for_collect(sent)
            kwargs["collect"] = True
            kwargs["existing"] = _existing_keys(unit) if unit.get("resume") else {}
        fut = client.submit(remote_unit, sent, pure=False, retries=retries, **kwargs)
        futures[fut] = (unit, back)
        ac.add(fut)

    def top_up() -> None:
        # one unit per worker thread, as the local pool gives one to each idle worker: the
        # scheduler then never holds innocent units on a worker that dies (each would count
        # towards its allowed-failures), and a cancelled batch leaves little work behind
        while queue or local:
            while local:  # collect: "finish" needs every frame, so it runs where they are, here
                u = local.popleft()
                queue.extend(on_done(u, run_unit(u)) or [])
            if not queue or len(futures) >= state["limit"]:
                return
            u = queue.popleft()
            if collect and u["kind"] == "finish":
                local.append(u)
            else:
                submit(u)

    try:
        top_up()
        for fut in ac:
            unit, back = futures.pop(fut)
            try:
                result = fut.result()
            except Exception as exc:  # noqa: BLE001 - every task failure becomes a reported unit failure
                result = _failure(exc, retries + 1)
            result = _relocate(result, back)
            if collect and unit["kind"] == "frames":
                result = _store(unit, result)
            queue.extend(on_done(unit, result) or [])
            refresh()
            top_up()
    except BaseException:
        if futures:
            try:
                client.cancel(list(futures), force=True)
            except Exception:  # pragma: no cover
                pass
        raise
    finally:
        futures.clear()


__all__ = ["UnitFailed", "close_clients", "cluster_slots", "get_client", "remote_unit", "run_units", "worker_version"]
