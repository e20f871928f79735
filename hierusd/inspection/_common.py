"""
Shared by the inspection modules: stage arguments, time codes, prim roots, USD errors as InputError,
and printing numbers and matrices the way USD prints them. L3.
"""
from __future__ import annotations

import math

from ..errors import InputError

USD_LAYOUT_NOTE = "USD row-vector form (p' = p * M), translation in the last row"
"""How matrices are shown to users (``"layout": "usd"`` in JSON)."""


def traversal_predicate(instance_proxies: bool):
    from pxr import Usd

    if instance_proxies:
        return Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)
    return Usd.PrimDefaultPredicate


def root_prims(stage, paths, source):
    """Prims to start from; every path is checked before anything is produced."""
    from pxr import Sdf

    if not paths:
        return [stage.GetPseudoRoot()]
    prims = []
    for text in paths:
        text = str(text)
        if not Sdf.Path.IsValidPathString(text) or not Sdf.Path(text).IsAbsolutePath() \
                or not Sdf.Path(text).IsPrimPath() and text != "/":
            raise InputError(source, None, f"{text!r} is not an absolute prim path (e.g. /World/arm)")
        prim = stage.GetPrimAtPath(text)
        if not prim:
            raise InputError(source, text, "no such prim")
        prims.append(prim)
    return prims


def tf_input_error(exc, source, where) -> InputError:
    """A USD error about authored data, as an InputError at `where`."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    msg = lines[-1] if lines else "USD error"
    if " : " in msg:
        msg = msg.split(" : ", 1)[1]
    return InputError(source, where, msg.strip("'").replace(" Returning identity matrix.", ""))


def tf_guard(fn, source, where):
    """Run `fn`, turning a USD error about authored data into an InputError at `where`."""
    from pxr import Tf

    try:
        return fn()
    except Tf.ErrorException as exc:
        raise tf_input_error(exc, source, where) from None


def usd_number(x: float) -> str:
    """A double the way USD prints it (``TfStringify``): shortest digits, exponent outside [1e-6, 1e15)."""
    x = float(x)
    if x == 0.0:
        return "-0" if math.copysign(1.0, x) < 0 else "0"
    if not math.isfinite(x):
        return "nan" if x != x else ("inf" if x > 0 else "-inf")
    r = repr(x)
    mant, _, exp = r.partition("e")
    neg = mant.startswith("-")
    mant = mant.lstrip("-")
    ip, _, fp = mant.partition(".")
    if fp == "0":
        fp = ""
    e10 = int(exp) if exp else 0
    digits = (ip + fp).lstrip("0")
    # scientific exponent of the leading significant digit
    if ip.strip("0"):
        sci = len(ip.lstrip("0")) - 1 + e10
    else:
        sci = -(len(fp) - len(fp.lstrip("0")) + 1) + e10
    digits = digits.rstrip("0") or "0"
    if -6 <= sci < 15:
        if sci >= 0:
            if len(digits) <= sci + 1:
                s = digits + "0" * (sci + 1 - len(digits))
            else:
                s = digits[:sci + 1] + "." + digits[sci + 1:]
        else:
            s = "0." + "0" * (-sci - 1) + digits
    else:
        s = digits[0] + ("." + digits[1:] if len(digits) > 1 else "") + f"e{sci}"
    return "-" + s if neg else s


def json_safe(obj):
    """`obj` (nested lists/dicts/tuples of numbers) with nan and +-inf as None: standard JSON has no NaN."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj


def usd_matrix_text(rows) -> str:
    """A row-form 4x4 (nested sequence) as USD prints a ``GfMatrix4d``: ``( (1, 0, 0, 0), ... )``."""
    return "( " + ", ".join("(" + ", ".join(usd_number(v + 0.0) for v in r) + ")" for r in rows) + " )"


def time_text(time) -> str:
    return "default" if time is None else usd_number(float(time))
