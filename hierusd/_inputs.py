"""Reading users' input files with one-line errors that name the file (and line). L0."""
from __future__ import annotations

import json
from pathlib import Path

from ._types import PathLike
from .errors import InputError


def read_text(path: PathLike, what: str) -> str:
    """
    The UTF-8 text of a user's `what` file (``"table"``, ``"model"``…); a BOM is allowed.

    Raises
    ------
    InputError
      Missing, a folder, unreadable, or not UTF-8 text.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(path, None, f"no such {what} file")
    if path.is_dir():
        raise InputError(path, None, f"is a folder, not a {what} file")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(path, None, f"cannot read: {exc.strerror or exc}") from None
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
