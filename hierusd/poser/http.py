"""
The poser's HTTP side: routes, request checks and the 127.0.0.1-only server. L4.

Standard library only (``http.server.ThreadingHTTPServer``). Every request is checked before
the session sees it; any 4xx answers ``{"error": message}``, closes the connection and changes
nothing. Only the page itself is served: no path maps to a file on disk. The session is ``hierusd.poser.session``;
:func:`make_poser` opens one and binds its server.

No one but the user steers it: every page and API path starts with a random token
(``http://127.0.0.1:PORT/TOKEN/``, the URL the command prints), so another local process or a
web page cannot guess an address that answers; a request that carries an ``Origin`` other than
the poser's own is refused; every answer forbids framing (``X-Frame-Options: DENY``, CSP
``frame-ancestors 'none'``) and sends no referrer. A connection that sends nothing for
:data:`CONNECTION_TIMEOUT` seconds is closed, and at most :data:`MAX_CONNECTIONS` are served at
once (more are answered 503 and closed). A client that goes away mid-answer (a reload, an
aborted fetch, a port scan) is routine: nothing is printed, the poser serves on.
"""
from __future__ import annotations

import base64
import hashlib
import hmac
import json
import math
import re
import secrets
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any, Callable
from urllib.parse import parse_qs, urlsplit

from .._types import PathLike
from ..errors import InputError
from .._inputs import load_json
from ..authoring.articulation import MAX_TIME
from .session import HOST, MAX_BODY, MAX_SIDE, PAGE, PoserSession, RequestError, fmt

ROUTES = {"GET": ("/", "/index.html", "/api/dofs", "/api/frame"),
          "POST": ("/api/pose", "/api/save", "/api/keyframe")}
#: seconds a connection may stay silent (between requests, or inside one) before it is closed
CONNECTION_TIMEOUT = 15.0
#: connections served at once; one more is answered 503 and closed
MAX_CONNECTIONS = 32
#: what a client that went away mid-answer raises (routine, not an error)
GONE = (BrokenPipeError, ConnectionResetError, ConnectionAbortedError, TimeoutError)
_BUSY = (b"HTTP/1.1 503 Service Unavailable\r\nContent-Type: application/json\r\nConnection: close\r\n"
         b"Content-Length: 62\r\n\r\n" + b'{"error": "too many connections; try again", "status": 503}  ')


def _page_policy(page: bytes) -> str:
    """The page's Content-Security-Policy: its own inline script and style (by hash), images from blobs."""
    def hashes(tag: str) -> str:
        found = re.findall(rb"<" + tag.encode() + rb">(.*?)</" + tag.encode() + rb">", page, re.S)
        return " ".join("'sha256-" + base64.b64encode(hashlib.sha256(b).digest()).decode() + "'"
                        for b in found) or "'none'"

    return (f"default-src 'none'; script-src {hashes('script')}; style-src {hashes('style')}; img-src blob:; "
            "connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'")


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
    if len(vals) != 1 or not (text.isascii() and text.isdigit()) or len(text) > 9:
        raise RequestError(400, f"{name} must be a whole number of pixels, got {vals[0]!r}")
    v = int(text)
    if not lo <= v <= hi:
        raise RequestError(400, f"{name} must be in [{lo}, {hi}], got {v}")
    return v


