"""``spl dashboard`` and ``spl view``: the live web dashboard and the meshcat 3D view.

One process serves both on 127.0.0.1 (``spl view`` opens on the 3D page, ``spl
dashboard`` on the dashboard, the other page is one link away):

* ``/``, ``/view``      the dashboard page / the meshcat 3D page
* ``/events``           server-sent events: the newest frame (``dashboards.model`` form),
                        at most ``DASHBOARD_HZ`` a second
* ``/scene``            server-sent events: meshcat commands (only what changed)
* ``/api/state``        the newest frame as JSON
* ``/api/meta``         match id, robots, which control requests the world accepts
* ``/api/control``      POST ``{"type": "SetChannel", "loss": 0.5}`` and the like: sent to
                        the world's control queryable, the world's reply comes back
* ``/api/layers``       GET the 3D belief layers that are on; POST ``{"hypotheses": false}``
                        (the 3D page reports its visibility toggles)

A pump thread builds a frame at most ``VIEW_FPS`` times a second from the newest data
(``LiveObserver``); nothing the pages do reaches back into the match except the
control requests a user sends.
"""

from __future__ import annotations

import json
import logging
import signal
import threading
import time
from pathlib import Path
from typing import Any

import msgspec
import zenoh

from dashboards import model
from dashboards.live import CONTROL_TYPES, LiveObserver
from dashboards.scene3d import Scene3D
from dashboards.web import CommandHub, HttpError, LatestValue, Request, WebServer, fps_arg, json_call
from match_runtime import codec
from match_runtime import messages as m
from match_runtime.config import MOTION_TICK_MS, MatchConfig
from match_runtime.keys import KeySpace
from match_runtime.transport import query

log = logging.getLogger(__name__)

VIEW_FPS = 10.0  # 3D redraws per second while a browser shows the scene
IDLE_FPS = 2.0  # ... and while none does (the scene stays current for the next one)
DASHBOARD_HZ = 4.0  # dashboard updates per second
BELIEF_LAYERS_HZ = 5.0  # 3D belief layers (hypotheses, ellipses, team balls, tracked robots) per second
STEP_WALL_S_PER_TICK = 0.2
PENALIZE_TYPES = (("GcPenalize", "GcUnpenalize"), ("Penalize", "Unpenalize"), ("PenalizeRobot", "UnpenalizeRobot"))


def penalize_controls() -> dict | None:
    """The world's penalize / unpenalize requests, once the control union has them."""
    for penalize, unpenalize in PENALIZE_TYPES:
        if penalize in CONTROL_TYPES:
            try:
                from game_controller.profile import PENALTY_NAMES as names
            except ImportError:
                from game_controller.wire import Penalty

                names = [p.name.lower() for p in Penalty if p.name not in ("NONE", "SUBSTITUTE")]
            return {"penalize": penalize, "unpenalize": unpenalize if unpenalize in CONTROL_TYPES else None,
                    "penalties": list(names)}
    return None


