"""TeamBallModelProvider: the team ball, the own ball and the teammates' balls fused.

The own ball joins the teammates' (team_ball.py) as one more candidate, weighted by its
age and the own pose quality (left out below the senders' threshold, as a teammate's
would be), with its filter covariance plus the pose's position covariance (its field
position inherits the pose's error). ``own_ball_agrees`` says whether it is in the
winning cluster (True when the own ball is not a candidate).
"""

from __future__ import annotations

from robot_agent.framework import Inputs, Module
from robot_agent.modules.cognition.team_ball import (
    BallCandidate,
    TeamBallParameters,
    age_weight,
    fuse,
    teammate_balls,
)
from robot_agent.representations import BallModel, FrameInfo, RobotPose, TeamBallModel, TeammateData

_UNKNOWN = TeamBallModel()


class TeamBallModelProvider(Module):
    REQUIRES = (TeammateData, BallModel, RobotPose, FrameInfo)
    PROVIDES = (TeamBallModel,)
    Parameters = TeamBallParameters

    def provide(self, inputs: Inputs) -> TeamBallModel:
        candidates = teammate_balls(inputs[TeammateData].teammates, inputs[FrameInfo].time_ms,
                                    self.params)
        own = self._own(inputs[BallModel], inputs[RobotPose])
        if own is not None:
            candidates.append(own)
        fused = fuse(candidates, self.params.cluster_radius_mm)
        if fused is None:
            return _UNKNOWN
        fields = fused._asdict()
        del fields["weight"]
        return TeamBallModel(**fields,
                             own_ball_agrees=own is None or own.player in fused.contributors)

    def _own(self, ball: BallModel, pose: RobotPose) -> BallCandidate | None:
        if not ball.known or ball.age_ms > self.params.max_age_ms:
            return None
        weight = age_weight(ball.age_ms, self.params.age_horizon_ms) * pose.quality
        if pose.quality < self.params.min_pose_quality or weight <= 0.0:
            return None
        bxx, bxy, byy = ball.covariance_field_mm2
        pxx, pxy, _, pyy, _, _ = pose.covariance_field
        return BallCandidate(self.context.player, ball.position_field_mm,
                             ball.velocity_field_mmps, (bxx + pxx, bxy + pxy, byy + pyy),
                             ball.age_ms, weight)
