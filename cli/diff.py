"""``hierusd diff A B``: compare two images with idiff's thresholds. L5."""
from __future__ import annotations

import argparse
import json
import math
import os

from hierusd import InputError

from ._args import add_hidden_alias, add_json_arg, finite_float

EPILOG = """\
A pixel fails when any channel differs by more than --fail and warns above --warn
(differences of stored values: 8-bit files are compared as value/255). The images
FAIL when more than --failpercent % of the pixels (or --allowfailures pixels) fail,
or one pixel differs by more than --hardfail; different sizes or channel counts fail.
Same defaults and rules as OpenImageIO's idiff.

exit codes: 0 PASS or WARNING; 1 FAILURE; 2 an image cannot be read.

examples:
  hierusd diff out/chair.0001.png golden/chair.0001.png
  hierusd diff a.png b.png --fail 0.02 --failpercent 0.1 --hardfail 0.5 -o diff.png
"""


def _nonneg(text: str) -> float:
    v = finite_float(text) if text.strip().lower() not in ("inf", "infinity") else math.inf
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text!r}")
    return v


def register(sub):
    p = sub.add_parser("diff", help="compare two images (idiff semantics): exit 0 pass, 1 fail, 2 error",
                       description="Compare two images the way OpenImageIO's idiff does; write a difference "
                                   "image when they fail.",
                       epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("a", metavar="A", help="image (e.g. the new render)")
    p.add_argument("b", metavar="B", help="image to compare with (e.g. the golden)")
    p.add_argument("--fail", type=_nonneg, default=1e-6, metavar="F",
                   help="failure threshold per channel (default: 1e-06)")
    p.add_argument("--failpercent", type=_nonneg, default=0.0, metavar="P",
                   help="allow this percentage of failing pixels (default: 0)")
    p.add_argument("--hardfail", type=_nonneg, default=math.inf, metavar="H",
                   help="fail if any one pixel differs by more than H (default: inf)")
    p.add_argument("--allowfailures", type=int, default=0, metavar="N",
                   help="allow this many failing pixels (default: 0)")
    p.add_argument("--warn", type=_nonneg, default=1e-6, metavar="W",
                   help="warning threshold per channel (default: 1e-06)")
    p.add_argument("--warnpercent", type=_nonneg, default=0.0, metavar="P",
                   help="allow this percentage of warning pixels (default: 0)")
    p.add_argument("--hardwarn", type=_nonneg, default=math.inf, metavar="H",
                   help="warn if any one pixel differs by more than H (default: inf)")
    out = p.add_argument("-o", "--output", metavar="DIFF", default=None,
                   help="write |A - B| (times --scale; .png or .exr, opaque RGB, alpha differences folded in) "
                        "when the images fail (or always with --always)")
    add_hidden_alias(p, out, "--out")  # the old spelling keeps working
    p.add_argument("--always", action="store_true", help="write the difference image even when they pass")
    p.add_argument("--scale", type=_nonneg, default=1.0, metavar="K",
                   help="scale the difference image by K (default: 1)")
    add_json_arg(p)
    return p


def run(args, console) -> int:
    from hierusd import check_image_file, check_not_input, compare_images, write_difference

    for path in (args.a, args.b):
        check_image_file(path)
    check_not_input(args.output, [(args.a, "image A"), (args.b, "image B")])
    if args.output and os.path.splitext(args.output)[1].lower() not in (".png", ".exr"):
        raise InputError(args.output, None, "the difference image must be .png or .exr")
    if args.allowfailures < 0:
        raise InputError(None, "--allowfailures", f"must be >= 0, got {args.allowfailures}")
    kw = dict(fail=args.fail, failpercent=args.failpercent, hardfail=args.hardfail,
              allowfailures=args.allowfailures, warn=args.warn, warnpercent=args.warnpercent,
              hardwarn=args.hardwarn)
    try:
        res = compare_images(args.a, args.b, **kw)
    except ValueError as exc:  # not an image OpenImageIO can read
        raise _unreadable(exc, (args.a, args.b)) from None
    diff = None
    comparable = res.npixels and not res.reason.startswith("size/channels differ")
    if args.output and comparable and (args.always or not res.passed):
        write_difference(args.a, args.b, args.output, args.scale)
        diff = args.output
    if args.json:
        console.print(json.dumps({
            "a": args.a, "b": args.b, "status": res.status, "passed": res.passed, "reason": res.reason or None,
            "meanerror": _j(res.meanerror), "rms": _j(res.rms), "psnr": _j(res.psnr),
            "maxerror": _j(res.maxerror), "maxx": res.maxx, "maxy": res.maxy, "nfail": res.nfail,
            "nwarn": res.nwarn, "npixels": res.npixels, "diff": diff,
            "thresholds": {k: _j(v) for k, v in kw.items()}}, indent=1, sort_keys=True))
    else:
        pct = 100.0 * res.nfail / max(1, res.npixels)
        console.print(f"Comparing {args.a} and {args.b}")
        if res.reason.startswith("size/channels differ"):
            console.print(f"  {res.reason}")
        else:
            console.print(f"  Mean error = {res.meanerror:.6g}")
            console.print(f"  RMS error = {res.rms:.6g}")
            console.print(f"  Peak SNR = {res.psnr:.6g}")
            console.print(f"  Max error  = {res.maxerror:.6g} @ ({res.maxx}, {res.maxy})")
            console.print(f"  {res.nwarn} pixels ({100.0 * res.nwarn / max(1, res.npixels):.3g}%) over {args.warn:g}")
            console.print(f"  {res.nfail} pixels ({pct:.3g}%) over {args.fail:g}")
        console.print(res.status)
        if diff:
            console.info(f"difference image: {diff}")
    return 0 if res.passed else 1


def _unreadable(exc: ValueError, paths) -> InputError:
    """OpenImageIO's 'cannot read image (...)' (several lines, repeated) as one line naming the file."""
    text = str(exc)
    path = next((p for p in paths if text.startswith(f"{p}: ")), None)
    detail = text[len(path) + 2:] if path else text
    head, _, rest = detail.partition(" (")
    reasons = [r.strip() for r in rest.rstrip(")").splitlines() if r.strip()] if rest else []
    reason = reasons[0] if reasons else ""
    for prefix in ("Could not open file: ",):
        reason = reason[len(prefix):] if reason.startswith(prefix) else reason
    return InputError(path, None, f"{head}: {reason}" if reason else head)


def _j(v):
    """JSON has no inf/nan: write them as strings."""
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return v
