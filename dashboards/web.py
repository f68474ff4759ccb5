"""A small local web server on the standard library: static files, JSON, server-sent events.

Every dashboard page (live dashboard, 3D view, replay) is served by one ``WebServer`` on
127.0.0.1. Live updates travel as server-sent events: each client has its own stream
thread that sends only the newest state (``LatestValue``) or the coalesced pending
commands (``CommandHub``), so a slow browser loses intermediate frames and never makes
anything upstream wait.
"""

from __future__ import annotations

import json
import logging
import mimetypes
import threading
import time
from collections import OrderedDict
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any, Callable
from urllib.parse import parse_qs, urlsplit

import meshcat

log = logging.getLogger(__name__)

STATIC_DIR = Path(__file__).with_name("static")
MESHCAT_DIST = Path(meshcat.__file__).parent / "viewer" / "dist"
SSE_KEEPALIVE_S = 10.0

Handler = Callable[["Request"], Any]


class HttpError(Exception):
    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message


class Request:
    def __init__(self, handler: BaseHTTPRequestHandler, path: str, query: dict[str, list[str]],
                 body: bytes) -> None:
        self.handler = handler
        self.path = path
        self.query = query
        self.body = body

    def arg(self, name: str, default: str | None = None) -> str | None:
        values = self.query.get(name)
        return values[0] if values else default

    def int_arg(self, name: str, default: int) -> int:
        value = self.arg(name)
        if value is None:
            return default
        try:
            return int(value)
        except ValueError:
            raise HttpError(HTTPStatus.BAD_REQUEST, f"{name}: {value!r} is not an integer") from None

    def json(self) -> Any:
        try:
            return json.loads(self.body or b"null")
        except json.JSONDecodeError as error:
            raise HttpError(HTTPStatus.BAD_REQUEST, f"body is not JSON: {error}") from None


def fps_arg(request: Request, limit: float) -> float:
    """``/scene?fps=N``: a browser may ask for fewer redraws (never more than ``limit``)."""
    try:
        return min(limit, max(0.5, float(request.arg("fps", limit))))
    except ValueError:
        return limit


def json_call(function: Callable[[Any], Any], request: Request) -> Any:
    """``function(request's JSON body)``; a ValueError it raises is the client's error (400)."""
    try:
        return function(request.json())
    except ValueError as error:
        raise HttpError(HTTPStatus.BAD_REQUEST, str(error)) from None


class EventStream:
    """What a route returns to stream server-sent events: ``source(send)`` runs until the
    client goes away (``send`` raises ``OSError``) or the server stops."""

    def __init__(self, source: Callable[[Callable[[str, str], None], threading.Event], None]) -> None:
        self.source = source


