"""
Verified atomic file output; access checks as this process; outputs that would replace inputs. L0.

Every file hierusd writes goes to a temporary sibling ``.STEM.<host>-<pid>-<random>.tmp.EXT``, is
written to the end (each ``write`` checked, so a full disk, a quota, an I/O error or a read-only
file system is seen), ``fsync``-ed, and only then renamed onto its name: the previous file stays
untouched until the new one is complete, and on any failure the temporary is removed. A failed
write is an :class:`~hierusd.errors.InputError` naming the file and the system's reason, the
one line the command line prints with exit code 2 (``out.png: cannot write: no space left on
device``). Temporaries of a run that was killed (SIGKILL, a power cut) are swept when the next
run first writes into that folder: those of processes of this machine that no longer exist.
"""
from __future__ import annotations

import contextlib
import errno
import os
import re
import time
from pathlib import Path
from typing import Iterable, Iterator

from ._types import PathLike
from .errors import InputError

_EFFECTIVE = os.access in os.supports_effective_ids

#: errno values of a write that the machine or the user must fix (not a bug in hierusd): reported
#: as one line naming the file and the system's reason, exit code 2
WRITE_ERRNOS = frozenset(e for e in (errno.ENOSPC, getattr(errno, "EDQUOT", None), errno.EIO, errno.EROFS,
                                     errno.EACCES, errno.EPERM, errno.EFBIG, errno.ENAMETOOLONG, errno.ENOTDIR,
                                     errno.EISDIR, errno.ENOENT, errno.ENXIO, errno.ETXTBSY) if e is not None)
#: a temporary of a process on another machine (a shared folder) is swept only when older than this (s)
FOREIGN_TEMP_AGE = 24 * 3600.0

_HOST: list = []  # this machine's tag in temporary names (computed once, on the first write)
_TEMP_RE = re.compile(r"^\.(?P<stem>.*)\.(?P<host>[0-9a-f]{8})-(?P<pid>\d+)-[0-9a-z]{6}\.tmp(?:\.[^.]*)?$")
_OLD_TEMP_RE = re.compile(r"^\.(?P<stem>.*)\.[0-9a-z_]{8}\.tmp(?:\.[^.]*)?$")  # tempfile.mkstemp's names
_SWEPT: set = set()  # folders this process has swept


def may_access(path: PathLike, mode: int) -> bool:
    """
    Whether this process may access `path` with `mode` (``os.R_OK``, ``os.W_OK``, ``os.X_OK``), judged by
    its effective ids and capabilities -- what an ``open`` will meet -- rather than by the real user's.
    """
    return os.access(path, mode, effective_ids=_EFFECTIVE)


# --------------------------------------------------------------------------- errors
def os_reason(exc: OSError) -> str:
    """The system's reason for `exc` in the house style: ``no space left on device``."""
    text = exc.strerror or str(exc) or type(exc).__name__
    return text[:1].lower() + text[1:]


def write_error(target: PathLike, exc: OSError) -> InputError:
    """
    `exc` (a failed write of `target`) as the user's one line: ``TARGET: cannot write: REASON``;
    the error's ``errno`` attribute keeps `exc`'s (a server answers a full disk apart from a refusal).
    """
    err = InputError(target, None, f"cannot write: {os_reason(exc)}")
    err.errno = exc.errno
    return err


def is_write_problem(exc: BaseException) -> bool:
    """Whether `exc` is an OSError that the machine or the user must fix (:data:`WRITE_ERRNOS`)."""
    return isinstance(exc, OSError) and exc.errno in WRITE_ERRNOS


# --------------------------------------------------------------------------- temporaries
def _host() -> str:
    if not _HOST:
        import hashlib
        import socket

        _HOST.append(hashlib.sha1(socket.gethostname().encode("utf-8", "replace")).hexdigest()[:8])
    return _HOST[0]


