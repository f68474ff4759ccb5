"""Motion selection: walk, kick, special actions and standing, with handovers only when
the walking engine is stable to stop; falls stop everything and lead to a stand-up."""

from __future__ import annotations

import numpy as np
import pytest

from robot_agent.motion_engine import nao_model as nao
from robot_agent.motion_engine.motion_selector import (
    FALLEN,
    KICK,
    SPECIAL,
    TRANSITION,
    WALK,
    MotionCommand,
    MotionSelector,
)
from robot_agent.motion_engine.special_actions import (
    REQUIRED,
    SpecialActionPlayer,
    parse_special_actions,
)
from robot_agent.motion_engine.walking_engine import WalkSensors

WALK_CMD = MotionCommand("walk_speed", speed=(0.3, 0.0, 0.0))


def _run(selector, command, ticks, **kwargs):
    return [selector.tick(command, **kwargs) for _ in range(ticks)]


def _motions(frames):
    out = []
    for f in frames:
        if not out or out[-1] != f.motion:
            out.append(f.motion)
    return out


@pytest.fixture(scope="module")
def selector_factory():
    base = MotionSelector()

    def make():
        return MotionSelector(kick=base.kick, special=base.special)
    return make


def test_a_kick_starts_only_once_the_walk_is_stable_to_stop(selector_factory):
    s = selector_factory()
    _run(s, WALK_CMD, 300)
    kick = MotionCommand("kick", kick_target=(3.0, 0.05))
    frames = _run(s, kick, 700, ball=(0.15, 0.05))
    start = next(i for i, f in enumerate(frames) if f.motion == KICK)
    assert frames[start - 1].motion == WALK and frames[start - 1].standing
    assert not any(f.standing for f in frames[:start - 1][:50])  # it had to stop first
    assert _motions(frames) == [WALK, KICK, WALK]
    events = [f.kick for f in frames if f.kick is not None]
    assert len(events) == 1  # kicks once per request
    assert events[0].direction == pytest.approx(np.arctan2(0.0, 2.85), abs=0.02)
    assert all(f.torso_delta == (0.0, 0.0, 0.0) for f in frames if f.motion == KICK)


def test_a_kick_re_arms_when_the_request_kind_changes(selector_factory):
    s = selector_factory()
    kick = MotionCommand("kick", kick_direction=0.0)
    first = _run(s, kick, 400, ball=(0.15, 0.05))
    _run(s, MotionCommand("stand"), 5)
    second = _run(s, kick, 400, ball=(0.15, 0.05))
    assert sum(f.kick is not None for f in first) == 1
    assert sum(f.kick is not None for f in second) == 1


def test_kick_direction_without_a_target_aims_from_the_ball(selector_factory):
    s = selector_factory()
    frames = _run(s, MotionCommand("kick", kick_direction=-0.3), 400, ball=(0.15, -0.05))
    event = next(f.kick for f in frames if f.kick is not None)
    assert event.direction == pytest.approx(-0.3, abs=1e-6)


def test_a_special_action_waits_for_the_walk_to_stop_and_hands_back_through_a_transition(
        selector_factory):
    s = selector_factory()
    _run(s, WALK_CMD, 300)
    sit = MotionCommand("special_action", special="sit")
    frames = _run(s, sit, 800)
    start = next(i for i, f in enumerate(frames) if f.motion == SPECIAL)
    assert frames[start - 1].standing
    assert frames[-1].motion == SPECIAL  # held while requested
    held = frames[-1].joints
    assert frames[-1].joints == pytest.approx(frames[-50].joints)
    back = _run(s, WALK_CMD, 500)
    assert _motions(back) == [SPECIAL, TRANSITION, WALK]  # exit frames, then the handover
    first_walk = next(i for i, f in enumerate(back) if f.motion == WALK)
    assert back[first_walk - 1].joints == pytest.approx(s.walking.stand_joints(), abs=1e-9)
    assert not np.allclose(held, back[first_walk - 1].joints)
    assert any(abs(f.torso_delta[0]) > 0.0 for f in back[first_walk:])  # walking again


def test_a_non_held_action_plays_once_per_request(selector_factory):
    s = selector_factory()
    stand = MotionCommand("special_action", special="stand")
    frames = _run(s, stand, 600)
    assert _motions(frames) == [WALK, SPECIAL, TRANSITION, WALK]


def test_only_the_walk_moves_the_robot_and_the_odometry_continues(selector_factory):
    s = selector_factory()
    frames = _run(s, WALK_CMD, 400)
    frames += _run(s, MotionCommand("special_action", special="sit"), 600)
    frames += _run(s, WALK_CMD, 600)
    pose = (0.0, 0.0, 0.0)
    from robot_agent.motion_engine import poses
    for f in frames:
        if f.motion != WALK:
            assert f.torso_delta == (0.0, 0.0, 0.0)
        pose = poses.compose(pose, f.torso_delta)
    assert frames[-1].odometry[:2] == pytest.approx(pose[:2], abs=1e-9)
    assert frames[-1].odometry[0] > 1.0


