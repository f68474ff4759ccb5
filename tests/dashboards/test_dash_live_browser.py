"""Acceptance: the meshcat view and the dashboard of a running lockstep match, in a real
headless Chromium; the match is stepped from the test (match_runtime.scenario)."""

import json
import math
import time
import urllib.request

import pytest

from match_runtime.recorder import read_messages
from match_runtime.scenario import ScenarioMatch

pytestmark = [pytest.mark.browser, pytest.mark.scenario]

ROBOTS = {"1_1", "1_2", "2_1", "2_2"}
SCENE_ROBOTS_JS = "Object.keys(viewer.scene_tree.find(['meshcat', 'robots']).children).sort()"
BALL_JS = """(() => {
  const node = viewer.scene_tree.find(['meshcat', 'ball']);
  const mesh = node.children['<object>'];
  return mesh && mesh.object.type === 'Mesh' ? node.object.position.toArray() : null;
})()"""


def wait_text_change(page, selector, old, timeout_ms=15000):
    page.wait_for_function("([s, old]) => document.querySelector(s).textContent !== old",
                           arg=[selector, old], timeout=timeout_ms)
    return page.inner_text(selector)


@pytest.fixture
def match(tmp_path):
    started = ScenarioMatch(tmp_path / "match", "2v2", seed=5)
    yield started
    started.close()


