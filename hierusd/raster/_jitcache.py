"""
numba's on-disk cache of the rasteriser's kernels, kept in step with all of their source. L2.

numba keys a cached kernel by the content of the file that defines it, not by the files
of the jitted helpers it compiles in: a kernel of ``kernels.py`` inlines helpers of
``vertex.py`` and ``shading.py``. After an upgrade (or an edit) that changes only a
helper's file, numba would load the old kernel, with the old helper in it. So each cache
folder of this package carries a digest of the whole package's source, and this
package's cache files in a folder whose digest differs are dropped before any kernel is
loaded (at import: numba loads a cached kernel at its first call, not before).

It also decides which kernels a frame runs without compiling (`parallel_ready`), and loads
cached kernels without initialising numba's compiler (`load`).
"""
from __future__ import annotations

import contextlib
import hashlib
import os
import time
from pathlib import Path
from typing import Iterable

#: the file, in each cache folder, that holds the digest its cache files were made from
STAMP = "hierusd-raster.digest"
_HERE = Path(__file__).resolve().parent


def source_digest(folder: Path = _HERE) -> str:
    """SHA-256 over the names and bytes of the package's ``.py`` files, in name order."""
    h = hashlib.sha256()
    for f in sorted(folder.glob("*.py")):
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def cache_folders(modules: Iterable) -> set[str]:
    """The folders numba caches these modules' ``cache=True`` kernels in (none with the JIT disabled)."""
    out = set()
    for mod in modules:
        for obj in vars(mod).values():
            path = getattr(getattr(obj, "_cache", None), "_cache_path", None)
            if isinstance(path, str):
                out.add(path)
    return out


def sync(folders: Iterable[str], digest: str, stems: Iterable[str]) -> list[str]:
    """
    Drop the cache files of modules `stems` in every folder whose stamp is not `digest`, then stamp it.

    Best effort: a folder that cannot be read or written is left as it is (numba then
    does not cache there either). Returns the files removed.
    """
    stems = set(stems)
    removed = []
    for folder in folders:
        stamp = os.path.join(folder, STAMP)
        try:
            with open(stamp, encoding="ascii") as fh:
                if fh.read().strip() == digest:
                    continue
        except (OSError, UnicodeDecodeError):
            pass
        try:
            names = os.listdir(folder)
        except FileNotFoundError:  # nothing cached yet: stamp the folder numba is about to fill
            try:
                os.makedirs(folder, exist_ok=True)
            except OSError:
                continue
            names = []
        except OSError:
            continue
        for name in names:
            if name.endswith((".nbi", ".nbc")) and name.split(".", 1)[0] in stems:
                try:
                    os.remove(os.path.join(folder, name))
                    removed.append(name)
                except OSError:
                    pass
        tmp = f"{stamp}.{os.getpid()}.tmp"
        try:
            with open(tmp, "w", encoding="ascii") as fh:
                fh.write(digest + "\n")
            os.replace(tmp, stamp)
        except OSError:
            try:
                os.remove(tmp)
            except OSError:
                pass
    return removed


def package_stems(folder: Path = _HERE) -> set[str]:
    """The module names of the package's ``.py`` files: whose cache files a changed digest drops (all of them,
    not only those of the modules imported so far: a material pass's kernel, cached under ``materialpass``,
    inlines helpers of ``brdf``, ``surface`` and ``textures``, each cached under its own name)."""
    return {f.stem for f in folder.glob("*.py")}


def check(modules: Iterable) -> list[str]:
    """`sync` the cache folders of `modules` (this package's) with the package's current source: every cache
    file of the package's modules goes where the digest differs."""
    return sync(cache_folders(list(modules)), source_digest(), package_stems())


#: a parallel kernel that is neither compiled in this process nor in the cache is compiled only
#: once this process has drawn this many frames; until then its serial twin runs (the same bytes).
#: A still image never pays for compiling the parallel kernels (a large part of all compiling); a
#: turntable or the poser does, from its third frame, once; a warm cache has them from the first.
PARALLEL_AFTER = 2

_STATE = {"frames": 0, "force": False, "room_at": -1.0, "room": True}
_READY: dict = {}


_LATER: list = []


def frame_drawn() -> None:
    """Count a frame drawn by this process (`parallel_ready`, `when_worth_compiling`)."""
    _STATE["frames"] += 1
    if _LATER and _STATE["frames"] >= PARALLEL_AFTER:
        for kernel, use in _LATER:
            use(kernel)
        _LATER.clear()


def when_worth_compiling(kernel, args, use) -> None:
    """
    ``use(kernel)`` now if `kernel` runs on arguments like `args` without compiling (`ready`), else
    once this process has drawn `PARALLEL_AFTER` frames (an optional kernel: what it replaces is
    not worth a compile in a process that draws a frame or two).
    """
    if load(kernel, args) or _STATE["frames"] >= PARALLEL_AFTER:
        use(kernel)
    else:
        _LATER.append((kernel, use))