def temp_path(target: PathLike, suffix: str | None = None) -> Path:
    """The name of a new temporary beside `target` (see the module docstring); nothing is created."""
    import secrets

    target = Path(target)
    suffix = target.suffix if suffix is None else suffix
    rand = "".join(secrets.choice("0123456789abcdefghijklmnopqrstuvwxyz") for _ in range(6))
    return target.with_name(f".{target.stem}.{_host()}-{os.getpid()}-{rand}.tmp{suffix}")


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True  # exists (someone else's), or cannot tell: keep its file
    return True


def sweep_stale_temporaries(folder: PathLike, stem: str | None = None, *, force: bool = False) -> list[Path]:
    """
    Remove the temporaries that killed runs left in `folder`; return what was removed.

    A temporary of this machine is removed when the process that made it no longer exists; one
    of another machine (a shared folder) or with an older name (``.STEM.XXXXXXXX.tmp.EXT``, only
    for `stem` when given) when it is older than :data:`FOREIGN_TEMP_AGE`. Runs once per folder
    and process unless `force`; never raises (a folder that cannot be listed is left alone).
    """
    folder = Path(folder)
    key = os.path.abspath(folder)
    if key in _SWEPT and not force:
        return []
    _SWEPT.add(key)
    removed = []
    now = time.time()
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return []
    for e in entries:
        name = e.name
        if not name.startswith(".") or ".tmp" not in name:
            continue
        m = _TEMP_RE.match(name)
        if m:
            stale = not _pid_alive(int(m["pid"])) if m["host"] == _host() else None
        else:
            m = _OLD_TEMP_RE.match(name)
            if m is None or (stem is not None and m["stem"] != stem):
                continue
            stale = None
        try:
            if stale is None:
                stale = now - e.stat(follow_symlinks=False).st_mtime > FOREIGN_TEMP_AGE
            if stale and e.is_file(follow_symlinks=False):
                os.unlink(e.path)
                removed.append(Path(e.path))
        except OSError:
            continue
    return removed


def _check_target(target: Path) -> None:
    if target.is_dir():
        raise InputError(target, None, "is a folder; give a file name")


def _prepare_folder(target: Path) -> None:
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(target, None, f"cannot write: {_parent_problem(target.parent, exc)}") from None
    sweep_stale_temporaries(target.parent, target.stem)


def _create_temp(target: Path, suffix: str | None = None) -> tuple[int, Path]:
    """A new temporary beside `target`, opened for writing (mode 0666 less the umask)."""
    for _ in range(16):
        tmp = temp_path(target, suffix)
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o666)
        except FileExistsError:
            continue
        except OSError as exc:
            if exc.errno in (errno.ENOSPC, getattr(errno, "EDQUOT", -1), errno.EIO, errno.EROFS):
                raise write_error(target, exc) from None
            raise InputError(target, None, f"cannot write: {_parent_problem(target.parent, exc)}") from None
        return fd, tmp
    raise InputError(target, None, "cannot write: no free temporary name beside it")  # pragma: no cover


def _parent_problem(folder: Path, exc: OSError) -> str:
    for p in (folder, *folder.parents):
        if p.exists():
            if not p.is_dir():
                return f"{p} is a file, not a folder"
            break
    return f"{folder} is not a writable folder ({os_reason(exc)})"


def _unlink_quietly(path: Path) -> None:
    with contextlib.suppress(OSError):
        os.unlink(path)


def _injected_limit() -> int | None:
    """``HIERUSD_FAULT=enospc:N``: every file write fails with ENOSPC at byte N (fault-injection tests)."""
    spec = os.environ.get("HIERUSD_FAULT", "")
    if spec.startswith("enospc:"):
        try:
            return max(0, int(spec.split(":", 1)[1]))
        except ValueError:
            return None
    return None


def _write_all(fd: int, data) -> None:
    view = memoryview(data).cast("B")
    limit = _injected_limit()
    if limit is not None and len(view) > limit:
        _write_all(fd, view[:limit])
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    pos, n = 0, len(view)
    while pos < n:
        pos += os.write(fd, view[pos:pos + (1 << 24)])  # a short write continues; a failed one raises


