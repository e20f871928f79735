"""
Batch inputs: the stages of a batch from paths, globs and manifests, and its shards. L4.

:func:`collect_stages` expands stage arguments and manifest files into one sorted list
of stage paths (every way a manifest cannot be read is an InputError naming it, a glob
that matches nothing names its manifest line); :func:`parse_shard` and
:func:`select_shard` deal those stages to ``K/N`` shards, deterministically, so N CI
jobs render disjoint shares of one list. :func:`hierusd.batch.run.batch_turntables` renders them.
"""
from __future__ import annotations

import glob as _glob
import os
from pathlib import Path
from typing import Iterable, Sequence

from .._inputs import read_input_bytes
from .._types import PathLike
from ..errors import InputError
from ..turntable.plan import CAMERA_SUFFIX

GLOB_CHARS = set("*?[")

# ---------------------------------------------------------------------------------------------
# inputs: paths, globs, manifests; shards


def collect_stages(inputs: Iterable[PathLike] = (), manifests: Iterable[PathLike] = ()) -> list[str]:
    """
    Expand stage arguments into a sorted, de-duplicated list of stage paths.

    Parameters
    ----------
    inputs : iterable of path
      Stage paths or glob patterns (``assets/*.usda``, ``assets/**/*.usd*``). A plain path is
      kept even if it does not exist, so that it fails alone at render time. Globs skip
      turntable camera layers (``*.turntable.usda``) that an earlier run wrote.
    manifests : iterable of path
      Text files with one path or glob per line; blank lines and ``#`` comments are skipped;
      relative entries are relative to the manifest's folder.

    Returns
    -------
    stages : list of str

    Raises
    ------
    InputError
      A manifest that cannot be read, or a glob that matches no file (naming the manifest line).
    """
    found: list[str] = []

    def add(entry: str, source, where):
        if GLOB_CHARS & set(entry):
            hits = sorted(p for p in _glob.glob(entry, recursive=True)
                          if os.path.isfile(p) and not p.endswith(CAMERA_SUFFIX))  # not our own camera layers
            if not hits:
                raise InputError(source, where, f"{entry}: the pattern matches no file")
            found.extend(hits)
        else:
            found.append(entry)

    for item in inputs:
        add(os.fspath(item), None, None)
    for man in manifests:
        man = Path(man)
        text = _manifest_text(man)
        for lineno, line in enumerate(text.splitlines(), 1):
            line = line.split("#", 1)[0].strip() if not line.lstrip().startswith("#") else ""
            if not line:
                continue
            entry = line if os.path.isabs(line) else os.path.join(man.parent, line)
            add(os.path.normpath(entry), man, lineno)
    seen, out = set(), []
    for p in found:
        k = os.path.normpath(os.path.abspath(p))
        if k not in seen:
            seen.add(k)
            out.append(os.path.normpath(p))
    return sorted(out)


def _manifest_text(man: Path) -> str:
    """A manifest's text; every way it cannot be read is one InputError naming it."""
    data = read_input_bytes(man, "manifest", "cannot read the manifest")
    bad = data.find(b"\0")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        bad = exc.start if bad < 0 else min(bad, exc.start)
    if bad >= 0:
        raise InputError(man, None, f"not a text manifest (byte 0x{data[bad]:02x} at offset {bad} is not UTF-8 "
                                    f"text); a manifest lists one stage path or glob per line") from None
    return text


def parse_shard(text: str) -> tuple[int, int]:
    """``"2/3"`` -> (2, 3); K counts from 1. Raises InputError for anything else."""
    try:
        k_s, n_s = str(text).split("/")
        k, n = int(k_s), int(n_s)
    except ValueError:
        raise InputError(None, "--shard", f"shard must be K/N with whole numbers, e.g. 2/3, got {text!r}") from None
    if n < 1 or not 1 <= k <= n:
        raise InputError(None, "--shard", f"shard K/N needs 1 <= K <= N, got {text!r}")
    return k, n


def select_shard(names: Sequence[str], shard: tuple[int, int] | None) -> list[str]:
    """
    The deterministic share of `names` for shard ``(K, N)``.

    Names are sorted, then dealt round-robin: shard K gets positions K-1, K-1+N, ...
    The shards of one N partition the set (their union is all names, with no overlap)
    and differ in size by at most one.
    """
    ordered = sorted(names)
    if shard is None:
        return ordered
    k, n = shard
    return ordered[k - 1::n]