class PoserHandler(BaseHTTPRequestHandler):
    """Routes of the poser; the session is ``self.server.session``."""

    server_version = "hierusd-poser"
    protocol_version = "HTTP/1.1"
    timeout = CONNECTION_TIMEOUT  # socket timeout: a silent or half-sent request does not hold a thread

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
        self.send_header("X-Frame-Options", "DENY")
        self.send_header("Content-Security-Policy", self.server.policy if ctype.startswith("text/html")
                         else "default-src 'none'; frame-ancestors 'none'")
        self.send_header("Referrer-Policy", "no-referrer")
        self.send_header("Cross-Origin-Resource-Policy", "same-origin")
        for k, v in (extra or {}).items():
            self.send_header(k, v)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _json(self, status: int, obj: Any) -> None:
        self._send(status, json.dumps(obj, allow_nan=False).encode(), "application/json")

    def _error(self, status: int, message: str, details: dict | None = None) -> None:
        self._json(status, {"error": message, "status": status, **(details or {})})

    def _check_host(self) -> None:
        """Refuse requests addressed to another host name (DNS rebinding)."""
        host = (self.headers.get("Host") or "").strip().lower()
        port = self.server.server_address[1]
        if host not in {f"127.0.0.1:{port}", f"localhost:{port}"}:
            raise RequestError(421, f"this poser answers only on 127.0.0.1:{port}")

    def _check_origin(self) -> None:
        """Refuse a request sent by another site's page (its Origin, or the browser's Sec-Fetch-Site, says so)."""
        port = self.server.server_address[1]
        origin = self.headers.get("Origin")
        if origin is not None and origin.strip().lower() not in {f"http://127.0.0.1:{port}", f"http://localhost:{port}"}:
            raise RequestError(403, "requests from other pages are refused")
        if (self.headers.get("Sec-Fetch-Site") or "").strip().lower() == "cross-site":
            raise RequestError(403, "requests from other pages are refused")

    def _route(self) -> str | None:
        """The path after the token, or None (answered: a redirect to add the slash)."""
        path = urlsplit(self.path).path
        token = self.server.token
        head, sep, rest = path[1:].partition("/")
        if not path.startswith("/") or not hmac.compare_digest(head.encode("utf-8", "replace"), token.encode()):
            raise RequestError(403, "this poser answers only at the address it printed (with its token)")
        if not sep:
            self._send(301, b"", "text/plain", {"Location": f"/{token}/"})
            return None
        return "/" + rest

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
        if len(raw) != n:
            self.close_connection = True
            raise ConnectionAbortedError("the client sent less than its Content-Length")
        try:
            return load_json(raw.decode("utf-8"), "the request body", allow_constants=False)
        except UnicodeDecodeError as exc:
            raise RequestError(400, f"malformed JSON: {exc}") from None
        except InputError as exc:
            raise RequestError(400, f"malformed JSON: {exc.message}") from None

    def _dispatch(self, routes: dict[str, Callable[[], None]]) -> None:
        try:
            self._check_host()
            self._check_origin()
            path = self._route()
            if path is None:
                return
            handler = routes.get(path)
            if handler is None:
                other = self.server.routes_any.get(path)
                if other:
                    raise RequestError(405, f"{path} does not accept {self.command}")
                raise RequestError(404, f"no such page: {path[:200]}")
            handler()
        except GONE:  # the client went away: routine
            self.close_connection = True
        except RequestError as exc:
            self._answer_error(exc.status, exc.message, exc.details)
        except InputError as exc:
            self._answer_error(400, str(exc))
        except Exception as exc:  # a bug: answer 500 and let the server log it
            self._error(500, f"internal error: {type(exc).__name__}: {exc}")
            raise

    def _answer_error(self, status: int, message: str, details: dict | None = None) -> None:
        try:
            self._error(status, message, details)
        except GONE:
            self.close_connection = True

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
        t = _parse_number(q, "t", None, -MAX_TIME, MAX_TIME) if q.get("t") != [""] else None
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
        unknown = set(body) - {"to", "path", "overwrite"}
        if unknown:
            raise RequestError(400, f"unknown save option(s): {', '.join(sorted(unknown))}")
        overwrite = body.get("overwrite", False)
        if not isinstance(overwrite, bool):
            raise RequestError(400, "'overwrite' must be true or false")
        s = self.server.session
        target = s.save(body.get("to"), body.get("path"), overwrite=overwrite)
        self._json(200, {"written": s._rel(target), "to": body.get("to") or s.edit})

    def _keyframe(self):
        body = self._body()
        if not isinstance(body, dict) or set(body) != {"time"}:
            raise RequestError(400, "keyframe takes a JSON object {\"time\": number}")
        s = self.server.session
        t = s.keyframe(body["time"])
        self._json(200, {"time": t, "keyframes": sorted(s.keyframes)})


class PoserServer(ThreadingHTTPServer):
    """
    A ThreadingHTTPServer on 127.0.0.1 carrying one PoserSession.

    Attributes
    ----------
    token : str
      The random first path segment every request needs (``url`` has it).
    """

    daemon_threads = True
    allow_reuse_address = True
    request_queue_size = 64  # the listen backlog: a burst of connections is answered (served, or 503), not lost

    def __init__(self, session: PoserSession, port: int = 8000, log: Callable[[str], None] | None = None):
        self.session = session
        self.log = log
        self.routes_any = {p: True for paths in ROUTES.values() for p in paths}
        self.token = secrets.token_urlsafe(18)
        self.policy = _page_policy(PAGE.read_bytes())
        self.slots = threading.BoundedSemaphore(MAX_CONNECTIONS)
        super().__init__((HOST, int(port)), PoserHandler)

    @property
    def url(self) -> str:
        return f"http://{HOST}:{self.server_address[1]}/{self.token}/"

    def process_request(self, request, client_address):
        if not self.slots.acquire(blocking=False):  # full: say so and close, without a thread
            try:
                request.sendall(_BUSY)
            except OSError:
                pass
            self.shutdown_request(request)
            return
        try:
            super().process_request(request, client_address)
        except Exception:  # the thread did not start (it gives the slot back once it has)
            self.slots.release()
            raise
        # (not on Ctrl-C: a signal while Thread.start waits for the new thread to run comes after the thread
        # started, which then answers and gives the slot back itself; giving it back here too raised
        # ValueError, which the server logged and served on, the KeyboardInterrupt lost)

    def process_request_thread(self, request, client_address):
        try:
            super().process_request_thread(request, client_address)
        finally:
            self.slots.release()

    def handle_error(self, request, client_address):
        import sys

        if isinstance(sys.exc_info()[1], GONE):  # a client that went away mid-answer: routine
            return
        super().handle_error(request, client_address)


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
