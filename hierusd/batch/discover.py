"""
Which layers of an asset repository are assets, what they are called, and their own options. L4.

A repository's layers are not all assets: an asset sublayers its geometry and material
layers, keeps variants in layers it references or payloads, and shots reference assets.
:func:`find_assets` turns stage arguments and manifests into the :class:`Asset` list a batch
renders, by three rules:

**A glob finds assets; a path you name is rendered as named.** The files a glob (on the
command line or in a manifest) matches are *candidates*. A candidate is a *part* of another,
and left out, when another candidate (matched or named) sublayers it or payloads it, or
references it while it is not itself a model (its defaultPrim has no kind ``component`` or
``assembly``): a geometry, material or variant layer is part of its asset, while an asset that
a shot references is still an asset. Every other candidate is rendered; one with nothing to
draw (a camera-only layer, an empty one) is reported and skipped when it renders, without
failing the batch. Layers are read with ``Sdf`` only (their own opinions, nothing composed).

**Names are file stems, qualified by folders only where stems collide**: ``a/model.usda`` and
``b/model.usda`` are ``a/model`` and ``b/model`` (each file gets the fewest trailing folders that
no other file of its stem shares), ``chair.usda`` is ``chair``. An asset
named ``a/model`` is written to ``OUT/a/model/model.0001.png`` and checked against
``GOLDEN/a/model/``. A manifest may name an asset itself.

**A structured manifest** (``.json`` or ``.toml``) lists assets with names and their own
options::

    # assets.toml
    [[assets]]
    stage = "chars/hero/hero.usda"
    name = "hero"
    options = { frames = 24, elevation = 10, fail = 0.05 }

    [[assets]]
    stage = "props/**/*.usda"          # a glob: its matches go through discovery

The JSON form is ``{"assets": [{"stage": ..., "name": ..., "options": {...}}, ...]}``. Any
other manifest is text: one stage path or glob per line, ``#`` comments
(:func:`hierusd.batch.inputs.collect_stages`).
"""
from __future__ import annotations

import glob as _glob
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

from .._types import PathLike
from ..errors import InputError
from ..turntable.plan import CAMERA_SUFFIX, asset_name, check_asset_name
from .inputs import GLOB_CHARS, _manifest_text

#: Options an asset of a structured manifest may set for itself (TurntableOptions fields, and the
#: golden thresholds by their flag names).
ASSET_OPTIONS = ("frames", "elevation", "start_azimuth", "fit", "padding", "size", "time", "animate", "fov", "aa",
                 "background")
THRESHOLD_OPTIONS = ("fail", "failpercent", "hardfail", "warn", "warnpercent")
MODEL_KINDS = ("component", "assembly")


@dataclass(frozen=True)
class Asset:
    """
    One stage a batch renders.

    Attributes
    ----------
    stage : str
      The stage file.
    name : str or None
      Its name (None: the file stem, qualified by folders where stems collide).
    options : dict
      Its own options over the batch's (keys of :data:`ASSET_OPTIONS` and :data:`THRESHOLD_OPTIONS`).
    source : str or None
      Where it was listed (``assets.toml:assets[2]``), for messages.
    """

    stage: str
    name: str | None = None
    options: dict = field(default_factory=dict)
    source: str | None = None


@dataclass(frozen=True)
class Selection:
    """What :func:`find_assets` found: the assets, and each layer left out with why."""

    assets: tuple
    skipped: tuple = ()  # ((stage, reason), ...)


# ---------------------------------------------------------------------------------------------- manifests


