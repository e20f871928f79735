"""
The poser end to end in a real headless Chromium: slider, keyboard, orbit drag, save.

The browser is driven over its DevTools pipe (``tests/_cdp.py``, standard library only).
Skipped, with the reason shown, only when no Chromium-family browser is installed
(Debian: ``apt-get install -y chromium``); `.ci/run` installs it so CI always runs this.
"""
from __future__ import annotations

import math
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from _cdp import Browser, find_browser
from hierusd import build_model
from hierusd.poser.http import make_poser

ROOT = Path(__file__).resolve().parent.parent
BROWSER = find_browser()

pytestmark = pytest.mark.skipif(
    BROWSER is None,
    reason="no Chromium-family browser on PATH (Debian: apt-get install -y chromium); "
           "the poser's end-to-end browser test did not run")

SNAP = """(() => {
  const img = document.getElementById('view');
  const c = document.createElement('canvas');
  c.width = img.naturalWidth; c.height = img.naturalHeight;
  const g = c.getContext('2d'); g.drawImage(img, 0, 0);
  (window.__snaps = window.__snaps || []).push(g.getImageData(0, 0, c.width, c.height).data);
  return [window.__snaps.length - 1, c.width, c.height];
})()"""

DIFF = """((i, j) => {
  const a = window.__snaps[i], b = window.__snaps[j];
  let n = 0;
  for (let k = 0; k < a.length; k += 4)
    if (Math.abs(a[k] - b[k]) + Math.abs(a[k + 1] - b[k + 1]) + Math.abs(a[k + 2] - b[k + 2]) > 12) n++;
  return n / (a.length / 4);
})(%d, %d)"""


def wait_until(fn, timeout=20.0, what="condition"):
    deadline = time.monotonic() + timeout
    while True:
        v = fn()
        if v:
            return v
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


def fk_upper(theta, phi, psi):
    def ry(a):
        c, s = math.cos(math.radians(a)), math.sin(math.radians(a))
        return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])

    def rz(a):
        c, s = math.cos(math.radians(a)), math.sin(math.radians(a))
        return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])

    def ty(h):
        m = np.eye(4)
        m[1, 3] = h
        return m

    return ry(theta) @ ty(2) @ rz(phi) @ ty(5) @ rz(psi)


@pytest.fixture
def poser(tmp_path):
    stage = tmp_path / "robot_arm.usda"
    build_model(ROOT / "samples" / "models" / "robot_arm.json", stage)
    server = make_poser(stage, port=0, size=(320, 240))
    t = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
    t.start()
    yield server, stage
    server.shutdown()
    server.server_close()
    t.join(10)


