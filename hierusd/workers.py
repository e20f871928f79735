"""
Worker processes for batch work: one unit at a time each, crash and timeout isolation. L4.

Started from a fork server (a clean process: no threads of ours, no OpenImageIO or
numba thread pools), so forking is safe whatever the parent has done.
"""
from __future__ import annotations

import os
import signal
import time as _time
from collections import deque
from typing import Callable, Iterable


def worker_main(conn, threads: int | None, environ: dict, fn: Callable[[dict], dict]) -> None:
    """A worker process: run `fn` on each unit received on `conn`, send back its result; None ends it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides; Ctrl-C must not spray tracebacks
    # a fork-server child inherits the server's environment, which may be older than the parent's
    os.environ.clear()
    os.environ.update(environ)
    if threads:
        os.environ["NUMBA_NUM_THREADS"] = str(threads)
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
        try:
            self.ctx.set_forkserver_preload(["hierusd.workers", "hierusd.batch", "pxr.Usd", "pxr.UsdGeom", "numpy"])
        except Exception:  # pragma: no cover - preload is an optimisation
            pass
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

    def run(self, units: Iterable[dict], on_done: Callable[[dict, dict], list]) -> None:
        """
        Run every unit; ``on_done(unit, result)`` is called as each finishes (in this process)
        and returns further units to run (e.g. an asset's finishing step once its frames are done).
        A dead or timed-out worker's unit gets a result with ``ok`` False and ``kind``
        ``"crash"`` / ``"timeout"``. The workers are stopped on return.
        """
        from multiprocessing.connection import wait

        pending = deque(units)
        idle = [self._spawn() for _ in range(min(self.jobs, max(1, len(pending))))]
        self.workers = list(idle)
        busy: dict[int, tuple] = {}  # id(worker) -> (worker, unit)
        try:
            while pending or busy:
                while pending and idle:
                    w = idle.pop()
                    u = pending.popleft()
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
        finally:
            self.close()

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

    def close(self):
        for proc, conn in self.workers:
            try:
                conn.send(None)
            except (BrokenPipeError, OSError):
                pass
        for proc, conn in self.workers:
            proc.join(2)
            if proc.is_alive():
                proc.kill()
                proc.join(2)
            conn.close()
        self.workers = []
