"""``hierusd poser``: the HTTP API, its validation and file safety, against a real server on 127.0.0.1."""
from __future__ import annotations

import http.client
import json
import math
import os
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
import zlib
from pathlib import Path

import numpy as np
import pytest

from hierusd import build_model
from hierusd.poser.http import make_poser

ROOT = Path(__file__).resolve().parent.parent
ARM_JSON = ROOT / "samples" / "models" / "robot_arm.json"

# a prismatic DOF driving a wheel (rolling), to check driven DOFs are read-only in the poser
CART = {
    "name": "cart", "upAxis": "Y",
    "nodes": [
        {"name": "Cart", "ops": [{"op": "translate:travel"}],
         "dofs": [{"name": "travel", "op": "translate:travel", "axis": "X", "lower": -10, "upper": 10}],
         "geometry": {"symbol": "box", "params": {"length": 2, "width": 1, "height": 0.5}}},
        {"name": "Wheel", "parent": "Cart", "ops": [{"op": "translate", "value": [0, 0.5, 0.6]}, {"op": "rotateZ"}],
         "dofs": [{"name": "spin", "op": "rotateZ", "rolling": {"dof": "travel", "radius": 0.5}}],
         "geometry": {"symbol": "box", "params": {"length": 1, "width": 0.2, "height": 1}}},
    ],
}


# --------------------------------------------------------------------------- helpers
class Client:
    def __init__(self, url: str):
        self.url = url.rstrip("/")

    def request(self, method: str, path: str, body=None, raw: bytes | None = None, ctype="application/json",
                headers=None):
        data = raw if raw is not None else (None if body is None else json.dumps(body).encode())
        req = urllib.request.Request(self.url + path, data=data, method=method)
        if data is not None and ctype:
            req.add_header("Content-Type", ctype)
        for k, v in (headers or {}).items():
            req.add_header(k, v)
        try:
            with urllib.request.urlopen(req, timeout=60) as r:
                return r.status, r.headers, r.read()
        except urllib.error.HTTPError as e:
            return e.code, e.headers, e.read()

    def get_json(self, path):
        status, _, body = self.request("GET", path)
        return status, json.loads(body)

    def post(self, path, body=None, **kw):
        status, _, data = self.request("POST", path, body, **kw)
        return status, json.loads(data)


def png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n", data[:16]
    w, h = struct.unpack(">II", data[16:24])
    return w, h


def decode_png(data: bytes) -> np.ndarray:
    """Decode an 8-bit RGB/RGBA PNG with zlib alone (independent of the writer); floats in 0..1."""
    w, h = png_size(data)
    depth, ctype = data[24], data[25]
    assert depth == 8 and ctype in (2, 6), (depth, ctype)
    ch = 4 if ctype == 6 else 3
    pos, idat = 8, b""
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        if kind == b"IDAT":
            idat += data[pos + 8:pos + 8 + n]
        pos += 12 + n
    raw = zlib.decompress(idat)
    stride = w * ch
    out = np.zeros((h, stride), np.int32)
    prev = np.zeros(stride, np.int32)
    for y in range(h):
        f = raw[y * (stride + 1)]
        line = np.frombuffer(raw, np.uint8, stride, y * (stride + 1) + 1).astype(np.int32)
        cur = np.zeros(stride, np.int32)
        for x in range(stride):
            a = cur[x - ch] if x >= ch else 0
            b = prev[x]
            c = prev[x - ch] if x >= ch else 0
            if f == 0:
                pred = 0
            elif f == 1:
                pred = a
            elif f == 2:
                pred = b
            elif f == 3:
                pred = (a + b) // 2
            else:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                pred = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
            cur[x] = (line[x] + pred) & 0xFF
        out[y] = cur
        prev = cur
    return out.reshape(h, w, ch).astype(np.float64) / 255.0


