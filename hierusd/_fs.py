"""Atomic file output: write next to the target, then ``os.replace``; access checks as this process. L0."""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import Iterator

from ._types import PathLike
from .errors import InputError

_EFFECTIVE = os.access in os.supports_effective_ids


def may_access(path: PathLike, mode: int) -> bool:
    """
    Whether this process may access `path` with `mode` (``os.R_OK``, ``os.W_OK``, ``os.X_OK``), judged by
    its effective ids and capabilities -- what an ``open`` will meet -- rather than by the real user's.
    """
    return os.access(path, mode, effective_ids=_EFFECTIVE)


@contextlib.contextmanager
def atomic_path(target: PathLike, suffix: str | None = None) -> Iterator[Path]:
    """
    Yield a temporary path beside `target`; on success it is renamed onto `target`.

    On any exception the temporary file is removed and `target` is left untouched,
    so no half-written output ever exists under the target name. The temporary
    name keeps the target's extension (USD and OpenImageIO pick formats by it).

    Parameters
    ----------
    target : path
      Final output path. Its folder must exist (it is created if missing).
    suffix : str, optional
      Extension for the temporary file; defaults to the target's own.

    Raises
    ------
    InputError
      The folder cannot be made or written to (a file is in the way, no permission),
      or `target` is a folder: a user mistake, nothing is written.
    """
    target = Path(target)
    if target.is_dir():
        raise InputError(target, None, "is a folder; give a file name")
    suffix = target.suffix if suffix is None else suffix
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.stem}.", suffix=".tmp" + suffix, dir=target.parent)
    except OSError as exc:
        raise InputError(target, None, f"cannot write: {_parent_problem(target.parent, exc)}") from None
    os.close(fd)
    tmp_path = Path(tmp)
    os.chmod(tmp_path, 0o666 & ~_umask())  # mkstemp makes 0600; outputs get the usual mode
    try:
        yield tmp_path
        os.replace(tmp_path, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


def _parent_problem(folder: Path, exc: OSError) -> str:
    for p in (folder, *folder.parents):
        if p.exists():
            if not p.is_dir():
                return f"{p} is a file, not a folder"
            break
    return f"{folder} is not a writable folder ({exc.strerror or exc})"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_bytes_atomic(target: PathLike, data: bytes) -> None:
    """Write `data` to `target` atomically."""
    with atomic_path(target) as tmp:
        tmp.write_bytes(data)


def write_text_atomic(target: PathLike, text: str) -> None:
    """Write `text` (UTF-8) to `target` atomically."""
    write_bytes_atomic(target, text.encode("utf-8"))
