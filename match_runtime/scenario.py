"""Scenario-test API: a real multi-process lockstep match driven tick by tick.

The world starts paused; the test sets robots, ball and game state (a whole scene in one
tick, penalties through the game controller), then steps the match or runs it until a
condition holds, injects faults (teleports, kills, restarts, loss and delay, hidden field
features, a mirrored pose belief) and reads ground truth and every robot's published
beliefs.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Callable

import msgspec

from game_controller.commands import GcPenalize, GcUnpenalize
from match_runtime import messages as m
from match_runtime.config import MOTION_TICK_MS, MatchConfig, parse_players
from match_runtime.launcher import MatchSupervisor

STEP_WALL_BUDGET_S = 0.2  # generous wall time per tick before a step query gives up
STARTUP_WALL_S = 120.0


class ScenarioMatch:
    def __init__(self, run_dir: Path, players: str = "1v1", *, seed: int = 1,
                 restart_crashed: bool = False, secure: bool = True, **config_fields) -> None:
        match_id = config_fields.pop("match_id", f"scn{time.monotonic_ns() % 10**9}")
        config = MatchConfig(match_id=match_id, players=parse_players(players), seed=seed, mode="lockstep",
                             start_paused=True, log_path=str(run_dir / "match.mcap"),
                             summary_json=str(run_dir / "summary.json"), **config_fields)
        self.config = config
        self.supervisor = MatchSupervisor(config, run_dir, restart_crashed=restart_crashed, secure=secure)
        self.exit_code: int | None = None
        self.supervisor.start()
        self._watch = threading.Thread(target=self._supervise, daemon=True)
        self._watch.start()
        self._wait_started()

    def _supervise(self) -> None:
        self.exit_code = self.supervisor.wait()

    def _wait_started(self) -> None:
        deadline = time.monotonic() + STARTUP_WALL_S
        while time.monotonic() < deadline:
            if self.exit_code is not None:
                raise RuntimeError(f"match ended during start-up: {self.supervisor.events}")
            try:
                if self.state(timeout_s=1.0).truth is not None:
                    return
            except (TimeoutError, RuntimeError):
                pass
            time.sleep(0.2)
        raise TimeoutError("the match did not start")

    # ------------------------------------------------------------------ set-up and faults
    def control(self, request, timeout_s: float = 10.0) -> m.ControlReply:
        reply = self.supervisor.control(request, timeout_s)
        if not reply.ok:
            raise RuntimeError(f"{request!r} refused: {reply.message}")
        return reply

    def teleport(self, team: int, player: int, x_mm: float, y_mm: float, theta_rad: float = 0.0) -> None:
        self.control(m.TeleportRobot(team, player, m.Pose2D(x_mm, y_mm, theta_rad)))

    def place_ball(self, x_mm: float, y_mm: float, vx_mmps: float = 0.0, vy_mmps: float = 0.0) -> None:
        self.control(m.PlaceBall(x_mm, y_mm, vx_mmps, vy_mmps))

    def place_scene(self, robots: dict[tuple[int, int], tuple[float, float, float]],
                    ball: tuple[float, float] | None = None) -> None:
        """Teleport robots ((team, player) -> (x mm, y mm, theta rad), field frame) and place
        the ball at rest, all in the same tick."""
        self.control(m.PlaceScene([m.TeleportRobot(team, player, m.Pose2D(*pose))
                                   for (team, player), pose in robots.items()],
                                  None if ball is None else m.PlaceBall(*ball)))

    def set_field_features(self, team: int, player: int, visible: bool) -> None:
        """From now on the robot perceives field lines, crossings, circle, penalty marks and
        goal posts (``visible``) or only the ball and robots."""
        self.control(m.SetFieldFeatures(team, player, visible))

    def mirror_belief(self, team: int, player: int) -> None:
        """The robot mirrors its pose belief through the field centre in its next cognition cycle."""
        self.control(m.MirrorBelief(team, player))

    def set_game_state(self, state: str, kicking_team: int = 0) -> None:
        self.control(m.SetGameState(state, kicking_team))

    def penalize(self, team: int, player: int, penalty: str = "manual") -> None:
        """Penalize a robot in the game controller (``game_controller.profile.PENALTY_NAMES``;
        ``manual`` keeps it in place, in every state); takes effect at the next tick."""
        self.control(GcPenalize(team, player, penalty))

    def unpenalize(self, team: int, player: int) -> None:
        """Lift the robot's penalty in the game controller at the next tick."""
        self.control(GcUnpenalize(team, player))

    def set_channel(self, loss: float | None = None, delay_ms: int | None = None) -> None:
        self.control(m.SetChannel(loss, delay_ms))

    def kill_robot(self, team: int, player: int) -> None:
        self.supervisor.kill_robot(team, player)

    def restart_robot(self, team: int, player: int) -> None:
        self.supervisor.restart_robot(team, player)

    # ------------------------------------------------------------------ time
    def step(self, ticks: int = 1) -> int:
        """Advance ``ticks`` motion ticks; returns the tick reached."""
        reply = self.control(m.Step(ticks), timeout_s=10.0 + ticks * STEP_WALL_BUDGET_S)
        return reply.tick

    def run_until(self, condition: Callable[[m.WorldState], bool], timeout_sim_s: float,
                  check_every_ticks: int = 10) -> m.WorldState:
        """Step until ``condition(state)`` holds; TimeoutError after ``timeout_sim_s``."""
        end_tick = self.state().truth.tick + round(timeout_sim_s * 1000 / MOTION_TICK_MS)
        while True:
            state = self.state()
            if condition(state):
                return state
            if state.truth.tick >= end_tick:
                raise TimeoutError(f"condition not met within {timeout_sim_s} sim s")
            self.step(min(check_every_ticks, end_tick - state.truth.tick))

    # ------------------------------------------------------------------ observation
    def state(self, timeout_s: float = 5.0) -> m.WorldState:
        return self.supervisor.world_state(timeout_s)

    def truth(self) -> m.GroundTruth:
        return self.state().truth

    def beliefs(self, team: int, player: int) -> m.RobotBeliefs | None:
        return self.state().beliefs.get(f"{team}.{player}")

    def robot_truth(self, team: int, player: int) -> m.RobotTruth:
        return next(r for r in self.truth().robots if (r.team, r.player) == (team, player))

    def finish(self, reason: str = "scenario done") -> dict:
        """End the match; returns the summary the world wrote."""
        self.supervisor.control(m.StopMatch(reason), timeout_s=5.0)
        self._watch.join(timeout=30)
        self.close()
        return msgspec.json.decode(Path(self.config.summary_json).read_bytes())

    def close(self) -> None:
        if self._watch.is_alive():
            self.supervisor.stop("scenario closed")
            self._watch.join(timeout=10)
        self.supervisor.close()
