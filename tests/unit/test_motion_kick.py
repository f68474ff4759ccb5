"""Dynamic kick: phases, allowed directions, kicking foot, ball read at the start of
prepare, one contact in execute, same IK, back to standing; strict kick parameters."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from robot_agent.motion_engine import kinematics as kin
from robot_agent.motion_engine import nao_model as nao
from robot_agent.motion_engine import parameters as mp
from robot_agent.motion_engine import poses
from robot_agent.motion_engine.kick_engine import (
    EXECUTE,
    LEAN,
    LEAN_BACK,
    PHASES,
    PREPARE,
    PREPARE_BACK,
    KickEngine,
    kick_direction,
)
from robot_agent.motion_engine.walking_engine import WalkingEngine

KICK = mp.load_kick()
WALK = WalkingEngine()
FEET = tuple(poses.relative(WALK.pose, f)[:2] for f in WALK.pattern.feet)


def _engine() -> KickEngine:
    return KickEngine(WALK.params, WALK.stand_joints(), FEET, WALK.zh)  # type: ignore[arg-type]


def _play(engine: KickEngine, target, ball, ball_after_prepare=None):
    engine.start(target)
    frames = []
    while True:
        use = ball if ball_after_prepare is None or engine.phase in (LEAN,) else ball_after_prepare
        frame = engine.tick(use)
        if frame.done:
            break
        frames.append(frame)
    return frames


@pytest.mark.parametrize("angle, kind, used", [
    (0.0, "front", 0.0), (math.radians(20), "front", math.radians(20)),
    (math.radians(-25), "front", math.radians(-25)),
    (math.radians(30), "front", math.radians(25)),  # between the ranges: the nearer one
    (math.radians(60), "side", math.radians(65)),
    (math.radians(80), "side", math.radians(80)), (math.radians(-90), "side", math.radians(-90)),
    (math.radians(120), "side", math.radians(90)),
])
def test_front_kicks_0_to_25_and_side_kicks_65_to_90_degrees(angle, kind, used):
    got_kind, got = kick_direction(KICK, angle)
    assert got_kind == kind and got == pytest.approx(used)


def test_phases_in_order_and_one_contact_in_execute():
    frames = _play(_engine(), target=(3.15, 0.05), ball=(0.15, 0.05))
    phases = []
    for f in frames:
        if not phases or phases[-1] != f.phase:
            phases.append(f.phase)
    assert tuple(phases) == PHASES
    contacts = [f for f in frames if f.contact]
    assert len(contacts) == 1 and contacts[0].phase == EXECUTE
    seconds = len(frames) * 0.01
    assert 1.5 < seconds < 3.0


@pytest.mark.parametrize("ball, target, side", [
    ((0.15, 0.05), (3.0, 0.3), nao.LEFT),  # front kick with the ball's foot
    ((0.15, -0.05), (3.0, -0.8), nao.RIGHT),
    ((0.12, -0.02), (0.3, 3.0), nao.RIGHT),  # to the left: the right foot's inner side
    ((0.12, 0.02), (0.3, -3.0), nao.LEFT),
])
def test_the_kicking_foot_and_direction_follow_ball_and_target(ball, target, side):
    engine = _engine()
    frames = _play(engine, target, ball)
    plan = frames[-1].plan
    assert plan.kicking_side == side
    requested = math.atan2(target[1] - ball[1], target[0] - ball[0])
    assert plan.requested_direction == pytest.approx(requested)
    assert plan.direction == pytest.approx(kick_direction(KICK, requested)[1])


def test_the_ball_is_read_at_the_start_of_prepare_only():
    moved = _play(_engine(), (3.0, 0.05), ball=(0.15, 0.05), ball_after_prepare=(0.5, -0.5))
    assert moved[-1].plan.ball == pytest.approx((0.15, 0.05))  # read when prepare started
    engine = _engine()
    engine.start((3.0, 0.05))
    frame = engine.tick((0.1, 0.4))
    while frame.phase == LEAN:
        frame = engine.tick((0.16, 0.04))  # the ball model moved during the lean
    assert frame.phase == PREPARE and frame.plan.ball == pytest.approx((0.16, 0.04))


def test_the_strike_is_a_straight_line_through_the_ball():
    engine = _engine()
    frames = _play(engine, (3.0, 0.5), (0.15, 0.07))
    plan = frames[-1].plan
    assert not plan.clipped
    execute = [f for f in frames if f.phase == EXECUTE]
    side = plan.kicking_side
    points = []
    for f in execute:
        rot, ankle = kin.leg_forward(side, f.joints[nao.LEG_START[side]:nao.LEG_START[side] + 6])
        standing = 1 - side
        s_rot, s_ankle = kin.leg_forward(standing, f.joints[nao.LEG_START[standing]:
                                                          nao.LEG_START[standing] + 6])
        rel = s_rot.T @ (ankle - s_ankle)  # kicking ankle seen from the standing ankle
        points.append(rel[:2] + FEET[standing])
    points = np.array(points)
    direction = np.array([math.cos(plan.direction), math.sin(plan.direction)])
    span = points[-1] - points[0]
    assert span @ direction == pytest.approx(np.linalg.norm(span), rel=0.02)  # along the kick
    normal = np.array([-direction[1], direction[0]])
    assert np.max(np.abs((points - points[0]) @ normal)) < 0.003  # straight
    # The contact point's line goes through the ball centre.
    contact = np.array([KICK.foot_contact_front, 0.0])
    c, s = np.cos(plan.foot_yaw), np.sin(plan.foot_yaw)
    tip = points[-1] + np.array([[c, -s], [s, c]]) @ contact
    assert abs((tip - np.array(plan.ball)) @ normal) < 0.003


def _kicking_ankle(frame, side=None):
    """The kicking ankle seen from the standing ankle, in the standing feet's frame (m)."""
    side = frame.plan.kicking_side if side is None else side
    standing = 1 - side
    rot, ankle = kin.leg_forward(side, frame.joints[nao.LEG_START[side]:nao.LEG_START[side] + 6])
    s_rot, s_ankle = kin.leg_forward(standing, frame.joints[nao.LEG_START[standing]:
                                                          nao.LEG_START[standing] + 6])
    rel = s_rot.T @ (ankle - s_ankle)
    return np.array([rel[0] + FEET[standing][0], rel[1] + FEET[standing][1], rel[2]])