def test_live_view_and_dashboard_of_a_lockstep_match(match, browser, serve, tmp_path):
    supervisor = match.supervisor
    connect = ["--config", str(supervisor.config_path), "--connect", supervisor.endpoint]
    if getattr(supervisor, "credentials", None) is not None:  # a secured match: the control identity
        connect += ["--credentials", str(supervisor.credentials.path("control"))]
    view_url = serve("view", *connect)
    dashboard_url = serve("dashboard", *connect)
    assert view_url.endswith("/view")
    match.set_game_state("playing")
    match.step(300)

    # ---- meshcat view: the ball and every robot are in the scene, at their true places
    view = browser.new_page()
    view.goto(view_url)
    view.wait_for_function(f"{SCENE_ROBOTS_JS}.length === {len(ROBOTS)}", timeout=20000)
    assert set(view.evaluate(SCENE_ROBOTS_JS)) == ROBOTS
    for name in ROBOTS:
        parts = view.evaluate(f"Object.keys(viewer.scene_tree.find(['meshcat','robots','{name}','body']).children)")
        assert {"torso", "head", "number", "foot_l", "foot_r"} <= set(parts)
        for toggle in ("belief_pose", "belief_ball"):  # per-robot toggles in meshcat's controls
            view.evaluate(f"viewer.scene_tree.find(['meshcat','robots','{name}','{toggle}']).object.type")
    truth = match.truth()
    ball = truth.ball_field_mm
    view.wait_for_function(
        f"(() => {{ const p = {BALL_JS}; return p && Math.abs(p[0] - {ball.x / 1000}) < 0.02 "
        f"&& Math.abs(p[1] - {ball.y / 1000}) < 0.02; }})()", timeout=15000)
    robot = next(r for r in truth.robots if (r.team, r.player) == (1, 2))
    position = view.evaluate("viewer.scene_tree.find(['meshcat','robots','1_2','body']).object.position.toArray()")
    assert math.hypot(position[0] - robot.pose_field.x_mm / 1000, position[1] - robot.pose_field.y_mm / 1000) < 0.02
    view.screenshot(path=str(tmp_path / "meshcat_view.png"))

    # ---- belief layers: meshcat's visibility toggle of a layer reaches the view process
    layers_url = view_url.rsplit("/", 1)[0] + "/api/layers"
    assert json.load(urllib.request.urlopen(layers_url))["tracked_robots"] is False
    view.evaluate("viewer.scene_tree.find(['meshcat', 'tracked_robots']).object.visible = true")
    deadline = time.monotonic() + 10
    while not json.load(urllib.request.urlopen(layers_url))["tracked_robots"] and time.monotonic() < deadline:
        time.sleep(0.1)
    assert json.load(urllib.request.urlopen(layers_url))["tracked_robots"] is True

    # ---- dashboard: score and clock update as the match runs
    dash = browser.new_page()
    dash.goto(dashboard_url)
    dash.wait_for_function("window.framesReceived > 0 && document.querySelector('#clock').textContent.includes(':')",
                           timeout=20000)
    assert dash.inner_text("#game-state") == "playing"
    assert dash.locator("#robots tbody tr").count() == 4
    clock, sim = dash.inner_text("#clock"), dash.inner_text("#sim-time")
    assert (dash.inner_text("#score-1"), dash.inner_text("#score-2")) == ("0", "0")
    match.step(200)
    assert wait_text_change(dash, "#sim-time", sim) != sim
    assert wait_text_change(dash, "#clock", clock) != clock
    match.place_ball(4350.0, 0.0, 1500.0, 0.0)  # into the goal team 1 attacks
    match.run_until(lambda state: state.score[0] == 1, timeout_sim_s=5, check_every_ticks=5)
    dash.wait_for_function("document.querySelector('#score-1').textContent === '1'", timeout=15000)
    assert dash.inner_text("#score-2") == "0"
    dash.screenshot(path=str(tmp_path / "dashboard_goal.png"), full_page=True)

    # ---- penalize and unpenalize (enabled once the world takes game-controller commands)
    if dash.is_enabled("#penalize"):
        dash.select_option("#teleport-robot", "1.2")
        dash.select_option("#penalty-value", "player_pushing")
        dash.click("#penalize")
        dash.wait_for_function("document.querySelector('#control-log').textContent.includes('Penalize')",
                               timeout=15000)
        match.step(50)
        cell = "#robots tbody tr[data-robot='1.2'] td[data-field=penalty]"
        dash.wait_for_function(f"document.querySelector(\"{cell}\").textContent.includes('player_pushing')",
                               timeout=15000)
        dash.click("#unpenalize")
        match.step(50)
        dash.wait_for_function(f"document.querySelector(\"{cell}\").textContent === 'none'", timeout=15000)

    # ---- inject loss from the dashboard: its effect shows in the match
    match.step(300)  # team messages flow before
    dash.fill("#loss-value", "1")
    dash.click("#inject-loss")
    dash.wait_for_function("document.querySelector('#control-log').textContent.includes('SetChannel')",
                           timeout=15000)
    assert dash.inner_text("#control-log").startswith("ok")
    click_tick = match.truth().tick
    match.step(400)
    dash.wait_for_function(
        "[...document.querySelectorAll('#links tbody td[data-field=world-lost], #links tbody td[data-field=observed]')]"
        ".some(td => /[1-9]/.test(td.textContent.split('/').pop()))", timeout=20000)
    dash.screenshot(path=str(tmp_path / "dashboard_loss.png"), full_page=True)
    summary = match.finish()

    lost = sum(team.get("lost", 0) for team in summary["teamcomm"].values())
    assert lost > 0, summary["teamcomm"]
    log = supervisor.config.log_path
    requests = [d for _topic, _t, d in read_messages(log, "world/control") if d.get("type") == "SetChannel"]
    assert requests and requests[-1]["loss"] == 1.0
    deliveries = [(t, message) for _topic, t, d in read_messages(log, "/sensors") for message in d["team_messages"]]
    before = [1 for t, (_team, _player, sent_ms, _arrival, _payload) in deliveries if sent_ms < click_tick * 10]
    after = [1 for t, (_team, _player, sent_ms, _arrival, _payload) in deliveries if sent_ms > (click_tick + 5) * 10]
    assert before and not after  # delivered before the click, none sent after it
    for name in ("meshcat_view.png", "dashboard_goal.png", "dashboard_loss.png"):
        assert (tmp_path / name).stat().st_size > 10_000
