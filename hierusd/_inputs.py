"""Reading users' input files with one-line errors that name the file (and line). L0."""
from __future__ import annotations

import json
import os
import re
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


#: deepest nesting of arrays and objects in a JSON input (hierusd's documents need a handful of levels)
MAX_JSON_DEPTH = 64
#: longest number in a JSON input, in characters (a double needs at most 24)
MAX_NUMBER_CHARS = 64
#: deepest parent chain hierusd builds or walks (model nodes, table rows, stage prims), in levels
MAX_DEPTH = 10_000


class _NumberTooLong(ValueError):
    pass


def _int(text: str):
    if len(text) > MAX_NUMBER_CHARS:
        raise _NumberTooLong(text)
    return int(text)


def _float(text: str):
    if len(text) > MAX_NUMBER_CHARS:
        raise _NumberTooLong(text)
    return float(text)


def _reject_constant(name: str):
    raise ValueError(f"{name} is not valid JSON")


def _line_col(text: str, pos: int) -> tuple[int, int]:
    line = text.count("\n", 0, pos) + 1
    return line, pos - (text.rfind("\n", 0, pos) + 1) + 1


def _too_deep_at(text: str, limit: int) -> int:
    """The position where `text` nests deeper than `limit` (strings skipped), or -1."""
    depth, i, n = 0, 0, len(text)
    opening = re.compile(r'[\[\]{}"]')
    while True:
        m = opening.search(text, i)
        if m is None:
            return -1
        c, i = m.group(), m.end()
        if c == '"':
            while True:  # to the closing quote, over escapes
                j = text.find('"', i)
                if j < 0:
                    return -1
                k = j
                while k > i and text[k - 1] == "\\":
                    k -= 1
                i = j + 1
                if (j - k) % 2 == 0:
                    break
        elif c in "[{":
            depth += 1
            if depth > limit:
                return m.start()
        else:
            depth -= 1
        if i >= n:
            return -1


def _depth_exceeds(obj, limit: int) -> bool:
    """Whether the parsed `obj` nests more than `limit` arrays/objects deep (level by level, no recursion)."""
    level, d = [obj], 1
    while level:
        if d > limit:
            return True
        nxt: list = []
        for o in level:
            for v in (o.values() if type(o) is dict else o):
                if type(v) is dict or type(v) is list:
                    nxt.append(v)
        level, d = nxt, d + 1
    return False


_LONG_NUMBER = re.compile(r"[0-9]{%d}" % (MAX_NUMBER_CHARS - 8))


def load_json(text: str, source, *, allow_constants: bool = True) -> object:
    """
    Parse JSON `text` from `source`; a syntax error names its line and column.

    Nesting deeper than :data:`MAX_JSON_DEPTH` and numbers longer than :data:`MAX_NUMBER_CHARS`
    characters are refused (a 400-digit integer cannot become a float, and Python's parser
    recurses per level). With ``allow_constants=False``, ``NaN`` and ``Infinity`` are refused too.

    Raises
    ------
    InputError
      At `source` and the line: not valid JSON, nested too deeply, or a number too long.
    """
    def deep(pos):
        line, col = _line_col(text, pos) if pos >= 0 else (None, None)
        where = f" (column {col})" if col else ""
        return InputError(source, line, f"JSON nested deeper than {MAX_JSON_DEPTH} levels, the limit{where}")

    kw = {} if allow_constants else {"parse_constant": _reject_constant}
    if _LONG_NUMBER.search(text):  # a long run of digits somewhere: numbers are parsed through the checks
        kw.update(parse_int=_int, parse_float=_float)
    try:
        doc = json.loads(text, **kw)
    except json.JSONDecodeError as exc:
        raise InputError(source, exc.lineno, f"not valid JSON: {exc.msg} (column {exc.colno})") from None
    except _NumberTooLong as exc:
        token = str(exc)
        line, col = _line_col(text, text.find(token))
        raise InputError(source, line, f"a number of {len(token)} characters (column {col}); numbers are "
                                       f"limited to {MAX_NUMBER_CHARS}") from None
    except RecursionError:
        raise deep(_too_deep_at(text, MAX_JSON_DEPTH)) from None
    except ValueError as exc:  # a rejected constant
        raise InputError(source, None, str(exc)) from None
    if isinstance(doc, (dict, list)) and _depth_exceeds(doc, MAX_JSON_DEPTH):
        raise deep(_too_deep_at(text, MAX_JSON_DEPTH))
    return doc


def read_json(path: PathLike, what: str) -> object:
    """:func:`read_text` then :func:`load_json`."""
    return load_json(read_text(path, what), str(path))


#: longest line of a text table (CSV), in characters; a longer one is refused before it is held
MAX_LINE_CHARS = 1 << 20
#: longest CSV field, in characters (the csv module's own limit)
MAX_FIELD_CHARS = 1 << 17


def _decode_problem(path, lineno: int, exc: UnicodeDecodeError) -> InputError:
    return InputError(path, lineno, f"not UTF-8 text ({exc.reason})")


def text_lines(path: PathLike, what: str):
    """
    The lines of a user's `what` text file (UTF-8, a BOM allowed), read one at a time.

    The file is opened now (a missing, unreadable file or a folder fails here, as in
    :func:`read_input_bytes`); the returned iterator streams it and refuses a line longer than
    :data:`MAX_LINE_CHARS` characters before holding more of it. Lines keep their line ends (as the
    csv module wants).

    Raises
    ------
    InputError
      Naming `path` (and the line): missing, a folder, unreadable, not UTF-8, a line too long.
    """
    try:
        fh = open(path, encoding="utf-8-sig", newline="")
    except FileNotFoundError:
        raise InputError(path, None, f"no such {what} file") from None
    except IsADirectoryError:
        raise InputError(path, None, f"is a folder, not a {what} file") from None
    except PermissionError:
        raise InputError(path, None, "cannot read: permission denied") from None
    except OSError as exc:
        raise InputError(path, None, f"cannot read: {exc.strerror or exc}") from None

    def lines():
        with fh:
            n = 0
            while True:
                n += 1
                try:
                    line = fh.readline(MAX_LINE_CHARS + 1)
                except UnicodeDecodeError as exc:
                    raise _decode_problem(path, n, exc) from None
                except OSError as exc:
                    raise InputError(path, n, f"cannot read: {exc.strerror or exc}") from None
                if not line:
                    return
                if len(line) > MAX_LINE_CHARS and not line.endswith(("\n", "\r")):
                    raise InputError(path, n, f"line is longer than {MAX_LINE_CHARS:,} characters, the limit "
                                              f"for a line of a {what} file")
                yield line

    return lines()
