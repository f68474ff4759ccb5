"""``spl view``: the meshcat live 3D view of a running match.

The page runs meshcat's viewer (three.js with meshcat's scene tree and visibility
toggles) and gets its commands from this process over server-sent events
(``dashboards.scene3d`` builds them, ``dashboards.dashboard`` serves them). It keeps only
the newest data and redraws at most ``dashboards.dashboard.VIEW_FPS`` times a second, so it never slows the
match: frames are dropped, nothing blocks. It exits when the match finishes.
"""

from __future__ import annotations

from pathlib import Path

import zenoh

from dashboards.dashboard import serve_live
from match_runtime.config import MatchConfig


def run_view(session: zenoh.Session, config: MatchConfig, url_file: Path | None = None, port: int = 0,
             detail: str = "light") -> int:
    """Prints the view's URL (``http://127.0.0.1:PORT/view``) as its first line of output.

    ``detail="light"`` (default) reads no per-tick key (see ``LiveObserver``); ``"full"``
    adds head yaw (camera frustums), observed team-message links and jersey colours at
    the cost of receiving every robot answer and sensor frame."""
    return serve_live(session, config, port=port, start_page="view", url_file=url_file, detail=detail)