# --------------------------------------------------------------------------- writing
@contextlib.contextmanager
def atomic_path(target: PathLike, suffix: str | None = None) -> Iterator[Path]:
    """
    Yield a temporary path beside `target` for a library that writes files itself (USD's crate
    writer, zip packages); on success it is flushed to disk and renamed onto `target`.

    On any exception the temporary file is removed and `target` is left untouched,
    so no half-written output ever exists under the target name. The temporary
    name keeps the target's extension (USD and OpenImageIO pick formats by it).
    Prefer :func:`write_bytes_atomic` where the bytes can be made in memory: every write
    is then checked here, not by the library.

    Parameters
    ----------
    target : path
      Final output path. Its folder must exist (it is created if missing).
    suffix : str, optional
      Extension for the temporary file; defaults to the target's own.

    Raises
    ------
    InputError
      The folder cannot be made or written to (a file is in the way, no permission), `target`
      is a folder, or the disk refuses the data (:data:`WRITE_ERRNOS`): a line naming `target`
      and the reason; nothing is written.
    """
    target = Path(target)
    _check_target(target)
    _prepare_folder(target)
    fd, tmp_path = _create_temp(target, suffix)
    os.close(fd)
    try:
        yield tmp_path
        try:
            fd = os.open(tmp_path, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
            os.replace(tmp_path, target)
        except OSError as exc:
            raise write_error(target, exc) from None
    except OSError as exc:
        _unlink_quietly(tmp_path)
        if is_write_problem(exc):
            raise write_error(target, exc) from None
        raise
    except BaseException:
        _unlink_quietly(tmp_path)
        raise


def write_bytes_atomic(target: PathLike, data) -> Path:
    """
    Write `data` (bytes-like) to `target`: every byte checked, flushed to disk, then renamed into place.

    Raises
    ------
    InputError
      ``TARGET: cannot write: REASON`` -- no space, a quota, an I/O error, a read-only file
      system, no permission, a folder in the way; `target` is then untouched and no
      temporary is left.
    """
    target = Path(target)
    _check_target(target)
    _prepare_folder(target)
    fd, tmp = _create_temp(target)
    try:
        try:
            _write_all(fd, data)
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, target)
    except OSError as exc:
        _unlink_quietly(tmp)
        raise write_error(target, exc) from None
    except BaseException:
        _unlink_quietly(tmp)
        raise
    return target


def write_text_atomic(target: PathLike, text: str) -> Path:
    """Write `text` (UTF-8) to `target` atomically, as :func:`write_bytes_atomic`."""
    return write_bytes_atomic(target, text.encode("utf-8"))


# --------------------------------------------------------------------------- outputs vs inputs
def _same_file(a: str, b: str) -> bool:
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)  # a hard link
    except OSError:
        return False


def check_not_input(output: PathLike | None, inputs: Iterable[tuple[PathLike | None, str]]) -> None:
    """
    Refuse an `output` that is one of the command's `inputs` (links and ``..`` resolved).

    Parameters
    ----------
    output : path or None
      A file the command will write (None: nothing to check).
    inputs : iterable of (path, what)
      The files it reads, each with what it is (``"the stage"``, ``"a layer of the stage"``,
      ``"--pose"``); None paths are skipped.

    Raises
    ------
    InputError
      ``OUTPUT: is WHAT (INPUT); an output never replaces an input, choose another name``.
    """
    if output is None:
        return
    out = os.fspath(output)
    for path, what in inputs:
        if path is None:
            continue
        p = os.fspath(path)
        if _same_file(out, p):
            shown = "" if os.path.normpath(p) == os.path.normpath(out) else f" ({p})"
            raise InputError(out, None, f"is {what}{shown}; an output never replaces an input, "
                                        "choose another name")