@pytest.mark.parametrize("tilt, action", [(1.4, "stand_up_front"), (-1.4, "stand_up_back")])
def test_a_fall_stops_motion_and_the_robot_stands_up_front_or_back(selector_factory, tilt,
                                                                   action):
    s = selector_factory()
    _run(s, WALK_CMD, 200)
    lying = WalkSensors(body_angles=(0.0, tilt))
    frames = _run(s, WALK_CMD, 20, sensors=lying)
    assert frames[0].fallen and frames[0].motion == FALLEN
    assert all(np.all(f.stiffness == 0.0) for f in frames)
    assert all(f.torso_delta == (0.0, 0.0, 0.0) for f in frames)
    frames = _run(s, WALK_CMD, 80, sensors=lying)
    standing_up = [f for f in frames if f.motion == SPECIAL]
    assert standing_up and standing_up[0].special == action
    upright = WalkSensors(body_angles=(0.0, 0.0))
    frames = _run(s, WALK_CMD, 700, sensors=upright)
    assert _motions(frames)[-2:] == [TRANSITION, WALK]


def test_a_stand_up_can_be_requested_while_lying(selector_factory):
    s = selector_factory()
    s.auto_stand_up = False
    lying = WalkSensors(body_angles=(0.0, 1.5))
    frames = _run(s, MotionCommand("stand"), 200, sensors=lying)
    assert _motions(frames) == [FALLEN]
    frames = _run(s, MotionCommand("special_action", special="stand_up_back"), 5, sensors=lying)
    assert frames[0].motion == SPECIAL and frames[0].special == "stand_up_back"


def test_the_hardware_fall_flag_holds_until_it_clears(selector_factory):
    s = selector_factory()
    _run(s, WALK_CMD, 200)
    frames = _run(s, WALK_CMD, 150, fallen=True)
    assert _motions(frames) == [FALLEN]
    frames = _run(s, WALK_CMD, 300)
    assert _motions(frames) == [TRANSITION, WALK]


def test_joint_angles_are_within_limits_in_every_motion(selector_factory):
    s = selector_factory()
    frames = _run(s, WALK_CMD, 200)
    frames += _run(s, MotionCommand("kick", kick_target=(3.0, 0.0)), 500, ball=(0.15, 0.05))
    frames += _run(s, MotionCommand("special_action", special="goalie_block"), 400)
    frames += _run(s, MotionCommand("stand"), 300)
    assert {f.motion for f in frames} >= {WALK, KICK, SPECIAL, TRANSITION}
    for f in frames:
        assert np.all(f.joints >= nao.JOINT_MIN - 1e-12) and np.all(f.joints <= nao.JOINT_MAX + 1e-12)
        assert f.joints[nao.L_LEG] == f.joints[nao.R_LEG]


def test_unknown_command_kinds_are_rejected():
    with pytest.raises(ValueError, match="kind must be one of"):
        MotionCommand("dance")


LYING = WalkSensors(body_angles=(0.0, 1.4))
UPRIGHT = WalkSensors(body_angles=(0.0, 0.0), gyro=(0.0, 0.0))
FEET_LOADED = WalkSensors(body_angles=(0.0, 0.0), gyro=(0.0, 0.0), fsr_left=(0.7,) * 4,
                          fsr_right=(0.7,) * 4)  # 5.6 kg on the feet


def _fall(s):
    _run(s, WALK_CMD, 200)
    frames = _run(s, WALK_CMD, 10, sensors=LYING)
    assert frames[-1].motion == FALLEN


def test_a_robot_put_back_on_its_feet_stands_instead_of_playing_a_stand_up(selector_factory):
    s = selector_factory()
    _fall(s)
    frames = _run(s, WALK_CMD, 300, sensors=UPRIGHT)
    assert SPECIAL not in _motions(frames)
    assert _motions(frames) == [FALLEN, TRANSITION, WALK]
    handover = next(f for f in frames if f.motion == TRANSITION)
    assert np.all(handover.stiffness[nao.L_LEG] > 0.5)  # stiff at once: it must carry itself
    assert all(np.all(f.stiffness > 0.5) for f in frames if f.motion == FALLEN)  # held, not limp
    waited = sum(f.motion == FALLEN for f in frames)
    assert waited == pytest.approx(s.upright.rest_s / s.walking.dt, abs=2)


def test_upright_but_moving_is_not_at_rest(selector_factory):
    s = selector_factory()
    _fall(s)
    swaying = WalkSensors(body_angles=(0.0, 0.1), gyro=(0.0, 1.0))
    frames = _run(s, WALK_CMD, 100, sensors=swaying)
    assert _motions(frames) == [FALLEN]


def test_the_angles_change_stands_in_for_a_missing_gyro(selector_factory):
    s = selector_factory()
    _fall(s)
    rocking = [WalkSensors(body_angles=(0.0, 0.2 * (-1) ** i)) for i in range(100)]
    assert _motions([s.tick(WALK_CMD, sensors=x) for x in rocking]) == [FALLEN]
    frames = _run(s, WALK_CMD, 100, sensors=WalkSensors(body_angles=(0.0, 0.05)))
    assert _motions(frames)[:2] == [FALLEN, TRANSITION]


