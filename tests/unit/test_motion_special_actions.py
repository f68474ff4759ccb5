"""Special actions: key frames with transition times as synchronous joint interpolation;
the file's actions inside the joint limits; strict validation."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robot_agent.motion_engine import nao_model as nao
from robot_agent.motion_engine import parameters as mp
from robot_agent.motion_engine.special_actions import (
    REQUIRED,
    SpecialActionPlayer,
    feet_tip_rad,
    load_special_actions,
    parse_special_actions,
)

ACTIONS = load_special_actions()


def test_the_file_has_every_required_action_inside_the_joint_limits():
    assert set(REQUIRED) <= set(ACTIONS)
    for action in ACTIONS.values():
        for frame in (*action.frames, *action.exit):
            angles = frame.joints[~np.isnan(frame.joints)]
            index = np.flatnonzero(~np.isnan(frame.joints))
            assert np.all(angles >= nao.JOINT_MIN[index] - 1e-12)
            assert np.all(angles <= nao.JOINT_MAX[index] + 1e-12)
            assert frame.duration > 0.0 and 0.0 <= frame.stiffness <= 1.0


@pytest.mark.parametrize("name", sorted(ACTIONS))
def test_every_action_plays_within_the_limits(name):
    player = SpecialActionPlayer(ACTIONS)
    player.start(name, np.zeros(nao.NUM_JOINTS))
    ticks = 0
    while True:
        frame = player.tick()
        ticks += 1
        assert np.all(frame.joints >= nao.JOINT_MIN) and np.all(frame.joints <= nao.JOINT_MAX)
        assert frame.joints[nao.L_LEG] == frame.joints[nao.R_LEG]
        if frame.done:
            break
    assert ticks == pytest.approx(ACTIONS[name].duration / 0.01, abs=len(ACTIONS[name].frames))


def test_key_frames_are_synchronous_point_to_point_motions():
    data = {name: {"frames": [{"duration": 1.0, "stiffness": 1.0,
                               "jointsDeg": {"HeadYaw": 0.0}}]} for name in REQUIRED}
    data["wave"] = {"frames": [
        {"duration": 0.5, "stiffness": 0.7, "jointsDeg": {"LShoulderPitch": -60.0,
                                                           "RKneePitch": 90.0}},
        {"duration": 0.2, "stiffness": 0.9, "jointsDeg": {"LShoulderPitch": 30.0}}]}
    actions = parse_special_actions(data, "test")
    player = SpecialActionPlayer(actions)
    start = np.zeros(nao.NUM_JOINTS)
    player.start("wave", start)
    frames = [player.tick() for _ in range(70)]
    ls, rk = nao.JOINT_INDEX["LShoulderPitch"], nao.JOINT_INDEX["RKneePitch"]
    # Both joints move linearly and arrive together after 0.5 s.
    for k in (9, 24, 49):
        u = (k + 1) / 50
        assert frames[k].joints[ls] == pytest.approx(np.radians(-60.0) * u)
        assert frames[k].joints[rk] == pytest.approx(np.radians(90.0) * u)
    assert frames[49].joints[rk] == pytest.approx(np.radians(90.0))
    # Unlisted joints keep their previous target; the next frame starts where this ended.
    assert frames[60].joints[rk] == pytest.approx(np.radians(90.0))
    assert frames[59].joints[ls] == pytest.approx(np.radians(-60.0 + 90.0 * 10 / 20))
    assert frames[69].done and frames[69].joints[ls] == pytest.approx(np.radians(30.0))
    assert frames[0].stiffness[0] == 0.7 and frames[69].stiffness[0] == 0.9


def test_held_actions_keep_their_posture_and_play_exit_frames_when_left():
    player = SpecialActionPlayer(ACTIONS)
    player.start("sit", np.zeros(nao.NUM_JOINTS))
    for _ in range(round(ACTIONS["sit"].duration / 0.01) + 50):
        frame = player.tick()
    assert frame.done and not frame.exiting
    held = frame.joints
    assert player.tick().joints == pytest.approx(held)
    assert player.leave()
    frames = [player.tick() for _ in range(round(ACTIONS["sit"].exit[0].duration / 0.01))]
    assert frames[-1].done and frames[-1].exiting
    assert not np.allclose(frames[-1].joints, held)
    assert not player.leave()  # already leaving


def _write(tmp_path, change):
    data = json.loads(mp.SPECIAL_ACTIONS_FILE.read_text())
    change(data)
    path = tmp_path / "special_actions.json"
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize("change, message", [
    (lambda d: d["sit"]["frames"][0]["jointsDeg"].update(LKneePitch=150.0),
     "special action `sit`, frames 0: joint `LKneePitch` 150.0 deg is outside its limits"),
    (lambda d: d["sit"]["frames"][0]["jointsDeg"].update(LKnee=10.0), "unknown joint `LKnee`"),
    (lambda d: d["stand"]["frames"][0]["jointsDeg"].update(RHipYawPitch=0.0), "RHipYawPitch"),
    (lambda d: d["stand"]["frames"][0].update(speed=1.0), "unknown key `speed`"),
    (lambda d: d["stand"]["frames"][0].update(duration=0.0), "`duration`"),
    (lambda d: d["stand"]["frames"][0].update(onFeet="yes"), "`onFeet` must be true or false"),
    (lambda d: d["stand"].update(exit=d["sit"]["exit"]), "`exit` frames need `hold`"),
    (lambda d: d.pop("goalie_block"), "missing special action `goalie_block`"),
])
def test_the_file_is_strict_and_errors_name_file_action_frame_and_joint(tmp_path, change,
                                                                        message):
    path = _write(tmp_path, change)
    with pytest.raises(mp.MotionParameterError) as error:
        load_special_actions(path)
    assert str(path) in str(error.value) and message in str(error.value)


def test_on_feet_frames_are_marked_and_reported_while_they_play():
    data = {name: {"frames": [{"duration": 1.0, "stiffness": 1.0,
                               "jointsDeg": {"HeadYaw": 0.0}}]} for name in REQUIRED}
    data["rise"] = {"frames": [
        {"duration": 0.1, "stiffness": 1.0, "jointsDeg": {"LKneePitch": 90.0}},
        {"duration": 0.1, "stiffness": 1.0, "onFeet": True, "jointsDeg": {"LKneePitch": 40.0}}]}
    actions = parse_special_actions(data, "test")
    assert [f.on_feet for f in actions["rise"].frames] == [False, True]
    player = SpecialActionPlayer(actions)
    player.start("rise", np.zeros(nao.NUM_JOINTS))
    flags = []
    for _ in range(25):
        player.tick()
        flags.append(player.on_feet)
    assert flags[:9] == [False] * 9 and flags[10:] == [True] * 15  # the last one kept once done


def test_the_stand_ups_squat_on_their_feet_only_at_their_end():
    for name in ("stand_up_front", "stand_up_back"):
        marks = [f.on_feet for f in ACTIONS[name].frames]
        assert marks[-1] or not any(marks)
        assert marks == sorted(marks)  # lying frames first, then the rise on the feet


def test_the_stand_up_from_the_front_ends_lying_straight_for_the_one_from_the_back():
    # it rolls the robot onto its back and leaves the rise to the back one (the selector
    # starts that one when a stand-up ends with the robot still lying)
    last = ACTIONS["stand_up_front"].frames[-1]
    assert not any(f.on_feet for f in ACTIONS["stand_up_front"].frames)
    legs = [nao.JOINT_INDEX[side + name] for side in "LR" for name in ("HipPitch", "KneePitch")]
    assert np.degrees(last.joints[legs]) == pytest.approx(0.0, abs=1.0)
    assert last.duration >= 0.5  # at rest on its back before the next action starts


def test_the_stand_action_ends_in_the_walks_standing_posture():
    from robot_agent.motion_engine.walking_engine import WalkingEngine

    stand = ACTIONS["stand"].frames[-1].joints
    walk = WalkingEngine().stand_joints()
    legs = list(range(nao.L_LEG, nao.L_LEG + 6)) + list(range(nao.R_LEG, nao.R_LEG + 6))
    assert np.degrees(stand[legs]) == pytest.approx(np.degrees(walk[legs]), abs=0.6)


STAND_LEGS = np.radians([0.0, 0.0, -19.0, 39.5, -20.5, 0.0])  # the feet flat under the torso


def _stand_joints(ankle_pitch_rad=0.0):
    joints = np.clip(np.zeros(nao.NUM_JOINTS), nao.JOINT_MIN, nao.JOINT_MAX)
    for start in nao.LEG_START:
        joints[start:start + 6] = STAND_LEGS
        joints[start + 4] += ankle_pitch_rad
    return joints


@pytest.mark.parametrize("body_tilt, ankle, tip", [
    (0.0, 0.0, 0.0),
    (-0.1, 0.0, 0.1),  # the robot pivots back on its heels: toes up
    (0.05, 0.0, -0.05),
    (0.0, 0.1, -0.1),  # ankle pitch > 0 puts the toes down
    (-0.1, 0.1, 0.0),
])
def test_the_feet_tip_is_the_soles_pitch_against_the_ground(body_tilt, ankle, tip):
    assert feet_tip_rad(_stand_joints(ankle), (0.0, body_tilt)) == pytest.approx(tip, abs=1e-6)
    # a roll of the torso alone does not tip the soles' toes up
    assert feet_tip_rad(_stand_joints(ankle), (0.2, body_tilt)) == pytest.approx(tip, abs=0.02)


def _balanced_actions(gains):
    data = {name: {"frames": [{"duration": 1.0, "stiffness": 1.0,
                               "jointsDeg": {"HeadYaw": 0.0}}]} for name in REQUIRED}
    stand = {side + name: value for side in "LR" for name, value in
             (("HipPitch", -19.0), ("KneePitch", 39.5), ("AnklePitch", -20.5))}
    data["rise"] = {"balance": gains, "frames": [
        {"duration": 0.1, "stiffness": 1.0, "jointsDeg": stand},
        {"duration": 1.0, "stiffness": 1.0, "onFeet": True, "balance": True,
         "jointsDeg": stand}]}
    return parse_special_actions(data, "test")


GAINS = {"ankleP": 1.0, "ankleDS": 0.1, "hipP": 0.5, "hipDS": 0.0, "limitRad": 0.3}
ANKLES = [nao.JOINT_INDEX["LAnklePitch"], nao.JOINT_INDEX["RAnklePitch"]]
HIPS = [nao.JOINT_INDEX["LHipPitch"], nao.JOINT_INDEX["RHipPitch"]]


def test_balanced_frames_push_the_toes_down_and_lean_forward_when_the_feet_tip_back():
    player = SpecialActionPlayer(_balanced_actions(GAINS))
    player.start("rise", _stand_joints())
    leaning_back = (0.0, -0.1)
    stand = _stand_joints()
    for _ in range(10):  # not balanced: the targets alone
        frame = player.tick(leaning_back, stand)
        assert frame.joints == pytest.approx(stand)
    frame = player.tick(leaning_back, stand)  # balanced, the tip steady (no rate yet)
    assert frame.joints[ANKLES] == pytest.approx(stand[ANKLES] + 0.1)
    assert frame.joints[HIPS] == pytest.approx(stand[HIPS] - 0.05)
    frame = player.tick((0.0, -0.11), stand)  # tipping back at 1 rad/s: the D term
    assert frame.joints[ANKLES] == pytest.approx(stand[ANKLES] + 0.11 + 0.1)
    assert frame.joints[HIPS] == pytest.approx(stand[HIPS] - 0.055)
    frame = player.tick((0.0, -0.6), stand)  # clipped
    assert frame.joints[ANKLES] == pytest.approx(stand[ANKLES] + 0.3)
    assert frame.joints[HIPS] == pytest.approx(stand[HIPS] - 0.3)
    frame = player.tick((0.0, 0.0), stand)  # back on flat feet: the rate pulls the toes up
    assert frame.joints[ANKLES] == pytest.approx(stand[ANKLES] - 0.3)
    frame = player.tick((0.0, 0.0), stand)
    assert frame.joints == pytest.approx(stand)


def test_balanced_frames_without_body_angles_play_the_targets():
    player = SpecialActionPlayer(_balanced_actions(GAINS))
    player.start("rise", _stand_joints())
    frames = [player.tick() for _ in range(40)]
    assert frames[-1].joints == pytest.approx(_stand_joints())


def test_without_measured_joints_the_balance_reads_the_frame_targets():
    player = SpecialActionPlayer(_balanced_actions(GAINS))
    player.start("rise", _stand_joints())
    for _ in range(10):
        player.tick((0.0, -0.1))
    # the targets are flat feet: the torso tipped back 0.1 is a tip of 0.1 on every tick,
    # not one that the correction itself (toes down) would take back on the next
    for _ in range(10):
        joints = player.tick((0.0, -0.1)).joints
        assert joints[ANKLES] == pytest.approx(_stand_joints()[ANKLES] + 0.1)


@pytest.mark.parametrize("change, message", [
    (lambda d: d["stand_up_back"]["frames"][-1].update(balance="yes"),
     "`balance` must be true or false"),
    (lambda d: d["stand_up_back"].pop("balance"), "frames marked `balance` need"),
    (lambda d: d["stand"].update(balance=d["stand_up_back"]["balance"]),
     "the gains need such frames"),
    (lambda d: d["stand_up_back"]["balance"].update(ankleP=-1.0), "`ankleP` must be in [0, 5]"),
    (lambda d: d["stand_up_back"]["balance"].update(hipDS=2.0), "`hipDS` must be in [0, 1] s"),
    (lambda d: d["stand_up_back"]["balance"].update(limitRad=0.0),
     "`limitRad` must be in (0, 0.5] rad"),
    (lambda d: d["stand_up_back"]["balance"].update(gain=1.0), "gain"),
])
def test_the_balance_gains_are_strict(tmp_path, change, message):
    path = _write(tmp_path, change)
    with pytest.raises(mp.MotionParameterError) as error:
        load_special_actions(path)
    assert str(path) in str(error.value)
    assert "`stand`" in str(error.value) if "such frames" in message \
        else "`stand_up_back`" in str(error.value)
    assert message in str(error.value)