class WebServer:
    def __init__(self, port: int = 0, host: str = "127.0.0.1") -> None:
        self.routes: dict[tuple[str, str], Handler] = {}
        self.static_roots: dict[str, Path] = {"/static/": STATIC_DIR, "/meshcat/": MESHCAT_DIST}
        self.stopping = threading.Event()
        server = self

        class _Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def log_message(self, fmt: str, *args: Any) -> None:  # quiet: no line per request
                log.debug("%s " + fmt, self.address_string(), *args)

            def do_GET(self) -> None:
                server._dispatch(self, "GET")

            def do_POST(self) -> None:
                server._dispatch(self, "POST")

        self.httpd = ThreadingHTTPServer((host, port), _Handler)
        self.httpd.daemon_threads = True
        self.host, self.port = self.httpd.server_address[:2]
        self._thread: threading.Thread | None = None
        self.route("GET", "/favicon.ico", lambda _request: (STATIC_DIR / "favicon.svg", None))

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/"

    def route(self, method: str, path: str, handler: Handler) -> None:
        self.routes[(method, path)] = handler

    def page(self, path: str, file_name: str) -> None:
        """Serve ``static/<file_name>`` at ``path``."""
        self.route("GET", path, lambda _request: (STATIC_DIR / file_name, None))

    def start(self) -> None:
        self._thread = threading.Thread(target=self.httpd.serve_forever, kwargs={"poll_interval": 0.2},
                                        name="web", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self.stopping.set()
        if self._thread is not None:
            self.httpd.shutdown()
        self.httpd.server_close()

    # ------------------------------------------------------------------ dispatch
    def _dispatch(self, handler: BaseHTTPRequestHandler, method: str) -> None:
        split = urlsplit(handler.path)
        length = int(handler.headers.get("Content-Length") or 0)
        body = handler.rfile.read(length) if length else b""
        request = Request(handler, split.path, parse_qs(split.query), body)
        try:
            route = self.routes.get((method, split.path))
            if route is not None:
                result = route(request)
            elif method == "GET" and self._static_file(split.path) is not None:
                result = (self._static_file(split.path), None)
            else:
                raise HttpError(HTTPStatus.NOT_FOUND, f"no such page: {split.path}")
            if isinstance(result, EventStream):
                self._stream(handler, result)
            elif isinstance(result, tuple) and isinstance(result[0], Path):
                self._send_file(handler, result[0])
            else:
                self._send(handler, HTTPStatus.OK, "application/json",
                           json.dumps(result, allow_nan=False).encode())
        except HttpError as error:
            self._send(handler, error.status, "application/json",
                       json.dumps({"ok": False, "message": error.message}).encode())
        except (BrokenPipeError, ConnectionResetError):
            pass
        except Exception as error:  # a bad request must not take the server down
            log.exception("%s %s failed", method, split.path)
            try:
                self._send(handler, HTTPStatus.INTERNAL_SERVER_ERROR, "application/json",
                           json.dumps({"ok": False, "message": f"{type(error).__name__}: {error}"}).encode())
            except OSError:
                pass

    def _static_file(self, path: str) -> Path | None:
        for prefix, root in self.static_roots.items():
            if path.startswith(prefix):
                candidate = (root / path[len(prefix):]).resolve()
                if candidate.is_file() and root.resolve() in candidate.parents:
                    return candidate
        return None

    @staticmethod
    def _send(handler: BaseHTTPRequestHandler, status: int, content_type: str, body: bytes) -> None:
        handler.send_response(status)
        handler.send_header("Content-Type", content_type)
        handler.send_header("Content-Length", str(len(body)))
        handler.send_header("Cache-Control", "no-store")
        handler.end_headers()
        handler.wfile.write(body)

    def _send_file(self, handler: BaseHTTPRequestHandler, path: Path) -> None:
        kind = mimetypes.guess_type(path.name)[0] or "application/octet-stream"
        if kind.startswith("text/") or kind in ("application/javascript",):
            kind += "; charset=utf-8"
        self._send(handler, HTTPStatus.OK, kind, path.read_bytes())

    def _stream(self, handler: BaseHTTPRequestHandler, stream: EventStream) -> None:
        handler.send_response(HTTPStatus.OK)
        handler.send_header("Content-Type", "text/event-stream")
        handler.send_header("Cache-Control", "no-store")
        handler.send_header("Connection", "close")
        handler.end_headers()
        handler.close_connection = True
        out = handler.wfile

        def send(event: str, data: str) -> None:
            out.write(f"event: {event}\ndata: {data}\n\n".encode())
            out.flush()

        try:
            stream.source(send, self.stopping)
        except (BrokenPipeError, ConnectionResetError, OSError):
            pass


# --------------------------------------------------------------------------- live values
class LatestValue:
    """A value that only the newest version of matters; readers wait for a newer one."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._value: Any = None
        self._version = 0

    def set(self, value: Any) -> None:
        with self._cond:
            self._value = value
            self._version += 1
            self._cond.notify_all()

    def get(self) -> tuple[int, Any]:
        with self._cond:
            return self._version, self._value

    def wait_newer(self, version: int, timeout_s: float) -> tuple[int, Any]:
        with self._cond:
            self._cond.wait_for(lambda: self._version != version, timeout_s)
            return self._version, self._value

    def stream(self, event: str, max_rate_hz: float) -> EventStream:
        """Server-sent events of the newest value, at most ``max_rate_hz`` per second."""

        def source(send: Callable[[str, str], None], stopping: threading.Event) -> None:
            version, last_sent = 0, time.monotonic()
            while not stopping.is_set():
                new_version, value = self.wait_newer(version, SSE_KEEPALIVE_S)
                if new_version == version:
                    send("keepalive", "{}")
                    continue
                version = new_version
                send(event, value if isinstance(value, str) else json.dumps(value, allow_nan=False))
                pause = 1.0 / max_rate_hz - (time.monotonic() - last_sent)
                last_sent = time.monotonic()
                if pause > 0:
                    stopping.wait(pause)

        return EventStream(source)


class CommandHub:
    """The meshcat scene as commands keyed by (type, path, property).

    The hub keeps the newest command of every key (a new browser gets the whole scene)
    and, per connected browser, the keys changed since its last send, so a browser that
    lags behind gets the newest transforms only: memory stays bounded by the scene size.
    """

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._scene: OrderedDict[tuple, dict] = OrderedDict()
        self._clients: list[OrderedDict[tuple, dict]] = []
        self.frames = 0

    @staticmethod
    def key(command: dict) -> tuple:
        return command["type"], command.get("path"), command.get("property")

    def push(self, commands: list[dict]) -> None:
        if not commands:
            return
        with self._cond:
            for command in commands:
                key = self.key(command)
                if command["type"] == "delete":  # a new browser need not see what is gone
                    prefix = command["path"]
                    for old in [k for k in self._scene if k[1] and (k[1] == prefix or k[1].startswith(prefix + "/"))]:
                        del self._scene[old]
                else:
                    self._scene.pop(key, None)
                    self._scene[key] = command
                for pending in self._clients:
                    pending.pop(key, None)
                    pending[key] = command
            self.frames += 1
            self._cond.notify_all()

    def clients(self) -> int:
        with self._cond:
            return len(self._clients)

    def scene_paths(self) -> list[str]:
        with self._cond:
            return sorted({k[1] for k in self._scene if k[0] == "set_object"})

    def stream(self, max_rate_hz: float) -> EventStream:
        def source(send: Callable[[str, str], None], stopping: threading.Event) -> None:
            with self._cond:
                pending: OrderedDict[tuple, dict] = OrderedDict(self._scene)
                self._clients.append(pending)
            try:
                while not stopping.is_set():
                    with self._cond:
                        self._cond.wait_for(lambda: bool(pending) or stopping.is_set(), SSE_KEEPALIVE_S)
                        batch = list(pending.values())
                        pending.clear()
                    if batch:
                        send("commands", json.dumps(batch, allow_nan=False))
                    else:
                        send("keepalive", "{}")
                    stopping.wait(1.0 / max_rate_hz)
            finally:
                with self._cond:
                    self._clients.remove(pending)

        return EventStream(source)
