"""
numba's on-disk cache of the rasteriser's kernels, kept in step with all of their source. L2.

numba keys a cached kernel by the content of the file that defines it, not by the files
of the jitted helpers it compiles in: a kernel of ``kernels.py`` inlines helpers of
``vertex.py`` and ``shading.py``. After an upgrade (or an edit) that changes only a
helper's file, numba would load the old kernel, with the old helper in it. So each cache
folder of this package carries a digest of the whole package's source, and this
package's cache files in a folder whose digest differs are dropped before any kernel is
loaded (at import: numba loads a cached kernel at its first call, not before).
"""
from __future__ import annotations

import hashlib
import os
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


def check(modules: Iterable) -> list[str]:
    """`sync` the cache folders of `modules` (this package's) with the package's current source."""
    modules = list(modules)
    stems = {m.__name__.rsplit(".", 1)[-1] for m in modules}
    return sync(cache_folders(modules), source_digest(), stems)
