"""``fleet gcs serve``: the live map, one web page and its feed, served from this machine.

Routes: ``/`` and ``/static/*`` (the page, its script and style, shipped in ``fleet/gcs/web``:
nothing is fetched from elsewhere), ``/api/layout`` (field, zones, partitions, lanes),
``/api/feed`` (Server-Sent Events: one JSON frame for the whole fleet, ``FEED_HZ`` a second) and
``/api/command`` (POST ``{"verb", "uavs"}``: the operator's buttons, answered with each drone's
acknowledgement).  On a loopback address nothing more is asked; on any other address every
request must carry the operator token (``?token=`` or the ``X-Fleet-Token`` header), since the
buttons command the fleet.  One producer thread builds each frame once for every browser.
"""

from __future__ import annotations

import hmac
import ipaddress
import json
import threading
import time
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from typing import Any, Callable
from urllib.parse import parse_qs, urlparse

from fleet import log
from fleet.gcs.picture import Picture

_log = log.get("fleet.gcs.serve")

FEED_HZ = 10.0
STATIC = {"index.html": "text/html; charset=utf-8", "map.js": "text/javascript; charset=utf-8",
          "map.css": "text/css; charset=utf-8"}
Commander = Callable[[str, list[int] | None], dict[str, Any]]


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class Feed:
    """The latest frame, built by one thread; browsers wait on it (``wait_next``)."""

    def __init__(self, snapshot: Callable[[], dict[str, Any]], picture: Picture,
                 lock: threading.Lock) -> None:
        self._snapshot, self._picture, self._lock = snapshot, picture, lock
        self._cond = threading.Condition()
        self.frame: bytes = b"{}"
        self.seq = 0

    def build_once(self) -> None:
        snap = self._snapshot()
        with self._lock:
            frame = self._picture.frame(snap, time.monotonic())
        data = json.dumps(frame, separators=(",", ":")).encode()
        with self._cond:
            self.frame, self.seq = data, self.seq + 1
            self._cond.notify_all()

    def run(self, stop: threading.Event) -> None:
        period = 1.0 / FEED_HZ
        while not stop.wait(period):
            self.build_once()

    def wait_next(self, after: int, timeout_s: float) -> tuple[int, bytes]:
        with self._cond:
            self._cond.wait_for(lambda: self.seq > after, timeout=timeout_s)
            return self.seq, self.frame


