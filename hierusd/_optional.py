"""Import helpers for heavy or optional dependencies. L0."""
from __future__ import annotations

import importlib

from .errors import HierusdError


class MissingDependency(HierusdError, ImportError):
    pass


def require(name: str, hint: str | None = None):
    """
    Import module `name`, or raise a clear error with an install hint.

    Parameters
    ----------
    name : str
      Module to import, e.g. ``"OpenImageIO"``.
    hint : str, optional
      What the user should run, e.g. ``"pip install OpenImageIO"``.
    """
    try:
        return importlib.import_module(name)
    except ImportError as exc:
        msg = f"{name} is required for this ({exc})"
        if hint:
            msg += f"; {hint}"
        raise MissingDependency(msg) from exc
