"""
Reviews people can read: golden | new | difference triplets, and one HTML page per run. L4.

A failing frame gets a *triplet* beside it (``NAME.0007.triplet.png``): the golden, the new
frame and a heat map of their difference, scaled so that the largest difference is the
brightest colour whatever its size, with the numbers under it (largest difference and where,
mean, the share of pixels over ``--fail``). Small frames are enlarged by a whole factor
(nearest neighbour) so that a 64-pixel turntable is still a picture.

:func:`write_report` writes one self-contained folder per run: ``index.html`` (no script, no
network: the pictures are copied next to it) listing every asset, the failing ones first
with their triplets, then the contact sheets; the thresholds and the command line; layers
left out and why; golden folders no asset of the run uses (stale); and ``summary.md``, the
same in a few Markdown lines for a CI job summary (``$GITHUB_STEP_SUMMARY``).
"""
from __future__ import annotations

import html
import math
import os
import shutil
from pathlib import Path
from typing import Sequence

import numpy as np

from .._fs import write_text_atomic
from .._types import PathLike
from ..images import imageio as _imageio
from ..images.annotate import with_caption

#: Heat-map colours from no difference to the largest: black, dark red, red, orange, yellow, white.
HEAT_STOPS = np.array([[0.0, 0.0, 0.0], [0.45, 0.0, 0.0], [0.9, 0.1, 0.0], [1.0, 0.55, 0.0], [1.0, 0.95, 0.2],
                       [1.0, 1.0, 1.0]])
#: Triplet tiles are enlarged by a whole factor until their larger side reaches this (pixels).
MIN_TILE = 192


def heat_map(d: np.ndarray) -> np.ndarray:
    """
    Colours of differences `d` in 0..1 (1 = the largest), as :data:`HEAT_STOPS` interpolated.

    Parameters
    ----------
    d : (h, w) float

    Returns
    -------
    rgb : (h, w, 3) float64
      Display (sRGB-encoded) values in 0..1.
    """
    d = np.clip(np.asarray(d, dtype=np.float64), 0.0, 1.0)
    x = d * (len(HEAT_STOPS) - 1)
    i = np.minimum(np.floor(x).astype(np.int64), len(HEAT_STOPS) - 2)
    f = (x - i)[..., None]
    return HEAT_STOPS[i] * (1 - f) + HEAT_STOPS[i + 1] * f


def difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per pixel, the largest channel difference ``|a - b|`` of two (h, w, c) images (alpha included)."""
    if a.shape != b.shape:
        raise ValueError(f"images differ in size: {a.shape} vs {b.shape}")
    return np.abs(a.astype(np.float64) - b.astype(np.float64)).max(axis=2)


def _display(a: np.ndarray) -> np.ndarray:
    """Stored values (0..1) as 8-bit display values over black (alpha composited), (h, w, 3) uint8."""
    rgb = a[..., :3] if a.shape[2] >= 3 else np.repeat(a[..., :1], 3, axis=2)
    if a.shape[2] in (2, 4):
        rgb = rgb * a[..., -1:]
    return np.floor(np.clip(rgb, 0, 1) * 255 + 0.5).astype(np.uint8)


def write_triplet(frame: PathLike, golden: PathLike, out: PathLike, *, label: str = "",
                  fail: float | None = None, failpercent: float | None = None) -> dict:
    """
    Write golden | new | heat-mapped difference side by side, with the numbers under it.

    Parameters
    ----------
    frame, golden : path
      Same-sized images (stored values are compared, as the golden check does).
    out : path
      The ``.png`` to write (atomically).
    label : str
      Named in the first caption line (e.g. ``chair frame 7``).
    fail, failpercent : float, optional
      The thresholds, to count and state the failing pixels.

    Returns
    -------
    numbers : dict
      ``max`` (largest channel difference), ``at`` ((x, y) of it), ``mean``, ``scale`` (the
      heat map's factor: the largest difference is shown at full brightness), and with `fail`
      ``over`` (percentage of pixels over it).
    """
    A, B = _imageio.read_image(frame), _imageio.read_image(golden)
    d = difference(A, B)
    h, w = d.shape
    peak = float(d.max())
    y, x = np.unravel_index(int(np.argmax(d)), d.shape)
    scale = 1.0 / peak if peak > 0 else 1.0
    nums = {"max": peak, "at": [int(x), int(y)], "mean": float(d.mean()), "scale": scale}
    heat = np.floor(heat_map(d * scale) * 255 + 0.5).astype(np.uint8)
    k = max(1, math.ceil(MIN_TILE / max(h, w)))
    tiles = [np.repeat(np.repeat(t, k, axis=0), k, axis=1) for t in (_display(B), _display(A), heat)]
    sheet = _imageio.contact_sheet(tiles, ["golden", "new", f"difference x{scale:.3g}"], 3)
    lines = [f"{label}: " if label else ""]
    lines[0] += f"largest difference {peak:.4g} at ({x}, {y}), mean {nums['mean']:.3g}"
    if fail is not None:
        nums["over"] = 100.0 * float((d > fail).mean())
        allowed = f" (allowed {failpercent:g}%)" if failpercent is not None else ""
        lines.append(f"{nums['over']:.3g}% of pixels differ by more than {fail:g}{allowed}")
    lines.append("heat map: black none, red, yellow, white the largest difference")
    _imageio.write_image(out, with_caption(sheet, lines, font_size=max(11, min(16, sheet.shape[1] // 40))))
    return nums


# --------------------------------------------------------------------------------------------- the run's report

_STYLE = """
body{font:14px/1.4 system-ui,sans-serif;margin:1.5em;background:#111;color:#ddd}
a{color:#8cf}h1{font-size:1.4em}h2{font-size:1.15em;margin-top:1.6em}
table{border-collapse:collapse}td,th{padding:2px 10px;text-align:left;border-bottom:1px solid #333}
.fail{color:#f66}.ok{color:#6c6}.skip{color:#cc6}code,pre{background:#222;padding:1px 4px}
pre{white-space:pre-wrap;padding:6px}.asset{border-top:1px solid #444;margin-top:1.2em}
img{max-width:100%;image-rendering:pixelated;border:1px solid #333;margin:4px 0}
"""


def _copy(src: str | None, folder: Path, rel: str) -> str | None:
    """Copy `src` into the report as `rel` (a path below `folder`); the relative link, or None."""
    if not src or not os.path.isfile(src):
        return None
    dst = folder / rel
    dst.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(src, dst)
    return rel


def _status_class(status: str) -> str:
    return {"ok": "ok", "skipped": "skip"}.get(status, "fail")


def _failing_first(assets: Sequence[dict]) -> list:
    rank = {"failed": 0, "golden-failed": 0, "skipped": 2, "ok": 3}
    return sorted(assets, key=lambda a: (rank.get(a["status"], 1), a["name"]))


def write_report(doc: dict, folder: PathLike, *, command: str = "") -> Path:
    """
    Write the run's review folder: ``index.html`` with the pictures beside it, and ``summary.md``.

    Parameters
    ----------
    doc : dict
      The batch's JSON document (:meth:`hierusd.batch.report.BatchReport.to_dict`).
    folder : path
      Created if missing; ``index.html``, ``summary.md`` and ``assets/NAME/...`` are written in it.
    command : str
      The command line, shown as it was typed.

    Returns
    -------
    index : Path
      ``folder/index.html``.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    e = html.escape
    s = doc["summary"]
    th = (doc.get("options") or {}).get("thresholds") or {}
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>hierusd turntables</title>"
             f"<style>{_STYLE}</style></head><body>",
             "<h1>hierusd turntables</h1>",
             f"<p><b>{s['assets']}</b> assets: <span class='ok'>{s['ok']} ok</span>, "
             f"<span class='fail'>{s['failed']} failed</span>, <span class='skip'>{s.get('skipped', 0)} skipped"
             f"</span>; {s['golden_failed']} of {s['golden_checks']} golden frames failed; "
             f"{s['rendered']} frames rendered, {s['kept']} kept"
             + (f"; shard {e(doc['shard'])}" if doc.get("shard") else "") + "</p>"]
    if command:
        parts.append(f"<p>command: <code>{e(command)}</code></p>")
    if th:
        parts.append("<p>thresholds (idiff): a pixel fails over <code>--fail {fail}</code>; a frame fails when more "
                     "than <code>--failpercent {failpercent}</code>% of its pixels fail or one differs by more "
                     "than <code>--hardfail {hardfail}</code>; warnings over <code>--warn {warn}</code></p>"
                     .format(**{k: e(str(v)) for k, v in th.items()}))
    parts.append(f"<p>hierusd {e(str(doc.get('hierusd', '')))}</p>")
    stale = doc.get("stale_goldens") or []
    if stale:
        parts.append("<h2 class='skip'>Stale goldens</h2><p>Golden folders no asset of this run uses (the asset was "
                     "removed or renamed): delete them, or rename them with the asset.</p><ul>"
                     + "".join(f"<li><code>{e(g)}</code></li>" for g in stale) + "</ul>")
    parts.append("<h2>Assets</h2><table><tr><th>asset</th><th>status</th><th>failed frames</th><th>stage</th></tr>")
    ordered = _failing_first(doc["assets"])
    for a in ordered:
        bad = [c for c in a["golden"] if c["status"] in ("fail", "missing")]
        parts.append(f"<tr><td><a href='#{e(a['name'])}'>{e(a['name'])}</a></td>"
                     f"<td class='{_status_class(a['status'])}'>{e(a['status'])}</td><td>{len(bad) or ''}</td>"
                     f"<td><code>{e(a['stage'])}</code></td></tr>")
    parts.append("</table>")
    for a in ordered:
        name = a["name"]
        parts.append(f"<div class='asset' id='{e(name)}'><h2 class='{_status_class(a['status'])}'>{e(name)}: "
                     f"{e(a['status'])}</h2><p><code>{e(a['stage'])}</code></p>")
        if a.get("error"):
            parts.append(f"<pre>{e(a['error'])}</pre>")
        for change in a.get("option_changes") or []:
            parts.append(f"<p class='fail'>option changed since the goldens were approved: <code>{e(change)}"
                         f"</code>: run with <code>--update-golden</code> once the new frames are right</p>")
        if a.get("options"):
            parts.append(f"<p>own options: <code>{e(str(a['options']))}</code></p>")
        for c in [c for c in a["golden"] if c["status"] in ("fail", "missing")]:
            parts.append(f"<h3>frame {c['frame']}: {e(c['status'])}</h3><p>{e(c['message'] or '')}</p>")
            link = _copy(c.get("triplet"), folder, f"assets/{name}/{Path(c['triplet']).name}"
                         if c.get("triplet") else "")
            if link:
                parts.append(f"<img src='{e(link)}' alt='golden | new | difference, frame {c['frame']}'>")
        outputs = a.get("outputs") or {}
        sheet = _copy(outputs.get("sheet"), folder, f"assets/{name}/{Path(outputs['sheet']).name}"
                      if outputs.get("sheet") else "")
        if sheet:
            parts.append(f"<p>contact sheet:</p><img src='{e(sheet)}' alt='contact sheet of {e(name)}'>")
        for line in a.get("usd_diagnostics") or []:
            parts.append(f"<p class='skip'>USD: {e(line)}</p>")
        parts.append("</div>")
    skipped_layers = doc.get("skipped_layers") or []
    if skipped_layers:
        parts.append("<h2>Layers left out</h2><table><tr><th>layer</th><th>why</th></tr>"
                     + "".join(f"<tr><td><code>{e(x['stage'])}</code></td><td>{e(x['reason'])}</td></tr>"
                               for x in skipped_layers) + "</table>")
    parts.append("</body></html>\n")
    index = folder / "index.html"
    write_text_atomic(index, "\n".join(parts))
    write_text_atomic(folder / "summary.md", summary_markdown(doc, command=command))
    return index


def summary_markdown(doc: dict, *, command: str = "") -> str:
    """A few Markdown lines for a CI job summary: the counts, then one row per asset, failing first."""
    s = doc["summary"]
    shard = f" (shard {doc['shard']})" if doc.get("shard") else ""
    lines = [f"### hierusd turntables{shard}", "",
             f"{s['assets']} assets: {s['ok']} ok, {s['failed']} failed, {s.get('skipped', 0)} skipped; "
             f"{s['golden_failed']} of {s['golden_checks']} golden frames failed.", ""]
    if command:
        lines += [f"`{command}`", ""]
    lines += ["| asset | status | failed frames | note |", "| --- | --- | --- | --- |"]
    for a in _failing_first(doc["assets"]):
        bad = [str(c["frame"]) for c in a["golden"] if c["status"] in ("fail", "missing")]
        note = "; ".join(a.get("option_changes") or []) or (a.get("error") or "").replace("|", "/")
        lines.append(f"| {a['name']} | {a['status']} | {', '.join(bad)} | {note} |")
    stale = doc.get("stale_goldens") or []
    if stale:
        lines += ["", "Stale goldens (no asset uses them): " + ", ".join(f"`{g}`" for g in stale)]
    lines += ["", "The full review (golden | new | difference of every failing frame) is report/index.html in "
                  "this job's artifact."]
    return "\n".join(lines) + "\n"