def parallel_ready(kernel, args) -> bool:
    """
    Whether parallel `kernel` should run `args` now: it runs without compiling (`ready`), or this
    process has drawn `PARALLEL_AFTER` frames and compiling it pays off. Decided once per kernel
    (per process) once true; while false, probed again only after a frame.
    """
    got = _READY.get(kernel)
    if got is True or _STATE["force"]:
        return True
    frames = _STATE["frames"]
    if got == frames:  # probed during this frame: not ready
        return False
    ok = load(kernel, args) or frames >= PARALLEL_AFTER
    _READY[kernel] = True if ok else frames
    return ok


#: seconds a `room_for_threads` verdict is kept
ROOM_EVERY = 1.0
_START = (time.monotonic(), time.process_time())


def room_for_threads(threads: int) -> bool:
    """
    Whether a parallel kernel's `threads` threads find cores of their own now: the machine's
    1-minute load average, less this process's own average use of the cores since it started,
    is less than one core beyond what `threads` leave free (on 2 cores with 2 threads: other work
    averages under one core; a light background still leaves the threads a core each most of the time). Where it does not (other work holds the cores),
    the serial twins run: a parallel kernel's threads then wait for a core at every kernel's
    end, which made small frames several times slower on a loaded machine; the bytes are the
    same either way. Re-read every `ROOM_EVERY` seconds; True where the load is unknown.
    """
    if _STATE["force"]:
        return True
    now = time.monotonic()
    if now - _STATE["room_at"] < ROOM_EVERY:
        return _STATE["room"]
    _STATE["room_at"] = now
    try:
        load = os.getloadavg()[0]
        cores = len(os.sched_getaffinity(0))
    except (OSError, AttributeError):  # pragma: no cover - no load average here
        _STATE["room"] = True
        return True
    ours = (time.process_time() - _START[1]) / max(now - _START[0], 1.0)
    others = load - min(ours, float(threads))
    _STATE["room"] = others < cores - threads + 1.0
    return _STATE["room"]


@contextlib.contextmanager
def forcing_parallel(flag: bool = True):
    """Within: `parallel_ready` is True (where `flag`), whatever the kernels' state (``warm.warmup``)."""
    was = _STATE["force"]
    _STATE["force"] = bool(flag) or was
    try:
        yield
    finally:
        _STATE["force"] = was


def ready(kernel, args) -> bool:
    """
    Whether jitted `kernel` runs on `args` without compiling: compiled (or loaded) in this process
    for their types, or in numba's on-disk cache for them. True without the JIT (plain Python).

    Reads numba's cache index the way numba does before it compiles (``Cache._index_key``, the
    index file); where that fails (another numba), False: the caller then runs the serial twin.
    """
    overloads = getattr(kernel, "overloads", None)
    if overloads is None:
        return True
    try:
        from numba.core.typing.typeof import Purpose, typeof

        sig = tuple(typeof(a, Purpose.argument) for a in args)
        if sig in overloads:
            return True
        cache = kernel._cache
        key = cache._index_key(sig, kernel.targetctx.codegen())
        return key in cache._cache_file._load_index()
    except Exception:  # pragma: no cover - a numba whose cache internals differ
        return False


_LOADED: set = set()


def call(kernel, *args):
    """``kernel(*args)``, its cached code loaded first with `load` (tried once per kernel and process)."""
    if kernel not in _LOADED:
        _LOADED.add(kernel)
        load(kernel, args)
    return kernel(*args)


def load(kernel, args) -> bool:
    """
    Make jitted `kernel` ready for the types of `args` without compiling: True when it is compiled
    or loaded in this process already, or has now been loaded from numba's on-disk cache.

    Loads the way numba's ``Dispatcher.compile`` does on a cache hit, minus its
    ``targetctx.refresh()``: before its first compile or cache load numba imports and registers
    its compiler's implementations (hundreds of modules, and scipy's BLAS where scipy is
    installed), the largest part of a warm process's start, which a cached kernel does not need
    (its object code only needs numba's runtime, initialised here). A later compile in the process
    refreshes them itself. Where loading fails (a numba whose internals differ), False: the call
    then loads or compiles as numba does.
    """
    overloads = getattr(kernel, "overloads", None)
    if overloads is None:
        return True  # without the JIT: plain Python
    try:
        from numba.core.compiler_lock import global_compiler_lock
        from numba.core.runtime import rtsys
        from numba.core.typing.typeof import Purpose, typeof

        sig = tuple(typeof(a, Purpose.argument) for a in args)
        if sig in overloads:
            return True
        with global_compiler_lock:
            if sig in overloads:
                return True
            cache = kernel._cache
            ctx = kernel.targetctx
            rtsys.initialize(ctx)
            data = cache._cache_file.load(cache._index_key(sig, ctx.codegen()))
            if data is None:
                return False
            cres = cache._impl.rebuild(ctx, data)
            kernel._cache_hits[sig] += 1
            ctx.insert_user_function(cres.entry_point, cres.fndesc, [cres.library])
            kernel.add_overload(cres)
            return True
    except Exception:  # pragma: no cover - a numba whose cache internals differ
        return False
