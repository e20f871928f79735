"""
Worker processes for batch work: one unit at a time each, crash and timeout isolation. L4.

Workers are forked from a fork server: a clean process that has loaded, and run once,
everything a turntable worker needs (numpy, numba with the rasteriser's kernels loaded
from numba's cache, OpenImageIO's PNG writer, the turntable code), but has started no
thread (no OpenImageIO, TBB or numba pool: its warm-up render runs the rasteriser's
serial twins). So forking is safe whatever the parent has done, and a worker starts
in milliseconds instead of paying the imports and the kernel loads itself. pxr is not
preloaded: the parent ships each asset's extracted scene with its units
(:func:`hierusd.batch.run.batch_turntables`), and a worker that still needs USD imports it.
"""
from __future__ import annotations

import os
import signal
import time as _time
from collections import deque
from typing import Callable, Iterable

#: what the fork server imports (and so warms: see `warm`) before it forks any worker
PRELOAD = ["hierusd.batch._forkserver_preload", "hierusd.cli.main"]
#: the fork server's environment, so that loading its libraries starts no thread: OpenBLAS starts its
#: pool when numpy loads, USD's Work (TBB) when `import hierusd` registers the schema (the alert off:
#: USD would print a banner about the override)
SERVER_ENVIRONMENT = {"OPENBLAS_NUM_THREADS": "1", "PXR_WORK_THREAD_LIMIT": "1", "TF_ENV_SETTING_ALERTS_ENABLED": "0"}
# environment variables that this process's preloaded imports set (see `warm`)
_IMPORTS_ENV: dict = {}
# the fork server this process started: its pid and the NUMBA_NUM_THREADS its numba was imported with
_SERVER = {"pid": None, "numba_threads": None}


def warm() -> None:
    """
    Import and run once, on this thread only, what a turntable worker runs.

    A tiny render (two batches: with and without normals and colours, instanced) through
    the rasteriser's serial twins loads every kernel from numba's cache (compiling it
    when the cache is cold), and a PNG write loads OpenImageIO's writer. No thread pool
    is started, so the process stays safe to fork. Called in the fork server (its
    preload, :mod:`hierusd.batch._forkserver_preload`).
    """
    import tempfile

    before = dict(os.environ)
    import numpy as np

    # what a worker runs, imported here (the fork server's preload) and not by the module: numba, the kernels
    from .. import raster
    from ..geometry.camera import Camera, look_at
    from ..geometry.drawlist import DrawList, MeshBatch
    from ..images import imageio
    from . import units  # noqa: F401  (the units' code: turntable, golden, overlay)

    pts = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], np.float32)
    tris = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                     [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]], np.int32)
    inst = np.stack([np.eye(4), np.eye(4)])
    inst[1, :3, 3] = (2.5, 0.0, 0.0)
    nrm = pts / np.linalg.norm(pts, axis=1, keepdims=True)
    batches = (MeshBatch(points=pts, triangles=tris, instances=inst, normals=nrm.astype(np.float32),
                         colors=np.abs(nrm).astype(np.float32), name="warm_a"),
               MeshBatch(points=pts, triangles=tris, instances=inst[:1], prim_id=1, name="warm_b"))
    scene = DrawList(batches=batches, prim_paths=("/a", "/b"))
    cam = Camera(to_world=look_at((6.0, 4.0, 9.0), (1.2, 0.0, 0.0)), near=0.5, far=100.0)
    raster.set_serial(True)
    try:
        # wide enough that some tiles stay empty: their clearing is a kernel of its own
        raster.render(scene, cam, 192, 16)
        frame = raster.render(scene, cam, 24, 16)
        with tempfile.TemporaryDirectory(prefix="hierusd-warm.") as tmp:
            imageio.write_image(os.path.join(tmp, "warm.png"), frame, metadata={"hierusd:warm": "1"})
    finally:
        raster.set_serial(False)  # each worker chooses (worker_main)
    # what the imports put in the environment for themselves (OpenImageIO_ROOT: where OpenImageIO's
    # fonts are; GOMP_SPINCOUNT): the workers keep it under the caller's environment
    _IMPORTS_ENV.update({k: v for k, v in os.environ.items() if before.get(k) != v})


def _numba_threads(environ) -> int:
    value = environ.get("NUMBA_NUM_THREADS")
    try:
        return max(1, int(value)) if value else max(1, len(os.sched_getaffinity(0)))
    except (ValueError, AttributeError):
        return max(1, os.cpu_count() or 1)


