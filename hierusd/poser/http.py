"""
The poser's HTTP side: routes, request checks and the 127.0.0.1-only server. L4.

Standard library only (``http.server.ThreadingHTTPServer``). Every request is checked before
the session sees it; any 4xx answers ``{"error": message}``, closes the connection and changes
nothing. Only the page itself is served: no path maps to a file on disk. The session is ``hierusd.poser.session``;
:func:`make_poser` opens one and binds its server.
"""
from __future__ import annotations

import json
import math
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any, Callable
from urllib.parse import parse_qs, urlsplit

from .._types import PathLike
from ..errors import InputError
from .session import HOST, MAX_BODY, MAX_SIDE, PAGE, PoserSession, RequestError, fmt

ROUTES = {"GET": ("/", "/index.html", "/api/dofs", "/api/frame"),
          "POST": ("/api/pose", "/api/save", "/api/keyframe")}


def _reject_constant(name: str):
    raise ValueError(f"{name} is not valid JSON")


def _parse_number(q: dict, name: str, default: float, lo: float, hi: float) -> float:
    vals = q.get(name)
    if not vals:
        return default
    if len(vals) != 1:
        raise RequestError(400, f"{name} given {len(vals)} times")
    try:
        v = float(vals[0])
    except ValueError:
        raise RequestError(400, f"{name} must be a number, got {vals[0]!r}") from None
    if not math.isfinite(v):
        raise RequestError(400, f"{name} must be finite, got {vals[0]!r}")
    if not lo <= v <= hi:
        raise RequestError(400, f"{name} must be in [{fmt(lo)}, {fmt(hi)}], got {vals[0]!r}")
    return v


def _parse_int(q: dict, name: str, default: int, lo: int, hi: int) -> int:
    vals = q.get(name)
    if not vals:
        return default
    text = vals[0].strip()
    if len(vals) != 1 or not text.isdigit():
        raise RequestError(400, f"{name} must be a whole number of pixels, got {vals[0]!r}")
    v = int(text)
    if not lo <= v <= hi:
        raise RequestError(400, f"{name} must be in [{lo}, {hi}], got {v}")
    return v


class PoserHandler(BaseHTTPRequestHandler):
    """Routes of the poser; the session is ``self.server.session``."""

    server_version = "hierusd-poser"
    protocol_version = "HTTP/1.1"

    # -- plumbing ------------------------------------------------------------------------
    def log_message(self, format, *args):  # noqa: A002  (BaseHTTPRequestHandler's name)
        log = getattr(self.server, "log", None)
        if log is not None:
            log(f"{self.address_string()} {format % args}")

    def _send(self, status: int, body: bytes, ctype: str, extra: dict | None = None) -> None:
        if status >= 400:  # the request body may be unread: never reuse this connection
            self.close_connection = True
            extra = {**(extra or {}), "Connection": "close"}
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        for k, v in (extra or {}).items():
            self.send_header(k, v)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _json(self, status: int, obj: Any) -> None:
        self._send(status, json.dumps(obj, allow_nan=False).encode(), "application/json")

    def _error(self, status: int, message: str) -> None:
        self._json(status, {"error": message, "status": status})

    def _check_host(self) -> None:
        """Refuse requests addressed to another host name (DNS rebinding)."""
        host = (self.headers.get("Host") or "").strip().lower()
        port = self.server.server_address[1]
        if host not in {f"127.0.0.1:{port}", f"localhost:{port}"}:
            raise RequestError(421, f"this poser answers only on 127.0.0.1:{port}")

    def _body(self) -> Any:
        ctype = (self.headers.get("Content-Type") or "").split(";")[0].strip().lower()
        if ctype != "application/json":
            raise RequestError(415, "send the body as Content-Type: application/json")
        length = self.headers.get("Content-Length")
        if length is None or not length.strip().isdigit():
            raise RequestError(411, "Content-Length is required")
        n = int(length)
        if n > MAX_BODY:
            raise RequestError(413, f"body is {n} bytes; the limit is {MAX_BODY}")
        raw = self.rfile.read(n)
        try:
            return json.loads(raw.decode("utf-8"), parse_constant=_reject_constant)
        except (UnicodeDecodeError, ValueError) as exc:
            raise RequestError(400, f"malformed JSON: {exc}") from None

    def _dispatch(self, routes: dict[str, Callable[[], None]]) -> None:
        try:
            self._check_host()
            path = urlsplit(self.path).path
            handler = routes.get(path)
            if handler is None:
                other = self.server.routes_any.get(path)
                if other:
                    raise RequestError(405, f"{path} does not accept {self.command}")
                raise RequestError(404, f"no such page: {path[:200]}")
            handler()
        except RequestError as exc:
            self._error(exc.status, exc.message)
        except InputError as exc:
            self._error(400, str(exc))
        except BrokenPipeError:
            pass
        except Exception as exc:  # a bug: answer 500 and let the server log it
            self._error(500, f"internal error: {type(exc).__name__}: {exc}")
            raise

    # -- methods -------------------------------------------------------------------------
    def do_GET(self):
        self._dispatch({"/": self._page, "/index.html": self._page, "/api/dofs": self._dofs,
                        "/api/frame": self._frame})

    do_HEAD = do_GET

    def do_POST(self):
        self._dispatch({"/api/pose": self._pose, "/api/save": self._save, "/api/keyframe": self._keyframe})

    def do_PUT(self):
        self._dispatch({})

    do_DELETE = do_PATCH = do_PUT

    # -- routes --------------------------------------------------------------------------
    def _page(self):
        self._send(200, PAGE.read_bytes(), "text/html; charset=utf-8")

    def _dofs(self):
        self._json(200, self.server.session.info())

    def _frame(self):
        s = self.server.session
        q = parse_qs(urlsplit(self.path).query, keep_blank_values=True)
        az = _parse_number(q, "az", 30.0, -1e6, 1e6)
        el = _parse_number(q, "el", 20.0, -89.9, 89.9)
        w = _parse_int(q, "w", s.size[0], 1, MAX_SIDE)
        h = _parse_int(q, "h", s.size[1], 1, MAX_SIDE)
        zoom = _parse_number(q, "zoom", 1.0, 0.05, 20.0)
        t = _parse_number(q, "t", None, -1e15, 1e15) if q.get("t") != [""] else None
        png, ms = s.frame(az, el, w, h, zoom, t)
        self._send(200, png, "image/png", {"X-Render-Ms": f"{ms:.1f}"})

    def _pose(self):
        notes: list[str] = []
        pose = self.server.session.set_pose(self._body(), warnings=notes)
        self._json(200, {"pose": pose, "warnings": notes})

    def _save(self):
        body = self._body()
        if not isinstance(body, dict):
            raise RequestError(400, "save takes a JSON object {\"to\": ..., \"path\": ...}")
        unknown = set(body) - {"to", "path"}
        if unknown:
            raise RequestError(400, f"unknown save option(s): {', '.join(sorted(unknown))}")
        s = self.server.session
        target = s.save(body.get("to"), body.get("path"))
        self._json(200, {"written": s._rel(target), "to": body.get("to") or s.edit})

    def _keyframe(self):
        body = self._body()
        if not isinstance(body, dict) or set(body) != {"time"}:
            raise RequestError(400, "keyframe takes a JSON object {\"time\": number}")
        s = self.server.session
        t = s.keyframe(body["time"])
        self._json(200, {"time": t, "keyframes": sorted(s.keyframes)})


