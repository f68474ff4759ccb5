"""Fixtures of the dashboard tests: a real headless Chromium (Debian's, driven by
playwright) and the dashboards' command-line servers as subprocesses.

Browser tests carry ``@pytest.mark.browser`` and are skipped, with the reason, when
``/usr/bin/chromium`` or the ``playwright`` package is missing. Install them with::

    apt-get install -y chromium chromium-driver
    .venv/bin/pip install playwright        # no `playwright install`: Debian's chromium is used
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import threading
from pathlib import Path

import pytest

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-quic",
                 "--no-first-run", "--disable-component-update", "--disable-sync"]
URL_LINE = re.compile(r"^http://127\.0\.0\.1:\d+/\S*$")
REPO = Path(__file__).resolve().parents[2]


def browser_missing() -> str | None:
    if not os.path.exists(CHROMIUM):
        return f"{CHROMIUM} is missing (apt-get install -y chromium chromium-driver)"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "the playwright package is missing (pip install playwright; Debian's chromium is used)"
    return None


def pytest_configure(config) -> None:
    config.addinivalue_line("markers", "browser: drives a real headless Chromium (skipped without "
                                       "/usr/bin/chromium or the playwright package)")


def pytest_collection_modifyitems(config, items) -> None:
    reason = browser_missing()
    if reason is None:
        return
    for item in items:
        if "browser" in item.keywords:
            item.add_marker(pytest.mark.skip(reason=reason))


@pytest.fixture
def browser(tmp_path):
    """A fresh headless Chromium profile (playwright persistent context)."""
    reason = browser_missing()
    if reason:
        pytest.skip(reason)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        context = playwright.chromium.launch_persistent_context(
            str(tmp_path / "chromium-profile"), executable_path=CHROMIUM, headless=True,
            args=CHROMIUM_ARGS, viewport={"width": 1600, "height": 1000})
        try:
            yield context
        finally:
            context.close()


def read_first_line(proc: subprocess.Popen, timeout_s: float) -> str:
    line: list[str] = []
    reader = threading.Thread(target=lambda: line.append(proc.stdout.readline()), daemon=True)
    reader.start()
    reader.join(timeout_s)
    if not line:
        raise TimeoutError(f"no output line within {timeout_s} s")
    return line[0].strip()


@pytest.fixture
def serve(tmp_path):
    """``serve("replay", LOG)`` starts ``python -m dashboards.cli replay LOG --port 0`` (no
    ``--port 0`` when the arguments have a port) and returns the URL it printed on its
    first line of output (checked)."""
    started: list[subprocess.Popen] = []

    def start(*args: str, timeout_s: float = 60.0) -> str:
        log = open(tmp_path / f"{args[0]}{len(started)}.log", "w")
        port = [] if "--port" in args else ["--port", "0"]
        proc = subprocess.Popen([sys.executable, "-m", "dashboards.cli", *args, *port],
                                stdout=subprocess.PIPE, stderr=log, text=True, cwd=REPO)
        started.append(proc)
        url = read_first_line(proc, timeout_s)
        assert URL_LINE.match(url), f"first line is not the URL: {url!r}"
        return url

    yield start
    for proc in started:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
