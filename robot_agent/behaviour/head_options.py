"""The head's option graph: where the camera looks (a second engine beside the body's).

``head_control`` looks at the own ball while it is fresh; else at what the body's walk
wants kept in sight (an obstacle in the way: within 1 m, or any while the team knows no
ball); else, while the team knows the ball, at the
team ball for ``team_ball_look_ms``, then as long at the team ball mirrored through the
centre (a mirrored belief looks there and so meets the ball: the self-locator's symmetry
cue), then scans one period; without any ball it scans. Output: the head yaw (the motion
cycle moves the joint at a limited speed, within the Nao's limits).
"""

from __future__ import annotations

import math

from robot_agent.behaviour.option_graph import (
    Option,
    OptionGraph,
    OptionParams,
    common_transition,
    initial_state,
    state,
)
from robot_agent.behaviour.symbols import BehaviourInputs as In
from robot_agent.behaviour.symbols import BehaviourOutputs as Out
from robot_agent.geometry import to_local

HEAD_YAW_LIMIT_RAD = 2.0  # a little inside the Nao's 2.0857


def _look_at_robot(f, x_mm: float, y_mm: float) -> None:
    """Turn the head towards a point in the robot frame, within the yaw limit."""
    f.outputs.head_yaw_rad = max(-HEAD_YAW_LIMIT_RAD, min(HEAD_YAW_LIMIT_RAD, math.atan2(y_mm, x_mm)))


def _look_at(f, point_field_mm) -> None:
    _look_at_robot(f, *to_local(f.inputs.pose, point_field_mm[0], point_field_mm[1]))


class HeadControl(Option[In, Out]):
    class Params(OptionParams):
        ball_fresh_ms: int = 1000
        team_ball_look_ms: int = 1000
        scan_period_ms: int = 4000
        scan_amplitude_rad: float = 1.0
        obstacle_near_mm: float = 1000.0  # an obstacle in the way this near comes before the
        # team ball (farther ones wait: looking for the ball keeps the side right)

    @common_transition(to=("ball", "keep_in_sight", "team_ball", "mirrored_team_ball", "scan"))
    def choose(self, f):
        i, p = f.inputs, f.params
        if i.ball.known and i.ball.age_ms <= p.ball_fresh_ms:
            return "ball"
        look = f.outputs.head_look_at_field_mm
        if look is not None and (i.team_ball.age_ms < 0 or i.distance_to(look) < p.obstacle_near_mm):
            return "keep_in_sight"
        if i.team_ball.age_ms < 0:
            return "scan"
        # looking for the team's ball: team ball, its mirror, one scan period, again
        if f.state not in ("team_ball", "mirrored_team_ball", "scan") or f.option_time_ms == 0:
            return "team_ball"
        cycle = 2 * p.team_ball_look_ms + p.scan_period_ms
        if f.state == "team_ball" and f.state_time_ms >= p.team_ball_look_ms:
            return "mirrored_team_ball"
        if f.state == "mirrored_team_ball" and f.state_time_ms >= p.team_ball_look_ms:
            return "scan"
        if f.state == "scan" and f.state_time_ms >= cycle - 2 * p.team_ball_look_ms:
            return "team_ball"
        return f.state

    @initial_state
    class scan:
        def action(self, f):
            p = f.params
            phase = (f.inputs.now_ms % p.scan_period_ms) / p.scan_period_ms
            f.outputs.head_yaw_rad = p.scan_amplitude_rad * (4.0 * abs(phase - 0.5) - 1.0)

    @state
    class ball:
        def action(self, f):
            _look_at_robot(f, *f.inputs.ball.position_robot_mm)

    @state
    class keep_in_sight:
        def action(self, f):
            _look_at(f, f.outputs.head_look_at_field_mm)

    @state
    class team_ball:
        def action(self, f):
            _look_at(f, f.inputs.team_ball.position_field_mm)

    @state
    class mirrored_team_ball:
        def action(self, f):
            x, y = f.inputs.team_ball.position_field_mm
            _look_at(f, (-x, -y))


HEAD_GRAPH = OptionGraph([HeadControl], root="head_control")
