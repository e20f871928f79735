"""``hierusd turntable``: orbit turntables of many stages, in parallel, against goldens. L5."""
from __future__ import annotations

import argparse
import json
import os

from hierusd import MAX_AA, MAX_SAMPLES, InputError

from ._args import (
    add_frames_args,
    add_framing_args,
    background_value,
    add_hidden_alias,
    add_json_arg,
    add_lights_arg,
    finite_float,
    parse_size,
    positive_int,
    time_help,
    time_value,
)

EPILOG = """\
which stages (the README's CI section walks through a layout): a glob finds assets -- of the files it matches, those that
another one sublayers or payloads, or references without being a model itself (a defaultPrim
of kind component or assembly), are parts of an asset and left out (--every-layer keeps them);
a path you name is rendered as named. A stage with nothing to draw is reported and skipped.
Names are file stems, qualified by the shortest folders that tell them apart where stems
collide (a/model, b/model). A .json or .toml --manifest names assets and gives them options.

outputs (per asset NAME, in DIR/NAME/):
  NAME.0001.png ...     the frames (--pattern), with the resume key in their metadata
  NAME.turntable.usda   the orbit camera: sublayers the asset, camera /HierusdTurntable/Camera,
                        frame N at time code N (with --animate: at the time it shows);
                        the asset itself is never modified
  NAME.turntable.json   what was rendered, from what (the asset time shown: time, time_source),
                        and the golden results
  NAME.gif NAME.webp NAME.sheet.png   with --gif, --webp (lossless), --sheet (frame numbers on the tiles)
  NAME.0001.diff.png    the difference image of a frame that failed its golden check
  NAME.0001.triplet.png golden | new | heat-mapped difference of that frame, with its numbers
  --report DIR          index.html (every asset, failing frames first, thresholds, command line,
                        stale goldens; the pictures beside it, no network) and summary.md

exit codes: 0 all ok (skipped stages and stale goldens are said, not failed); 1 a golden check
failed or a render crashed; 2 bad input (a stage that cannot be read, a bad option) -- the
other stages are still rendered.

examples:
  hierusd turntable samples/*.usda -o out/tt --frames 36 --gif --sheet
  hierusd turntable --manifest assets.txt -o out/tt --jobs 2 --shard 1/3 --resume --junit report.xml
  hierusd turntable chair.usda -o out/tt --golden goldens --update-golden
  hierusd turntable assets/*.usda -o /shared/tt --scheduler tcp://farm:8786 --resume
"""