def test_a_stand_up_hands_over_once_the_feet_carry_the_robot_upright(selector_factory):
    s = selector_factory()
    _fall(s)
    frames = _run(s, WALK_CMD, 60, sensors=LYING)
    assert frames[-1].motion == SPECIAL
    frames = _run(s, WALK_CMD, 50, sensors=FEET_LOADED)
    assert _motions(frames) == [SPECIAL, TRANSITION]
    assert sum(f.motion == SPECIAL for f in frames) == pytest.approx(
        s.upright.rest_s / s.walking.dt, abs=2)


def test_a_stand_up_upright_without_weight_on_the_feet_plays_on(selector_factory):
    s = selector_factory()
    _fall(s)
    frames = _run(s, WALK_CMD, 60, sensors=LYING)
    assert frames[-1].motion == SPECIAL
    sitting = WalkSensors(body_angles=(0.0, 0.0), gyro=(0.0, 0.0), fsr_left=(0.1,) * 4,
                          fsr_right=(0.1,) * 4)
    frames = _run(s, WALK_CMD, 100, sensors=sitting)
    assert _motions(frames) == [SPECIAL]
    frames = _run(s, WALK_CMD, 100, sensors=UPRIGHT)  # no FSR readings: it plays on
    assert _motions(frames) == [SPECIAL]


def test_a_stand_up_rising_on_its_feet_is_not_cut_short_by_the_handover():
    frame = {"duration": 0.5, "stiffness": 1.0, "jointsDeg": {"LKneePitch": 60.0}}
    data = {name: {"frames": [frame]} for name in REQUIRED}
    data["stand_up_front"] = {"frames": [
        {"duration": 0.3, "stiffness": 1.0, "jointsDeg": {"LHipPitch": -80.0}},
        {"duration": 1.0, "stiffness": 1.0, "onFeet": True, "jointsDeg": {"LKneePitch": 100.0}}]}
    s = MotionSelector(special=SpecialActionPlayer(parse_special_actions(data, "test")))
    _fall(s)
    frames = _run(s, WALK_CMD, 60, sensors=LYING)
    assert frames[-1].motion == SPECIAL
    while not s.special.on_feet:
        assert s.tick(WALK_CMD, sensors=LYING).motion == SPECIAL
    motions = []
    while not motions or motions[-1] == SPECIAL:
        motions.append(s.tick(WALK_CMD, sensors=FEET_LOADED).motion)
    assert motions[-1] == TRANSITION
    assert len(motions) == pytest.approx(100, abs=2)  # the frame played to its end (1 s), not
    # the handover's 0.3 s upright at rest


def test_a_stand_up_that_ends_lying_starts_the_one_for_the_side_it_lies_on(selector_factory):
    s = selector_factory()
    _fall(s)
    on_back = WalkSensors(body_angles=(0.0, -1.4))
    frames = _run(s, WALK_CMD, 60, sensors=on_back)
    assert frames[-1].special == "stand_up_back"
    ticks = round(s.special.actions["stand_up_back"].duration / s.walking.dt)
    frames = _run(s, WALK_CMD, ticks + 5, sensors=LYING)  # it rolled onto its front
    assert [f.special for f in frames if f.motion == SPECIAL][-1] == "stand_up_front"
    assert all(f.motion == SPECIAL for f in frames)


def test_the_stand_up_balance_reads_the_selectors_body_angles():
    # two robots play the stand-up from the back; one's IMU keeps showing it lying on its
    # back (a tip far beyond the limit), the other's shows nothing after the start
    players = [SpecialActionPlayer(), SpecialActionPlayer()]
    selectors = [MotionSelector(special=p) for p in players]
    on_back = WalkSensors(body_angles=(0.0, -1.4))
    for s in selectors:
        _fall(s)
        _run(s, WALK_CMD, 60, sensors=on_back)
        assert s.special.name == "stand_up_back"
    action = players[0].actions["stand_up_back"]
    ankles = [nao.JOINT_INDEX["LAnklePitch"], nao.JOINT_INDEX["RAnklePitch"]]
    balanced = []
    while selectors[1].state == SPECIAL:  # to the end (the other one, lying, starts again)
        balanced.append(players[0].frame.balance)
        a = selectors[0].tick(WALK_CMD, sensors=on_back)
        b = selectors[1].tick(WALK_CMD, sensors=WalkSensors())
        assert a.motion == SPECIAL and b.motion == SPECIAL
        expected = action.balance.limit_rad if balanced[-1] else 0.0
        assert a.joints[ankles] - b.joints[ankles] == pytest.approx([expected] * 2, abs=1e-9)
    assert any(balanced) and not all(balanced)


def test_upright_handover_parameters_are_checked():
    from robot_agent.motion_engine.motion_selector import UprightHandover
    with pytest.raises(ValueError, match="upright_rad"):
        UprightHandover(upright_rad=0.0)
    with pytest.raises(ValueError, match="rest_s"):
        UprightHandover(rest_s=10.0)