@pytest.fixture(scope="module")
def arm_usda(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("arm")
    path = folder / "robot_arm.usda"
    build_model(ARM_JSON, path)
    return path


@pytest.fixture
def arm(arm_usda, tmp_path) -> Path:
    """A fresh copy of the robot arm in its own folder."""
    path = tmp_path / "stage" / "robot_arm.usda"
    path.parent.mkdir()
    path.write_bytes(arm_usda.read_bytes())
    return path


def serve(path, **kw):
    server = make_poser(path, port=0, **kw)
    t = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
    t.start()
    return server, t


@pytest.fixture
def running(arm):
    server, t = serve(arm)
    yield server, Client(server.url), arm
    server.shutdown()
    server.server_close()
    t.join(10)


def stage_value(path: Path, prim: str, attr: str, time=None):
    from pxr import Usd

    stage = Usd.Stage.Open(str(path))
    a = stage.GetPrimAtPath(prim).GetAttribute(attr)
    return a.Get(Usd.TimeCode.Default() if time is None else Usd.TimeCode(time)), stage


def upper_world(stage):
    from pxr import Usd, UsdGeom

    from hierusd.usd.gf import from_gf

    return from_gf(UsdGeom.XformCache(Usd.TimeCode.Default()).GetLocalToWorldTransform(
        stage.GetPrimAtPath("/Arm/Lower/Upper")))


def fk_upper(theta, phi, psi):
    """M_ua = R_y(theta) T(0,2,0) R_z(phi) T(0,5,0) R_z(psi), column form, in numpy."""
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


# --------------------------------------------------------------------------- reading
def test_page_and_dofs(running):
    server, c, arm = running
    assert server.server_address[0] == "127.0.0.1"
    status, headers, body = c.request("GET", "/")
    assert status == 200 and headers["Content-Type"].startswith("text/html")
    assert b"<title>hierusd poser</title>" in body
    status, info = c.get_json("/api/dofs")
    assert status == 200
    assert [d["name"] for d in info["dofs"]] == ["theta", "phi", "psi"]
    theta = info["dofs"][0]
    assert (theta["prim"], theta["op"], theta["lower"], theta["upper"], theta["default"], theta["value"]) == \
        ("/Arm", "xformOp:rotateY", -180.0, 180.0, 0.0, 0.0)
    assert info["edit"] == "layer" and info["size"] == [640, 480]
    assert info["save_targets"] == [{"to": "layer", "path": "robot_arm.pose.usda"},
                                    {"to": "json", "path": "robot_arm.pose.json"}]


def test_frame_is_png_of_the_asked_size_and_follows_the_pose(running):
    server, c, arm = running
    status, headers, a = c.request("GET", "/api/frame?az=30&el=20&w=160&h=120")
    assert status == 200 and headers["Content-Type"] == "image/png"
    assert png_size(a) == (160, 120)
    img_a = decode_png(a)
    assert img_a.shape[:2] == (120, 160)
    # the model is on screen: some pixels differ from the background corner
    bg = img_a[0, 0]
    assert np.mean(np.any(np.abs(img_a - bg) > 0.02, axis=-1)) > 0.005
    status, _ = c.post("/api/pose", {"phi": 90})
    assert status == 200
    _, _, b = c.request("GET", "/api/frame?az=30&el=20&w=160&h=120")
    img_b = decode_png(b)
    assert np.mean(np.any(np.abs(img_a - img_b) > 0.02, axis=-1)) > 0.005  # the arm moved
    # orbiting changes the view too; default size comes from --size
    _, _, d = c.request("GET", "/api/frame?az=120&el=20")
    assert png_size(d) == (640, 480)


def test_frames_are_the_pixels_write_image_writes(running, tmp_path):
    """encode_png (in memory) holds the pixels of write_image's PNG file, so frames equal `hierusd render`'s."""
    from hierusd.images import imageio, srgb
    from hierusd import raster
    from hierusd.render.extract import extract_scene

    server, c, arm = running
    s = server.session
    from hierusd.raster.lighting import for_drawlist

    dl = extract_scene(s.stage)
    frame = raster.render(dl, s.camera(30.0, 20.0, 96, 64), 96, 64, lights=for_drawlist("auto", dl))  # the default
    imageio.write_image(tmp_path / "f.png", frame)
    want = decode_png((tmp_path / "f.png").read_bytes())
    np.testing.assert_array_equal(decode_png(srgb.encode_png(frame)), want)
    _, _, body = c.request("GET", "/api/frame?az=30&el=20&w=96&h=64")
    np.testing.assert_array_equal(decode_png(body), want)
    # and OpenImageIO reads our bytes back as the same image
    (tmp_path / "g.png").write_bytes(body)
    np.testing.assert_array_equal(imageio.read_image(tmp_path / "g.png"), imageio.read_image(tmp_path / "f.png"))
    with pytest.raises(ValueError, match="level must be an integer 0-9"):
        srgb.encode_png(frame, level=10)


@pytest.fixture(params=["compiled", "numpy"])
def encode_path(request):
    """encode8 through the rasteriser's compiled loop, then through srgb's numpy path."""
    from hierusd import raster
    from hierusd.images import srgb

    saved = srgb._KERNEL[0]
    srgb.use_kernel(raster.encode.encode8_pixels if request.param == "compiled" else None)
    yield request.param
    srgb.use_kernel(saved)


def test_table_srgb_encoding_equals_imageio(encode_path):
    from hierusd.images.srgb import _encode8_reference, _srgb_tables, encode8, srgb_encode

    base, thr = _srgb_tables()
    steps = thr[thr < np.iinfo(np.int32).max].astype(np.int64)
    assert len(steps) == 255  # one boundary per output step 1..255
    bits = np.concatenate([np.arange(0, int(np.float32(1).view(np.int32)) + 1, 4099), steps - 1, steps, steps + 1])
    xs = bits.astype(np.int32).view(np.float32)
    xs = np.concatenate([np.array([np.nan, -np.nan, -1, 2, np.inf, -np.inf, -0.0, 1e-45, 0.0031308], np.float32), xs])
    n = len(xs) // 3 * 3
    rgba = np.concatenate([xs[:n].reshape(-1, 1, 3), np.ones((n // 3, 1, 1), np.float32)], axis=2)
    rgba[:, :, 3] = np.linspace(-0.5, 1.5, n // 3, dtype=np.float32)[:, None]
    got = encode8(rgba)
    np.testing.assert_array_equal(got[..., :3], srgb_encode(rgba[..., :3]))
    np.testing.assert_array_equal(got, _encode8_reference(rgba))
    # mostly background (the shortcut path), with NaN, -0.0 and near-background pixels in it
    img = np.tile(np.array([0.1, 0.2, 0.3, 1.0], np.float32), (40, 50, 1))
    img[5:9, 7:30] = rgba[:92].reshape(4, 23, 4)
    img[0, 1] = [np.nextafter(np.float32(0.1), np.float32(1)), 0.2, 0.3, 1.0]
    img[1, 0, :3] = [np.nan, -0.0, 0.0]
    np.testing.assert_array_equal(encode8(img), _encode8_reference(img))
    np.testing.assert_array_equal(encode8(img[:1, :1]), _encode8_reference(img[:1, :1]))


# --------------------------------------------------------------------------- posing
def test_pose_sets_the_stage_and_matches_fk_and_xformcache(running):
    server, c, arm = running
    status, d = c.post("/api/pose", {"theta": 30, "phi": -45.5, "psi": 60})
    assert status == 200 and d["pose"] == {"theta": 30.0, "phi": -45.5, "psi": 60.0}
    m = upper_world(server.session.stage)
    np.testing.assert_allclose(m, fk_upper(30, -45.5, 60), atol=1e-9)
    status, info = c.get_json("/api/dofs")
    assert [x["value"] for x in info["dofs"]] == [30.0, -45.5, 60.0] and info["dirty"] is True


@pytest.mark.parametrize("body, status, message", [
    ({"theta": 30, "elbow": 5}, 400, "unknown DOF 'elbow' (known: phi, psi, theta)"),
    ({"theta": 30, "phi": 181}, 400, "DOF 'phi': 181 is outside its limits [-180, 180]"),
    ({"theta": 30, "phi": -1e9}, 400, "outside its limits"),
    ({"theta": "30"}, 400, "DOF 'theta': value must be a number, got \"30\""),
    ({"theta": True}, 400, "value must be a number, got true"),
    ({"theta": None}, 400, "value must be a number, got null"),
    ({"theta": [1]}, 400, "value must be a number"),
    ([30, 40], 400, "pose must be a JSON object"),
    ({}, 400, "pose is empty"),
])
def test_bad_pose_is_4xx_and_changes_nothing(running, body, status, message):
    server, c, arm = running
    before = server.session.read_pose()
    v0 = server.session.version
    got, d = c.post("/api/pose", body)
    assert got == status and message in d["error"], d
    assert server.session.read_pose() == before and server.session.version == v0
    assert not server.session.dirty


@pytest.mark.parametrize("raw, message", [
    (b"{theta: 30}", "malformed JSON"),
    (b'{"theta": 30', "malformed JSON"),
    (b'{"theta": NaN}', "NaN is not valid JSON"),
    (b'{"theta": Infinity}', "Infinity is not valid JSON"),
    (b'{"theta": 1e999}', "must be finite"),
    (b"\xff\xfe", "malformed JSON"),
    (b"", "malformed JSON"),
])
def test_malformed_json_and_bad_numbers(running, raw, message):
    server, c, arm = running
    before = server.session.read_pose()
    status, d = c.post("/api/pose", raw=raw)
    assert status == 400 and message in d["error"], d
    assert server.session.read_pose() == before


def test_request_framing_errors(running):
    server, c, arm = running
    assert c.post("/api/pose", {"theta": 1}, ctype="text/plain")[0] == 415
    big = json.dumps({"theta": 1, "pad": "x" * 70000}).encode()
    assert c.post("/api/pose", raw=big)[0] == 413
    conn = http.client.HTTPConnection("127.0.0.1", server.server_address[1], timeout=30)
    conn.putrequest("POST", f"/{server.token}/api/pose")
    conn.putheader("Content-Type", "application/json")
    conn.endheaders()
    r = conn.getresponse()
    assert r.status == 411 and "Content-Length" in json.loads(r.read())["error"]
    conn.close()
    assert c.request("GET", "/api/nothing")[0] == 404
    assert c.request("POST", "/api/dofs", {"a": 1})[0] == 405
    assert c.request("GET", "/api/pose")[0] == 405
    assert c.request("DELETE", "/api/pose")[0] == 405
    assert not server.session.dirty


def test_an_error_closes_the_connection_so_an_unread_body_cannot_leak_into_the_next_request(running):
    server, c, arm = running
    conn = http.client.HTTPConnection("127.0.0.1", server.server_address[1], timeout=30)
    conn.request("POST", f"/{server.token}/api/pose", body=b'{"theta": 5}', headers={"Content-Type": "text/plain"})
    r = conn.getresponse()
    assert r.status == 415 and r.getheader("Connection") == "close"
    r.read()
    conn.close()
    conn = http.client.HTTPConnection("127.0.0.1", server.server_address[1], timeout=30)
    conn.request("GET", f"/{server.token}/api/dofs")  # keep-alive works for good requests
    r = conn.getresponse()
    assert r.status == 200 and r.getheader("Connection") != "close"
    r.read()
    conn.request("GET", f"/{server.token}/api/dofs")
    assert conn.getresponse().status == 200
    conn.close()
    assert server.session.read_pose()["theta"] == 0.0


def test_foreign_host_header_is_refused(running):
    """DNS rebinding: a page on evil.example resolving to 127.0.0.1 gets nothing."""
    server, c, arm = running
    conn = http.client.HTTPConnection("127.0.0.1", server.server_address[1], timeout=30)
    conn.request("GET", "/api/dofs", headers={"Host": "evil.example:%d" % server.server_address[1]})
    r = conn.getresponse()
    assert r.status == 421 and b"theta" not in r.read()
    conn.close()


@pytest.mark.parametrize("query, message", [
    ("az=abc", "az must be a number, got 'abc'"),
    ("az=nan", "az must be finite"),
    ("el=95", "el must be in [-89.9, 89.9]"),
    ("w=0&h=10", "w must be in [1, 4096], got 0"),
    ("w=99999", "w must be in [1, 4096]"),
    ("w=12.5", "w must be a whole number of pixels"),
    ("h=-3", "h must be a whole number of pixels"),
    ("zoom=0", "zoom must be in"),
    ("az=1&az=2", "az given 2 times"),
])
def test_bad_frame_queries(running, query, message):
    server, c, arm = running
    status, _, body = c.request("GET", "/api/frame?" + query)
    assert status == 400 and message in json.loads(body)["error"]


# --------------------------------------------------------------------------- files
def test_no_file_is_served_from_disk(running):
    server, c, arm = running
    (arm.parent / "secret.txt").write_text("top secret")
    for path in ["/robot_arm.usda", "/secret.txt", "/../../../../etc/passwd", "/%2e%2e/%2e%2e/etc/passwd",
                 "/..%2f..%2fetc%2fpasswd", "//etc/passwd", "/api/../secret.txt", "/poser_page.html"]:
        # with the token: no such page; without it (or with another): refused
        for prefix, status in ((f"/{server.token}", 404), ("", 403), ("/x" + server.token[1:], 403)):
            conn = http.client.HTTPConnection("127.0.0.1", server.server_address[1], timeout=30)
            conn.request("GET", prefix + path)
            r = conn.getresponse()
            body = r.read()
            conn.close()
            assert r.status == status, (prefix + path, r.status)
            assert b"root:" not in body and b"top secret" not in body and b"def Xform" not in body


def test_save_layer_writes_a_sublayer_over_and_leaves_the_stage_alone(running):
    from pxr import Usd

    server, c, arm = running
    original = arm.read_bytes()
    assert c.post("/api/pose", {"phi": 90, "psi": -30})[0] == 200
    status, d = c.post("/api/save", {})
    assert status == 200 and d == {"written": "robot_arm.pose.usda", "to": "layer"}
    assert arm.read_bytes() == original  # the asset is untouched
    pose_file = arm.parent / "robot_arm.pose.usda"
    layer_text = pose_file.read_text()
    assert "@./robot_arm.usda@" in layer_text.replace("@robot_arm.usda@", "@./robot_arm.usda@")
    phi, stage = stage_value(pose_file, "/Arm/Lower", "xformOp:rotateZ")
    assert phi == 90.0
    from pxr import UsdGeom

    assert UsdGeom.GetStageUpAxis(stage) == "Y" and stage.GetDefaultPrim().GetPath() == "/Arm"
    np.testing.assert_allclose(upper_world(stage), fk_upper(0, 90, -30), atol=1e-9)
    # the unedited stage still has the rest pose
    assert Usd.Stage.Open(str(arm)).GetPrimAtPath("/Arm/Lower").GetAttribute("xformOp:rotateZ").Get() == 0.0
    assert not server.session.dirty
    # nothing else appeared in the folder (atomic writes leave no temporaries)
    assert sorted(p.name for p in arm.parent.iterdir()) == ["robot_arm.pose.usda", "robot_arm.usda"]


def test_save_json_is_read_by_hierusd_pose(running, cli):
    server, c, arm = running
    c.post("/api/pose", {"theta": 45, "psi": 12.5})
    status, d = c.post("/api/save", {"to": "json"})
    assert status == 200 and d["written"] == "robot_arm.pose.json"
    doc = json.loads((arm.parent / "robot_arm.pose.json").read_text())
    assert doc["values"] == {"theta": 45.0, "phi": 0.0, "psi": 12.5}
    out = arm.parent / "posed.usda"
    code, stdout, err = cli("pose", arm, "--pose", arm.parent / "robot_arm.pose.json", "-o", out)
    assert code == 0, err
    assert stage_value(out, "/Arm", "xformOp:rotateY")[0] == 45.0
    # a name of one's own, inside the folder
    status, d = c.post("/api/save", {"to": "json", "path": "poses/a.json"})
    assert status == 400 and "does not exist" in d["error"]
    (arm.parent / "poses").mkdir()
    status, d = c.post("/api/save", {"to": "json", "path": "poses/a.json"})
    assert status == 200 and d["written"] == "poses/a.json"


@pytest.mark.parametrize("body, status, message", [
    ({"to": "json", "path": "../escape.json"}, 403, "leaves the stage's folder"),
    ({"to": "json", "path": "poses/../../escape.json"}, 403, "leaves the stage's folder"),
    ({"to": "layer", "path": "/tmp/escape.usda"}, 403, "must be relative"),
    ({"to": "layer", "path": "~/escape.usda"}, 403, "must be relative"),
    ({"to": "json", "path": "C:/escape.json"}, 403, "must be relative"),
    ({"to": "layer", "path": "robot_arm.usda"}, 403, "one of the stage's own layers"),
    ({"to": "layer", "path": "./robot_arm.usda"}, 403, "one of the stage's own layers"),
    ({"to": "layer", "path": "x.json"}, 400, "must end in .usda or .usdc or .usd"),
    ({"to": "json", "path": "x.usda"}, 400, "must end in .json"),
    ({"to": "json", "path": "a\u0000.json"}, 400, "non-empty file name"),
    ({"to": "json", "path": ""}, 400, "non-empty file name"),
    ({"to": "json", "path": 3}, 400, "non-empty file name"),
    ({"to": "stage"}, 409, "started with --edit layer"),
    ({"to": "png"}, 400, "'to' must be layer, stage or json"),
    ({"to": "json", "mode": "x"}, 400, "unknown save option(s): mode"),
    ([1], 400, "save takes a JSON object"),
])
def test_save_refuses_paths_outside_the_folder(running, body, status, message):
    server, c, arm = running
    c.post("/api/pose", {"theta": 10})
    parent_before = sorted(p.name for p in arm.parent.parent.iterdir())
    original = arm.read_bytes()
    got, d = c.post("/api/save", body)
    assert got == status and message in d["error"], d
    assert sorted(p.name for p in arm.parent.parent.iterdir()) == parent_before
    assert sorted(p.name for p in arm.parent.iterdir()) == ["robot_arm.usda"]
    assert arm.read_bytes() == original
    assert not Path("/tmp/escape.usda").exists()


def test_save_refuses_a_symlink_that_points_outside(running, tmp_path):
    server, c, arm = running
    outside = tmp_path / "outside.json"
    (arm.parent / "link.json").symlink_to(outside)
    (arm.parent / "linkdir").symlink_to(tmp_path)
    for path in ("link.json", "linkdir/x.json"):
        status, d = c.post("/api/save", {"to": "json", "path": path})
        assert status == 403 and "leaves the stage's folder" in d["error"]
    assert not outside.exists() and not (tmp_path / "x.json").exists()


def test_keyframes_become_time_samples_and_a_time_range(running):
    from pxr import Usd

    server, c, arm = running
    c.post("/api/pose", {"theta": 0})
    status, d = c.post("/api/keyframe", {"time": 1})
    assert status == 200 and d == {"time": 1.0, "keyframes": [1.0]}
    c.post("/api/pose", {"theta": 90, "phi": 30})
    status, d = c.post("/api/keyframe", {"time": 25})
    assert d["keyframes"] == [1.0, 25.0]
    for body, message in [({"time": "x"}, "'time' must be a number"), ({"time": None}, "'time' must be a number"),
                          ({"t": 3}, "keyframe takes"), (b'{"time": 1e999}', "'time' must be finite")]:
        if isinstance(body, bytes):
            status, e = c.post("/api/keyframe", raw=body)
        else:
            status, e = c.post("/api/keyframe", body)
        assert status == 400 and message in e["error"]
    # the frames at the two keys differ, and neither is the pose being edited (theta 90, phi 30 now)
    _, _, f1 = c.request("GET", "/api/frame?w=80&h=60&t=1")
    _, _, f25 = c.request("GET", "/api/frame?w=80&h=60&t=25")
    _, _, f13 = c.request("GET", "/api/frame?w=80&h=60&t=13")
    _, _, fpose = c.request("GET", "/api/frame?w=80&h=60")
    _, _, fempty = c.request("GET", "/api/frame?w=80&h=60&t=")
    assert len({f1, f25, f13}) == 3 and fpose == fempty == f25  # the pose is the last key's
    status, _, body = c.request("GET", "/api/frame?t=later")
    assert status == 400 and "t must be a number, got 'later'" in json.loads(body)["error"]
    # posing the default of a now animated DOF says so once
    status, d = c.post("/api/pose", {"theta": 10})
    assert status == 200 and len(d["warnings"]) == 1 and "DOF 'theta' is animated" in d["warnings"][0]
    assert c.post("/api/pose", {"theta": 11})[1]["warnings"] == []
    c.post("/api/pose", {"theta": 90})
    assert c.post("/api/save", {})[0] == 200
    stage = Usd.Stage.Open(str(arm.parent / "robot_arm.pose.usda"))
    attr = stage.GetPrimAtPath("/Arm").GetAttribute("xformOp:rotateY")
    assert attr.GetTimeSamples() == [1.0, 25.0]
    assert attr.Get(13) == pytest.approx(45.0)  # linear interpolation between the keys
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (1.0, 25.0)
    phi = stage.GetPrimAtPath("/Arm/Lower").GetAttribute("xformOp:rotateZ")
    assert phi.Get(1) == 0.0 and phi.Get(25) == 30.0


def test_reopening_continues_from_the_pose_layer(arm):
    server, t = serve(arm)
    try:
        c = Client(server.url)
        c.post("/api/pose", {"psi": -77})
        assert c.post("/api/save", {})[0] == 200
    finally:
        server.shutdown()
        server.server_close()
    server2 = make_poser(arm, port=0)
    try:
        assert server2.session.continued and server2.session.read_pose()["psi"] == -77.0
    finally:
        server2.server_close()


def test_edit_stage_saves_in_place(arm):
    server, t = serve(arm, edit="stage")
    try:
        c = Client(server.url)
        status, info = c.get_json("/api/dofs")
        assert info["save_targets"][0] == {"to": "stage", "path": "robot_arm.usda"}
        c.post("/api/pose", {"theta": -120})
        assert c.post("/api/save", {"to": "layer"})[0] == 409
        status, d = c.post("/api/save", {})
        assert status == 200 and d == {"written": "robot_arm.usda", "to": "stage"}
    finally:
        server.shutdown()
        server.server_close()
    assert stage_value(arm, "/Arm", "xformOp:rotateY")[0] == -120.0
    assert sorted(p.name for p in arm.parent.iterdir()) == ["robot_arm.usda"]


def test_a_refused_write_is_403_and_leaves_nothing(running, monkeypatch):
    """A folder the user may not write to (simulated: the suite runs as root, which writes anywhere)."""
    server, c, arm = running
    real = os.replace

    def refuse(src, dst, *a, **k):
        if Path(dst).parent == arm.parent:
            raise PermissionError(13, "Permission denied", str(dst))
        return real(src, dst, *a, **k)

    monkeypatch.setattr(os, "replace", refuse)
    for to, name in (("json", "robot_arm.pose.json"), ("layer", "robot_arm.pose.usda")):
        status, d = c.post("/api/save", {"to": to})
        assert status == 403 and d["error"] == f"cannot write {name}: permission denied"
    assert sorted(p.name for p in arm.parent.iterdir()) == ["robot_arm.usda"]


def test_usdz_cannot_be_edited_in_place(arm, tmp_path, cli):
    from pxr import Usd, UsdUtils

    z = tmp_path / "arm.usdz"
    assert UsdUtils.CreateNewUsdzPackage(str(arm), str(z))
    code, out, err = cli("poser", z, "--edit", "stage", "--port", "0")
    assert code == 2 and "a .usdz package cannot be edited in place" in err
    server = make_poser(z, port=0)  # an edit layer over it is fine
    try:
        assert [d.name for d in server.session.dofs] == ["theta", "phi", "psi"]
    finally:
        server.server_close()
    assert Usd.Stage.Open(str(z))


def test_driven_dofs_are_shown_but_not_settable(tmp_path):
    path = tmp_path / "cart.usda"
    build_model(CART, path)
    server, t = serve(path)
    try:
        c = Client(server.url)
        status, info = c.get_json("/api/dofs")
        spin = next(d for d in info["dofs"] if d["name"] == "spin")
        travel = next(d for d in info["dofs"] if d["name"] == "travel")
        assert spin["driven_by"] == "travel" and spin["lower"] is None and spin["upper"] is None
        assert travel["type"] == "prismatic" and travel["unit"] == "units" and travel["step"] == pytest.approx(0.2)
        status, d = c.post("/api/spin", {"spin": 3})
        assert status == 404
        status, d = c.post("/api/pose", {"spin": 3})
        assert status == 400 and "driven by 'travel'" in d["error"]
        status, d = c.post("/api/pose", {"travel": math.pi * 0.5})  # a quarter turn of a radius-0.5 wheel
        assert status == 200 and abs(d["pose"]["spin"]) == pytest.approx(180.0)
        assert c.request("GET", "/api/frame?w=64&h=48")[0] == 200
    finally:
        server.shutdown()
        server.server_close()


# --------------------------------------------------------------------------- CLI
def test_cli_errors(cli, tmp_path, arm):
    code, out, err = cli("poser", tmp_path / "missing.usda", "--port", "0")
    assert code == 2 and err == f"hierusd poser: error: {tmp_path / 'missing.usda'}: no such file\n"
    flat = tmp_path / "flat.usda"
    flat.write_text('#usda 1.0\n(\n    upAxis = "Y"\n)\ndef Cube "Box" {}\n')
    code, out, err = cli("poser", flat, "--port", "0")
    assert code == 2 and "has no DOFs to pose" in err
    code, out, err = cli("poser", arm, "--size", "0x10")
    assert code == 2 and "size must be at least 1x1" in err
    code, out, err = cli("poser", arm, "--size", "5000x100", "--port", "0")
    assert code == 2 and "--size must be at most 4096x4096 for the poser, got 5000x100" in err
    code, out, err = cli("poser", arm, "--port", "70000")
    assert code == 2 and "--port must be in 0..65535" in err
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        code, out, err = cli("poser", arm, "--port", port)
    assert code == 2 and f"cannot listen on 127.0.0.1:{port}" in err and out == ""


def test_ctrl_c_while_a_request_thread_starts_stops_the_server(arm, monkeypatch):
    """Under load the new thread can answer its request before Thread.start returns; Ctrl-C then arrives
    inside start(). It must reach serve_forever's caller, and the connection slot be given back once."""
    server = make_poser(arm, port=0)
    started = threading.Thread.start

    def start_then_interrupted(self):
        started(self)
        self.join(10)  # the request is answered and its slot given back, as under load
        raise KeyboardInterrupt

    a, b = socket.socketpair()
    try:
        b.sendall(b"GET /nothing HTTP/1.0\r\n\r\n")
        monkeypatch.setattr(threading.Thread, "start", start_then_interrupted)
        with pytest.raises(KeyboardInterrupt):
            server.process_request(a, ("127.0.0.1", 1))
        monkeypatch.undo()
        assert b.recv(64).startswith(b"HTTP/1.")  # answered (421: the request names no host)
        # every slot is free: as many acquires as the cap, then none
        got = 0
        while server.slots.acquire(blocking=False):
            got += 1
        from hierusd.poser.http import MAX_CONNECTIONS
        assert got == MAX_CONNECTIONS
    finally:
        b.close()
        server.server_close()


def test_cli_prints_the_url_serves_and_exits_130_on_ctrl_c(arm):
    # (faulthandler: a child that does not stop is sent SIGABRT and prints every thread's stack; this test once
    # timed out twice under load with no cause found)
    env = dict(os.environ, PYTHONUNBUFFERED="1", PYTHONFAULTHANDLER="1")
    p = subprocess.Popen([sys.executable, "-m", "hierusd.cli.main", "poser", str(arm), "--port", "0"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        url = p.stdout.readline().strip()
        assert url.startswith("http://127.0.0.1:") and url.endswith("/"), (url, p.stderr.read() if p.poll() else "")
        c = Client(url)
        assert c.post("/api/pose", {"theta": 5})[0] == 200
        p.send_signal(signal.SIGINT)
        try:
            out, err = p.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            p.send_signal(signal.SIGABRT)
            out, err = p.communicate(timeout=30)
            pytest.fail(f"the poser did not stop within 30 s of SIGINT; its threads:\n{err}")
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == 130
    assert "3 DOFs; edits go to robot_arm.pose.usda" in err
    assert "hierusd poser: warning: unsaved pose edits were discarded" in err
    assert err.rstrip().endswith("hierusd poser: error: interrupted") and "Traceback" not in err
    assert sorted(x.name for x in arm.parent.iterdir()) == ["robot_arm.usda"]
