"""
USD's own diagnostics, said once each as one hierusd line naming the layer and prim. L3.

USD reports problems it does not raise (a reference it cannot open, an xformOp it skips, a
deprecated field) through its diagnostic manager, which by default prints several lines of
C++ text on stderr (``Warning: in _ReportErrors at line 3166 of .../stage.cpp -- In
</World/Ref>: Could not open asset @missing.usda@ ... (instantiating stage on stage @a.usda@
<0x55a3...>)``). :func:`capture` installs a ``UsdUtils.CoalescingDiagnosticDelegate`` for
the process (a Tf diagnostic delegate: while one is installed USD prints nothing itself);
:func:`take` turns what it collected into :class:`UsdDiagnostic` values, each said once per
process however often USD repeats it::

    a.usda:</World/Ref>: Could not open asset @missing.usda@ for reference (USD warning)

The layer is the one USD names (``introduced by @layer@``, ``on stage @layer@``), else the
stage being opened when it was said; absolute paths under the working folder are shown
relative to it. Every command prints what :func:`take` returns as warnings when it ends
(``cli/main.py``); batch units carry theirs back in their results.

Composition errors are also in ``stage.GetCompositionErrors()``; a caller that reports those
itself, naming the prim (``hierusd render``'s warnings), calls :func:`claim_composition` so
that each is said once.
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass

_DELEGATE = None  # the process's UsdUtils.CoalescingDiagnosticDelegate, once installed
_PENDING: list = []  # UsdDiagnostic values collected, not yet taken
_SAID: set = set()  # texts already taken in this process: each is said once
_CONTEXT: list = [None]  # the last stage opened: the layer named where USD names none

_KINDS = {"TF_DIAGNOSTIC_WARNING_TYPE": "warning", "TF_DIAGNOSTIC_STATUS_TYPE": "status"}
_ON_STAGE = re.compile(r"\s*\([^()]*\bon stage @([^@]*)@ <0x[0-9a-fA-F]+>\)\s*$")
_IN_PRIM = re.compile(r"^In <(/[^>]*)>:\s*")
_DASH_PRIM = re.compile(r"^(/[^\s<>]*) -- ")  # "/World/PI -- invalid prototype index: 5..."
_INTRODUCED = re.compile(r" introduced by @([^@]*)@<(/[^>]*)>")
_FOUND_IN = re.compile(r" found in layer @([^@]*)@")
_PRIM = re.compile(r"<(/[^>]*)>")


@dataclass(frozen=True)
class UsdDiagnostic:
    """
    One USD diagnostic, on one line.

    Attributes
    ----------
    kind : {"warning", "status", "error"}
    layer : str or None
      The layer it is about (as USD names it, relative to the working folder when inside it).
    prim : str or None
      The prim path it is about.
    message : str
      USD's text on one line, without the location parts and the stage address.
    composition : bool
      It is one of the stage's composition errors (``stage.GetCompositionErrors()``).
    stage : str or None
      Root layer identifier of the stage being opened when it was said.
    """

    kind: str
    layer: str | None
    prim: str | None
    message: str
    composition: bool = False
    stage: str | None = None

    def __str__(self) -> str:
        where = self.layer or ""
        if self.prim:
            where += f":<{self.prim}>" if where else f"<{self.prim}>"
        return f"{where + ': ' if where else ''}{self.message} (USD {self.kind})"


def capture() -> None:
    """Install the process's diagnostic delegate (idempotent; needs pxr, so called where USD is used)."""
    global _DELEGATE
    if _DELEGATE is None:
        from pxr import UsdUtils

        _DELEGATE = UsdUtils.CoalescingDiagnosticDelegate()


def _shown(path: str) -> str:
    """An absolute layer path under the working folder, relative to it; anything else as it is."""
    if os.path.isabs(path):
        try:
            rel = os.path.relpath(path)
        except ValueError:  # another drive
            return path
        if not rel.startswith(os.pardir):
            return rel
    return path


def parse(commentary: str, code: str = "TF_DIAGNOSTIC_WARNING_TYPE", context: str | None = None,
          composition=(), stage: str | None = None) -> UsdDiagnostic:
    """
    One diagnostic's text -> :class:`UsdDiagnostic`.

    Parameters
    ----------
    commentary : str
      USD's message (``TfDiagnosticBase.GetCommentary``), possibly on several lines.
    code : str
      ``diagnosticCodeString``: ``TF_DIAGNOSTIC_WARNING_TYPE``, ``..._STATUS_TYPE``, or an error type.
    context : str, optional
      The layer to name when the text names none (the stage being opened).
    composition : iterable of str
      The stage's composition errors: a text containing one is marked ``composition``.
    stage : str, optional
      Root layer identifier of that stage.
    """
    text = " ".join(str(commentary).split())
    is_composition = any(c and c in text for c in composition)
    layer = prim = None
    m = _ON_STAGE.search(text)
    if m:
        layer = m.group(1)
        text = text[:m.start()]
    m = _IN_PRIM.match(text) or _DASH_PRIM.match(text)
    if m:
        prim = m.group(1)
        text = text[m.end():]
    m = _INTRODUCED.search(text)
    if m:
        layer, prim = m.group(1), prim or m.group(2)
        text = text[:m.start()] + text[m.end():]
    m = _FOUND_IN.search(text)
    if m:
        layer = layer or m.group(1)
        text = text[:m.start()] + text[m.end():]
    if prim is None:
        m = _PRIM.search(text)
        prim = m.group(1) if m else None
    layer = layer or context
    text = text.strip()
    if text.endswith(".") and not text.endswith(".."):
        text = text[:-1]
    kind = _KINDS.get(str(code), "error")
    return UsdDiagnostic(kind, None if layer is None else _shown(str(layer)), prim, text, is_composition, stage)


def collect(context: str | None = None, stage=None) -> None:
    """
    Move what the delegate holds into the pending list, naming `context` where USD names no layer.

    `context` (the stage being opened) stays the layer named until the next one is given.

    `stage` (the stage just opened) marks its composition errors, so that a caller reporting
    them itself can :func:`claim_composition` them.
    """
    if _DELEGATE is None:
        return
    if context is not None:
        _CONTEXT[0] = str(context)
    context = _CONTEXT[0]
    composition, ident = (), None
    if stage is not None:
        composition = tuple(" ".join(str(e).split()) for e in stage.GetCompositionErrors())
        ident = stage.GetRootLayer().identifier
    for d in _DELEGATE.TakeUncoalescedDiagnostics():
        _PENDING.append(parse(d.commentary, d.diagnosticCodeString, context, composition, ident))


def claim_composition(stage) -> None:
    """Drop the pending composition errors of `stage`: the caller reports them itself, naming the prim."""
    collect()
    ident = stage.GetRootLayer().identifier
    _PENDING[:] = [d for d in _PENDING if not (d.composition and d.stage == ident)]


def take() -> list[UsdDiagnostic]:
    """
    Every diagnostic collected since the last call and not said before in this process, in order.

    Nothing (and no pxr import) before :func:`capture`.
    """
    if _DELEGATE is None and not _PENDING:
        return []
    collect()
    out = []
    for d in _PENDING:
        key = str(d)
        if key not in _SAID:
            _SAID.add(key)
            out.append(d)
    _PENDING.clear()
    return out


def take_usd_diagnostics() -> list[str]:
    """:func:`take` as one-line texts: what a command prints as warnings when it ends."""
    return [str(d) for d in take()]