def test_the_strike_end_is_held_before_the_foot_comes_back():
    engine = _engine()
    frames = _play(engine, (3.0, 0.05), (0.15, 0.05))
    plan = frames[-1].plan
    execute = [f for f in frames if f.phase == EXECUTE]
    assert len(execute) == plan.execute_ticks > plan.strike_ticks
    held = np.array([_kicking_ankle(f) for f in execute[plan.strike_ticks - 1:]])
    assert np.ptp(held, axis=0).max() < 1e-6  # the end pose, unchanged while held
    assert held[0][:2] == pytest.approx(plan.end_ankle, abs=0.002)


def test_the_foot_goes_back_before_the_strike_and_returns_from_up_high():
    frames = _play(_engine(), (3.0, 0.05), (0.15, 0.05))
    start = _kicking_ankle(frames[0], frames[-1].plan.kicking_side)
    prepare = [_kicking_ankle(f) for f in frames if f.phase == PREPARE]
    assert max(p[0] for p in prepare) <= start[0] + 1e-3  # never towards the ball
    execute = [_kicking_ankle(f) for f in frames if f.phase == EXECUTE]
    assert execute[-1][2] == pytest.approx(execute[0][2] + KICK.lift_height - KICK.strike_height,
                                           abs=0.002)  # the follow-through rises
    back = [_kicking_ankle(f) for f in frames if f.phase == PREPARE_BACK]
    first = np.array(back[: len(back) * 3 // 10])
    assert np.ptp(first, axis=0).max() < 0.002  # waits up there, off the ball


def test_a_ball_too_close_to_the_standing_foot_is_reported_as_clipped():
    frames = _play(_engine(), (3.0, 0.5), (0.15, 0.02))
    assert frames[-1].plan.clipped


def test_joint_angles_within_limits_hip_yaw_pitch_shared_and_back_to_standing():
    engine = _engine()
    for ball, target in (((0.15, 0.05), (3.0, 0.0)), ((0.12, -0.02), (0.3, 3.0))):
        frames = _play(engine, target, ball)
        for f in frames:
            assert np.all(np.isfinite(f.joints))
            assert np.all(f.joints >= nao.JOINT_MIN) and np.all(f.joints <= nao.JOINT_MAX)
            assert f.joints[nao.L_LEG] == f.joints[nao.R_LEG]
        assert frames[-1].phase == LEAN_BACK
        assert frames[-1].joints == pytest.approx(WALK.stand_joints(), abs=0.01)
        assert engine.tick().done and not engine.active


def test_the_com_is_over_the_standing_foot_while_kicking():
    engine = _engine()
    frames = _play(engine, (3.0, 0.05), (0.15, 0.05))
    standing = 1 - frames[-1].plan.kicking_side
    for f in frames:
        if f.phase in (PREPARE, EXECUTE):
            com = np.array(f.com)
            foot = np.array(FEET[standing])
            assert np.linalg.norm(com - foot) < 0.04


def test_kick_file_is_strict(tmp_path):
    data = json.loads(mp.KICK_FILE.read_text())
    data["kickPower"] = 1.0
    path = tmp_path / "kick.json"
    path.write_text(json.dumps(data))
    with pytest.raises(mp.MotionParameterError, match="unknown field `kickPower`"):
        mp.load_kick(path)
    data = json.loads(mp.KICK_FILE.read_text())
    data["sideAngleMin"] = 0.1
    path.write_text(json.dumps(data))
    with pytest.raises(mp.MotionParameterError, match=str(path)):
        mp.load_kick(path)
