"""
The workers' fork server imports this (its preload): everything a worker needs, loaded and run once. L4.

See :func:`hierusd.batch.workers.warm`. The server ends when the process that started it does,
and then skips the interpreter's teardown (~0.15 s of numba's registries freeing
themselves, which a CI job capturing the output would wait for): it holds no file or
state of its own to flush. Its workers never run it (they leave through ``os._exit``).
Importing this module anywhere else than the fork server is a mistake.
"""
import atexit
import os
import signal

signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle (the server ignores it from here on)

from .workers import warm  # noqa: E402

try:
    warm()
except Exception:  # pragma: no cover - an optimisation: a worker then loads what it needs itself
    pass           # (and its unit reports what is missing, e.g. OpenImageIO); the server must start
atexit.register(os._exit, 0)  # registered last, so it runs first at exit
