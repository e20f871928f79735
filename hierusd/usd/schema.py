"""
Registers hierusd's codeless USD schemas (``schemas/plugInfo.json``) with USD. L3.

Importing this module registers them once per process; other USD tools find them
through ``PXR_PLUGINPATH_NAME`` pointing at ``hierusd.schemas``'s folder.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

from ..errors import HierusdError

#: The codeless API schemas of ``schemas/generatedSchema.usda``: a node of a model, and a joint's DOF.
NODE_API = "HierusdNodeAPI"
DOF_API = "HierusdDofAPI"

_REGISTERED = False
_PATH_VAR = "PXR_PLUGINPATH_NAME"


def schema_folder() -> Path:
    """The folder holding ``plugInfo.json`` and ``generatedSchema.usda``."""
    from hierusd import schemas  # the schemas/ folder, installed as hierusd.schemas

    return Path(schemas.__file__).resolve().parent


def register() -> None:
    """
    Register the plugin with USD (idempotent).

    Before USD is loaded in this process, the folder joins ``PXR_PLUGINPATH_NAME``, which
    USD reads when its plugin registry starts: nothing of USD is imported now (a process
    that never opens a stage, like a render worker, does not pay for loading it). Once
    USD is loaded, the plugin is registered with the running registry.
    """
    global _REGISTERED
    if _REGISTERED:
        return
    folder = schema_folder()
    if (folder / "plugInfo.json").exists():
        if "pxr.Plug" in sys.modules or "pxr.Tf" in sys.modules:
            from pxr import Plug

            Plug.Registry().RegisterPlugins(str(folder))
        else:
            paths = [p for p in os.environ.get(_PATH_VAR, "").split(os.pathsep) if p]
            if str(folder) not in paths:
                os.environ[_PATH_VAR] = os.pathsep.join([str(folder)] + paths)
    _REGISTERED = True


def require_schemas() -> None:
    """
    Raise a clear error when USD cannot see the DOF schema.

    USD builds its schema registry once, on first use, so a plugin registered after the
    process has already used USD is never seen: ``import hierusd`` first, or point
    ``PXR_PLUGINPATH_NAME`` at :func:`schema_folder`.
    """
    from pxr import Usd

    if Usd.SchemaRegistry().FindAppliedAPIPrimDefinition("HierusdNodeAPI") is None:
        raise HierusdError(
            "USD does not know hierusd's DOF schema: this process used USD before importing hierusd, "
            "and USD reads schema plugins only once. Import hierusd before using pxr, or set "
            f"PXR_PLUGINPATH_NAME={schema_folder()}")


register()