def default_threads(jobs: int) -> int:
    """Rasteriser threads per worker when not given: the cores shared out, at least 1."""
    return max(1, (os.cpu_count() or 1) // max(1, jobs))


def start_worker_server(threads: int | None = None, jobs: int = 1) -> None:
    """
    Start the workers' fork server now, if it is not running (it then loads in the background).

    Call it as early as possible: the server boots on another core while this process
    does its own part (parsing, opening and extracting the stages). With ``threads > 1``
    its numba is imported with ``NUMBA_NUM_THREADS=threads`` (a running server started
    with another count is replaced); one-thread workers use the serial kernels and take
    any server.

    Parameters
    ----------
    threads : int, optional
      Rasteriser threads per worker (default: `default_threads` of `jobs`).
    jobs : int
      Worker processes that will be started.
    """
    import multiprocessing as mp
    from multiprocessing import forkserver

    threads = threads or default_threads(jobs)
    want = _numba_threads(os.environ) if threads == 1 else int(threads)
    server = forkserver._forkserver
    ours = server._forkserver_pid is not None and server._forkserver_pid == _SERVER["pid"]
    if ours and threads > 1 and _SERVER["numba_threads"] != want:
        try:
            server._stop()  # its numba has another thread count, and numba reads it once, at import
        except Exception:  # pragma: no cover - then the workers run with the server's count
            pass
    mp.get_context("forkserver").set_forkserver_preload(PRELOAD)
    # the server's own environment (its libraries read it once, as they load); workers get the caller's
    server_env = dict(SERVER_ENVIRONMENT, NUMBA_NUM_THREADS=str(want))
    saved = {k: os.environ.get(k) for k in server_env}
    os.environ.update(server_env)
    # started with Ctrl-C ignored (an ignored signal stays ignored across exec, and Python keeps it so):
    # the server and the resource tracker leave Ctrl-C to this process even while they start up
    import threading

    old_int = signal.signal(signal.SIGINT, signal.SIG_IGN) if threading.current_thread() is threading.main_thread() \
        else None
    try:
        forkserver.ensure_running()
    finally:
        if old_int is not None:
            signal.signal(signal.SIGINT, old_int)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    if server._forkserver_pid != _SERVER["pid"]:
        _SERVER.update(pid=server._forkserver_pid, numba_threads=want)


class _Stopped(SystemExit):
    """SIGTERM in a worker: unwinds (temporaries removed) and ends the process."""


def _on_sigterm(signum, frame):
    raise _Stopped(128 + signum)


def _exit_with_parent() -> None:
    """
    End this worker when the process that started it goes: the kernel's parent-death signal where
    there is one (Linux), and everywhere a watchdog thread that sees the parent change (an orphan is
    adopted by another process). A worker's parent is the fork server, which ends with the batch.
    """
    parent = os.getppid()
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM, 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: the watchdog alone
        pass
    if parent == 1:  # orphaned before the signal was asked for (adopted by init)
        os.kill(os.getpid(), signal.SIGTERM)

    def watch():
        while True:
            _time.sleep(0.25)
            if os.getppid() != parent:
                os.kill(os.getpid(), signal.SIGTERM)
                return

    import threading

    threading.Thread(target=watch, name="hierusd-parent-watch", daemon=True).start()


def worker_main(conn, threads: int | None, environ: dict, fn: Callable[[dict], dict]) -> None:
    """
    A worker process: run `fn` on each unit received on `conn`, send back its result; None ends it.

    SIGTERM (the pool stopping early, or the parent's death) ends it cleanly: the file being
    written is removed, not left half-written.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides; Ctrl-C must not spray tracebacks
    signal.signal(signal.SIGTERM, _on_sigterm)
    _exit_with_parent()
    # a fork-server child inherits the server's environment, which may be older than the parent's
    os.environ.clear()
    os.environ.update(environ)
    for k, v in _IMPORTS_ENV.items():  # as if this process had imported them itself
        os.environ.setdefault(k, v)
    if threads:
        os.environ["NUMBA_NUM_THREADS"] = str(threads)  # for a numba not imported yet
    if threads == 1:
        from .. import raster  # numba: in the worker, not in the parent that imports this module

        raster.set_serial(True)  # the serial twins: no thread pool, no hand-offs
    while True:
        try:
            unit = conn.recv()
        except (EOFError, OSError):
            return
        if unit is None:
            return
        conn.send(fn(unit))


class WorkerPool:
    """
    `jobs` worker processes from a clean fork server, each running ``fn(unit)`` one unit at a time.

    The pool knows which unit each worker runs, so a worker that dies (segfault, SIGKILL,
    out of memory) or overruns `timeout` fails exactly that unit; a fresh worker takes its
    place. Workers get the parent's environment at start (a fork-server child would
    otherwise see the server's) and ``NUMBA_NUM_THREADS=threads``.
    """

    def __init__(self, jobs: int, threads: int | None, timeout: float | None = None, *,
                 fn: Callable[[dict], dict]):
        import multiprocessing as mp

        self.ctx = mp.get_context("forkserver")
        start_worker_server(threads)  # usually already booting (the CLI starts it first thing)
        self.jobs = jobs
        self.threads = threads
        self.timeout = timeout
        self.fn = fn
        self.workers: list = []

    def _spawn(self):
        parent, child = self.ctx.Pipe()
        proc = self.ctx.Process(target=worker_main, args=(child, self.threads, dict(os.environ), self.fn),
                                daemon=True)
        proc.start()
        child.close()
        return [proc, parent]

    def run(self, units: Iterable[dict], on_done: Callable[[dict, dict], list],
            prepare: Callable[[dict], None] | None = None) -> None:
        """
        Run every unit; ``on_done(unit, result)`` is called as each finishes (in this process)
        and returns further units to run (e.g. an asset's finishing step once its frames are done).
        A dead or timed-out worker's unit gets a result with ``ok`` False and ``kind``
        ``"crash"`` / ``"timeout"``. The workers are stopped on return.

        ``prepare(unit)``, when given, completes a unit in this process before it is sent
        (it must be cheap to call again): for the first units while the fork server is still
        loading, then for the next unit while the workers are busy.
        """
        from multiprocessing.connection import wait

        pending = deque(units)
        if prepare is not None:
            for u in list(pending)[:self.jobs]:  # while the fork server loads, on another core
                prepare(u)
        idle = [self._spawn() for _ in range(min(self.jobs, max(1, len(pending))))]
        self.workers = list(idle)
        busy: dict[int, tuple] = {}  # id(worker) -> (worker, unit)
        stopped_early = True
        try:
            while pending or busy:
                while pending and idle:
                    w = idle.pop()
                    u = pending.popleft()
                    if prepare is not None:
                        prepare(u)
                    try:
                        w[1].send(u)
                    except (BrokenPipeError, OSError):
                        pending.appendleft(u)
                        self._replace(w)
                        idle.append(self.workers[-1])
                        continue
                    busy[id(w)] = (w, u, _time.monotonic())
                if not busy:
                    continue
                if prepare is not None and pending:
                    prepare(pending[0])  # the next one, while the workers render
                waitables = {}
                for w, _, _ in busy.values():
                    waitables[w[1]] = w
                    waitables[w[0].sentinel] = w
                left = None
                if self.timeout is not None:
                    left = max(0.0, min(t for _, _, t in busy.values()) + self.timeout - _time.monotonic())
                ready_list = wait(list(waitables), timeout=left)
                if self.timeout is not None:
                    now = _time.monotonic()
                    for key, (w, u, t) in list(busy.items()):
                        if now - t >= self.timeout and not w[1].poll():
                            w[0].kill()
                            w[0].join(5)
                            del busy[key]
                            idle.append(self._replace(w))
                            pending.extend(on_done(u, {
                                "ok": False, "kind": "timeout", "traceback": "",
                                "error": f"stopped after --timeout {self.timeout:g} s (this share of the asset's "
                                         f"work did not finish; its worker process was killed)"}))
                for ready in ready_list:
                    w = waitables[ready]
                    if id(w) not in busy:
                        continue
                    _, u, _ = busy[id(w)]
                    result = None
                    try:
                        if w[1].poll():
                            result = w[1].recv()
                    except (EOFError, OSError):
                        result = None
                    if result is None:
                        if w[0].is_alive() and ready is w[1]:
                            continue  # spurious wake-up
                        w[0].join(5)
                        code = w[0].exitcode
                        how = f"signal {-code}" if code is not None and code < 0 else f"exit code {code}"
                        result = {"ok": False, "kind": "crash", "traceback": "",
                                  "error": f"the worker process died ({how}) while rendering this asset"}
                        del busy[id(w)]
                        idle.append(self._replace(w))
                    else:
                        del busy[id(w)]
                        idle.append(w)
                    pending.extend(on_done(u, result))
            stopped_early = False
        finally:
            self.close(abort=stopped_early)

    def _replace(self, w):
        try:
            w[1].close()
        except OSError:
            pass
        if w in self.workers:
            self.workers.remove(w)
        nw = self._spawn()
        self.workers.append(nw)
        return nw

    def close(self, abort: bool = False):
        """
        Stop the workers: idle ones are told to end; with `abort` (Ctrl-C, SIGTERM, an error), busy
        ones get SIGTERM at once, so they remove the file they are writing and end; one that does
        not end within 2 s is killed.
        """
        for proc, conn in self.workers:
            try:
                conn.send(None)
            except (BrokenPipeError, OSError):
                pass
        if abort:
            for proc, _conn in self.workers:
                if proc.is_alive():
                    proc.terminate()
        for proc, conn in self.workers:
            proc.join(2)
            if proc.is_alive():
                proc.terminate()
                proc.join(2)
            if proc.is_alive():
                proc.kill()
                proc.join(2)
            conn.close()
        self.workers = []