def make_handler(feed: Feed, layout: dict[str, Any], commander: Commander | None,
                 token: str | None, stop: threading.Event):
    layout_json = json.dumps(layout).encode()

    class Handler(BaseHTTPRequestHandler):
        server_version = "fleet-gcs"
        protocol_version = "HTTP/1.1"

        def log_message(self, fmt: str, *args: Any) -> None:  # our logger, not stderr
            _log.debug("%s %s", self.address_string(), fmt % args)

        def _authorised(self, query: dict[str, list[str]]) -> bool:
            if token is None:
                return True
            given = self.headers.get("X-Fleet-Token") or (query.get("token") or [""])[0]
            return hmac.compare_digest(given.encode(), token.encode())

        def _send(self, status: HTTPStatus, body: bytes, ctype: str) -> None:
            self.send_response(status)
            self.send_header("Content-Type", ctype)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.send_header("Content-Security-Policy",
                             "default-src 'self'; img-src 'self' data:; connect-src 'self'")
            self.end_headers()
            self.wfile.write(body)

        def _json(self, status: HTTPStatus, obj: Any) -> None:
            self._send(status, json.dumps(obj).encode(), "application/json")

        def do_GET(self) -> None:  # noqa: N802 (http.server's name)
            url = urlparse(self.path)
            query = parse_qs(url.query)
            if not self._authorised(query):
                return self._json(HTTPStatus.UNAUTHORIZED, {"error": "operator token required"})
            path = url.path
            if path in ("/", "/index.html"):
                path = "/static/index.html"
            if path.startswith("/static/") and path[len("/static/"):] in STATIC:
                name = path[len("/static/"):]
                body = resources.files("fleet.gcs.web").joinpath(name).read_bytes()
                return self._send(HTTPStatus.OK, body, STATIC[name])
            if path == "/api/layout":
                return self._send(HTTPStatus.OK, layout_json, "application/json")
            if path == "/api/feed":
                return self._stream()
            if path == "/favicon.ico":
                return self._send(HTTPStatus.NO_CONTENT, b"", "image/x-icon")
            return self._json(HTTPStatus.NOT_FOUND, {"error": f"no such page: {url.path}"})

        def _stream(self) -> None:
            self.send_response(HTTPStatus.OK)
            self.send_header("Content-Type", "text/event-stream")
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            seq = 0
            try:
                while not stop.is_set():
                    seq, frame = feed.wait_next(seq, timeout_s=1.0)
                    self.wfile.write(b"data: " + frame + b"\n\n")
                    self.wfile.flush()
            except (BrokenPipeError, ConnectionResetError):
                return  # the browser went away

        def do_POST(self) -> None:  # noqa: N802
            url = urlparse(self.path)
            if not self._authorised(parse_qs(url.query)):
                return self._json(HTTPStatus.UNAUTHORIZED, {"error": "operator token required"})
            if url.path != "/api/command":
                return self._json(HTTPStatus.NOT_FOUND, {"error": f"no such endpoint: {url.path}"})
            try:
                n = int(self.headers.get("Content-Length", "0"))
                body = json.loads(self.rfile.read(min(n, 4096)) or b"{}")
                verb = str(body["verb"])
                uavs = body.get("uavs")
                uavs = None if uavs in (None, "all") else [int(u) for u in uavs]
            except (KeyError, TypeError, ValueError) as exc:
                return self._json(HTTPStatus.BAD_REQUEST, {"error": f"bad command request: {exc}"})
            if commander is None:
                return self._json(HTTPStatus.SERVICE_UNAVAILABLE,
                                  {"error": "this ground station sends no commands"})
            try:
                result = commander(verb, uavs)
            except ValueError as exc:
                return self._json(HTTPStatus.BAD_REQUEST, {"error": str(exc)})
            return self._json(HTTPStatus.OK, result)

    return Handler


class MapServer:
    """The HTTP server and the feed's producer thread; ``close()`` stops both."""

    def __init__(self, host: str, port: int, feed: Feed, layout: dict[str, Any],
                 commander: Commander | None, token: str | None) -> None:
        if not is_loopback(host) and not token:
            raise ValueError(f"serving on {host} (not loopback) needs an operator token "
                             "(--token or FLEET_GCS_TOKEN): the map's buttons command the fleet")
        self.stop = threading.Event()
        self.feed = feed
        self.httpd = ThreadingHTTPServer((host, port),
                                         make_handler(feed, layout, commander, token, self.stop))
        self.httpd.daemon_threads = True
        self.host, self.port = self.httpd.server_address[:2]
        self.failed: BaseException | None = None
        self._threads = [self._guarded("gcs-map-feed", lambda: feed.run(self.stop)),
                         self._guarded("gcs-map-http", self.httpd.serve_forever)]

    def _guarded(self, name: str, target: Callable[[], None]) -> threading.Thread:
        def run() -> None:
            try:
                target()
            except BaseException as exc:  # a dead thread stops the server, named
                _log.critical("thread %s died: %r", name, exc, exc_info=True)
                self.failed = exc
                self.stop.set()

        return threading.Thread(target=run, name=name, daemon=True)

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/"

    def start(self) -> "MapServer":
        self.feed.build_once()
        for t in self._threads:
            t.start()
        return self

    def close(self) -> None:
        self.stop.set()
        self.httpd.shutdown()
        self.httpd.server_close()
        for t in self._threads:
            t.join(timeout=5)
