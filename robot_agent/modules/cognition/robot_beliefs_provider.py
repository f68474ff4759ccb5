"""RobotBeliefsProvider: what the robot believes, in the form the world publishes.

One RobotBeliefs per cognition frame (tests, dashboards and the log read it): the best
pose with its covariance, every pose hypothesis, the own ball, the team ball, the tracked
robots of the team robot map, the behaviour's role and soccer symbol, and the behaviour
log. Field frame, mm, rad.
"""

from __future__ import annotations

from match_runtime.messages import RobotBeliefs
from robot_agent.framework import Inputs, Module
from robot_agent.representations import (
    BallModel,
    BehaviourStatus,
    GameState,
    PoseHypotheses,
    RobotPose,
    TeamBallModel,
    TeamRobotMap,
)


class RobotBeliefsProvider(Module):
    REQUIRES = (RobotPose, PoseHypotheses, BallModel, TeamBallModel, TeamRobotMap, GameState,
                BehaviourStatus)
    PROVIDES = (RobotBeliefs,)

    def provide(self, inputs: Inputs) -> RobotBeliefs:
        pose = inputs[RobotPose]
        ball = inputs[BallModel]
        team_ball = inputs[TeamBallModel]
        known_team_ball = team_ball.age_ms >= 0
        behaviour = inputs[BehaviourStatus]
        return RobotBeliefs(
            pose_field=pose.pose_field, pose_quality=pose.quality,
            ball_field_mm=ball.position_field_mm if ball.known else None,
            ball_age_ms=ball.age_ms, role=behaviour.role,
            soccer_symbol=behaviour.soccer_symbol, behaviour=behaviour.log,
            game_state=inputs[GameState].state, pose_covariance=pose.covariance_field,
            hypotheses=[(h.pose_field.x_mm, h.pose_field.y_mm, h.pose_field.theta_rad, h.weight)
                        for h in inputs[PoseHypotheses].hypotheses],
            team_ball_field_mm=team_ball.position_field_mm if known_team_ball else None,
            team_ball_age_ms=team_ball.age_ms,
            robots=[(r.position_field_mm[0], r.position_field_mm[1], r.team)
                    for r in inputs[TeamRobotMap].robots])
