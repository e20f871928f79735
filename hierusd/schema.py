"""
Registers hierusd's codeless USD schemas (``schemas/plugInfo.json``) with USD. L3.

Importing this module registers them once per process; other USD tools find them
through ``PXR_PLUGINPATH_NAME`` pointing at ``hierusd.schemas``'s folder.
"""
from __future__ import annotations

from pathlib import Path

_REGISTERED = False


def schema_folder() -> Path:
    """The folder holding ``plugInfo.json`` and ``generatedSchema.usda``."""
    from hierusd import schemas  # the schemas/ folder, installed as hierusd.schemas

    return Path(schemas.__file__).resolve().parent


def register() -> None:
    """Register the plugin with USD's plugin registry (idempotent)."""
    global _REGISTERED
    if _REGISTERED:
        return
    folder = schema_folder()
    if (folder / "plugInfo.json").exists():
        from pxr import Plug

        Plug.Registry().RegisterPlugins(str(folder))
    _REGISTERED = True


def require_schemas() -> None:
    """
    Raise a clear error when USD cannot see the DOF schema.

    USD builds its schema registry once, on first use, so a plugin registered after the
    process has already used USD is never seen: ``import hierusd`` first, or point
    ``PXR_PLUGINPATH_NAME`` at :func:`schema_folder`.
    """
    from pxr import Usd

    from .errors import HierusdError

    if Usd.SchemaRegistry().FindAppliedAPIPrimDefinition("HierusdNodeAPI") is None:
        raise HierusdError(
            "USD does not know hierusd's DOF schema: this process used USD before importing hierusd, "
            "and USD reads schema plugins only once. Import hierusd before using pxr, or set "
            f"PXR_PLUGINPATH_NAME={schema_folder()}")


register()