def register(sub):
    p = sub.add_parser("turntable", help="render orbit turntables of stages (batch, golden checks, CI reports)",
                       description="Render a camera orbit around each stage's up axis: frames, GIF, "
                                   "contact sheet, golden-image checks; many stages in parallel.",
                       epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("stages", nargs="*", metavar="STAGE", help="stage files or glob patterns (quote globs)")
    p.add_argument("--manifest", action="append", default=[], metavar="FILE",
                   help="the assets: a .json or .toml file of {stage, name, options} entries, or a text file "
                        "with one stage path or glob per line (# comments); repeatable")
    p.add_argument("--every-layer", action="store_true",
                   help="render every file a glob matches, parts of assets included (default: leave out layers "
                        "that other matched files sublayer, payload or reference; see below)")
    out = p.add_argument("-o", "--output", required=True, metavar="DIR",
                         help="output folder; asset NAME goes to DIR/NAME/ (created if missing)")
    add_hidden_alias(p, out, "--out")  # the old spelling keeps working
    add_frames_args(p)
    g = p._action_groups[-1]  # the frames group: where the orbit starts and how close it comes
    g.add_argument("--start-azimuth", type=finite_float, default=0.0, metavar="DEG",
                   help="azimuth of the first frame in degrees; positive azimuth turns the camera counter-clockwise "
                        "about the up axis seen from above (right-handed about +up), from the front (+Z of a "
                        "Y-up stage, -Y of a Z-up one) towards +X, so the asset seems to turn clockwise (default: 0)")
    add_framing_args(g, orbit=True)
    g = p.add_argument_group("image")
    g.add_argument("--size", type=parse_size, default=(512, 512), metavar="WxH",
                   help="image size in pixels (default: 512x512)")
    g.add_argument("--time", default=None, metavar="T",
                   help=time_help("time code every frame shows (recorded in NAME.turntable.json)"))
    g.add_argument("--animate", action="store_true",
                   help="play the stage's time range while turning (extracted per frame)")
    g.add_argument("--format", dest="fmt", choices=("png", "exr"), default="png",
                   help="frame format when --pattern is not given (default: png)")
    g.add_argument("--fov", type=finite_float, default=40.0, metavar="DEG",
                   help="vertical field of view in degrees (default: 40)")
    g.add_argument("--aa", type=positive_int, default=1, metavar="N",
                   help=f"supersampling, N x N samples per pixel, 1..{MAX_AA}; width x height x N^2 is at most "
                        f"{MAX_SAMPLES:,} samples (default: 1)")
    g.add_argument("--background", default=None, metavar="R,G,B[,A]",
                   help="linear background colour in 0..1, or 'transparent' (default: the rasteriser's dark slate)")
    add_lights_arg(g)
    g = p.add_argument_group("extra outputs")
    g.add_argument("--gif", action="store_true", help="also write NAME.gif")
    g.add_argument("--webp", action="store_true",
                   help="also write NAME.webp: animated, lossless, full colour (the GIF has 256 colours)")
    g.add_argument("--sheet", action="store_true", help="also write NAME.sheet.png, frame numbers on the tiles")
    g.add_argument("--sheet-tile", type=positive_int, default=256, metavar="PX",
                   help="largest side of a contact-sheet tile; bigger frames are scaled down by a whole factor "
                        "(default: 256)")
    g.add_argument("--fps", type=finite_float, default=12.0, metavar="FPS",
                   help="frames per second of the GIF and WebP (default: 12)")
    g = p.add_argument_group("golden images (idiff semantics; differences are on 0..1 channel values)")
    g.add_argument("--golden", metavar="DIR", help="compare every frame with DIR/NAME/<frame file>")
    g.add_argument("--update-golden", action="store_true", help="write the frames into --golden DIR instead")
    g.add_argument("--fail", type=finite_float, default=0.02, metavar="F",
                   help="a pixel fails when a channel differs by more than F (default: 0.02)")
    g.add_argument("--failpercent", type=finite_float, default=0.1, metavar="P",
                   help="pass while at most P%% of the pixels fail (default: 0.1)")
    g.add_argument("--hardfail", type=finite_float, default=0.5, metavar="H",
                   help="fail if any one pixel differs by more than H (default: 0.5)")
    g.add_argument("--warn", type=finite_float, default=0.01, metavar="W",
                   help="a pixel warns when a channel differs by more than W (default: 0.01)")
    g.add_argument("--warnpercent", type=finite_float, default=0.0, metavar="P",
                   help="warn once more than P%% of the pixels warn (default: 0)")
    g = p.add_argument_group("batch")
    g.add_argument("-j", "--jobs", type=positive_int, default=1, metavar="N",
                   help="worker processes; a worker that crashes fails only its asset (default: 1: render in "
                        "this process, where a crash ends the run)")
    g.add_argument("--timeout", type=finite_float, default=None, metavar="SEC",
                   help="kill a worker whose share of an asset's work runs longer than SEC seconds; that asset "
                        "fails, the others go on (default: no limit; with --jobs 1 it renders in one worker)")
    g.add_argument("--threads", type=positive_int, default=None, metavar="N",
                   help="rasteriser threads per worker with --jobs > 1 (default: cores / jobs)")
    g.add_argument("--shard", default=None, metavar="K/N",
                   help="render only shard K of N (assets sorted by name, dealt round-robin)")
    g.add_argument("--resume", action="store_true",
                   help="keep frames whose inputs (stage layers, options, hierusd version) are unchanged")
    g.add_argument("--junit", metavar="FILE", help="write a JUnit XML report (one case per asset and frame check)")
    g.add_argument("--report", metavar="DIR",
                   help="write the run's review into DIR: index.html (self-contained: every asset's contact sheet, "
                        "failing frames first as golden | new | difference) and summary.md for a CI job summary; "
                        "implies --sheet")
    g = p.add_argument_group("Dask cluster (pip install hierusd[dask])")
    g.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="run the units on this Dask scheduler's workers, which read the stages and write the "
                        "outputs at the same absolute paths (default: $HIERUSD_SCHEDULER, else local)")
    g.add_argument("--collect", action="store_true",
                   help="with --scheduler, for workers without the output folder: they return the encoded frames "
                        "and this process writes them")
    g.add_argument("--retries", type=int, default=1, metavar="N",
                   help="with --scheduler, tries again of a unit that failed with an internal error "
                        "(Dask retries=; default: 1)")
    add_json_arg(g)
    return p