def _structured(path: Path) -> list:
    """The entries of a .json/.toml manifest: [(stage, name, options, where)]; InputError naming the entry."""
    text = _manifest_text(path)
    try:
        if path.suffix.lower() == ".toml":
            import tomllib

            doc = tomllib.loads(text)
        else:
            doc = json.loads(text)
    except (ValueError, json.JSONDecodeError) as exc:  # tomllib.TOMLDecodeError is a ValueError
        raise InputError(path, None, f"not a {path.suffix.lower()[1:].upper()} manifest: {exc}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("assets"), list):
        raise InputError(path, None, "a manifest holds a list 'assets' of {stage, name, options} entries")
    unknown = sorted(set(doc) - {"assets"})
    if unknown:
        raise InputError(path, unknown[0], "unknown field (a manifest holds only 'assets')")
    out = []
    for i, entry in enumerate(doc["assets"]):
        where = f"assets[{i}]"
        if isinstance(entry, str):
            entry = {"stage": entry}
        if not isinstance(entry, dict) or not isinstance(entry.get("stage"), str) or not entry["stage"]:
            raise InputError(path, where, "each asset needs 'stage', a path or glob")
        extra = sorted(set(entry) - {"stage", "name", "options"})
        if extra:
            raise InputError(path, f"{where}: {extra[0]}", "unknown field (an asset has stage, name, options)")
        name = entry.get("name")
        if name is not None:
            if not isinstance(name, str):
                raise InputError(path, f"{where}: name", "must be a string")
            check_asset_name(name, path, f"{where}: name")
            if GLOB_CHARS & set(entry["stage"]):
                raise InputError(path, f"{where}: name", "a glob's matches cannot share one name")
        options = entry.get("options", {})
        if not isinstance(options, dict):
            raise InputError(path, f"{where}: options", "must be a table of option values")
        bad = sorted(set(options) - set(ASSET_OPTIONS) - set(THRESHOLD_OPTIONS))
        if bad:
            raise InputError(path, f"{where}: options: {bad[0]}",
                             f"unknown option (an asset may set {', '.join(ASSET_OPTIONS + THRESHOLD_OPTIONS)})")
        out.append((entry["stage"], name, dict(options), where))
    return out


def _text_entries(path: Path) -> list:
    out = []
    for lineno, line in enumerate(_manifest_text(path).splitlines(), 1):
        line = line.split("#", 1)[0].strip() if not line.lstrip().startswith("#") else ""
        if line:
            out.append((line, None, {}, str(lineno)))
    return out


# ---------------------------------------------------------------------------------------------- layers


def _real(path: str) -> str:
    return os.path.normcase(os.path.realpath(path))


def _layer_arcs(path: str) -> tuple[list, str | None] | None:
    """
    ``([(arc, target realpath)], kind of the defaultPrim)`` of one layer, from its own specs
    (``Sdf``, nothing composed); arcs are ``"sublayer"``, ``"reference"``, ``"payload"``,
    variants included. None when the layer cannot be read (the batch reports why when it renders it).
    """
    from pxr import Sdf, Tf

    try:
        layer = Sdf.Layer.FindOrOpen(path)
    except Tf.ErrorException:
        return None
    if layer is None:
        return None
    arcs = []

    def add(arc, asset_path):
        if asset_path:
            arcs.append((arc, _real(Sdf.ComputeAssetPathRelativeToLayer(layer, asset_path))))

    for sub in layer.subLayerPaths:
        add("sublayer", sub)

    def visit(spec_path):
        if not spec_path.IsPrimPath():  # prims, those inside variants included
            return
        spec = layer.GetObjectAtPath(spec_path)
        if not isinstance(spec, Sdf.PrimSpec):
            return
        for arc, lst in (("reference", spec.referenceList), ("payload", spec.payloadList)):
            for attr in ("explicitItems", "prependedItems", "appendedItems", "addedItems"):
                for item in getattr(lst, attr, []) or []:
                    add(arc, item.assetPath)

    layer.Traverse(Sdf.Path.absoluteRootPath, visit)
    kind = None
    if layer.defaultPrim:
        spec = layer.GetPrimAtPath(Sdf.Path.absoluteRootPath.AppendChild(layer.defaultPrim))
        kind = (spec.kind or None) if spec is not None else None
    return arcs, kind


def _off_process(fn, *args):
    """
    ``fn(*args)`` in a child forked from this process while it has not loaded USD (Linux), so that
    the batch's parent stays without USD (its workers and preparing child fork from a clean
    process) and a layer that crashes USD costs only this child; in this process otherwise.
    None when the child dies.
    """
    import signal
    import sys

    if "pxr" in sys.modules or not sys.platform.startswith("linux"):
        return fn(*args)
    from multiprocessing import Pipe

    ours, theirs = Pipe(duplex=False)
    pid = os.fork()
    if pid == 0:  # the child: never returns into the caller's stack
        try:
            ours.close()
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            theirs.send(fn(*args))
        except BaseException:  # noqa: BLE001 - a child must not unwind into the parent's code
            pass
        finally:
            os._exit(0)
    theirs.close()
    try:
        return ours.recv()
    except (EOFError, OSError):
        return None
    finally:
        ours.close()
        os.waitpid(pid, 0)


def _arcs_or_none(path: str):
    try:
        return _layer_arcs(path)
    except Exception:  # noqa: BLE001 - a layer discovery cannot read is rendered, and fails there with its reason
        return None


def discover(candidates: Iterable[str], named: Iterable[str] = ()) -> tuple[list, list]:
    """
    The candidates that are assets, and ``(candidate, reason)`` for each that is a part of another.

    Parameters
    ----------
    candidates : iterable of str
      Files a glob matched.
    named : iterable of str
      Files named as they are: always assets, and their arcs count.

    Returns
    -------
    (kept, skipped)
      ``kept``: candidates in their order; ``skipped``: ``(candidate, reason)``, e.g.
      ``"sublayered by assets/chair/chair.usda"``.
    """
    candidates, named = list(candidates), list(named)
    paths = list(dict.fromkeys(candidates + named))
    found = _off_process(lambda: [_arcs_or_none(p) for p in paths])
    facts = dict(zip(paths, found if found is not None else [None] * len(paths)))
    real = {p: _real(p) for p in facts}
    kind_of = {real[p]: (f[1] if f else None) for p, f in facts.items()}
    used: dict[str, tuple[str, str]] = {}  # target realpath -> (arc, user) of the first arc that makes it a part
    order = {"sublayer": 0, "payload": 1, "reference": 2}
    for user, f in facts.items():
        if not f:
            continue
        for arc, target in f[0]:
            if target == real[user] or target not in kind_of:
                continue
            if arc == "reference" and kind_of[target] in MODEL_KINDS:
                continue  # an asset that is used (a shot's reference) is still an asset
            if target not in used or order[arc] < order[used[target][0]]:
                used[target] = (arc, user)
    kept, skipped = [], []
    words = {"sublayer": "sublayered by", "payload": "a payload of", "reference": "referenced by"}
    for c in candidates:
        hit = used.get(real[c])
        if hit is None:
            kept.append(c)
        else:
            arc, user = hit
            why = f"{words[arc]} {user}"
            if arc == "reference":
                why += " (and not itself a model: its defaultPrim's kind is not component or assembly)"
            skipped.append((c, f"part of another asset: {why}"))
    return kept, skipped


# ---------------------------------------------------------------------------------------------- names


def qualified_names(stages: Iterable[str]) -> dict[str, str]:
    """
    Each stage's asset name: its file stem; where several stages share a stem, each is named by the
    fewest trailing folders that no other stage of that stem shares, joined by ``/``
    (``a/model``, ``b/model``; ``x/a/model``, ``y/a/model`` next to ``b/model``).
    """
    stages = list(dict.fromkeys(stages))
    by_stem: dict[str, list] = {}
    for s in stages:
        by_stem.setdefault(asset_name(s), []).append(s)
    names = {}
    for stem, group in by_stem.items():
        if len(group) == 1:
            names[group[0]] = stem
            continue
        folders = {s: Path(os.path.abspath(s)).parent.parts[1:] for s in group}

        def tail(s, d):
            return folders[s][max(0, len(folders[s]) - d):]

        for s in group:
            d = 1
            while d < len(folders[s]) and any(tail(o, d) == tail(s, d) for o in group if o != s):
                d += 1
            names[s] = "/".join(list(tail(s, d)) + [stem])
    return names


# ---------------------------------------------------------------------------------------------- all together


def find_assets(inputs: Iterable[PathLike] = (), manifests: Iterable[PathLike] = (), *,
                discover_globs: bool = True) -> Selection:
    """
    The assets of stage arguments and manifests (see the module's rules).

    Parameters
    ----------
    inputs : iterable of path
      Stage paths and globs (``assets/**/*.usd*``).
    manifests : iterable of path
      ``.json``/``.toml`` manifests (names, per-asset options), or text ones (a path or glob a line).
    discover_globs : bool
      Leave out the parts among the files globs match (default); False renders every match.

    Returns
    -------
    Selection
      ``assets`` sorted by name; ``skipped`` the parts left out.

    Raises
    ------
    InputError
      A manifest that cannot be read or has a bad entry, a glob that matches nothing, two assets
      given one name.
    """
    named: list = []  # (stage, name, options, source)
    globbed: list = []  # (stage, options, source)

    def add(entry: str, name, options, source, where, base: Path | None):
        if base is not None and not os.path.isabs(entry):
            entry = os.path.join(base, entry)
        entry = os.path.normpath(entry)
        src = f"{source}:{where}" if source else None
        if GLOB_CHARS & set(entry):
            hits = sorted(p for p in _glob.glob(entry, recursive=True)
                          if os.path.isfile(p) and not p.endswith(CAMERA_SUFFIX))  # not our own camera layers
            if not hits:
                raise InputError(source, where, f"{entry}: the pattern matches no file")
            globbed.extend((os.path.normpath(h), options, src) for h in hits)
        else:
            named.append((entry, name, options, src))

    for item in inputs:
        add(os.fspath(item), None, {}, None, None, None)
    for man in manifests:
        man = Path(man)
        rows = _structured(man) if man.suffix.lower() in (".json", ".toml") else _text_entries(man)
        for stage, name, options, where in rows:
            add(stage, name, options, man, where, man.parent)
    named_real = {_real(s) for s, *_ in named}
    globbed = [g for g in globbed if _real(g[0]) not in named_real]  # a named file is named, not found
    seen, uniq = set(), []
    for g in globbed:
        if _real(g[0]) not in seen:
            seen.add(_real(g[0]))
            uniq.append(g)
    if discover_globs and uniq:
        kept, skipped = discover([g[0] for g in uniq], [s for s, *_ in named])
    else:
        kept, skipped = [g[0] for g in uniq], []
    keep = set(kept)
    rows = [(s, n, o, src) for s, n, o, src in named]
    seen_named = set()
    rows = [r for r in rows if not (_real(r[0]) in seen_named or seen_named.add(_real(r[0])))]
    rows += [(s, None, o, src) for s, o, src in uniq if s in keep]
    auto = qualified_names([s for s, n, *_ in rows if n is None])
    assets, taken = [], {}
    for stage, name, options, src in rows:
        final = name or auto[stage]
        if final in taken:
            raise InputError(src or stage, None, f"asset name {final!r} is also the name of {taken[final]}; "
                                                 f"outputs would collide (name one of them in a manifest)")
        taken[final] = stage
        assets.append(Asset(stage, final, options, src))
    assets.sort(key=lambda a: a.name)
    return Selection(tuple(assets), tuple(sorted(skipped)))
