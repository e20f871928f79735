"""
The README's screenshot of ``hierusd poser``: docs/poser.png, taken in headless Chromium.

    .venv/bin/python benchmarks/poser_screenshot.py [--out docs/poser.png] [--model samples/models/humanoid.json]

Builds the model into a temporary folder, serves it with the poser on a free port of
127.0.0.1, poses it through the page itself (a slider click, the keyboard, an orbit drag)
and captures the browser window. Needs a Chromium-family browser (Debian: ``chromium``).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))  # the DevTools-pipe driver shared with the browser test

from _cdp import Browser, find_browser  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=str(ROOT / "docs" / "poser.png"))
    ap.add_argument("--model", default=str(ROOT / "samples" / "models" / "humanoid.json"))
    args = ap.parse_args()
    browser = find_browser()
    if browser is None:
        print("poser_screenshot: no Chromium-family browser on PATH (apt-get install -y chromium)", file=sys.stderr)
        return 2
    from hierusd import build_model, make_poser

    with tempfile.TemporaryDirectory() as tmp:
        stage = Path(tmp) / (Path(args.model).stem + ".usda")
        build_model(args.model, stage)
        server = make_poser(stage, port=0, size=(640, 480))
        t = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
        t.start()
        try:
            with Browser(browser, width=1040, height=760) as b:
                b.goto(server.url)
                b.wait_for("window.poser && window.poser.frames >= 1")
                # a pose typed with the keyboard: select a DOF with the arrows, shift+arrow = 10 degrees
                moves = {"torso": 2, "head2": 3, "leftUpperArm": 15, "leftLowerArm": -3, "rightUpperArm": -9,
                         "rightLowerArm": -4, "leftUpperLeg": -3, "rightLowerLeg": 4}
                names = b.eval("window.poser.dofs.map(d => d.name)")
                for name, tens in moves.items():
                    target = names.index(name)
                    while b.eval("window.poser.sel") != target:
                        b.key("ArrowDown" if b.eval("window.poser.sel") < target else "ArrowUp")
                    key = "ArrowRight" if tens > 0 else "ArrowLeft"
                    for _ in range(abs(tens)):
                        for kind in ("rawKeyDown", "keyUp"):
                            b.call("Input.dispatchKeyEvent", type=kind, key=key, code=key, modifiers=8,
                                   windowsVirtualKeyCode=39 if tens > 0 else 37)
                deadline = time.monotonic() + 20
                while b.eval("Object.keys(posePending).length > 0 || poseBusy"):
                    if time.monotonic() > deadline:
                        raise RuntimeError("the page did not finish posting the pose")
                    time.sleep(0.05)
                # orbit a little with the mouse
                r = b.eval("(() => { const r = document.getElementById('view').getBoundingClientRect();"
                           " return [r.left + r.width / 2, r.top + r.height / 2]; })()")
                b.drag(r[0], r[1], r[0] - 60, r[1] + 10)
                b.key("ArrowUp")  # leave the selection on a visible row
                b.wait_for("!frameBusy && !poseBusy")
                time.sleep(0.2)
                b.wait_for("!frameBusy")
                out = Path(args.out)
                out.parent.mkdir(parents=True, exist_ok=True)
                b.screenshot(out)
                pose = server.session.read_pose()
        finally:
            server.shutdown()
            server.server_close()
    print(f"wrote {out}  (pose: " + ", ".join(f"{k}={v:g}" for k, v in pose.items()) + ")")
    return 0


if __name__ == "__main__":
    sys.exit(main())
