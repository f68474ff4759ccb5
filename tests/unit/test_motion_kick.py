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


FOOT_CORNERS = np.array([[x, y, z] for x in (0.1, -0.05) for y in (0.05, -0.05)
                         for z in (-nao.FOOT_HEIGHT, -nao.FOOT_HEIGHT + 0.02)])


def _kicking_foot(frame):
    """The kicking foot's rotation and ankle seen from the standing ankle (m)."""
    side = frame.plan.kicking_side
    standing = 1 - side
    rot, ankle = kin.leg_forward(side, frame.joints[nao.LEG_START[side]:nao.LEG_START[side] + 6])
    s_rot, s_ankle = kin.leg_forward(standing, frame.joints[nao.LEG_START[standing]:
                                                          nao.LEG_START[standing] + 6])
    return s_rot.T @ rot, s_rot.T @ (ankle - s_ankle)


def _contact_point(frame):
    """The front kick's contact point, at the ball centre's height when the sole is at the
    strike height (robot frame, m; z above the standing ankle)."""
    rot, ankle = _kicking_foot(frame)
    up = KICK.ball_radius - KICK.strike_height - nao.FOOT_HEIGHT
    point = ankle + rot @ np.array([*frame.plan.contact_point, up])
    return point + np.array([*FEET[1 - frame.plan.kicking_side], 0.0])


def _torso(frame):
    """The torso's rotation against the standing foot."""
    standing = 1 - frame.plan.kicking_side
    rot, _ = kin.leg_forward(standing, frame.joints[nao.LEG_START[standing]:
                                                    nao.LEG_START[standing] + 6])
    return rot.T


def _torso_pitch(frame):
    """The torso's pitch against the standing foot (rad, > 0: leaning forward)."""
    return -math.asin(float(np.clip(_torso(frame)[2, 0], -1.0, 1.0)))


def _torso_roll(frame):
    """The torso's roll against the standing foot (rad, > 0: its top to the right)."""
    rot = _torso(frame)
    return math.atan2(rot[2, 1], rot[2, 2])


@pytest.mark.parametrize("ball, target", [((0.15, 0.05), (3.15, 0.05)),
                                          ((0.16, 0.06), (3.0, 0.6)),
                                          ((0.16, -0.06), (3.0, -0.6))])
def test_the_strike_swings_the_pitch_joints_at_full_speed_into_the_ball(ball, target):
    frames = _play(_engine(), target, ball)
    plan = frames[-1].plan
    assert not plan.clipped
    execute = [f for f in frames if f.phase == EXECUTE]
    hit = execute[plan.contact_ticks - 1]
    assert hit.contact and hit.joints == pytest.approx(plan.contact_joints)
    # The contact point on the ball centre, the foot turned to the kick direction.
    point = _contact_point(hit)
    assert point[:2] == pytest.approx(ball, abs=0.002)
    assert point[2] + nao.FOOT_HEIGHT == pytest.approx(KICK.ball_radius, abs=0.002)
    # HipPitch, KneePitch and AnklePitch all at the strike joint speed at the ball and on
    # past it (the servos lag), each in the direction it came from.
    pitch = slice(nao.LEG_START[plan.kicking_side] + 2, nao.LEG_START[plan.kicking_side] + 5)
    before = execute[plan.contact_ticks - 2].joints[pitch]
    after = execute[plan.contact_ticks].joints[pitch]
    step = KICK.strike_joint_speed * 0.01
    assert np.abs(hit.joints[pitch] - before) == pytest.approx([step] * 3, abs=1e-9)
    assert np.sign(after - hit.joints[pitch]) == pytest.approx(np.sign(hit.joints[pitch] - before))
    # Fast forward along the kick direction at the ball, far above what a Cartesian line
    # through the IK reached (about 1 m/s).
    direction = np.array([math.cos(plan.direction), math.sin(plan.direction)])
    speed = (point[:2] - _contact_point(execute[plan.contact_ticks - 2])[:2]) @ direction / 0.01
    assert speed == pytest.approx(plan.strike_speed, rel=1e-6)
    assert speed > 1.3
    # The swinging foot never touches the floor before the ball.
    for f in execute[:plan.contact_ticks]:
        rot, ankle = _kicking_foot(f)
        assert np.min((FOOT_CORNERS @ rot.T + ankle)[:, 2]) + nao.FOOT_HEIGHT > 0.005