def run(args, console) -> int:
    scheduler = args.scheduler or os.environ.get("HIERUSD_SCHEDULER") or None
    if scheduler is None and (args.jobs > 1 or args.timeout is not None):
        from hierusd import start_worker_server

        # first thing: the workers' fork server loads on another core while this process
        # reads the options and opens and extracts the stages
        start_worker_server(args.threads, args.jobs)
    from hierusd import Thresholds, TurntableOptions, batch_turntables, find_assets, parse_shard

    shard = parse_shard(args.shard) if args.shard else None
    selection = find_assets(args.stages, args.manifest, discover_globs=not args.every_layer)
    stages = list(selection.assets)
    for layer, why in selection.skipped:
        console.debug(f"left out {layer}: {why}")
    if selection.skipped:
        console.info(f"turntable: {len(selection.skipped)} layer(s) left out as parts of assets (-v lists them; "
                     f"--every-layer keeps them)")
    if not stages and args.manifest and not args.stages:
        raise InputError(", ".join(args.manifest), None, "the manifest lists no stages (one stage path or glob "
                                                         "per line; # starts a comment)")
    if not stages:
        raise InputError(None, None, "no stages given (STAGE arguments or --manifest FILE)")
    if args.golden and os.path.exists(args.golden) and not os.path.isdir(args.golden):
        raise InputError(args.golden, None, "is a file, not a folder (--golden DIR)")
    if args.golden and not args.update_golden and not os.path.isdir(args.golden):
        raise InputError(args.golden, None, "golden folder does not exist (create it with --update-golden)")
    time = time_value(args.time)  # None: the default time; "auto" when not given
    options = TurntableOptions(
        frames=args.frames, elevation=args.elevation, start_azimuth=args.start_azimuth, fit=args.fit,
        padding=args.padding, background=background_value(args.background), size=args.size, time=time,
        animate=args.animate,
        pattern=args.pattern, fmt=args.fmt, start_frame=args.start_frame, fov=args.fov, aa=args.aa,
        gif=args.gif, webp=args.webp, sheet=args.sheet or bool(args.report), sheet_tile=args.sheet_tile, fps=args.fps,
        golden=args.golden,
        update_golden=args.update_golden, lights=args.lights,
        thresholds=Thresholds(fail=args.fail, failpercent=args.failpercent, hardfail=args.hardfail,
                              warn=args.warn, warnpercent=args.warnpercent))

    import time

    start = time.monotonic()
    bar = console.interactive and console.verbosity >= 0

    def frame_progress(done, total):
        console.step(done, total, "turntable", start)

    def progress(rep, done, total):
        if bar:
            return
        if rep.status == "ok":
            status = f"ok {rep.name}: {rep.frames} frames ({rep.rendered} rendered, {rep.kept} kept)"
        elif rep.status == "golden-failed":
            status = f"FAILED {rep.name}: {len(rep.failed_checks)} of {len(rep.checks)} frames differ from golden"
        elif rep.status == "skipped":
            status = f"skipped {rep.name}: nothing to draw"
        else:
            status = f"FAILED {rep.name}: {rep.error}"
        console.step(done, total, "turntable", status=status)

    report = batch_turntables(stages, args.output, options=options, jobs=args.jobs, shard=shard,
                              resume=args.resume, threads=args.threads, progress=progress,
                              scheduler=scheduler, collect=args.collect, retries=args.retries,
                              frame_progress=frame_progress if bar else None, timeout=args.timeout)
    if bar:
        console.err.write("\n")
    report.skipped_layers = list(selection.skipped)
    for a in report.assets:
        for line in a.usd_diagnostics:
            console.warn(line)
        for w in a.warnings:
            console.warn(w)
        if a.error_kind == "internal" and a.traceback:
            console.err.write(a.traceback)
        if a.status == "skipped":
            console.warn(f"{a.error}; skipped")
        elif a.error:
            console.error(a.error if a.error.startswith(a.stage) else f"{a.stage}: {a.error}")
        for c in a.failed_checks:
            console.error(f"{c['path']}: {c['message']}" + (f" (golden | new | difference: {c['triplet']})"
                                                            if c.get("triplet") else ""))
    for g in report.stale_goldens:
        console.warn(f"{os.path.join(args.golden, g)}: stale golden: no asset of this run is named {g} "
                     f"(removed or renamed? delete or rename the folder)")
    if args.junit:
        report.write_junit(args.junit)
    if args.report:
        import shlex

        index = report.write_report(args.report, command=shlex.join(["hierusd", *getattr(args, "_argv", [])]))
        console.info(f"turntable: review in {index}")
    s = report.to_dict()["summary"]
    fps = report.frames_rendered / report.seconds if report.seconds > 0 else 0.0
    shard_txt = f" (shard {shard[0]}/{shard[1]}, {s['skipped_by_shard']} other assets skipped)" if shard else ""
    skipped_txt = f", {s['skipped']} skipped" if s["skipped"] else ""
    console.info(f"turntable: {s['assets']} assets, {s['ok']} ok, {s['failed']} failed{skipped_txt}; {s['rendered']} frames "
                 f"rendered, {s['kept']} kept, in {report.seconds:.1f} s ({fps:.1f} frames/s){shard_txt}")
    if args.json:
        console.print(json.dumps(report.to_dict(), indent=1, sort_keys=True))
    else:
        for a in report.assets:
            console.print(f"{a.name}\t{a.status}\t{a.out_dir}")
    return report.exit_code
