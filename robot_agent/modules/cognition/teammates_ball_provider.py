"""TeammatesBallProvider: the ball as the teammates report it, fused (team_ball.py).

Only the teammates' balls, never the own one and never the own pose: the self-locator
reads it to resolve the field's symmetry and for its cooperative step, so it must not
depend on RobotPose.
"""

from __future__ import annotations

from robot_agent.framework import Inputs, Module
from robot_agent.modules.cognition.team_ball import TeamBallParameters, fuse, teammate_balls
from robot_agent.representations import FrameInfo, TeammateData, TeammatesBall

_UNKNOWN = TeammatesBall()


class TeammatesBallProvider(Module):
    REQUIRES = (TeammateData, FrameInfo)
    PROVIDES = (TeammatesBall,)
    Parameters = TeamBallParameters

    def provide(self, inputs: Inputs) -> TeammatesBall:
        now = inputs[FrameInfo].time_ms
        fused = fuse(teammate_balls(inputs[TeammateData].teammates, now, self.params),
                     self.params.cluster_radius_mm)
        return _UNKNOWN if fused is None else TeammatesBall(**fused._asdict())
