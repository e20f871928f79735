"""Errors that reach users. L0: standard library only."""
from __future__ import annotations

import os

STRICT = os.environ.get("HIERUSD_STRICT", "") not in ("", "0")
"""Paranoid invariant checks (``if STRICT:``); the test suite turns them on."""


class HierusdError(Exception):
    """Base of every error hierusd raises on purpose."""


class InputError(HierusdError, ValueError):
    """
    A user mistake: bad file, bad row, bad prim, bad option.

    Printed by the CLI as ``hierusd CMD: error: SOURCE:WHERE: MESSAGE`` with exit code 2.

    Parameters
    ----------
    source : str or path or None
      The file (or other input) at fault, e.g. ``"arm.csv"``.
    where : str or int or None
      Where in it: a line number (``14``), ``"row 3"``, or a prim path (``"</World/arm>"``).
      A prim path string that does not start with ``<`` is wrapped in ``<...>``.
    message : str
      What is wrong, in words a user can act on.
    """

    def __init__(self, source, where, message: str):
        self.source = None if source is None else os.fspath(source)
        if isinstance(where, str) and where.startswith("/"):
            where = f"<{where}>"
        self.where = where
        self.message = message
        super().__init__(str(self))

    def __str__(self) -> str:
        parts = []
        if self.source:
            parts.append(self.source)
        if self.where not in (None, ""):
            parts.append(str(self.where))
        prefix = ":".join(parts)
        return f"{prefix}: {self.message}" if prefix else self.message

    def __reduce__(self):  # picklable across worker processes
        return (type(self), (self.source, self.where, self.message))
