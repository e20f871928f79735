"""Reading users' input files with one-line errors that name the file (and line). L0."""
from __future__ import annotations

import json
import os
from pathlib import Path

from ._fs import may_access
from ._types import PathLike
from .errors import InputError


def check_input_file(path: PathLike, kind: str, denied: str = "permission denied") -> Path:
    """
    `path`, once it is known to be an existing file, not a folder, that this process may read.

    For inputs that a library (USD, trimesh, OpenImageIO) opens next: its own error would
    not say which of these is wrong. `kind` names what a folder is not (``"a USD file"``);
    `denied` is the message for an unreadable file.

    Raises
    ------
    InputError
      Naming `path`: missing, a folder, or not readable.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(path, None, "no such file")
    if path.is_dir():
        raise InputError(path, None, f"is a folder, not {kind}")
    if not may_access(path, os.R_OK):
        raise InputError(path, None, denied)
    return path


def read_input_bytes(path: PathLike, what: str, cannot: str = "cannot read") -> bytes:
    """
    The bytes of a user's `what` file (``"table"``, ``"manifest"``…).

    Raises
    ------
    InputError
      Naming `path`: ``no such WHAT file``, ``is a folder, not a WHAT file``, or
      ``CANNOT: permission denied`` / ``CANNOT: <the system's reason>``.
    """
    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        raise InputError(path, None, f"no such {what} file") from None
    except IsADirectoryError:
        raise InputError(path, None, f"is a folder, not a {what} file") from None
    except PermissionError:
        raise InputError(path, None, f"{cannot}: permission denied") from None
    except OSError as exc:
        raise InputError(path, None, f"{cannot}: {exc.strerror or exc}") from None


def read_text(path: PathLike, what: str) -> str:
    """
    The UTF-8 text of a user's `what` file (``"table"``, ``"model"``…); a BOM is allowed.

    Raises
    ------
    InputError
      Missing, a folder, unreadable (:func:`read_input_bytes`), or not UTF-8 text.
    """
    data = read_input_bytes(path, what)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(path, None, f"not UTF-8 text (byte {exc.start})") from None


def load_json(text: str, source) -> object:
    """Parse JSON `text` from `source`; a syntax error names its line and column."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(source, exc.lineno, f"not valid JSON: {exc.msg} (column {exc.colno})") from None


def read_json(path: PathLike, what: str) -> object:
    """:func:`read_text` then :func:`load_json`."""
    return load_json(read_text(path, what), str(path))