class PoserServer(ThreadingHTTPServer):
    """A ThreadingHTTPServer on 127.0.0.1 carrying one PoserSession."""

    daemon_threads = True
    allow_reuse_address = True

    def __init__(self, session: PoserSession, port: int = 8000, log: Callable[[str], None] | None = None):
        self.session = session
        self.log = log
        self.routes_any = {p: True for paths in ROUTES.values() for p in paths}
        super().__init__((HOST, int(port)), PoserHandler)

    @property
    def url(self) -> str:
        return f"http://{HOST}:{self.server_address[1]}/"


def make_poser(stage_path: PathLike, *, port: int = 8000, edit: str = "layer",
               size: tuple[int, int] = (640, 480), log: Callable[[str], None] | None = None,
               lights: str = "auto") -> "PoserServer":
    """
    Open `stage_path` for posing and bind the server on 127.0.0.1 (not yet serving).

    Parameters
    ----------
    stage_path : path
      A stage whose joints apply HierusdDofAPI.
    port : int
      TCP port; 0 picks a free one (read it back from ``server.url``).
    edit : {"layer", "stage"}
      Author edits on ``<stem>.pose.usda`` (sublayering the stage) or on the stage itself.
    size : (int, int)
      The page's image size in pixels.
    log : callable, optional
      Receives one line per request.
    lights : {"auto", "stage", "camera", "studio", "none"}
      How the stage is lit (see :mod:`hierusd.raster.lighting`).

    Returns
    -------
    server : PoserServer
      Call ``serve_forever()``; ``shutdown()`` and ``server_close()`` stop it.

    Raises
    ------
    InputError
      Unreadable stage, a stage without DOFs, or a port that is in use.
    """
    if not 0 <= int(port) <= 65535:
        raise InputError(None, None, f"--port must be in 0..65535, got {port}")
    if not (1 <= size[0] <= MAX_SIDE and 1 <= size[1] <= MAX_SIDE):
        raise InputError(None, None, f"--size must be at most {MAX_SIDE}x{MAX_SIDE} for the poser, "
                                     f"got {size[0]}x{size[1]}")
    session = PoserSession(stage_path, edit=edit, size=size, lights=lights)
    try:
        return PoserServer(session, port=port, log=log)
    except OSError as exc:
        raise InputError(None, None, f"cannot listen on {HOST}:{port}: {exc.strerror or exc}; "
                                     "pick another --port (0 = any free port)") from None
