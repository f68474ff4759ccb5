"""BehaviourControl: the option graphs of the body and of the head, run every cognition frame.

The body's graph (robot_agent.behaviour.soccer_options) chooses from the game state, the
role (RoleAssignment) and the tactic symbols what to do, down to the MotionRequest; the
head's graph (robot_agent.behaviour.head_options) where the camera looks. Both read the
same input symbols (robot_agent.behaviour.symbols), built once per frame from the robot's
beliefs only, never truth. Provides the MotionRequest (head yaw included) and the
BehaviourStatus: role, soccer symbol, kick target and the behaviour log (both activation
paths with states, times and parameters, and the input and output symbols), which the
robot's beliefs carry into the match log, the live dashboard and the replay.
"""

from __future__ import annotations

import msgspec
from msgspec import Struct

from match_runtime.messages import BehaviourLog, BehaviourOption
from robot_agent.behaviour.head_options import HEAD_GRAPH
from robot_agent.behaviour.option_graph import OptionEngine
from robot_agent.behaviour.soccer_options import SOCCER_GRAPH
from robot_agent.behaviour.symbols import BehaviourInputs, BehaviourOutputs
from robot_agent.framework import Inputs, Module, ModuleContext
from robot_agent.modules.cognition.role_provider import attack_sign
from robot_agent.representations import (
    BallModel,
    BehaviourStatus,
    FrameInfo,
    GameState,
    MotionEngineState,
    MotionRequest,
    RobotPose,
    RoleAssignment,
    TacticSymbols,
    TeamBallModel,
    TeamRobotMap,
)


class BehaviourParameters(Struct, frozen=True, forbid_unknown_fields=True):
    ball_lost_ms: int = 3000  # the own ball is played while this fresh ...
    team_ball_max_age_ms: int = 6000  # ... else the team ball while this fresh
    obstacle_max_age_ms: int = 3000  # robots of the team robot map the walk goes around

    def __post_init__(self) -> None:
        for name in self.__struct_fields__:
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0")


class BehaviourControl(Module):
    REQUIRES = (GameState, RobotPose, BallModel, TeamBallModel, TeamRobotMap, RoleAssignment,
                TacticSymbols, FrameInfo, MotionEngineState)
    PROVIDES = (MotionRequest, BehaviourStatus)
    Parameters = BehaviourParameters

    def __init__(self, params: BehaviourParameters, context: ModuleContext) -> None:
        super().__init__(params, context)
        self.body = OptionEngine(SOCCER_GRAPH)
        self.head = OptionEngine(HEAD_GRAPH)

    def symbols(self, inputs: Inputs) -> BehaviourInputs:
        p = self.params
        ball, team_ball = inputs[BallModel], inputs[TeamBallModel]
        if ball.known and ball.age_ms <= p.ball_lost_ms:
            ball_field = ball.position_field_mm
        elif 0 <= team_ball.age_ms <= p.team_ball_max_age_ms:
            ball_field = team_ball.position_field_mm
        else:
            ball_field = None
        pose = inputs[RobotPose]
        return BehaviourInputs(
            now_ms=inputs[FrameInfo].time_ms, team=self.context.team, player=self.context.player,
            field=self.context.field, attack=attack_sign(self.context.team, inputs[GameState]),
            game=inputs[GameState],
            pose=pose.pose_field, pose_quality=pose.quality, ball=ball, team_ball=team_ball,
            ball_field_mm=ball_field, engine=inputs[MotionEngineState],
            robots=tuple(r for r in inputs[TeamRobotMap].robots
                         if r.age_ms <= p.obstacle_max_age_ms),
            roles=inputs[RoleAssignment], tactics=inputs[TacticSymbols])

    def provide(self, inputs: Inputs) -> tuple[MotionRequest, BehaviourStatus]:
        symbols = self.symbols(inputs)
        outputs = BehaviourOutputs()
        body_path = self.body.execute(symbols, outputs, symbols.now_ms)
        head_path = self.head.execute(symbols, outputs, symbols.now_ms)
        motion = outputs.motion
        request = MotionRequest(kind=motion.kind, speed_robot=motion.speed_robot,
                                target_robot=motion.target_robot, kick=motion.kick,
                                head_yaw_rad=outputs.head_yaw_rad)
        playing = symbols.game.state == "playing" and not symbols.game.penalized
        role = symbols.roles.role if playing else None
        log = BehaviourLog(
            options=[BehaviourOption(a.option, a.state, a.option_time_ms, a.state_time_ms,
                                     msgspec.structs.asdict(a.params))
                     for a in (*body_path, *head_path)],
            inputs=_input_symbols(symbols), outputs={
                "motion": motion.kind, "soccer_symbol": outputs.soccer_symbol.name.lower(),
                "walk_robot": _walk_of(motion),
                "obstacles": len(symbols.robots),
                "head_yaw_rad": round(outputs.head_yaw_rad, 3)})
        return request, BehaviourStatus(role=role, soccer_symbol=int(outputs.soccer_symbol),
                                        kick_target_field_mm=outputs.kick_target_field_mm,
                                        log=log)


def _walk_of(motion: MotionRequest) -> list[float] | None:
    """The walk's request for the log: its target (walk_to) or speed (walk_speed)."""
    if motion.kind == "walk_to":
        t = motion.target_robot
        return [round(t.x_mm), round(t.y_mm), round(t.theta_rad, 2)]
    if motion.kind == "walk_speed":
        s = motion.speed_robot
        return [round(s.x_mmps), round(s.y_mmps), round(s.theta_radps, 2)]
    return None


def _input_symbols(symbols: BehaviourInputs) -> dict[str, object]:
    """The input symbols the options decide on, for the behaviour log."""
    tactics, roles = symbols.tactics, symbols.roles
    ball = symbols.ball_field_mm
    return {"role": roles.role, "striker_player": roles.striker_player,
            "ball_field_mm": None if ball is None else [round(ball[0]), round(ball[1])],
            "nearest_to_ball": tactics.nearest_to_ball,
            "shot_on_goal_possible": tactics.shot_on_goal_possible, "pass_to": tactics.pass_to,
            "ball_in_own_penalty_area": tactics.ball_in_own_penalty_area,
            "opponent_set_play": symbols.opponent_set_play,
            "pose_quality": round(symbols.pose_quality, 2)}
