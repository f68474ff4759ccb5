"""Special actions (report 2.3): key frames played as synchronous joint interpolation.

A special action is a list of key frames, each a posture (joint angles) with the time to
reach it from the posture before: all joints move linearly and arrive together (a
synchronous point-to-point motion in joint space). The first frame starts from wherever
the joints are when the action starts. Optional ``exit`` frames are played when a held
action (``hold``: its last posture is kept while it is requested) is left.

File ``params/special_actions.json``: an object of actions by name::

    {"sit": {"hold": true,
             "frames": [{"duration": 1.2, "stiffness": 0.8,
                         "jointsDeg": {"LHipPitch": -48, "LKneePitch": 120, ...}}],
             "exit": [...]}}

Angles are in degrees (``jointsDeg``); a frame lists the joints it moves, the others keep
the previous frame's target. Optional ``onFeet`` (default false) marks the frames of a
stand-up in which the robot already stands on its feet and the frames themselves finish
the rise: the selector's upright handover (which would interpolate straight to the walk's
stand) does not cut such a frame short. Optional ``balance`` (default false) marks frames
played with the action's balance feedback (the action's ``balance`` gains,
:class:`FootBalance`, required then and only then): ``stand_up_back`` balances its squat
and rise, whose feet otherwise pivot back onto the heels (the robot falls on its back).
HipYawPitch is one motor: frames name ``LHipYawPitch`` and ``RHipYawPitch`` follows it
(naming ``RHipYawPitch`` is an error). Validation (a
:class:`MotionParameterError` naming the file, action, frame and joint): known joint
names, every angle inside its joint limits, durations in (0, 10] s, stiffness in [0, 1],
and the actions ``stand``, ``sit``, ``stand_up_front``, ``stand_up_back``, ``goalie_block``
present. ``stand_up_front`` only rolls the robot over its right side onto its back and
rests there, legs straight: the selector then plays ``stand_up_back`` (a stand-up that
ends lying starts the one for the side the robot lies on).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from msgspec import Struct

from robot_agent.motion_engine import kinematics as kin
from robot_agent.motion_engine import nao_model as nao
from robot_agent.motion_engine.parameters import (
    SPECIAL_ACTIONS_FILE,
    MotionParameterError,
    camel_key,
    convert,
    read_json,
)

REQUIRED = ("stand", "sit", "stand_up_front", "stand_up_back", "goalie_block")
_FRAME_KEYS = {"duration", "stiffness", "jointsDeg"}
_OPTIONAL_FRAME_KEYS = {"onFeet", "balance"}
_ACTION_KEYS = {"hold", "frames", "exit", "balance"}
_ANKLE_PITCH = (nao.L_LEG + 4, nao.R_LEG + 4)
_HIP_PITCH = (nao.L_LEG + 2, nao.R_LEG + 2)


class FootBalance(Struct, frozen=True, forbid_unknown_fields=True, rename="camel"):
    """Balance feedback of a stand-up's frames marked ``balance`` (as B-Human's key-frame
    engine balances): the feet pivoting back onto their heels tip toes-up, so a PD on the
    toes-up tip of the soles (:func:`feet_tip_rad`) adds ankle pitch (toes down: the
    centre of pressure moves to the toes) and hip flexion (the torso leans forward), both
    bringing the CoM back over the feet."""

    ankle_p: float  # rad of ankle pitch per rad of tip
    ankle_d_s: float  # rad of ankle pitch per rad/s of tip rate
    hip_p: float  # rad of hip flexion per rad of tip
    hip_d_s: float  # rad of hip flexion per rad/s of tip rate
    limit_rad: float  # each correction at most this

    def __post_init__(self) -> None:
        for name in self.__struct_fields__:
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"`{camel_key(name)}` must be finite")
        for name in ("ankle_p", "hip_p"):
            if not 0.0 <= getattr(self, name) <= 5.0:
                raise ValueError(f"`{camel_key(name)}` must be in [0, 5]")
        for name in ("ankle_d_s", "hip_d_s"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"`{camel_key(name)}` must be in [0, 1] s")
        if not 0.0 < self.limit_rad <= 0.5:
            raise ValueError("`limitRad` must be in (0, 0.5] rad")


def feet_tip_rad(joints: np.ndarray, body_angles: tuple[float, float]) -> float:
    """How far the soles tip toes-up against the ground (rad, mean of both feet): the
    torso's orientation from the body angles (roll, tilt) composed with each foot's
    orientation in the torso frame (leg forward kinematics of ``joints``, 26 angles)."""
    torso = kin.rpy(body_angles[0], body_angles[1], 0.0)
    tips = []
    for side in (nao.LEFT, nao.RIGHT):
        start = nao.LEG_START[side]
        foot, _ = kin.leg_forward(side, joints[start:start + 6])
        sole = torso @ foot
        tips.append(math.atan2(sole[2, 0], sole[2, 2]))  # about the sole's y axis
    return float(np.mean(tips))


@dataclass(frozen=True)
class KeyFrame:
    duration: float  # s, to reach this posture from the previous one
    joints: np.ndarray  # 26 target angles (rad); NaN: keep the previous target
    stiffness: float
    on_feet: bool = False  # standing on the feet: the frames finish the rise (module doc)
    balance: bool = False  # played with the action's balance feedback


@dataclass(frozen=True)
class SpecialAction:
    name: str
    frames: tuple[KeyFrame, ...]
    hold: bool = False
    exit: tuple[KeyFrame, ...] = ()
    balance: FootBalance | None = None

    @property
    def duration(self) -> float:
        return sum(f.duration for f in self.frames)


def _reject_unknown(data: dict, allowed: set[str], where: str) -> None:
    unknown = set(data) - allowed
    if unknown:
        raise MotionParameterError(f"{where}: unknown key `{sorted(unknown)[0]}` "
                                   f"(allowed: {', '.join(sorted(allowed))})")


def _frame(data: Any, where: str) -> KeyFrame:
    if not isinstance(data, dict):
        raise MotionParameterError(f"{where}: a key frame must be an object")
    _reject_unknown(data, _FRAME_KEYS | _OPTIONAL_FRAME_KEYS, where)
    for key in _FRAME_KEYS:
        if key not in data:
            raise MotionParameterError(f"{where}: missing key `{key}`")
    duration, stiffness, joints = data["duration"], data["stiffness"], data["jointsDeg"]
    if not isinstance(duration, (int, float)) or isinstance(duration, bool) \
            or not 0.0 < duration <= 10.0:
        raise MotionParameterError(f"{where}: `duration` must be a number in (0, 10] s")
    if not isinstance(stiffness, (int, float)) or isinstance(stiffness, bool) \
            or not 0.0 <= stiffness <= 1.0:
        raise MotionParameterError(f"{where}: `stiffness` must be a number in [0, 1]")
    on_feet, balance = data.get("onFeet", False), data.get("balance", False)
    for key, value in (("onFeet", on_feet), ("balance", balance)):
        if not isinstance(value, bool):
            raise MotionParameterError(f"{where}: `{key}` must be true or false")
    if not isinstance(joints, dict) or not joints:
        raise MotionParameterError(f"{where}: `jointsDeg` must be a non-empty object")
    angles = np.full(nao.NUM_JOINTS, math.nan)
    for name, value in joints.items():
        if name == "RHipYawPitch":
            raise MotionParameterError(f"{where}: `RHipYawPitch` is driven by LHipYawPitch "
                                       f"(one motor); set LHipYawPitch only")
        if name not in nao.JOINT_INDEX:
            raise MotionParameterError(f"{where}: unknown joint `{name}`")
        if not isinstance(value, (int, float)) or isinstance(value, bool) \
                or not math.isfinite(value):
            raise MotionParameterError(f"{where}: joint `{name}` must be a finite number")
        index = nao.JOINT_INDEX[name]
        rad = math.radians(value)
        low, high = nao.JOINT_MIN[index], nao.JOINT_MAX[index]
        if not low - 1e-9 <= rad <= high + 1e-9:
            raise MotionParameterError(
                f"{where}: joint `{name}` {value} deg is outside its limits "
                f"[{math.degrees(low):.2f}, {math.degrees(high):.2f}] deg")
        angles[index] = min(max(rad, low), high)
    if not math.isnan(angles[nao.L_LEG]):
        angles[nao.R_LEG] = angles[nao.L_LEG]
    return KeyFrame(float(duration), angles, float(stiffness), on_feet, balance)


def parse_special_actions(data: Any, source: str) -> dict[str, SpecialAction]:
    if not isinstance(data, dict):
        raise MotionParameterError(f"{source}: expected an object of special actions")
    actions = {}
    for name, body in data.items():
        where = f"{source}: special action `{name}`"
        if not isinstance(body, dict):
            raise MotionParameterError(f"{where}: must be an object")
        _reject_unknown(body, _ACTION_KEYS, where)
        if "frames" not in body:
            raise MotionParameterError(f"{where}: missing key `frames`")
        hold = body.get("hold", False)
        if not isinstance(hold, bool):
            raise MotionParameterError(f"{where}: `hold` must be true or false")
        lists = {}
        for key in ("frames", "exit"):
            frames = body.get(key, [])
            if not isinstance(frames, list) or (key == "frames" and not frames):
                raise MotionParameterError(f"{where}: `{key}` must be a "
                                           f"{'non-empty ' if key == 'frames' else ''}list")
            lists[key] = tuple(_frame(f, f"{where}, {key} {i}") for i, f in enumerate(frames))
        if lists["exit"] and not hold:
            raise MotionParameterError(f"{where}: `exit` frames need `hold`: true")
        balance = (convert(FootBalance, body["balance"], f"{where}: `balance`")
                   if "balance" in body else None)
        balanced = any(f.balance for f in lists["frames"] + lists["exit"])
        if balanced != (balance is not None):
            raise MotionParameterError(f"{where}: frames marked `balance` need the action's "
                                       f"`balance` gains, and the gains need such frames")
        actions[name] = SpecialAction(name, lists["frames"], hold, lists["exit"], balance)
    missing = [name for name in REQUIRED if name not in actions]
    if missing:
        raise MotionParameterError(f"{source}: missing special action `{missing[0]}`")
    return actions


def load_special_actions(path: Path | str = SPECIAL_ACTIONS_FILE) -> dict[str, SpecialAction]:
    return parse_special_actions(read_json(path), str(path))


@dataclass(frozen=True)
class SpecialFrame:
    joints: np.ndarray
    stiffness: np.ndarray
    name: str
    done: bool  # the frames are played (a held action keeps its last posture)
    exiting: bool


class SpecialActionPlayer:
    """Plays special actions; one ``tick`` per 10 ms."""

    def __init__(self, actions: dict[str, SpecialAction] | None = None,
                 dt: float = 0.01) -> None:
        self.actions = actions if actions is not None else load_special_actions()
        self.dt = dt
        self.name: str | None = None
        self._frames: tuple[KeyFrame, ...] = ()
        self._index = 0
        self._tick = 0
        self._from = np.zeros(nao.NUM_JOINTS)
        self._target = np.zeros(nao.NUM_JOINTS)
        self._stiffness = 0.0
        self._last_tip: float | None = None
        self.exiting = False

    def start(self, name: str, current: np.ndarray) -> None:
        """Play action ``name`` from the joint angles ``current``."""
        if name not in self.actions:
            raise KeyError(f"no special action {name!r}; known: {', '.join(sorted(self.actions))}")
        self.name = name
        self.exiting = False
        self._begin(self.actions[name].frames, current)

    def leave(self) -> bool:
        """Leave a held action: plays its exit frames; False if it has none."""
        action = self.actions.get(self.name or "")
        if action is None or not action.exit or self.exiting:
            return False
        self.exiting = True
        self._begin(action.exit, self._target.copy())
        return True

    def _begin(self, frames: tuple[KeyFrame, ...], current: np.ndarray) -> None:
        self._frames = frames
        self._index = 0
        self._tick = 0
        self._from = np.array(current, dtype=float)
        self._target = self._resolve(frames[0], self._from)
        self._stiffness = frames[0].stiffness
        self._last_tip = None

    @staticmethod
    def _resolve(frame: KeyFrame, previous: np.ndarray) -> np.ndarray:
        return np.where(np.isnan(frame.joints), previous, frame.joints)

    @property
    def done(self) -> bool:
        return self._index >= len(self._frames)

    @property
    def frame(self) -> KeyFrame | None:
        """The frame being played (the last one once done; None before any action)."""
        if not self._frames:
            return None
        return self._frames[min(self._index, len(self._frames) - 1)]

    @property
    def on_feet(self) -> bool:
        """The frame being played has the robot on its feet."""
        return self.frame is not None and self.frame.on_feet

    def tick(self, body_angles: tuple[float, float] | None = None,
             joint_angles: np.ndarray | None = None) -> SpecialFrame:
        """``body_angles`` (roll, tilt, rad) and ``joint_angles`` (26 measured angles; else
        the frame's targets): what the balance feedback of frames marked ``balance``
        reads."""
        frame = self.frame
        if self.name is None or frame is None:
            raise RuntimeError("no special action started")
        if self.done:
            joints = self._target
        else:
            ticks = max(1, round(frame.duration / self.dt))
            self._tick += 1
            u = min(1.0, self._tick / ticks)
            joints = self._from + (self._target - self._from) * u
            if self._tick >= ticks:
                self._index += 1
                self._tick = 0
                if self._index < len(self._frames):
                    self._from = self._target
                    self._target = self._resolve(self._frames[self._index], self._from)
                    self._stiffness = self._frames[self._index].stiffness
        if frame.balance:
            joints = self._balanced(joints, body_angles, joint_angles)
        else:
            self._last_tip = None  # a later balanced frame starts its rate afresh
        return self._out(joints, self.done)

    def _balanced(self, joints: np.ndarray, body_angles: tuple[float, float] | None,
                  measured: np.ndarray | None) -> np.ndarray:
        """``joints`` with the :class:`FootBalance` PD's ankle and hip pitch added."""
        gains = self.actions[self.name or ""].balance
        if gains is None or body_angles is None:
            self._last_tip = None
            return joints
        # Without measured joints the tip comes from the frame's own targets (not the
        # corrected output: that would feed the correction back on itself).
        tip = feet_tip_rad(measured if measured is not None else joints, body_angles)
        rate = 0.0 if self._last_tip is None else (tip - self._last_tip) / self.dt
        self._last_tip = tip
        limit = gains.limit_rad
        ankle = min(max(gains.ankle_p * tip + gains.ankle_d_s * rate, -limit), limit)
        hip = min(max(gains.hip_p * tip + gains.hip_d_s * rate, -limit), limit)
        out = np.array(joints, dtype=float)
        out[list(_ANKLE_PITCH)] += ankle  # toes down
        out[list(_HIP_PITCH)] -= hip  # hip flexion: the torso leans forward
        return out

    def _out(self, joints: np.ndarray, done: bool) -> SpecialFrame:
        out = np.clip(joints, nao.JOINT_MIN, nao.JOINT_MAX)
        out[nao.R_LEG] = out[nao.L_LEG]
        return SpecialFrame(out, np.full(nao.NUM_JOINTS, self._stiffness), self.name or "",
                            done, self.exiting)