@pytest.mark.parametrize("ball, target", [((0.15, 0.05), (3.15, 0.05)),
                                          ((0.16, -0.06), (3.0, -0.6))])
def test_a_front_kick_leans_the_torso_back_fastest_at_the_ball(ball, target):
    frames = _play(_engine(), target, ball)
    plan = frames[-1].plan
    execute = [f for f in frames if f.phase == EXECUTE]
    prepared = [f for f in frames if f.phase == PREPARE][-1]
    assert _torso_pitch(prepared) == pytest.approx(0.0, abs=0.01)  # upright at the back-swing
    pitches = [_torso_pitch(f) for f in execute[:plan.contact_ticks]]
    assert pitches[-1] == pytest.approx(-KICK.strike_lean_back, abs=0.01)  # back at the ball
    assert max(pitches) < 0.01  # never forward
    assert np.all(np.diff(pitches[len(pitches) // 2:]) < 0.0)  # turning back into the ball
    mean_rate = (pitches[-1] - _torso_pitch(prepared)) / plan.contact_ticks
    assert pitches[-1] - pitches[-2] < 1.5 * mean_rate  # fastest at the ball
    # and the standing leg holds the lean through the follow-through
    assert _torso_pitch(execute[plan.contact_ticks]) == pytest.approx(pitches[-1], abs=1e-9)


@pytest.mark.parametrize("ball, direction_deg", [((0.155, -0.055), 67.0), ((0.16, 0.05), -88.0)])
def test_a_side_kick_rolls_the_torso_away_from_the_ball_s_way(ball, direction_deg):
    direction = math.radians(direction_deg)
    frames = _play(_engine(), (ball[0] + 3.0 * math.cos(direction),
                               ball[1] + 3.0 * math.sin(direction)), ball)
    plan = frames[-1].plan
    assert plan.kind == "side"
    execute = [f for f in frames if f.phase == EXECUTE]
    prepared = [f for f in frames if f.phase == PREPARE][-1]
    rolled = _torso_roll(execute[plan.contact_ticks - 1]) - _torso_roll(prepared)
    # the ball goes left (+y): the torso's top goes right, and the other way round
    assert rolled == pytest.approx(math.copysign(KICK.side_strike_roll, direction), abs=0.01)
    assert max(abs(_torso_pitch(f)) for f in execute) < 0.01


@pytest.mark.parametrize("ball, direction_deg", [((0.16, -0.058), -22.0), ((0.16, 0.058), 22.0)])
def test_an_outward_kick_of_a_ball_at_the_inside_strikes_it_further_in_on_the_toes(
        ball, direction_deg):
    direction = math.radians(direction_deg)
    frames = _play(_engine(), (ball[0] + 3.0 * math.cos(direction),
                               ball[1] + 3.0 * math.sin(direction)), ball)
    plan = frames[-1].plan
    assert not plan.clipped
    inwards = 1.0 if plan.kicking_side == nao.RIGHT else -1.0  # the foot's inner side
    assert 0.005 < inwards * plan.contact_point[1] <= KICK.front_contact_shift_max
    hit = [f for f in frames if f.phase == EXECUTE][plan.contact_ticks - 1]
    assert _contact_point(hit)[:2] == pytest.approx(ball, abs=0.002)
    rot, _ = _kicking_foot(hit)
    assert math.atan2(rot[1, 0], rot[0, 0]) == pytest.approx(direction, abs=0.01)  # toes on
    standing = 1 - plan.kicking_side                                     # the kick's line
    ankle = _kicking_ankle(hit)
    assert abs(ankle[1] - FEET[standing][1]) >= KICK.min_foot_distance - 1e-6


def test_a_foot_turned_inwards_still_strikes_the_ball_centre():
    ball, direction = (0.156, -0.06), math.radians(24.0)  # AnkleRoll at its limit
    frames = _play(_engine(), (ball[0] + 3.0 * math.cos(direction),
                               ball[1] + 3.0 * math.sin(direction)), ball)
    plan = frames[-1].plan
    assert not plan.clipped and plan.contact_point == (KICK.foot_contact_front, 0.0)
    hit = [f for f in frames if f.phase == EXECUTE][plan.contact_ticks - 1]
    assert _contact_point(hit)[:2] == pytest.approx(ball, abs=0.0015)


def test_a_side_kick_swings_hip_roll_at_full_speed_into_the_ball():
    ball = (0.155, -0.055)
    direction = math.radians(67.0)
    frames = _play(_engine(), (ball[0] + 3.0 * math.cos(direction),
                               ball[1] + 3.0 * math.sin(direction)), ball)
    plan = frames[-1].plan
    assert plan.kind == "side" and plan.kicking_side == nao.RIGHT and not plan.clipped
    execute = [f for f in frames if f.phase == EXECUTE]
    hit, before = execute[plan.contact_ticks - 1], execute[plan.contact_ticks - 2]
    assert hit.contact
    start = nao.LEG_START[nao.RIGHT]
    step = KICK.strike_roll_speed * 0.01
    assert abs(hit.joints[start + 1] - before.joints[start + 1]) == pytest.approx(step)  # HipRoll
    assert abs(hit.joints[start + 5] - before.joints[start + 5]) <= step + 1e-9  # AnkleRoll
    # The inner side's contact point on the ball centre, moving along the kick direction.
    rot, ankle = _kicking_foot(hit)
    up = KICK.ball_radius - KICK.strike_height - nao.FOOT_HEIGHT
    point = ankle + rot @ np.array([KICK.foot_contact_side_ahead, KICK.foot_contact_side, up])
    assert point[:2] + FEET[nao.LEFT] == pytest.approx(ball, abs=0.003)
    assert plan.strike_speed > 0.3


@pytest.mark.parametrize("ball, direction_deg, raised", [((0.16, 0.05), 0.0, False),
                                                       ((0.156, -0.06), 24.0, True)])
def test_the_knee_extends_into_the_ball_a_foot_turned_inwards_swings_from_higher(
        ball, direction_deg, raised):
    direction = math.radians(direction_deg)
    engine = _engine()
    engine.start((ball[0] + 3.0 * math.cos(direction), ball[1] + 3.0 * math.sin(direction)))
    frame = engine.tick(ball)
    while frame.plan is None:
        frame = engine.tick(ball)
    plan = frame.plan
    knee = nao.LEG_START[plan.kicking_side] + 3
    assert plan.back_joints[knee] > plan.contact_joints[knee]  # extending at the ball
    assert (plan.back_swing_height > KICK.back_swing_height) == raised
    prepare = [frame] + [engine.tick(ball) for _ in range(round(KICK.prepare_duration / 0.01))]
    assert prepare[-2].phase == PREPARE and prepare[-1].phase == EXECUTE
    assert prepare[-2].joints == pytest.approx(plan.back_joints, abs=0.08)  # no jump


def test_a_softer_kick_swings_slower():
    engine = _engine()
    hard = _play(engine, (3.15, 0.05), (0.15, 0.05))[-1].plan
    engine.start((3.15, 0.05), strike_speed=0.8)
    frame = engine.tick((0.15, 0.05))
    while frame.plan is None:
        frame = engine.tick((0.15, 0.05))
    soft = frame.plan
    assert soft.strike_speed == pytest.approx(0.8, rel=0.05)
    assert soft.joint_step < hard.joint_step and soft.contact_ticks > hard.contact_ticks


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
    assert held[0] == pytest.approx(plan.end_foot[:3], abs=0.002)
    assert held[0][0] > _kicking_ankle(execute[plan.contact_ticks - 1])[0] + 0.02  # past it


def test_the_foot_goes_back_before_the_strike_and_returns_from_up_high():
    frames = _play(_engine(), (3.0, 0.05), (0.15, 0.05))
    start = _kicking_ankle(frames[0], frames[-1].plan.kicking_side)
    prepare = [_kicking_ankle(f) for f in frames if f.phase == PREPARE]
    assert max(p[0] for p in prepare) <= start[0] + 1e-3  # never towards the ball
    assert prepare[-1][0] < start[0] - 0.03  # a back-swing
    assert prepare[-1][2] == pytest.approx(KICK.back_swing_height, abs=0.002)
    execute = [_kicking_ankle(f) for f in frames if f.phase == EXECUTE]
    assert execute[-1][2] > KICK.strike_height + 0.005  # the follow-through rises
    back = [_kicking_ankle(f) for f in frames if f.phase == PREPARE_BACK]
    first = np.array(back[: len(back) * 3 // 10])
    assert np.ptp(first[:, :2], axis=0).max() < 0.002  # up first, off the ball
    assert first[-1][2] == pytest.approx(KICK.lift_height, abs=0.005)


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