def test_slider_keyboard_orbit_and_save_in_a_real_browser(poser, tmp_path):
    from pxr import Usd, UsdGeom

    from hierusd.usd.gf import from_gf

    server, stage = poser
    session = server.session
    with Browser(BROWSER, width=1000, height=700) as b:
        b.goto(server.url)
        b.wait_for("window.poser && window.poser.frames >= 1 && document.getElementById('view').naturalWidth > 0")
        assert b.eval("[...document.querySelectorAll('.dof')].map(e => e.dataset.name)") == ["theta", "phi", "psi"]
        assert b.eval("[...document.querySelectorAll('.dof input')].map(e => [e.min, e.max, e.value])") == \
            [["-180", "180", "0"]] * 3
        s0 = b.eval(SNAP)
        assert s0[1:] == [320, 240]

        # 1. click on the phi slider at 3/4 of its track: a real mouse event, the page posts the value
        rect = b.eval("(() => { const r = document.querySelector('.dof[data-name=phi] input')"
                      ".getBoundingClientRect(); return [r.left, r.top, r.width, r.height]; })()")
        frames = b.eval("window.poser.frames")
        x, y = rect[0] + 0.75 * rect[2], rect[1] + rect[3] / 2
        b.mouse("mousePressed", x, y)
        b.mouse("mouseReleased", x, y, buttons=0)
        wait_until(lambda: abs(session.read_pose()["phi"]) > 1.0, what="the server to get the new phi")
        phi_page = b.wait_for("(() => { const d = window.poser.dofs[1]; return d.value !== 0 && d.value; })()")
        wait_until(lambda: session.read_pose()["phi"] == phi_page, what="page and server to agree on phi")
        assert 60 < phi_page < 120, phi_page  # 3/4 of [-180, 180] is 90, give or take the thumb
        b.wait_for(f"window.poser.frames > {frames} && !frameBusy")
        s1 = b.eval(SNAP)
        assert b.eval(DIFF % (s0[0], s1[0])) > 0.005  # the arm moved on screen

        # 2. keyboard: down selects psi, right arrow (shift = x10) changes it
        b.key("ArrowDown")
        assert b.eval("window.poser.sel") == 2
        for _ in range(2):
            b.call("Input.dispatchKeyEvent", type="rawKeyDown", key="ArrowRight", code="ArrowRight",
                   windowsVirtualKeyCode=39, modifiers=8)
            b.call("Input.dispatchKeyEvent", type="keyUp", key="ArrowRight", code="ArrowRight",
                   windowsVirtualKeyCode=39, modifiers=8)
        b.key("ArrowLeft")
        wait_until(lambda: session.read_pose()["psi"] == 19.0, what="psi = 2 x 10 - 1 on the server")
        assert b.wait_for("window.poser.dofs[2].value === 19 && document.querySelector("
                          "'.dof[data-name=psi] .val').textContent === '19'")

        # 3. drag on the image orbits the view (and changes nothing in the stage)
        pose_before = session.read_pose()
        b.wait_for("!frameBusy")
        s2 = b.eval(SNAP)
        frames = b.eval("window.poser.frames")
        r = b.eval("(() => { const r = document.getElementById('view').getBoundingClientRect();"
                   " return [r.left, r.top, r.width, r.height]; })()")
        cx, cy = r[0] + r[2] / 2, r[1] + r[3] / 2
        b.drag(cx, cy, cx + 120, cy + 30)
        assert b.eval("window.poser.az") == pytest.approx(330)  # 30 - 120 px * 0.5 deg/px
        assert b.eval("window.poser.el") == pytest.approx(35)
        b.wait_for(f"window.poser.frames > {frames} && !frameBusy")
        s3 = b.eval(SNAP)
        assert b.eval(DIFF % (s2[0], s3[0])) > 0.005
        assert session.read_pose() == pose_before

        # 4. Save pose writes the edit layer; the saved stage has the angles the page shows
        btn = b.eval("(() => { const r = document.getElementById('save').getBoundingClientRect();"
                     " return [r.left + r.width / 2, r.top + r.height / 2]; })()")
        b.mouse("mousePressed", *btn)
        b.mouse("mouseReleased", *btn, buttons=0)
        assert b.wait_for("document.getElementById('status').textContent") == "saved robot_arm.pose.usda"
        # 5. Keyframe at time: the typed time gets time samples of the current pose
        b.eval("document.getElementById('time').value = '12'")
        btn = b.eval("(() => { const r = document.getElementById('key').getBoundingClientRect();"
                     " return [r.left + r.width / 2, r.top + r.height / 2]; })()")
        b.mouse("mousePressed", *btn)
        b.mouse("mouseReleased", *btn, buttons=0)
        b.wait_for("document.getElementById('status').textContent.startsWith('keyframe')")
        assert b.eval("document.getElementById('status').textContent") == "keyframe at 12"
        assert session.keyframes == {12.0}
        psi_attr = session.stage.GetPrimAtPath("/Arm/Lower/Upper").GetAttribute("xformOp:rotateZ")
        assert psi_attr.GetTimeSamples() == [12.0] and psi_attr.Get(12.0) == 19.0
        # 6. View at time: the page asks for frames of that time code
        frames = b.eval("window.poser.frames")
        b.eval("(() => { const v = document.getElementById('viewtime'); v.value = '12';"
               " v.dispatchEvent(new Event('input')); })()")
        b.wait_for(f"window.poser.frames > {frames} && !frameBusy")
        assert b.eval("document.getElementById('hud').textContent").startswith("time 12  az 330")
        exceptions = [e for e in b.events if e.get("method") == "Runtime.exceptionThrown"]
        assert not exceptions, exceptions
        b.screenshot(tmp_path / "poser.png")

    saved = Usd.Stage.Open(str(stage.with_name("robot_arm.pose.usda")))
    phi = saved.GetPrimAtPath("/Arm/Lower").GetAttribute("xformOp:rotateZ").Get()
    psi = saved.GetPrimAtPath("/Arm/Lower/Upper").GetAttribute("xformOp:rotateZ").Get()
    assert (phi, psi) == (phi_page, 19.0)
    assert saved.GetPrimAtPath("/Arm/Lower").GetAttribute("xformOp:rotateZ").GetTimeSamples() == []  # saved before
    world = from_gf(UsdGeom.XformCache(Usd.TimeCode.Default()).GetLocalToWorldTransform(
        saved.GetPrimAtPath("/Arm/Lower/Upper")))
    np.testing.assert_allclose(world, fk_upper(0.0, phi_page, 19.0), atol=1e-9)
    # the asset itself still has the rest pose
    assert Usd.Stage.Open(str(stage)).GetPrimAtPath("/Arm/Lower").GetAttribute("xformOp:rotateZ").Get() == 0.0
