"""The scenario API's world side in a running match: scenes, field features, mirrored
beliefs and penalties through the game controller."""

import base64

import pytest

from game_controller.wire import Penalty, decode_control_data
from match_runtime import codec
from match_runtime import messages as m
from match_runtime.keys import KeySpace
from match_runtime.recorder import read_messages
from match_runtime.transport import open_session, query

pytestmark = pytest.mark.scenario

SCENE = {(1, 1): (-1500.0, 800.0, 0.5), (2, 1): (1200.0, -600.0, -2.0)}
BALL = (300.0, 200.0)


def placed(truth: dict, key: tuple[int, int]) -> bool:
    robot = next(r for r in truth["robots"] if (r[0], r[1]) == key)
    x_mm, y_mm, theta_rad = SCENE[key]
    return robot[2] == pytest.approx([x_mm, y_mm, theta_rad], abs=1e-6)


def control_as_dashboard(match, request) -> m.ControlReply:
    """A request sent as views and dashboards send it: as the match's ``control`` user,
    through the hub's access control."""
    session = open_session(credentials=match.supervisor.credentials.path("control"))
    try:
        return codec.CONTROL_REPLY.decode(query(session, KeySpace(match.config.match_id).world_control,
                                                codec.CONTROL_REQUEST.encode(request), 10.0))
    finally:
        session.close()


def penalties_of_robot_1_1(log_path: str, team_number: int) -> list[tuple[int, Penalty]]:
    """(sim ms, penalty of robot 1.1) of every GameController packet the GC sent."""
    out = []
    for _topic, ms, answer in read_messages(log_path, "gc/answer"):
        if answer["control_packet"] is not None:
            data = decode_control_data(base64.b64decode(answer["control_packet"]))
            team = next(t for t in data.teams if t.team_number == team_number)
            out.append((ms, team.players[0].penalty))
    return out


def test_scene_features_mirror_and_penalties_reach_world_and_game_controller(start_match):
    match = start_match("1v1", seed=5)
    match.step(2)
    match.place_scene(SCENE, ball=BALL)
    truth = match.truth()
    assert all((r.pose_field.x_mm, r.pose_field.y_mm) == pytest.approx(SCENE[(r.team, r.player)][:2])
               for r in truth.robots)
    assert (truth.ball_field_mm.x, truth.ball_field_mm.y) == pytest.approx(BALL)
    with pytest.raises(RuntimeError, match="no robot 2.7"):
        match.place_scene({(1, 1): (0.0, 0.0, 0.0), (2, 7): (0.0, 0.0, 0.0)})
    assert match.robot_truth(1, 1).pose_field.x_mm == pytest.approx(SCENE[(1, 1)][0])  # nothing moved

    match.set_field_features(1, 1, False)
    match.mirror_belief(2, 1)
    for refused in (lambda: match.set_field_features(2, 7, False), lambda: match.mirror_belief(3, 1)):
        with pytest.raises(RuntimeError, match="no robot"):
            refused()
    match.step(9)
    assert control_as_dashboard(match, m.SetFieldFeatures(1, 1, True)).ok
    match.penalize(1, 1)
    match.step(9)
    match.unpenalize(1, 1)
    match.step(9)
    features_on_at = match.truth().tick - 18
    match.finish()
    log = match.config.log_path

    # the scene: the first truth with one robot in place has the other one and the ball too
    truths = [t for _topic, _ms, t in read_messages(log, "world/ground_truth")]
    first = next(t for t in truths if placed(t, (1, 1)) or placed(t, (2, 1)))
    assert placed(first, (1, 1)) and placed(first, (2, 1))
    assert first["ball_field_mm"][:2] == pytest.approx(list(BALL))

    frames = {key: [f for _topic, _ms, f in read_messages(log, f"robot/{key[0]}/{key[1]}/sensors")]
              for key in SCENE}
    hidden = [f["tick"] for f in frames[(1, 1)] if f["snapshot"] and not f["snapshot"]["field_features_visible"]]
    assert hidden and min(hidden) > first["tick"] and max(hidden) < features_on_at
    assert len(hidden) == 3  # the cognition frames of the 9 ticks stepped
    assert all(f["snapshot"]["field_features_visible"] for f in frames[(2, 1)] if f["snapshot"])
    mirrored = [f for f in frames[(2, 1)] if f["mirror_belief"]]
    assert len(mirrored) == 1 and mirrored[0]["cognition"] and mirrored[0]["tick"] > first["tick"]
    assert not any(f["mirror_belief"] for f in frames[(1, 1)])

    penalties = [penalty for _ms, penalty in penalties_of_robot_1_1(log, match.config.team_numbers[0])]
    assert Penalty.MANUAL in penalties
    assert penalties[-1] == Penalty.NONE and penalties.index(Penalty.MANUAL) > 0  # penalized, then not
