"""
Nothing lost under faults: full disks, truncated frames, dropped connections, signals, deep and
oversized inputs, hostile JSON/CSV, a poser no other page can steer.

Every case asserts the exit code, the one line the user reads, and that no output was left
half-written or replaced (the previous file's bytes, the folder's listing: no temporary left).

The full disk is a real one where the suite may mount (root: a 200 KiB tmpfs filled to the brim);
elsewhere the same cases run with ``HIERUSD_FAULT=enospc:0`` (every file write of hierusd fails with
ENOSPC at its first byte), and the crate writer, which writes from C++, under ``RLIMIT_FSIZE`` in a
subprocess (the kernel's EFBIG, "file too large"). The mode is chosen automatically.
"""
from __future__ import annotations

import errno
import http.client
import json
import os
import re
import resource
import shutil
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
import zlib
from pathlib import Path

import numpy as np
import pytest

from _stages import make_stage
from hierusd import MAX_DEPTH, build_model, read_image

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ROOT / "samples"
ARM_JSON = SAMPLES / "models" / "robot_arm.json"
#: the command line as the console script runs it (SIGPIPE, SIGTERM and the C stack as installed)
ENTRY = "from hierusd.cli.main import entry; entry()"
TEMP = re.compile(r"^\..*\.tmp(\.[^.]*)?$")


def listing(folder: Path) -> list[str]:
    return sorted(p.name for p in Path(folder).iterdir())


def temporaries(folder: Path) -> list[str]:
    return [n for n in listing(folder) if TEMP.match(n)]


def entry(*args, env=None, timeout=120, preexec_fn=None, prefix=""):
    """Run ``hierusd ARGS`` in a subprocess through the console-script entry; (code, stdout, stderr)."""
    p = subprocess.run([sys.executable, "-c", prefix + ENTRY, *map(str, args)], capture_output=True, text=True,
                       timeout=timeout, env=dict(os.environ, **(env or {})), preexec_fn=preexec_fn)
    return p.returncode, p.stdout, p.stderr


_MEASURE = ("import resource, subprocess, sys\n"
            "p = subprocess.run(sys.argv[1:], capture_output=True, text=True)\n"
            "sys.stdout.write(p.stdout); sys.stderr.write(p.stderr)\n"
            "sys.stderr.write('\\nmaxrss %d' % resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)\n"
            "sys.exit(p.returncode)\n")


def measured(*args, env=None, timeout=180):
    """As :func:`entry`, plus the command's peak resident memory in KiB: (code, stdout, stderr, maxrss)."""
    p = subprocess.run([sys.executable, "-c", _MEASURE, sys.executable, "-c", ENTRY, *map(str, args)],
                       capture_output=True, text=True, timeout=timeout, env=dict(os.environ, **(env or {})))
    err, _, rss = p.stderr.rpartition("\nmaxrss ")
    return p.returncode, p.stdout, err, int(rss)


def one_error(err: str, command: str) -> str:
    """The one ``hierusd CMD: error:`` line of `err` (asserting there is exactly one, and no traceback)."""
    assert "Traceback" not in err, err
    lines = [ln for ln in err.splitlines() if ln.startswith(f"hierusd {command}: error: ")]
    assert len(lines) == 1, err
    return lines[0][len(f"hierusd {command}: error: "):]


# --------------------------------------------------------------------------- a full disk
def _mount_tmpfs(folder: Path) -> bool:
    if os.geteuid() != 0 or not shutil.which("mount") or os.environ.get("HIERUSD_TEST_NO_MOUNT"):
        return False
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=200k", "tmpfs", str(folder)], capture_output=True)
    return r.returncode == 0