class LiveServer:
    def __init__(self, session: zenoh.Session, config: MatchConfig, port: int = 0, *,
                 start_page: str = "dashboard", poll_world: bool = True, detail: str | None = None) -> None:
        self.session = session
        self.config = config
        self.keys = KeySpace(config.match_id)
        detail = detail or ("full" if start_page == "dashboard" else "light")
        self.observer = LiveObserver(session, config, poll_world=poll_world, detail=detail)
        self.hub = CommandHub()
        self.scene = Scene3D(self.hub, belief_interval_s=1.0 / BELIEF_LAYERS_HZ)
        self.state = LatestValue()
        self.stop_event = threading.Event()
        self.channel_set_here: dict | None = None
        self.control_log: list[dict] = []
        self.frames_built = 0
        self.web = WebServer(port)
        web = self.web
        web.page("/", "dashboard.html" if start_page == "dashboard" else "view.html")
        web.page("/dashboard", "dashboard.html")
        web.page("/view", "view.html")
        web.route("GET", "/events", lambda _r: self.state.stream("frame", DASHBOARD_HZ))
        web.route("GET", "/scene", lambda r: self.hub.stream(fps_arg(r, VIEW_FPS)))
        web.route("GET", "/api/state", lambda _r: self._frame())
        web.route("GET", "/api/meta", lambda _r: self.meta())
        web.route("POST", "/api/control", self._control)
        web.route("GET", "/api/layers", lambda _r: dict(self.scene.layers))
        web.route("POST", "/api/layers", lambda r: json_call(self.scene.set_layers, r))
        self.start_page = start_page

    @property
    def url(self) -> str:
        return self.web.url + ("" if self.start_page in ("dashboard", "view") else self.start_page)

    def meta(self) -> dict:
        return {
            "kind": "live", "match_id": self.config.match_id, "mode": self.config.mode,
            "players": list(self.config.players), "robots": self.observer.robot_names(),
            "tick_ms": MOTION_TICK_MS, "field": model.field_meta(),
            "controls": sorted(CONTROL_TYPES),
            "penalize": penalize_controls(),
        }

    def _frame(self) -> dict:
        frame = self.observer.frame()
        frame["channel_set_here"] = self.channel_set_here
        frame["control_log"] = self.control_log[-8:]
        frame["viewers"] = self.hub.clients()
        return frame

    # ------------------------------------------------------------------ controls
    def control(self, body: Any) -> dict:
        if not isinstance(body, dict) or body.get("type") not in CONTROL_TYPES:
            raise HttpError(400, f"unknown control request; known: {', '.join(sorted(CONTROL_TYPES))}")
        try:
            request = msgspec.convert(body, m.ControlRequest)
        except msgspec.ValidationError as error:
            raise HttpError(400, f"{body.get('type')}: {error}") from None
        timeout = 10.0 + (request.ticks * STEP_WALL_S_PER_TICK if isinstance(request, m.Step) else 0.0)
        try:
            reply = codec.CONTROL_REPLY.decode(
                query(self.session, self.keys.world_control, codec.CONTROL_REQUEST.encode(request), timeout))
        except (TimeoutError, RuntimeError, codec.DecodeError) as error:
            result = {"ok": False, "message": f"no reply from the world: {error}", "tick": None}
        else:
            result = {"ok": reply.ok, "message": reply.message, "tick": reply.tick}
        result["request"] = msgspec.to_builtins(request)
        if isinstance(request, m.SetChannel) and result["ok"]:
            previous = self.channel_set_here or {"loss": None, "delay_ms": None}
            self.channel_set_here = {
                "loss": request.loss if request.loss is not None else previous["loss"],
                "delay_ms": request.delay_ms if request.delay_ms is not None else previous["delay_ms"],
                "tick": result["tick"]}
        self.control_log.append(result)
        del self.control_log[:-50]
        return result

    def _control(self, request: Request) -> dict:
        return self.control(request.json())

    # ------------------------------------------------------------------ pump
    def pump_once(self) -> None:
        frame = self._frame()
        self.scene.update(frame)
        self.state.set(json.dumps(frame, allow_nan=False, default=str))
        self.frames_built += 1

    def run(self) -> None:
        """Redraw from the newest data until ``stop``: never faster than the rates above."""
        shown_tick, last_dashboard = None, 0.0
        while not self.stop_event.is_set():
            started = time.monotonic()
            tick = self.observer.tick()
            due_dashboard = started - last_dashboard >= 1.0 / DASHBOARD_HZ
            if tick != shown_tick or due_dashboard:
                self.pump_once()
                shown_tick, last_dashboard = tick, started
            status = self.observer.status
            if self.start_page == "view" and status is not None and status.finished:
                self.pump_once()
                break
            rate = VIEW_FPS if self.hub.clients() else IDLE_FPS
            self.observer.poll_hz = max(rate, 1.0 / 0.5)
            self.stop_event.wait(max(0.0, 1.0 / rate - (time.monotonic() - started)))

    def start(self) -> None:
        self.web.start()

    def stop(self) -> None:
        self.stop_event.set()

    def close(self) -> None:
        self.observer.close()
        self.web.stop()


def serve_live(session: zenoh.Session, config: MatchConfig, *, port: int = 0, start_page: str = "dashboard",
               url_file: Path | None = None, detail: str | None = None) -> int:
    """Serve until Ctrl-C / SIGTERM (``spl view``: also until the match finishes)."""
    server = LiveServer(session, config, port, start_page=start_page, detail=detail)
    server.start()
    url = server.url if start_page == "dashboard" else server.web.url + "view"
    if url_file is not None:
        url_file.write_text(url + "\n")
    print(url, flush=True)
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: server.stop())
    try:
        server.run()
    finally:
        server.close()
    time.sleep(0.05)
    return 0
