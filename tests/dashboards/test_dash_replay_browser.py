"""Acceptance: the replay page in a real headless Chromium shows, after stepping, exactly
the logged poses and option paths of that frame, for every robot at one sim time."""

import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from replay_logs import behaviour_at, write_behaviour_log  # noqa: E402

from match_runtime.launcher import spl_command  # noqa: E402
from match_runtime.recorder import read_messages  # noqa: E402

pytestmark = pytest.mark.browser

ROWS_JS = """[...document.querySelectorAll('#robots-body tr')].map(row => [
  row.dataset.robot,
  (row.querySelector('[data-field=truth] span') || {dataset: {}}).dataset.pose || null,
  (row.querySelector('[data-field=belief] span') || {dataset: {}}).dataset.pose || null,
  row.querySelector('[data-field=option-path]').textContent])"""


@pytest.fixture(scope="module")
def match_log(tmp_path_factory):
    """A real 2v2 lockstep match of 3 sim seconds, recorded by the world."""
    folder = tmp_path_factory.mktemp("replay_match")
    log = folder / "match.mcap"
    done = subprocess.run(spl_command() + ["match", "--players", "2v2", "--duration", "3", "--mode", "lockstep",
                                           "--headless", "--seed", "4", "--log", str(log),
                                           "--run-dir", str(folder / "run")],
                          capture_output=True, text=True, timeout=300, cwd=folder)
    assert done.returncode == 0, done.stdout + done.stderr
    return log


def expected_frame(log: Path, index: int) -> tuple[int, dict[str, list], dict[str, list | None],
                                                  dict[str, str]]:
    """What frame ``index`` must show: the index-th ground truth and, per robot, the
    beliefs of its newest answer logged at or before that sim time and the option path of
    the behaviour log in them (the body's options, then the head's)."""
    truths = read_messages(log, "world/ground_truth")
    _topic, time_ms, truth = truths[index]
    poses = {f"{team}.{player}": pose for team, player, pose, *_ in truth["robots"]}
    beliefs: dict[str, list | None] = {name: None for name in poses}
    options: dict[str, str] = {name: "absent" for name in poses}
    for topic, t, answer in read_messages(log, "/answer"):
        if topic.startswith("robot/") and t <= time_ms and answer["beliefs"] is not None:
            name = f"{answer['team']}.{answer['player']}"
            beliefs[name] = answer["beliefs"]["pose_field"]
            logged = answer["beliefs"]["behaviour"]["options"]
            options[name] = " > ".join(option["name"] for option in logged)
    return time_ms, poses, beliefs, options


def shown_rows(page) -> dict[str, tuple]:
    return {name: (truth, belief, option) for name, truth, belief, option in page.evaluate(ROWS_JS)}


def as_floats(text: str | None) -> list[float] | None:
    return None if text is None else [float(v) for v in text.split(",")]


def open_replay(browser, url):
    page = browser.new_page()
    page.goto(url)
    page.wait_for_function("window.replayReady === true", timeout=30000)
    return page


def step(page, times: int, expected_index: int) -> None:
    for _ in range(times):
        page.click("#step")
    page.wait_for_function(f"window.renderedFrame === {expected_index}", timeout=15000)
    assert page.inner_text("#frame-index") == str(expected_index)


def test_replay_of_a_match_log_steps_ten_frames(match_log, browser, serve, tmp_path):
    url = serve("replay", str(match_log), "--meshcat")
    page = open_replay(browser, url)
    for start, jump in ((0, None), (150, "#150")):
        if jump:
            page.fill("#jump", jump)
            page.click("#jump-go")
            page.wait_for_function(f"window.renderedFrame === {start}", timeout=15000)
        step(page, 10, start + 10)
        time_ms, poses, beliefs, options = expected_frame(match_log, start + 10)
        assert page.inner_text("#frame-time") == f"{time_ms / 1000:.2f} s"
        rows = shown_rows(page)
        assert set(rows) == set(poses) == {"1.1", "1.2", "2.1", "2.2"}
        for name, (truth, belief, option) in rows.items():
            assert as_floats(truth) == poses[name], name
            assert as_floats(belief) == beliefs[name], name
            assert option == options[name], name  # every robot's path at this sim time
            assert option.startswith("play_soccer > ") and option.endswith(" > head_control")
    page.screenshot(path=str(tmp_path / "replay.png"), full_page=True)
    # the 3D view follows the replay: its ball is where frame 160's ground truth has it
    ball = read_messages(match_log, "world/ground_truth")[160][2]["ball_field_mm"]
    view = page.frame_locator("#view3d")
    assert view is not None
    frame3d = next(f for f in page.frames if f.url.endswith("/view"))
    frame3d.wait_for_function(
        f"""(() => {{ const n = viewer.scene_tree.find(['meshcat','ball']); const p = n.object.position;
        return Math.abs(p.x - {ball[0] / 1000}) < 1e-3 && Math.abs(p.y - {ball[1] / 1000}) < 1e-3; }})()""",
        timeout=15000)
    # rewind and step back
    page.click("#rewind")
    page.wait_for_function("window.renderedFrame === 0", timeout=15000)
    page.click("#step")
    page.click("#step")
    page.click("#step-back")
    page.wait_for_function("window.renderedFrame === 1", timeout=15000)


def test_replay_shows_the_logged_option_path_and_symbols(browser, serve, tmp_path):
    log = write_behaviour_log(tmp_path / "behaviour.mcap")
    page = open_replay(browser, serve("replay", str(log)))
    step(page, 10, 10)
    rows = shown_rows(page)
    logged = behaviour_at(9)  # the newest behaviour message at or before frame 10 (tick 10)
    assert rows["1.1"][2] == " > ".join(o.name for o in logged.options)
    assert rows["2.1"][2] == "absent"
    tree = page.eval_on_selector_all("#option-tree [data-option]", "els => els.map(e => e.dataset.option)")
    assert tree == [o.name for o in logged.options]
    symbol = page.inner_text("#inputs [data-symbol='ball.distance']")
    assert float(symbol) == logged.inputs["ball.distance"]
    history = page.eval_on_selector_all("#history tbody tr", "rows => rows.map(r => r.dataset.frame)")
    assert history[0] == "10" and len(history) == 11  # frames 10 back to 0
    # the new beliefs of the newest answer (tick 9) in the robot table: hypotheses, team ball
    answers = {(d["team"], d["player"]): d["beliefs"] for _topic, t, d in read_messages(log, "/answer") if t == 90}
    cells = page.evaluate("""[...document.querySelectorAll('#robots-body tr')].map(row => [row.dataset.robot,
      row.querySelector('[data-field=hypotheses]').textContent,
      (row.querySelector('[data-field=team-ball] span') || {dataset: {}}).dataset.teamBall || null])""")
    assert {name: (int(count), as_floats(ball)) for name, count, ball in cells} == {
        "1.1": (len(answers[(1, 1)]["hypotheses"]), answers[(1, 1)]["team_ball_field_mm"]),
        "2.1": (len(answers[(2, 1)]["hypotheses"]), None)}  # team 2 has no team ball: absent
    step(page, 2, 12)
    assert shown_rows(page)["1.1"][2] == " > ".join(o.name for o in behaviour_at(12).options)
    page.screenshot(path=str(tmp_path / "replay_behaviour.png"), full_page=True)