class FullDisk:
    """
    A folder whose disk is full once :meth:`fill` is called: a real tmpfs (``kind == "tmpfs"``) or
    hierusd's injected ENOSPC (``kind == "injected"``). What was written before `fill` stays readable.
    """

    def __init__(self, path: Path, kind: str, monkeypatch):
        self.path, self.kind, self._mp = path, kind, monkeypatch
        self.env: dict = {}

    def fill(self) -> None:
        if self.kind == "tmpfs":
            fd = os.open(self.path / "filler.bin", os.O_WRONLY | os.O_CREAT)
            block = b"\0" * 65536
            try:
                while True:
                    try:
                        os.write(fd, block)
                    except OSError as exc:
                        assert exc.errno == errno.ENOSPC
                        if len(block) == 1:
                            break
                        block = block[:len(block) // 2]
            finally:
                os.close(fd)
        else:
            self._mp.setenv("HIERUSD_FAULT", "enospc:0")
            self.env = {"HIERUSD_FAULT": "enospc:0"}

    def files(self) -> list[str]:
        return [n for n in listing(self.path) if n != "filler.bin"]

    def crate(self, *args):
        """Run ``hierusd ARGS`` writing crate files from C++: on tmpfs as it is, else under RLIMIT_FSIZE."""
        if self.kind == "tmpfs":
            return entry(*args)

        def limit():
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
            resource.setrlimit(resource.RLIMIT_FSIZE, (0, 0))

        return entry(*args, preexec_fn=limit)

    @property
    def crate_reason(self) -> str:
        return "no space left on device" if self.kind == "tmpfs" else "file too large"


@pytest.fixture
def disk(tmp_path, monkeypatch):
    folder = tmp_path / "full"
    folder.mkdir()
    mounted = _mount_tmpfs(folder)
    yield FullDisk(folder, "tmpfs" if mounted else "injected", monkeypatch)
    if mounted:
        subprocess.run(["umount", "-l", str(folder)], check=False)


@pytest.fixture
def arm(tmp_path) -> Path:
    path = tmp_path / "stage" / "robot_arm.usda"
    path.parent.mkdir()
    build_model(ARM_JSON, path)
    return path


# 2 + 5: images on a full disk -------------------------------------------------------------
@pytest.mark.parametrize("ext", [".png", ".jpg", ".webp", ".gif", ".exr", ".tif"])
def test_an_image_on_a_full_disk_is_one_line_and_the_previous_file_stays(disk, cli, ext):
    out = disk.path / f"r{ext}"
    out.write_bytes(b"the previous render")
    disk.fill()
    code, stdout, err = cli("render", SAMPLES / "stages" / "gprims.usda", "-o", out, "--size", "256x256")
    assert code == 2
    assert one_error(err, "render") == f"{out}: cannot write: no space left on device"
    assert out.read_bytes() == b"the previous render"
    assert disk.files() == [out.name]


def test_turntable_frames_on_a_full_disk_fail_the_asset_and_leave_no_empty_frame(disk, cli, tmp_path):
    stage = make_stage(tmp_path / "apple.usda")
    out = disk.path / "tt"
    disk.fill()
    code, stdout, err = cli("turntable", stage, "-o", out, "--frames", "4", "--size", "64x64", "--gif")
    assert code == 2
    line = one_error(err, "turntable")
    assert line == f"{stage}: {out / 'apple' / 'apple.0001.png'}: cannot write: no space left on device"
    assert not (out / "apple").exists() or listing(out / "apple") == []


# 4: the USD text writer on a full disk ends at once ---------------------------------------
def test_usda_on_a_full_disk_ends_quickly_with_one_bounded_line(disk, tmp_path):
    table = tmp_path / "rows.csv"
    table.write_text("symbol,sx,sy,sz,ux,uy,uz,dx,dy,dz\n" + "".join(f"box,1,1,1,0,0,0,{i},0,0\n" for i in range(2000)))
    out = disk.path / "rows.usda"
    disk.fill()
    t0 = time.monotonic()
    code, _, err, rss = measured("convert", table, "-o", out, env=disk.env)
    seconds = time.monotonic() - t0
    assert code == 2
    assert err == f"hierusd convert: error: {out}: cannot write: no space left on device\n"
    assert seconds < 30 and rss < 600 * 1024  # KiB: the runaway took 748 MB and 69 MB of stderr
    assert disk.files() == []


# 5: every other writer on a full disk -----------------------------------------------------
def test_every_writer_on_a_full_disk_is_one_line_exit_2(disk, cli, arm, tmp_path):
    tray = tmp_path / "tray.usda"
    assert cli("convert", SAMPLES / "tables" / "tray.csv", "--symbols", SAMPLES / "tables" / "symbols.csv",
               "-o", tray)[0] == 0
    previous = disk.path / "p.usda"
    previous.write_text("#usda 1.0\n")
    apple = make_stage(tmp_path / "apple.usda")
    disk.fill()
    d = disk.path
    cases = [
        ("table", [tray, "-o", d / "t.csv"], d / "t.csv"),
        ("pose", [arm, "--set", "theta=30", "-o", previous], previous),
        ("pose", [arm, "--set", "theta=30", "--save-pose", d / "p.json"], d / "p.json"),
        ("animate", [arm, "--key", "1:theta=0", "--key", "24:theta=90", "-o", d / "a.usda"], d / "a.usda"),
        ("build", [ARM_JSON, "-o", d / "b.usda"], d / "b.usda"),
        ("flatten", [arm, "-o", d / "f.usda"], d / "f.usda"),
        ("convert", [SAMPLES / "tables" / "tray.csv", "--symbols", SAMPLES / "tables" / "symbols.csv",
                     "-o", d / "c.usda"], d / "c.usda"),
    ]
    for command, args, target in cases:
        code, _, err = cli(command, *args)
        assert code == 2, (command, err)
        assert one_error(err, command) == f"{target}: cannot write: no space left on device", command
    assert previous.read_text() == "#usda 1.0\n"
    assert disk.files() == ["p.usda"]
    code, _, err = cli("turntable", apple, "-o", tmp_path / "tt", "--frames", "2",
                       "--size", "32x32", "--junit", d / "report.xml")
    assert code == 2 and "Traceback" not in err  # (with the injected fault its frames cannot be written either)
    assert f"hierusd turntable: error: {d / 'report.xml'}: cannot write: no space left on device" in err.splitlines()
    assert disk.files() == ["p.usda"]


@pytest.mark.parametrize("ext", [".usdc", ".usdz"])
def test_crate_files_on_a_full_disk_stop_at_the_first_error(disk, ext):
    out = disk.path / f"arm{ext}"
    disk.fill()
    code, _, err = disk.crate("build", ARM_JSON, "-o", out)
    assert code == 2
    assert err == f"hierusd build: error: {out}: cannot write: {disk.crate_reason}\n"
    assert disk.files() == []


def test_the_poser_answers_a_full_disk_with_a_message_not_a_500(disk, tmp_path):
    stage = disk.path / "robot_arm.usda"
    build_model(ARM_JSON, stage)
    server = _serve(stage)
    try:
        disk.fill()
        c = _Client(server)
        assert c.post("api/pose", {"theta": 30})[0] == 200
        status, d = c.post("api/save", {"to": "json"})
        assert status == 507 and d["error"] == "cannot write robot_arm.pose.json: no space left on device"
        status, d = c.post("api/save", {})
        assert status == 507 and d["error"] == "cannot write robot_arm.pose.usda: no space left on device"
        assert c.get("api/dofs")[0] == 200  # still serving
    finally:
        _stop(server)
    assert disk.files() == ["robot_arm.usda"]


# 3: --resume trusts only frames that decode -------------------------------------------------
def test_resume_renders_a_truncated_frame_again_and_says_so(cli, tmp_path):
    stage = make_stage(tmp_path / "apple.usda")
    out = tmp_path / "tt"
    args = ["turntable", stage, "-o", out, "--frames", "4", "--size", "96x96"]
    assert cli(*args)[0] == 0
    frame = out / "apple" / "apple.0003.png"
    whole = frame.read_bytes()
    frame.write_bytes(whole[:len(whole) // 2])
    kept = {p.name: p.stat().st_mtime_ns for p in (out / "apple").glob("apple.000[124].png")}
    code, stdout, err = cli(*args, "--resume", "--sheet", "--gif")
    assert code == 0, err
    assert f"hierusd turntable: warning: {frame}: unreadable, truncated after {len(whole) // 2} bytes" in err
    assert "rendered again" in err and "Traceback" not in err
    assert frame.read_bytes() == whole  # the same frame again, whole
    assert {p.name: p.stat().st_mtime_ns for p in (out / "apple").glob("apple.000[124].png")} == kept
    assert read_image(out / "apple" / "apple.sheet.png").shape[2] == 4
    assert not temporaries(out / "apple")


def test_a_frame_that_cannot_be_read_back_is_one_line_when_finishing(cli, tmp_path):
    from hierusd.turntable.render import _load_frame
    from hierusd import InputError

    bad = tmp_path / "x.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 40)
    with pytest.raises(InputError, match=r"x.png: cannot read image .*; render it again"):
        _load_frame(bad)


# 1 + 12: the poser's connections ---------------------------------------------------------
class _Client:
    def __init__(self, server, headers=None):
        self.port, self.token, self.headers = server.server_address[1], server.token, headers or {}

    def request(self, method, path, body=None, headers=None, raw_path=False):
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=30)
        data = None if body is None else json.dumps(body).encode()
        h = {**self.headers, **(headers or {})}
        if data is not None:
            h["Content-Type"] = "application/json"
        conn.request(method, path if raw_path else f"/{self.token}/{path}", body=data, headers=h)
        r = conn.getresponse()
        out = r.status, dict(r.getheaders()), r.read()
        conn.close()
        return out

    def post(self, path, body):
        status, _, data = self.request("POST", path, body)
        return status, json.loads(data)

    def get(self, path):
        status, headers, data = self.request("GET", path)
        return status, headers, data


def _serve(stage, **kw):
    from hierusd.poser.http import make_poser

    server = make_poser(stage, port=0, size=(64, 48), **kw)
    t = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
    t.start()
    server._test_thread = t
    return server


def _stop(server):
    server.shutdown()
    server.server_close()
    server._test_thread.join(10)


def test_the_poser_survives_half_sent_requests_and_vanished_clients_then_stops_on_sigterm(arm):
    p = subprocess.Popen([sys.executable, "-c", ENTRY, "poser", str(arm), "--port", "0", "--size", "320x240"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        url = p.stdout.readline().strip()
        m = re.fullmatch(r"http://127\.0\.0\.1:(\d+)/([A-Za-z0-9_-]{20,})/", url)
        assert m, url
        port, token = int(m.group(1)), m.group(2)

        def raw(data: bytes, read: bool = False):
            s = socket.create_connection(("127.0.0.1", port), timeout=10)
            s.sendall(data)
            got = s.recv(65536) if read else b""
            s.close()
            return got

        raw(b"GET / HTTP/1.1\r\n")  # half a request, then gone (the repro)
        raw(b"GET /" + token.encode() + b"/api/frame?w=320&h=240 HTTP/1.1\r\nHost: 127.0.0.1:%d\r\n\r\n" % port)
        for _ in range(20):  # a port scan
            socket.create_connection(("127.0.0.1", port), timeout=10).close()
        s = socket.create_connection(("127.0.0.1", port), timeout=10)  # a body promised, never sent
        s.sendall(b"POST /" + token.encode() + b"/api/pose HTTP/1.1\r\nHost: 127.0.0.1:%d\r\n"
                  b"Content-Type: application/json\r\nContent-Length: 100\r\n\r\n{\"th" % port)
        s.close()
        for path, status in ((f"/{token}/api/dofs", 200), ("/api/dofs", 403)):
            conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
            conn.request("GET", path)
            r = conn.getresponse()
            body = r.read()
            conn.close()
            assert r.status == status and (b"theta" in body) == (status == 200)
        assert p.poll() is None  # still serving
        p.send_signal(signal.SIGTERM)
        out, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == 143
    assert err.rstrip().endswith("hierusd poser: error: terminated") and "Traceback" not in err
    assert listing(arm.parent) == ["robot_arm.usda"]


def test_the_poser_cannot_be_steered_by_another_page(arm):
    server = _serve(arm)
    try:
        c = _Client(server)
        status, headers, body = c.get("")
        assert status == 200 and b"<title>hierusd poser</title>" in body
        assert headers["X-Frame-Options"] == "DENY"
        assert "frame-ancestors 'none'" in headers["Content-Security-Policy"]
        assert headers["Referrer-Policy"] == "no-referrer"
        status, headers, _ = c.get("api/dofs")
        assert status == 200 and headers["X-Frame-Options"] == "DENY"
        assert "frame-ancestors 'none'" in headers["Content-Security-Policy"]
        for path in ("/api/dofs", "/x/api/dofs", "/" + server.token[:-1] + "/api/dofs", "/"):
            assert c.request("GET", path, raw_path=True)[0] == 403, path
        assert server.url.endswith(f"/{server.token}/") and len(server.token) >= 20
        evil = {"Origin": "http://evil.example"}
        status, _, body = c.request("POST", "api/pose", {"theta": 40}, headers=evil)
        assert status == 403 and json.loads(body)["error"] == "requests from other pages are refused"
        assert c.request("GET", "api/frame", headers={"Sec-Fetch-Site": "cross-site"})[0] == 403
        own = {"Origin": f"http://127.0.0.1:{server.server_address[1]}"}
        assert c.request("POST", "api/pose", {"theta": 40}, headers=own)[0] == 200
        assert server.session.read_pose()["theta"] == 40.0
    finally:
        _stop(server)


def test_the_poser_never_replaces_a_file_it_did_not_write_unless_asked(arm):
    folder = arm.parent
    (folder / "robot_arm.pose.json").write_text('{"mine": true}\n')
    (folder / "part.usda").write_text('#usda 1.0\ndef Xform "P" {}\n')
    text = arm.read_text().replace("(\n", '(\n    subLayers = [@./part.usda@]\n', 1)
    arm.write_text(text)
    server = _serve(arm)
    try:
        c = _Client(server)
        c.post("api/pose", {"theta": 10})
        status, d = c.post("api/save", {"to": "json"})
        assert status == 409 and d["exists"] is True and "exists and this poser did not write it" in d["error"]
        assert (folder / "robot_arm.pose.json").read_text() == '{"mine": true}\n'
        status, d = c.post("api/save", {"to": "layer", "path": "part.usda", "overwrite": True})
        assert status == 403 and "one of the stage's own layers" in d["error"]
        status, d = c.post("api/save", {"to": "json", "overwrite": True})
        assert status == 200 and json.loads((folder / "robot_arm.pose.json").read_text())["values"]["theta"] == 10
        c.post("api/pose", {"theta": 20})
        assert c.post("api/save", {"to": "json"})[0] == 200  # its own file now: no need to ask again
        status, d = c.post("api/save", {"to": "json", "path": "x" * 300 + ".json"})
        assert status == 400 and "file name too long" in d["error"]
        assert c.post("api/save", {"to": "json", "overwrite": "yes"})[0] == 400
    finally:
        _stop(server)
    assert (folder / "part.usda").read_text() == '#usda 1.0\ndef Xform "P" {}\n'
    assert not temporaries(folder)


def test_the_poser_caps_connections_and_closes_idle_ones(arm, monkeypatch):
    from hierusd.poser import http as poser_http

    monkeypatch.setattr(poser_http, "MAX_CONNECTIONS", 4)
    monkeypatch.setattr(poser_http.PoserHandler, "timeout", 3.0)
    server = _serve(arm)
    port = server.server_address[1]
    idle = []
    try:
        threads_before = threading.active_count()
        t0 = time.monotonic()
        for _ in range(40):  # idle connections (within the listen backlog)
            idle.append(socket.create_connection(("127.0.0.1", port), timeout=10))
        for s in idle[4:]:  # past the cap: answered 503 at once and closed
            s.settimeout(2.0)
            assert s.recv(200).startswith(b"HTTP/1.1 503 Service Unavailable")
        assert threading.active_count() <= threads_before + 4
        assert time.monotonic() - t0 < 3.0  # (all of it while the four held their slots)
        for s in idle[:4]:  # the four served ones said nothing: closed after the timeout
            s.settimeout(10.0)
            assert s.recv(10) == b""
        assert time.monotonic() - t0 < 10.0
        for s in idle:
            s.close()
        time.sleep(0.5)
        assert _Client(server).get("api/dofs")[0] == 200
    finally:
        for s in idle:
            s.close()
        _stop(server)


def test_a_thousand_idle_connections_do_not_make_a_thousand_threads(arm):
    p = subprocess.Popen([sys.executable, "-c", ENTRY, "poser", str(arm), "--port", "0", "--size", "64x48"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    idle = []
    try:
        url = p.stdout.readline().strip()
        port = int(re.match(r"http://127\.0\.0\.1:(\d+)/", url).group(1))
        threads = lambda: int(re.search(r"^Threads:\s+(\d+)", Path(f"/proc/{p.pid}/status").read_text(), re.M)[1])
        before = threads()
        for _ in range(1000):
            idle.append(socket.create_connection(("127.0.0.1", port), timeout=30))
        time.sleep(0.5)
        from hierusd.poser.http import MAX_CONNECTIONS

        assert threads() <= before + MAX_CONNECTIONS  # it was one thread per connection: 1,004
        for s in idle:
            s.close()
        idle = []
        deadline = time.monotonic() + 20
        while True:  # the slots come back once their connections are gone
            conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
            conn.request("GET", urllib_path(url, "api/dofs"))
            r = conn.getresponse()
            r.read()
            conn.close()
            if r.status == 200 or time.monotonic() > deadline:
                break
            time.sleep(0.2)
        assert r.status == 200
    finally:
        for s in idle:
            s.close()
        p.send_signal(signal.SIGINT)
        try:
            p.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def urllib_path(url: str, rel: str) -> str:
    return "/" + url.split("/", 3)[3] + rel


@pytest.mark.parametrize("query, message", [
    ("w=%D9%A3%D9%A3&h=10", "w must be a whole number of pixels"),  # Arabic-Indic digits
    ("w=%C2%B2", "w must be a whole number of pixels"),  # a superscript two: a digit to str.isdigit
    ("w=99999999999999999999", "w must be a whole number of pixels"),
])
def test_the_poser_refuses_odd_numbers_with_400(arm, query, message):
    server = _serve(arm)
    try:
        status, _, body = _Client(server).get("api/frame?" + query)
        assert status == 400 and message in json.loads(body)["error"]
    finally:
        _stop(server)


def test_keyframes_outside_the_playable_range_are_refused(arm, cli, tmp_path):
    server = _serve(arm)
    try:
        c = _Client(server)
        for t in (1e308, -1e308, 2e15):
            status, d = c.post("api/keyframe", {"time": t})
            assert status == 400 and "'time' must be in [-1e+15, 1e+15]" in d["error"]
        assert server.session.keyframes == set()
    finally:
        _stop(server)
    out = tmp_path / "a.usda"
    code, _, err = cli("animate", arm, "--key", "1e308:theta=0", "--key", "2:theta=9", "-o", out)
    assert code == 2 and "time 1e+308 is outside -1e+15..1e+15" in one_error(err, "animate")
    assert not out.exists()


# SIGTERM, SIGKILL and the temporaries they leave -------------------------------------------
_SLOW_FSYNC = """
import os, sys, time
READY = sys.argv.pop(1)
def slow(fd):
    open(READY, "w").close()  # the test's cue: the temporary is written, not yet renamed
    time.sleep(60)
os.fsync = slow
"""


def _convert_args(tmp_path, out):
    return [tmp_path / "ready", "convert", SAMPLES / "tables" / "tray.csv", "--symbols",
            SAMPLES / "tables" / "symbols.csv", "-o", out]


def _wait_for(path: Path, p, timeout=60.0):
    deadline = time.monotonic() + timeout
    while not path.exists():
        assert p.poll() is None, p.communicate()
        assert time.monotonic() < deadline, "the write never started"
        time.sleep(0.02)


def test_sigterm_mid_write_cleans_up_like_ctrl_c(tmp_path):
    out = tmp_path / "tray.usda"
    out.write_text("#usda 1.0\n# the previous stage\n")
    p = subprocess.Popen([sys.executable, "-c", _SLOW_FSYNC + ENTRY, *map(str, _convert_args(tmp_path, out))],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for(tmp_path / "ready", p)
    assert len(temporaries(tmp_path)) == 1  # mid-write
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=30)
    assert p.returncode == 143
    assert err == "hierusd convert: error: terminated\n"
    assert out.read_text() == "#usda 1.0\n# the previous stage\n"
    assert temporaries(tmp_path) == []


def test_temporaries_of_a_killed_run_are_swept_by_the_next_write(tmp_path, cli):
    out = tmp_path / "tray.usda"
    p = subprocess.Popen([sys.executable, "-c", _SLOW_FSYNC + ENTRY, *map(str, _convert_args(tmp_path, out))],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for(tmp_path / "ready", p)
    p.kill()
    p.wait()
    left = temporaries(tmp_path)
    assert len(left) == 1 and left[0].startswith(".tray.") and f"-{p.pid}-" in left[0]
    (tmp_path / "ready").unlink()
    # a live process's temporary (this one) is left alone
    mine = tmp_path / f".other.{left[0].split('.')[2].split('-')[0]}-{os.getpid()}-abcdef.tmp.usda"
    mine.write_text("in progress")
    code, _, err = cli(*map(str, _convert_args(tmp_path, out)[1:]))
    assert code == 0, err
    assert temporaries(tmp_path) == [mine.name]
    assert 'def Xform "World"' in out.read_text()


def test_workers_stop_when_their_parent_is_killed(tmp_path):
    assets = tmp_path / "assets"
    assets.mkdir()
    make_stage(assets / "apple.usda")
    out = tmp_path / "tt"
    p = subprocess.Popen([sys.executable, "-c", ENTRY, "turntable", str(assets / "apple.usda"), "-o", str(out),
                          "--frames", "400", "--size", "64x64", "--jobs", "2"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    frames = out / "apple"
    deadline = time.monotonic() + 120
    while not (frames.exists() and len(list(frames.glob("apple.*.png"))) >= 4):
        assert p.poll() is None, p.communicate()
        assert time.monotonic() < deadline, "no frame was rendered"
        time.sleep(0.05)
    family = _descendants(p.pid)
    assert family, "no worker processes found"
    p.kill()
    p.wait()
    deadline = time.monotonic() + 15
    while any(_alive(pid) for pid in family):
        assert time.monotonic() < deadline, f"orphans still running: {[x for x in family if _alive(x)]}"
        time.sleep(0.05)
    n = len(list(frames.glob("apple.*.png")))
    time.sleep(0.5)
    assert len(list(frames.glob("apple.*.png"))) == n  # nobody writes any more
    assert temporaries(frames) == []
    for f in frames.glob("apple.*.png"):  # every frame there is whole
        assert _png_whole(f.read_bytes()), f


def _descendants(pid: int) -> list[int]:
    children: dict = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(d.name))
    out, stack = [], [pid]
    while stack:
        for c in children.get(stack.pop(), []):
            out.append(c)
            stack.append(c)
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _png_whole(data: bytes) -> bool:
    """Every chunk's CRC checks and the stream ends in IEND (an oracle apart from hierusd's own check)."""
    pos = 8
    while pos + 12 <= len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        if zlib.crc32(data[pos + 4:pos + 8 + n]) & 0xFFFFFFFF != struct.unpack(">I", data[pos + 8 + n:pos + 12 + n])[0]:
            return False
        if kind == b"IEND":
            return pos + 12 + n == len(data)
        pos += 12 + n
    return False


# 6: deep chains ---------------------------------------------------------------------------
def _chain(n: int) -> dict:
    nodes = [{"name": "n0"}] + [{"name": f"n{i}", "parent": f"n{i - 1}", "ops": [{"op": "translate", "value": [0, 1, 0]}]}
                                for i in range(1, n)]
    nodes[-1]["geometry"] = {"symbol": "box", "params": {"length": 1, "width": 1, "height": 1}}
    return {"name": "chain", "nodes": nodes}


def test_a_10000_deep_model_builds_in_linear_time():
    from pxr import Usd, UsdGeom

    t0 = time.perf_counter()
    build_model(_chain(2500))
    small = time.perf_counter() - t0
    t0 = time.perf_counter()
    stage = build_model(_chain(MAX_DEPTH))
    big = time.perf_counter() - t0
    assert big / small < 8.0, (small, big)  # 4x the nodes: about 4x the time (quadratic would be 16x)
    leaf = stage.GetPrimAtPath("/" + "/".join(f"n{i}" for i in range(MAX_DEPTH)) + "/Geom")
    world = np.array(UsdGeom.XformCache(Usd.TimeCode.Default()).GetLocalToWorldTransform(leaf)).T
    np.testing.assert_allclose(world[:3, 3], [0, MAX_DEPTH - 1 + 0.5, 0])  # 9,999 unit steps, the box's lift


def test_a_deeper_model_is_refused_by_the_stated_limit(tmp_path, cli):
    path = tmp_path / "deep.json"
    path.write_text(json.dumps(_chain(100_000)))
    out = tmp_path / "deep.usda"
    t0 = time.perf_counter()
    code, _, err = cli("build", path, "-o", out)
    assert time.perf_counter() - t0 < 30
    assert code == 2
    assert one_error(err, "build") == (f"{path}:1: #/nodes/{MAX_DEPTH}: node 'n{MAX_DEPTH}' is 10,001 levels deep; "
                                       "a model may be at most 10,000 levels deep (hierusd.MAX_DEPTH)")
    assert not out.exists()


def test_a_1000_deep_model_writes_and_reads_back(tmp_path, cli):
    from pxr import Usd, UsdGeom

    path = tmp_path / "chain.json"
    path.write_text(json.dumps(_chain(1000)))
    out = tmp_path / "chain.usda"
    code, _, err = cli("build", path, "-o", out)
    assert code == 0, err
    stage = Usd.Stage.Open(str(out))
    leaf = stage.GetPrimAtPath("/" + "/".join(f"n{i}" for i in range(1000)) + "/Geom")
    world = np.array(UsdGeom.XformCache(Usd.TimeCode.Default()).GetLocalToWorldTransform(leaf)).T
    np.testing.assert_allclose(world[:3, 3], [0, 999.5, 0])


def _deep_stage(path: Path, levels: int) -> Path:
    """`levels` nested prims (Xforms, a Cube last), written without indentation (linear in size)."""
    parts = ['#usda 1.0\n(\n    defaultPrim = "n0"\n    metersPerUnit = 1\n    upAxis = "Y"\n)\n']
    for i in range(levels - 1):
        parts.append(f'def Xform "n{i}" {{\ndouble3 xformOp:translate = (0, 0.001, 0)\n'
                     'uniform token[] xformOpOrder = ["xformOp:translate"]\n')
    parts.append('def Cube "c" {\n}\n' + "}\n" * (levels - 1))
    path.write_text("".join(parts))
    return path


def test_a_10000_deep_stage_renders_and_a_100000_deep_one_is_refused(tmp_path):
    ok = _deep_stage(tmp_path / "deep.usda", MAX_DEPTH)
    code, _, err = entry("render", ok, "-o", tmp_path / "deep.png", "--size", "64x64")
    assert code == 0, err
    assert read_image(tmp_path / "deep.png")[..., 3].max() == 1.0
    deep = _deep_stage(tmp_path / "deeper.usda", 100_000)
    code, _, err = entry("render", deep, "-o", tmp_path / "deeper.png", "--size", "64x64")
    assert code == 2
    assert one_error(err, "render") == (f"{deep}:</n0/n1/n2/.../n9999/n10000>: is 10,001 levels deep; hierusd walks "
                                        "at most 10,000 levels (hierusd.MAX_DEPTH)")
    assert not (tmp_path / "deeper.png").exists()


def test_table_walks_a_deep_stage_without_recursion(tmp_path, cli):
    deep = _deep_stage(tmp_path / "deep.usda", 3000)
    code, _, err = cli("table", deep, "-o", tmp_path / "deep.csv")
    assert code == 0 and "the table is empty" in err
    deeper = _deep_stage(tmp_path / "deeper.usda", MAX_DEPTH + 1)
    code, _, err = cli("table", deeper, "-o", tmp_path / "deeper.csv")
    assert code == 2 and "is 10,001 levels deep; hierusd walks at most 10,000 levels" in one_error(err, "table")
    assert not (tmp_path / "deeper.csv").exists()


def test_an_instancer_that_is_its_own_prototype_is_a_warning_naming_it(tmp_path, cli):
    stage = tmp_path / "pi.usda"
    stage.write_text("""#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Y"
)
def Xform "World"
{
    def PointInstancer "PI"
    {
        rel prototypes = [</World/PI>, </World/PI/Protos/Ball>]
        int[] protoIndices = [0, 1, 1]
        point3f[] positions = [(0, 0, 0), (2, 0, 0), (4, 0, 0)]
        def Xform "Protos"
        {
            def Sphere "Ball"
            {
                double radius = 0.5
            }
        }
    }
    def PointInstancer "A"
    {
        rel prototypes = [</World/B>]
        int[] protoIndices = [0]
        point3f[] positions = [(0, 3, 0)]
    }
    def PointInstancer "B"
    {
        rel prototypes = [</World/A>]
        int[] protoIndices = [0]
        point3f[] positions = [(0, 3, 0)]
    }
}
""")
    out = tmp_path / "pi.png"
    code, _, err = cli("render", stage, "-o", out, "--size", "64x64")
    assert code == 0, err
    assert (f"hierusd render: warning: {stage}:</World/PI>: prototype /World/PI is this PointInstancer itself or one "
            "of its ancestors") in err
    assert f"hierusd render: warning: {stage}:</World/A>: not drawn inside its own prototype" in err
    assert read_image(out)[..., 3].max() == 1.0  # the two balls are drawn
    code, _, err = cli("turntable", stage, "-o", tmp_path / "tt", "--frames", "2", "--size", "32x32")
    assert code == 0, err


# 7: inputs are never overwritten -----------------------------------------------------------
def test_no_output_replaces_an_input(arm, cli, tmp_path):
    original = arm.read_bytes()
    code, _, err = cli("pose", arm, "--set", "theta=30", "--save-pose", arm)
    assert code == 2
    assert one_error(err, "pose") == f"{arm}: is the stage; an output never replaces an input, choose another name"
    link = tmp_path / "link.usda"
    link.symlink_to(arm)
    code, _, err = cli("pose", arm, "--set", "theta=30", "-o", link)
    assert code == 2 and one_error(err, "pose") == (f"{link}: is the stage ({arm}); an output never replaces an "
                                                    "input, choose another name")
    code, _, err = cli("animate", arm, "--key", "1:theta=0", "-o", tmp_path / ".." / tmp_path.name / "link.usda")
    assert code == 2 and "is the stage" in one_error(err, "animate")
    pose = tmp_path / "rest.json"
    pose.write_text(json.dumps({"values": {"theta": 5}}))
    code, _, err = cli("pose", arm, "--pose", pose, "--save-pose", pose)
    assert code == 2 and "is the --pose file" in one_error(err, "pose")
    assert arm.read_bytes() == original and json.loads(pose.read_text()) == {"values": {"theta": 5}}
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    assert cli("render", arm, "-o", a, "--size", "32x24")[0] == 0
    assert cli("render", arm, "-o", b, "--size", "32x24", "--azimuth", "90")[0] == 0
    before = a.read_bytes()
    code, _, err = cli("diff", a, b, "-o", a)
    assert code == 2 and one_error(err, "diff") == f"{a}: is image A; an output never replaces an input, choose another name"
    assert a.read_bytes() == before
    folder = tmp_path / "out" / "asset"  # an asset kept in its turntable folder, with a layer named like an output
    folder.mkdir(parents=True)
    sub = folder / "asset.turntable.usda"
    sub.write_text('#usda 1.0\ndef Xform "Extra" {\n}\n')
    asset = folder / "asset.usda"
    asset.write_text(arm.read_text().replace("(\n", "(\n    subLayers = [@./asset.turntable.usda@]\n", 1))
    code, _, err = cli("turntable", asset, "-o", tmp_path / "out", "--frames", "2", "--size", "16x16")
    assert code == 2 and one_error(err, "turntable") == (f"{asset}: {sub}: is a layer the stage uses; an output never "
                                                         "replaces an input, choose another name")
    assert sub.read_text() == '#usda 1.0\ndef Xform "Extra" {\n}\n' and listing(folder) == ["asset.turntable.usda",
                                                                                            "asset.usda"]


# 9: sizes are checked before anything is allocated ------------------------------------------
@pytest.mark.parametrize("args, message", [
    (["--size", "16384x16384"], "16384x16384 with aa 1 is 268,435,456 samples (width x height x aa^2); the limit is "
                                "67,108,864 (e.g. 8192x8192 at aa 1, 2048x2048 at aa 4)"),
    (["--size", "8192x8192", "--aa", "8"], "8192x8192 with aa 8 is 4,294,967,296 samples (width x height x aa^2); "
                                           "the limit is 67,108,864 (e.g. 8192x8192 at aa 1, 2048x2048 at aa 4)"),
    (["--size", "8192x8192", "--aov", "normal"], "8192x8192 with aa 1 and normals needs about 7.0 GB; the limit is "
                                                  "6.4 GB"),
])
def test_render_sizes_past_the_limits_are_refused_before_allocating(cli, tmp_path, args, message):
    out = tmp_path / ("x.exr" if "--aov" in args else "x.png")
    code, _, err = cli("render", SAMPLES / "stages" / "gprims.usda", "-o", out, *args)
    assert code == 2 and one_error(err, "render") == message
    assert listing(tmp_path) == []


def test_every_command_has_the_same_aa_range(cli, tmp_path):
    from hierusd import MAX_AA, TurntableOptions

    assert MAX_AA == 16
    TurntableOptions(aa=16, size=(16, 16))  # turntable --aa used to stop at 8
    code, _, err = cli("turntable", SAMPLES / "stages" / "gprims.usda", "-o", tmp_path, "--aa", "17")
    assert code == 2 and one_error(err, "turntable") == "--aa must be a whole number 1..16, got 17"
    code, _, err = cli("render", SAMPLES / "stages" / "gprims.usda", "-o", tmp_path / "x.png", "--aa", "17")
    assert code == 2 and one_error(err, "render") == "--aa: must be in 1..16, got 17"
    code, _, err = cli("turntable", SAMPLES / "stages" / "gprims.usda", "-o", tmp_path, "--size", "8192x8192",
                       "--aa", "8")
    assert code == 2 and "4,294,967,296 samples" in one_error(err, "turntable")
    assert listing(tmp_path) == []


# 10: hostile JSON and CSV -----------------------------------------------------------------
def test_deep_json_and_huge_numbers_are_one_line(tmp_path, cli, arm):
    deep = tmp_path / "deep.json"
    deep.write_text('{"name": "m", "nodes": ' + "[" * 100_000 + "]" * 100_000 + "}")
    code, _, err = cli("build", deep, "-o", tmp_path / "m.usda")
    assert code == 2 and one_error(err, "build") == (f"{deep}:1: JSON nested deeper than 64 levels, the limit "
                                                     "(column 87)")
    big = tmp_path / "big.json"
    big.write_text('{"name": "m", "nodes": [{"name": "a", "ops": [{"op": "rotateZ", "value": ' + "9" * 400 + "}]}]}")
    code, _, err = cli("build", big, "-o", tmp_path / "m.usda")
    assert code == 2 and one_error(err, "build") == (f"{big}:1: a number of 400 characters (column 74); numbers are "
                                                     "limited to 64")
    pose = tmp_path / "pose.json"
    pose.write_text('{"values": {"theta": ' + "1" * 400 + "}}")
    code, _, err = cli("pose", arm, "--pose", pose)
    assert code == 2 and "a number of 400 characters" in one_error(err, "pose")
    table = tmp_path / "t.json"
    table.write_text('{"instances": [{"symbol": "box", "dx": ' + "7" * 400 + "}]}")
    code, _, err = cli("convert", table, "-o", tmp_path / "t.usda")
    assert code == 2 and "a number of 400 characters" in one_error(err, "convert")
    server = _serve(arm)
    try:
        for raw, message in ((b"[" * 5000 + b"]" * 5000, "JSON nested deeper than 64 levels"),
                             (b'{"theta": ' + b"9" * 400 + b"}", "a number of 400 characters")):
            conn = http.client.HTTPConnection("127.0.0.1", server.server_address[1], timeout=30)
            conn.request("POST", f"/{server.token}/api/pose", body=raw, headers={"Content-Type": "application/json"})
            r = conn.getresponse()
            assert r.status == 400 and message in json.loads(r.read())["error"]
            conn.close()
        assert server.session.read_pose()["theta"] == 0.0 and not server.session.dirty
    finally:
        _stop(server)
    assert listing(tmp_path) == ["big.json", "deep.json", "pose.json", "stage", "t.json"]


HEADER = "symbol,sx,sy,sz,ux,uy,uz,dx,dy,dz,name\n"


@pytest.mark.parametrize("body, message", [
    ("box,1,1,1,0,0,0,0,0,0,\"" + "x" * 200_000 + "\"\n", "t.csv:2: a field is longer than 131,072 characters, the limit"),
    ("box,1,1,1,0,0,0,0,0,0," + "x" * (2 << 20) + "\n", "t.csv:2: line is longer than 1,048,576 characters, the limit "
                                                       "for a line of a table file"),
    ("box,1,1,1,0,0,0,0,0,0,\"a\nbox,1,1,1,0,0,0,1,0,0,b\n", "t.csv:2: unterminated quote: the quoted field that "
                                                             "starts on line 2 is never closed (it runs to the end of "
                                                             "the file, line 3)"),
])
def test_hostile_csv_is_one_line(tmp_path, cli, body, message):
    table = tmp_path / "t.csv"
    table.write_text(HEADER + body)
    out = tmp_path / "t.usda"
    code, _, err = cli("convert", table, "-o", out)
    assert code == 2 and one_error(err, "convert") == f"{tmp_path}/{message}"
    assert not out.exists()


def test_a_huge_csv_line_is_refused_without_holding_it(tmp_path):
    table = tmp_path / "t.csv"
    with open(table, "w") as f:
        f.write(HEADER + "box,1,1,1,0,0,0,0,0,0,")
        for _ in range(200):
            f.write("x" * (1 << 20))  # a 200 MiB line
        f.write("\n")
    code, _, err, rss = measured("convert", table, "-o", tmp_path / "t.usda")
    assert code == 2 and one_error(err, "convert") == (f"{table}:2: line is longer than 1,048,576 characters, the "
                                                       "limit for a line of a table file")
    assert rss < 400 * 1024  # KiB: it took 1.9 GB when the file was read whole


def test_a_huge_integer_in_a_symbols_table_is_one_line(tmp_path, cli):
    syms = tmp_path / "s.csv"
    syms.write_text("symbol,kind,radius\nball,sphere," + "9" * 400 + "\n")
    table = tmp_path / "t.csv"
    table.write_text("symbol,sx,sy,sz,ux,uy,uz,dx,dy,dz\nball,1,1,1,0,0,0,0,0,0\n")
    code, _, err = cli("convert", table, "--symbols", syms, "-o", tmp_path / "t.usda")
    assert code == 2 and one_error(err, "convert") == (f"{syms}:2: radius: 999999999999...999999 (400 characters) is not "
                                                       "a finite number (a double reaches about 1.8e308)")


# 11: render failures on a bad stage name the prim -----------------------------------------
STAGE_HEAD = '#usda 1.0\n(\n    defaultPrim = "World"\n    metersPerUnit = 1\n    upAxis = "Y"\n)\n'


@pytest.mark.parametrize("body, camera, message", [
    ('def Cube "Box" {\n double3 xformOp:translate = (1, 0, 0)\n'
     ' uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:bogus"]\n}\n', None,
     "</World/Box>: Invalid xform opType token 'bogus'."),
    ('def Cube "Box" {\n string xformOp:translate = "east"\n uniform token[] xformOpOrder = ["xformOp:translate"]\n}\n',
     None, "</World/Box>: Invalid combination of opType (TypeTranslate) and opVal (east)."),
    ('def Cube "Box" {\n}\ndef Camera "Cam" {\n double3 xformOp:scale = (0, 0, 0)\n'
     ' uniform token[] xformOpOrder = ["xformOp:scale"]\n}\n', "/World/Cam",
     "</World/Cam>: unusable camera: its transform is not invertible (a zero scale, or nan/inf in an xformOp)"),
])
def test_render_on_a_bad_stage_is_one_line_naming_the_prim(tmp_path, cli, body, camera, message):
    stage = tmp_path / "bad.usda"
    stage.write_text(STAGE_HEAD + 'def Xform "World" {\n' + body + "}\n")
    out = tmp_path / "bad.png"
    code, _, err = cli("render", stage, "-o", out, "--size", "32x32", *(["--camera", camera] if camera else []))
    assert code == 2 and one_error(err, "render") == f"{stage}:{message}"
    assert not out.exists()


def test_a_crate_array_past_its_file_is_one_line_naming_the_prim(tmp_path, cli):
    from pxr import Gf, Usd, UsdGeom

    src = tmp_path / "m.usdc"
    s = Usd.Stage.CreateInMemory()
    m = UsdGeom.Mesh.Define(s, "/World/M")
    m.CreatePointsAttr([Gf.Vec3f(1.5, 2.5, 3.5), Gf.Vec3f(4.5, 5.5, 6.5), Gf.Vec3f(7.5, 8.5, 9.5)])
    m.CreateFaceVertexCountsAttr([3])
    m.CreateFaceVertexIndicesAttr([0, 1, 2])
    s.GetRootLayer().Export(str(src))
    data = bytearray(src.read_bytes())
    at = data.find(struct.pack("<fff", 1.5, 2.5, 3.5))
    assert struct.unpack("<Q", bytes(data[at - 8:at]))[0] == 3  # the array's element count
    data[at - 8:at] = struct.pack("<Q", 10 ** 9)
    src.write_bytes(bytes(data))
    out = tmp_path / "m.png"
    code, _, err = cli("render", src, "-o", out, "--size", "32x32")
    assert code == 2
    assert re.fullmatch(rf"{re.escape(str(src))}:</World/M>: Zero-copy data range out-of-bounds: .*",
                        one_error(err, "render"))
    assert not out.exists()


# 12: the rest -----------------------------------------------------------------------------
def test_a_nan_transform_is_a_warning_naming_the_prim(tmp_path, cli):
    stage = tmp_path / "nan.usda"
    stage.write_text(STAGE_HEAD + 'def Xform "World" {\ndef Cube "Box" {\n double3 xformOp:translate = (nan, 0, 0)\n'
                     ' uniform token[] xformOpOrder = ["xformOp:translate"]\n}\ndef Sphere "Ball" {\n}\n}\n')
    code, _, err = cli("render", stage, "-o", tmp_path / "nan.png", "--size", "32x32")
    assert code == 0
    assert err.splitlines()[0] == (f"hierusd render: warning: {stage}:</World/Box>: not drawn: its transform is not "
                                   "finite (an xformOp on it or an ancestor holds nan or inf)")
    assert "RuntimeWarning" not in err


def test_nan_dof_metadata_is_one_line_and_a_nan_value_is_valid_json(arm, cli, tmp_path):
    bad = tmp_path / "nanlimit.usda"
    bad.write_text(arm.read_text().replace("double hierusd:dof:theta:lower = -180", "double hierusd:dof:theta:lower = nan"))
    code, out, err = cli("tree", bad, "--json")
    assert code == 2 and one_error(err, "tree") == (f"{bad}:</Arm>: DOF 'theta': hierusd:dof:theta:lower is nan; it "
                                                    "must be a finite number (or -inf/inf for no limit)")
    code, _, err = cli("poser", bad, "--port", "0")
    assert code == 2 and "hierusd:dof:theta:lower is nan" in one_error(err, "poser")
    value = tmp_path / "nanvalue.usda"
    value.write_text(arm.read_text().replace("double xformOp:rotateY = 0", "double xformOp:rotateY = nan"))
    code, out, err = cli("tree", value, "--json")
    assert code == 0
    theta = [d for p in json.loads(out)["prims"] for d in p["dofs"] if d["name"] == "theta"][0]
    assert theta["value"] is None


def test_data_on_a_full_stdout_is_one_line_exit_2():
    """``hierusd xforms big.usda > file`` on a full disk (/dev/full refuses every write with ENOSPC)."""
    for args in (["xforms", SAMPLES / "stages" / "gprims.usda"], ["tree", SAMPLES / "stages" / "gprims.usda", "--json"]):
        with open("/dev/full", "w") as full:
            p = subprocess.run([sys.executable, "-c", ENTRY, *map(str, args)], stdout=full, stderr=subprocess.PIPE,
                               text=True, timeout=120)
        assert p.returncode == 2, p.stderr
        assert re.fullmatch(r"hierusd( \w+)?: error: cannot write the output: no space left on device\n", p.stderr)
