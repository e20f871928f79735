"""``hierusd poser STAGE``: pose an articulated stage in a local web page. L5."""
from __future__ import annotations

import argparse

from ._args import add_lights_arg, parse_size


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "poser",
        help="pose an articulated stage interactively in a local web page",
        description="Serve a page on 127.0.0.1 with a slider per DOF (limits from the DOF schema), "
                    "keyboard control (up/down select a DOF, left/right change it), mouse-drag to orbit, "
                    "'Save pose' and 'Keyframe at time'. Prints the URL; Ctrl-C stops it.",
        epilog="examples:\n"
               "  hierusd build samples/models/humanoid.json -o humanoid.usda\n"
               "  hierusd poser humanoid.usda --port 0 --open\n"
               "  hierusd poser humanoid.usda --edit stage --size 800x600",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("stage", metavar="STAGE", help="a stage whose joints carry DOFs (e.g. from `hierusd build`)")
    p.add_argument("--port", type=int, default=8000, metavar="N",
                   help="TCP port on 127.0.0.1; 0 picks a free one (default: 8000)")
    p.add_argument("--size", type=parse_size, default=(640, 480), metavar="WxH",
                   help="image size in pixels (default: 640x480)")
    p.add_argument("--edit", choices=("layer", "stage"), default="layer",
                   help="where edits go: 'layer' = STEM.pose.usda beside the stage, sublayering it "
                        "(the stage is untouched); 'stage' = the stage's own file (default: layer)")
    p.add_argument("--open", action="store_true", help="open the page in the default web browser")
    add_lights_arg(p)
    return p


def run(args, console) -> int:
    from hierusd import make_poser

    import signal
    import threading

    if hasattr(signal, "SIGPIPE") and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGPIPE, signal.SIG_IGN)  # a browser that goes away mid-answer is routine here
    server = make_poser(args.stage, port=args.port, edit=args.edit, size=args.size, log=console.debug,
                        lights=args.lights)
    session = server.session
    try:
        if session.continued:
            console.info(f"continuing from {session.layer_path.name}")
        console.info(f"{args.stage}: {len(session.dofs)} DOFs; edits go to "
                     f"{session.default_target(session.edit).relative_to(session.folder).as_posix()}; Ctrl-C to stop")
        console.print(server.url)
        console.out.flush()
        if args.open:
            import webbrowser

            webbrowser.open(server.url)
        try:
            server.serve_forever(poll_interval=0.2)
        except KeyboardInterrupt:
            if session.dirty:
                console.warn("unsaved pose edits were discarded")
            raise
    finally:
        server.server_close()
    return 0
