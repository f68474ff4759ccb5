"""The game controller: a pure state machine on sim time (no I/O, no wall clock, no randomness).

It follows GameController3 (``game_controller_core``) and the SPL rules; parameters come from a
rule profile (``game_controller.profile``: ``champions_cup``, ``challenge_shield``, ``custom``).

Game
  Phases ``first_half``, ``second_half``, ``penalty_shootout``; states ``initial``,
  ``standby`` (only when the profile has one), ``ready``, ``set``, ``playing``, ``finished``,
  ``timeout``; set plays ``kick_off``, ``kick_in``, ``goal_kick``, ``corner_kick``,
  ``pushing_free_kick``, ``penalty_kick``. Set plays with a Ready time (kick-off, penalty kick)
  go Ready -> Set -> Playing; Ready ends by its timer, Set by the (automatic) referee's
  whistle after ``referee.set_s``; in Playing the set play lasts its duration or until the
  kicking team touches the ball ("ball free"). The others start in Playing at once.

Clock
  The half clock runs in Playing and, unless the game is "long", in Ready and Set after the
  first kick-off of the half (``clock_runs_in_first_ready_set`` also before it, as the short
  test matches need). At 0 the half ends (Finished); after the first half a half-time break
  follows, the sides switch at its middle (``plus_x_team`` is the team attacking +x now) and
  the second half starts with a kick-off for the other team. A timeout rewinds the clock to
  the start of the stoppage and gives the next kick-off to the other team.

Goals and the delayed broadcast
  A goal in Playing scores (not for a team with illegal communication), then a kick-off for
  the other team; at a score difference of ``mercy_rule_score_difference`` the game ends. The
  broadcast (``control_data``) keeps the state before a goal for ``delay_after_goal_s`` and
  keeps Set for ``delay_after_playing_s`` after the whistle, as GameController3 does (the
  robots are meant to hear the whistle); any other call than a penalty or "ball free" ends
  the delay. ``GcAnswer.state`` and ``state_name`` are always the true state.

Penalties
  GameController3 ids and durations from the profile; incremental ones add
  ``penalty_duration_increment_s`` per earlier incremental penalty of the team. Timers run in
  Ready and Playing (motion in Standby: Playing only) and stop at 0; motion-in-Set and
  motion-in-Standby penalties are lifted automatically at 0 (the robot stays in place), the
  others are lifted by the referee, which places the robot at its return position
  (``placement.return_pose``). Removed robots are placed off the carpet
  (``placement.removal_pose``). Starting a set play from a halted state stops all penalty
  timers (the robots come back), as GameController3 does.

Team messages
  ``GcInput.team_messages_sent`` of tick k counts iff the state at the end of step k-1 (the
  state of the previous ``GcAnswer``) is Standby, Ready, Set or Playing and the phase is not
  the penalty shoot-out. A message when the budget is used up, or one longer than
  ``max_message_bytes`` (if the input carries sizes), is illegal communication: the team's
  score becomes 0 and later goals do not count. An illegal message still uses budget.

Automatic referee
  ``game_controller.referee.AutoReferee`` turns ``GcInput.facts`` into calls (goals, ball out,
  pushing, leaving the field, positions, fallen/inactive robots, game stuck, ...).

Every call is a ``GcDecision`` (``decisions``, ``drain_decisions()``, ``last_decisions``);
``summary()`` is the ``gc`` block of the match summary. Manual commands: ``apply``.

Team identity: inside the simulator teams are 1 and 2 (team 1 first); on the wire they are
``config.team_numbers``, and the team attacking +x comes first in ``teams`` (GameController3
puts the team defending the left goal first).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field as dc_field
from pathlib import Path
from typing import Any

from game_controller import commands as c
from game_controller import placement
from game_controller.decisions import GcDecision
from game_controller.profile import (
    DEFAULT_PROFILE, PENALTY_NAMES, SET_PLAY_NAMES, RuleProfile, load_profile, resolve,
)
from game_controller.summary import build_summary
from game_controller.wire import (
    KICKING_TEAM_NONE, MAX_NUM_PLAYERS, CompetitionPhase, ControlData, GamePhase, GameState,
    Penalty, ReturnData, RobotInfo, SetPlay, TeamColour, TeamInfo, WireError,
    decode_return_data, encode_control_data,
)
from match_runtime.config import MatchConfig
from match_runtime.field import FIELD, FieldDimensions
from match_runtime.messages import GcAnswer, GcInput, PlaceBall, Pose2D, SetGameState, TeleportRobot

PACKET_PERIOD_MS = 500
CONNECTED_WITHIN_MS = 2000  # the GameController shows a robot as connected if heard within 2 s
COMPETITION_TYPE = 0
TEAM_COLOURS = ((TeamColour.BLUE, TeamColour.YELLOW), (TeamColour.RED, TeamColour.BLACK))
INITIAL_MESSAGE_BUDGET = 1200  # champions_cup / challenge_shield (kept for old imports)

INITIAL, STANDBY, READY, SET, PLAYING, FINISHED, TIMEOUT = (
    "initial", "standby", "ready", "set", "playing", "finished", "timeout")
STATES = (INITIAL, STANDBY, READY, SET, PLAYING, FINISHED, TIMEOUT)
FIRST_HALF, SECOND_HALF, SHOOTOUT = "first_half", "second_half", "penalty_shootout"
NO_SET_PLAY = "none"

_WIRE_STATE = {INITIAL: GameState.INITIAL, STANDBY: GameState.STANDBY, READY: GameState.READY,
               SET: GameState.SET, PLAYING: GameState.PLAYING, FINISHED: GameState.FINISHED,
               TIMEOUT: GameState.INITIAL}
_WIRE_SET_PLAY = {NO_SET_PLAY: SetPlay.NONE, "kick_off": SetPlay.NONE, "kick_in": SetPlay.KICK_IN,
                  "goal_kick": SetPlay.GOAL_KICK, "corner_kick": SetPlay.CORNER_KICK,
                  "pushing_free_kick": SetPlay.PUSHING_FREE_KICK,
                  "penalty_kick": SetPlay.PENALTY_KICK}
PENALTY_IDS: dict[str, Penalty] = {name: Penalty[name.upper()] for name in PENALTY_NAMES}
STATE_NAMES: dict[GameState, str] = {state: state.name.lower() for state in GameState}
STATES_BY_NAME: dict[str, GameState] = {name: state for state, name in STATE_NAMES.items()}
BUDGET_COUNTED_STATES = frozenset({STANDBY, READY, SET, PLAYING})
IN_PLACE_PENALTIES = frozenset({"illegal_motion_in_set", "illegal_motion_in_standby", "manual"})
EXPIRING_PENALTIES = frozenset({"illegal_motion_in_set", "illegal_motion_in_standby"})
_ALL = frozenset(STATES)
_PENALTY_STATES = {
    "request_for_pickup": _ALL,
    "manual": _ALL,
    "illegal_position": frozenset({READY, SET, PLAYING}),
    "illegal_position_in_set": frozenset({SET}),
    "illegal_motion_in_standby": frozenset({STANDBY}),
    "illegal_motion_in_set": frozenset({SET}),
    "inactive_player": frozenset({READY, SET, PLAYING}),
    "local_game_stuck": frozenset({PLAYING}),
    "illegal_ball_contact": frozenset({READY, PLAYING}),
    "player_stance": frozenset({READY, SET, PLAYING}),
    "player_pushing": frozenset({READY, SET, PLAYING}),
    "leaving_the_field": frozenset({READY, SET, PLAYING}),
}
_NOT_IN_SHOOTOUT = frozenset({"illegal_position", "illegal_position_in_set",
                              "illegal_motion_in_standby", "local_game_stuck"})


@dataclass
class _Game:
    """What GameController3 calls the game: the part the broadcast (and its delay) shows."""

    primary_ms: int
    kicking_team: int
    phase: str = FIRST_HALF
    state: str = INITIAL
    set_play: str = NO_SET_PLAY
    score: list[int] = dc_field(default_factory=lambda: [0, 0])
    clock_started: bool = False
    secondary_ms: int | None = None  # None: stopped
    secondary_kind: str = ""  # "ready", "set_play", "half_time", "timeout"
    penalty_shot: list[int] = dc_field(default_factory=lambda: [0, 0])
    shot_mask: list[int] = dc_field(default_factory=lambda: [0, 0])

    def copy(self) -> _Game:
        return dataclasses.replace(self, score=list(self.score), penalty_shot=list(self.penalty_shot),
                                   shot_mask=list(self.shot_mask))


@dataclass
class _RobotPenalty:
    name: str
    remaining_ms: int | None  # None: timer stopped (the penalty can be lifted)
    removed: bool  # placed off the field
    since_ms: int


@dataclass
class _Delay:
    game: _Game
    until_ms: int
    reason: str


class GameControllerRules:
    """Referee state machine: feed one ``GcInput`` per tick, get one ``GcAnswer``."""

    def __init__(self, config: MatchConfig, field: FieldDimensions = FIELD,
                 profile: RuleProfile | str | Path | None = None) -> None:
        from game_controller.referee import AutoReferee  # the referee calls back into the rules

        self.config = config
        self.field = field
        if profile is None:
            profile = getattr(config, "rules", None) or DEFAULT_PROFILE
        self.profile = profile if isinstance(profile, RuleProfile) else load_profile(profile)
        self.times = resolve(self.profile, config)
        kick_off = self.profile.referee.kick_off_team
        self.game = _Game(primary_ms=self.times.half_ms, kicking_team=kick_off)
        self.first_kick_off_team = kick_off
        self.plus_x_team = 1  # the team attacking the goal at +x (team 1 in the first half)
        self.penalties: dict[tuple[int, int], _RobotPenalty] = {}
        self.penalty_counter = [0, 0]
        self.timeout_budget = [self.profile.timeouts_per_team] * 2
        self.messages_used = [0, 0]
        self.message_allowance = [self.profile.messages_per_team] * 2
        self.illegal_communication = [False, False]
        self.goalkeeper = [1, 1]
        self.shootout_selection: dict[int, int] = {}  # team -> the one player not substitute
        self.packet_number = 0  # number of the next packet
        self.rejected_return_packets = 0
        self.last_heard_ms: dict[tuple[int, int], int] = {}
        self.last_return: dict[tuple[int, int], ReturnData] = {}
        self.now_ms: int | None = None  # sim time of the last step
        self.state_since_ms = 0
        self.set_play_since_ms = 0
        self.decisions: list[GcDecision] = []
        self.last_decisions: list[GcDecision] = []
        self._drained = 0
        self._step_start = 0
        self._requests: list[TeleportRobot | PlaceBall] = []
        self._delay: _Delay | None = None
        self._hold = False  # a manual Initial/Standby/Finished: no automatic start
        self._started = False
        self._count_state = (INITIAL, FIRST_HALF)
        self._last_signature: tuple | None = None
        self._switch_half_ms: int | None = None
        self._auto: tuple[str, int] | None = None  # (call, ms left) of the referee's next call
        self._rewind_ms: int | None = None
        self._game_over = False
        self.referee = AutoReferee(self)

    # ======================================================================= public API
    def step(self, inp: GcInput) -> GcAnswer:
        now = inp.sim_time_ms
        dt = 0 if self.now_ms is None else max(0, now - self.now_ms)
        self._count_messages(inp)
        self._receive_returns(inp)
        self.now_ms = now
        self._advance(dt)
        if not self._started:
            self._started = True
            self._start_sequence("the game starts", source="referee")
        self._automatic_calls()
        self.referee.observe(inp.facts, now)
        self._check_clock()
        packet = None
        signature = self._signature()
        if signature != self._last_signature or now % PACKET_PERIOD_MS == 0:
            packet = encode_control_data(self.control_data())
            self.packet_number = (self.packet_number + 1) % 256
            self._last_signature = signature
        requests, self._requests = self._requests, []
        self.last_decisions = self.decisions[self._step_start:]
        self._step_start = len(self.decisions)
        self._count_state = (self.game.state, self.game.phase)
        left = self.message_budget
        return GcAnswer(tick=inp.tick, control_packet=packet, requests=requests,
                        score=(self.game.score[0], self.game.score[1]), state=self.state_name,
                        decisions=list(self.last_decisions), plus_x_team=self.plus_x_team,
                        phase=self.game.phase, game_over=self._game_over,
                        budget_used=(self.messages_used[0], self.messages_used[1]),
                        budget_left=(left[0], left[1]),
                        illegal_communication=(self.illegal_communication[0], self.illegal_communication[1]))

    def apply(self, command: Any) -> None:
        """A manual command (``SetGameState`` or one of ``game_controller.commands``); takes
        effect at once, its placements and broadcast go out with the next step. Raises
        ValueError (and changes nothing) for an unknown or illegal command."""
        if isinstance(command, SetGameState):
            self.set_game_state(command.state, command.kicking_team)
        elif isinstance(command, c.GcPenalize):
            self.penalize(command.team, command.player, command.penalty, reason=command.reason,
                          source="manual")
        elif isinstance(command, c.GcUnpenalize):
            self.unpenalize(command.team, command.player, force=True, reason="manual",
                            source="manual")
        elif isinstance(command, c.GcSetPlay):
            ball = None if command.x_mm is None or command.y_mm is None else (command.x_mm, command.y_mm)
            self.start_set_play(command.kind, command.team, reason="manual", source="manual", ball=ball)
        elif isinstance(command, c.GcBallFree):
            self.ball_free(reason="manual", source="manual")
        elif isinstance(command, c.GcGoal):
            self.goal(command.team, reason="manual", source="manual")
        elif isinstance(command, c.GcTimeout):
            self.timeout(command.team, source="manual")
        elif isinstance(command, c.GcEndTimeout):
            self.end_timeout(source="manual")
        elif isinstance(command, c.GcGlobalGameStuck):
            self.global_game_stuck(reason="manual", source="manual")
        elif isinstance(command, c.GcFinishHalf):
            self.finish_half(reason="manual", source="manual")
        elif isinstance(command, c.GcAddExtraTime):
            self.add_extra_time(source="manual")
        elif isinstance(command, c.GcStartPenaltyShootout):
            self.start_penalty_shootout(force=command.force, source="manual")
        else:
            raise ValueError(f"unknown game-controller command {type(command).__name__}")

    # ----------------------------------------------------------------------- views
    @property
    def state_name(self) -> str:
        return self.game.state

    @property
    def state(self) -> GameState:
        """The true state as a wire state (a timeout is INITIAL, as on the wire)."""
        return _WIRE_STATE[self.game.state]

    @property
    def phase(self) -> str:
        return self.game.phase

    @property
    def set_play(self) -> str:
        return self.game.set_play

    @property
    def kicking_team(self) -> int:
        return self.game.kicking_team

    @property
    def first_half(self) -> bool:
        return self.game.phase == FIRST_HALF

    @property
    def score(self) -> list[int]:
        return self.game.score

    @property
    def message_budget(self) -> tuple[int, int]:
        """Messages left per team (negative when a team went beyond its budget)."""
        return (self.message_allowance[0] - self.messages_used[0],
                self.message_allowance[1] - self.messages_used[1])

    @property
    def secs_remaining(self) -> int:
        return max(0, math.ceil(self.game.primary_ms / 1000))

    @property
    def broadcast_state_name(self) -> str:
        """The state the robots are told (lags the true one during a delay)."""
        return self._broadcast_game().state

    @property
    def game_over(self) -> bool:
        return self._game_over

    def attack_sign(self, team: int) -> int:
        """+1 when ``team`` attacks the goal at +x now."""
        return 1 if team == self.plus_x_team else -1

    def defend_sign(self, team: int) -> int:
        return -self.attack_sign(team)

    def penalty_of(self, team: int, player: int) -> str:
        """``"none"``, ``"substitute"`` or the penalty name of a robot."""
        if not 1 <= player <= MAX_NUM_PLAYERS or team not in (1, 2):
            return "substitute"
        if player > self.config.players[team - 1]:
            return "substitute"
        if self.game.phase == SHOOTOUT and self.shootout_selection.get(team) != player:
            return "substitute"
        pen = self.penalties.get((team, player))
        return pen.name if pen is not None else "none"

    def is_penalized(self, team: int, player: int) -> bool:
        return self.penalty_of(team, player) != "none"

    def penalty_remaining_ms(self, team: int, player: int) -> int | None:
        pen = self.penalties.get((team, player))
        return None if pen is None else pen.remaining_ms

    def is_connected(self, team: int, player: int) -> bool:
        """Heard from within the last 2 s of sim time (as the GameController shows it)."""
        heard = self.last_heard_ms.get((team, player))
        return heard is not None and self.now_ms is not None and \
            self.now_ms - heard <= CONNECTED_WITHIN_MS

    def drain_decisions(self) -> list[GcDecision]:
        """Decisions not drained before (for the match log)."""
        out = self.decisions[self._drained:]
        self._drained = len(self.decisions)
        return out

    def summary(self) -> dict[str, Any]:
        left = self.message_budget
        return build_summary(
            self.decisions, final_state=self.state_name, phase=self.game.phase,
            score=(self.game.score[0], self.game.score[1]),
            budget_used=(self.messages_used[0], self.messages_used[1]),
            budget_left=(left[0], left[1]),
            illegal_communication=(self.illegal_communication[0], self.illegal_communication[1]),
            game_over=self._game_over, profile=self.profile.name)

    def control_data(self) -> ControlData:
        """The broadcast now (packet_number is that of the next packet)."""
        game = self._broadcast_game()
        teams = []
        for team in (self.plus_x_team, 3 - self.plus_x_team):
            index = team - 1
            players = tuple(RobotInfo(*self._wire_penalty(team, number))
                            for number in range(1, MAX_NUM_PLAYERS + 1))
            field_colour, keeper_colour = TEAM_COLOURS[index]
            left = self.message_allowance[index] - self.messages_used[index]
            teams.append(TeamInfo(
                team_number=self.config.team_numbers[index],
                field_player_colour=field_colour,
                goalkeeper_colour=keeper_colour,
                goalkeeper=self._wire_goalkeeper(team),
                score=min(game.score[index], 255),
                penalty_shot=min(game.penalty_shot[index], 255),
                single_shots=game.shot_mask[index] & 0xFFFF,
                message_budget=min(max(left, 0), 65535),
                players=players,
            ))
        if game.state == TIMEOUT:
            game_phase = GamePhase.TIMEOUT
        elif game.phase == SHOOTOUT:
            game_phase = GamePhase.PENALTY_SHOOT_OUT
        else:
            game_phase = GamePhase.NORMAL
        return ControlData(
            packet_number=self.packet_number,
            players_per_team=self.times.players_per_team,
            competition_phase=CompetitionPhase.PLAYOFF if self.profile.long_game
            else CompetitionPhase.ROUND_ROBIN,
            competition_type=COMPETITION_TYPE,
            game_phase=game_phase,
            state=_WIRE_STATE[game.state],
            set_play=_WIRE_SET_PLAY[game.set_play],
            first_half=game.phase == FIRST_HALF,
            kicking_team=(self.config.team_numbers[game.kicking_team - 1]
                          if game.kicking_team in (1, 2) else KICKING_TEAM_NONE),
            secs_remaining=_clamp_i16(math.ceil(game.primary_ms / 1000)),
            secondary_time=_clamp_i16(math.ceil(game.secondary_ms / 1000))
            if game.secondary_ms is not None else 0,
            teams=(teams[0], teams[1]),
        )

    # ======================================================================= calls
    def set_game_state(self, state: str, kicking_team: int = 0) -> None:
        """Manual state change (set-ups, tests). ``kicking_team`` 1 or 2, 0 keeps the current
        one. Initial, Standby and Finished hold (no automatic start); Ready starts a kick-off,
        Set waits for the automatic whistle, Playing plays on without a set play."""
        name = state.lower() if isinstance(state, str) else state
        if name not in STATES_BY_NAME:
            raise ValueError(f"SetGameState: unknown state {state!r}; expected one of "
                             f"{', '.join(STATES_BY_NAME)}")
        if kicking_team not in (0, 1, 2):
            raise ValueError(f"SetGameState: kicking_team {kicking_team} is not 0, 1 or 2")
        g = self.game
        self._cancel_delay()
        self._started = True
        self._auto = None
        if kicking_team:
            g.kicking_team = kicking_team
        reason = "manual state change"
        if name in (INITIAL, STANDBY, FINISHED):
            self._hold = True
            g.set_play = NO_SET_PLAY
            g.secondary_ms, g.secondary_kind = None, ""
            self._switch_half_ms = None
            self._enter(name, reason, "manual")
            return
        self._hold = False
        if name == READY:
            self._start_set_play("kick_off", g.kicking_team, reason, "manual", ball=None)
            return
        if name == SET:
            if g.set_play not in ("kick_off", "penalty_kick"):
                g.set_play = "kick_off"
            g.secondary_ms, g.secondary_kind = None, ""
            self._enter(SET, reason, "manual")
            self._auto = ("whistle", self.times.set_ms)
            self.referee.on_set()
            return
        g.set_play = NO_SET_PLAY
        g.secondary_ms, g.secondary_kind = None, ""
        self._rewind_ms = None
        self._enter(PLAYING, reason, "manual")

    def penalize(self, team: int, player: int, penalty: str, reason: str = "manual",
                 source: str = "manual", facts: dict[str, Any] | None = None) -> str:
        """Penalize a robot; returns the penalty given. Raises ValueError when illegal."""
        g = self.game
        self._check_robot(team, player)
        if penalty not in PENALTY_NAMES:
            raise ValueError(f"penalize: unknown penalty {penalty!r}; expected one of "
                             f"{', '.join(PENALTY_NAMES)}")
        name = "illegal_position_in_set" if penalty == "illegal_position" and g.state == SET else penalty
        current = self.penalty_of(team, player)
        if current == "substitute":
            raise ValueError(f"penalize: {team}.{player} is a substitute")
        if current != "none" and (name != "request_for_pickup" or current == "request_for_pickup"):
            raise ValueError(f"penalize: {team}.{player} is already penalized ({current})")
        if g.state not in _PENALTY_STATES[name] or (g.phase == SHOOTOUT and name in _NOT_IN_SHOOTOUT):
            raise ValueError(f"penalize: {name} is not possible in {g.state} ({g.phase})")
        params = self.profile.penalty(name)
        duration = round(params.duration_s * 1000)
        if params.incremental:
            duration += round(self.profile.penalty_duration_increment_s * 1000) * self.penalty_counter[team - 1]
        previous = self.penalties.get((team, player))
        if name == "request_for_pickup" and g.state in (INITIAL, FINISHED, TIMEOUT):
            remaining: int | None = None
        elif name == "request_for_pickup" and previous is not None:
            extra = duration - round(self.profile.penalty(previous.name).duration_s * 1000)
            remaining = (previous.remaining_ms or 0) + max(0, extra)
        else:
            remaining = duration
        removed = name not in IN_PLACE_PENALTIES or (previous is not None and previous.removed)
        self.penalties[(team, player)] = _RobotPenalty(name, remaining, removed, self._now())
        if params.incremental:
            self.penalty_counter[team - 1] += 1
        self._decide("penalty", team, player, name, reason, source,
                     {"penalty_id": int(PENALTY_IDS[name]),
                      "duration_s": None if remaining is None else remaining / 1000,
                      "team_penalty_count": self.penalty_counter[team - 1], **(facts or {})})
        if removed and not (previous is not None and previous.removed):
            ball = self.referee.ball_mm()
            pose = placement.removal_pose(self.defend_sign(team), player, ball[1], self.field)
            self._teleport(team, player, pose, f"removed for {name}")
        return name

    def unpenalize(self, team: int, player: int, force: bool = False, reason: str = "manual",
                   source: str = "manual") -> None:
        """Lift a penalty. Without ``force`` only once its time is over (motion in Set /
        Standby also during that state). A removed robot goes to its return position."""
        self._check_robot(team, player)
        pen = self.penalties.get((team, player))
        if pen is None or self.penalty_of(team, player) == "substitute":
            raise ValueError(f"unpenalize: {team}.{player} is not penalized")
        g = self.game
        if not force and not (pen.remaining_ms in (None, 0)
                              or (pen.name == "illegal_motion_in_set" and g.state == SET)
                              or (pen.name == "illegal_motion_in_standby" and g.state == STANDBY)):
            raise ValueError(f"unpenalize: {team}.{player} still has {pen.remaining_ms} ms of {pen.name}")
        del self.penalties[(team, player)]
        self._decide("unpenalize", team, player, pen.name, reason, source,
                     {"penalty_id": int(PENALTY_IDS[pen.name]),
                      "penalized_s": (self._now() - pen.since_ms) / 1000})
        if pen.removed:
            pose = placement.return_pose(self.defend_sign(team), self.referee.ball_mm(),
                                         self.referee.occupied(exclude=(team, player)),
                                         2 * self.profile.referee.robot_radius_mm + 100.0, self.field)
            self._teleport(team, player, pose, f"returned after {pen.name}")

    def start_set_play(self, kind: str, team: int, reason: str = "manual", source: str = "manual",
                       ball: tuple[float, float] | None = None,
                       facts: dict[str, Any] | None = None) -> None:
        """Call a set play (GameController3 ``StartSetPlay``); raises ValueError when illegal."""
        g = self.game
        if kind not in SET_PLAY_NAMES:
            raise ValueError(f"set play: unknown kind {kind!r}; expected one of {', '.join(SET_PLAY_NAMES)}")
        if team not in ((0, 1, 2) if kind == "kick_off" else (1, 2)):
            raise ValueError(f"set play: team {team} is not valid for {kind}")
        if g.phase == SHOOTOUT:
            raise ValueError("set play: not in the penalty shoot-out")
        if kind == "kick_off":
            allowed = (STANDBY,) if self.profile.has_standby else (INITIAL, TIMEOUT)
            if g.state not in allowed:
                raise ValueError(f"set play: a kick-off starts from {' or '.join(allowed)}, not {g.state}")
        elif g.state != PLAYING or (g.set_play != NO_SET_PLAY and g.kicking_team == team):
            raise ValueError(f"set play: {kind} for team {team} is not possible in {g.state} "
                             f"(set play {g.set_play}, kicking team {g.kicking_team})")
        self._start_set_play(kind, team, reason, source, ball, facts)

    def ball_free(self, reason: str = "manual", source: str = "manual") -> None:
        g = self.game
        if g.state != PLAYING or g.set_play == NO_SET_PLAY:
            raise ValueError("ball free: no set play is running")
        self._finish_set_play(reason, source)

    def goal(self, team: int, reason: str = "manual", source: str = "manual",
             facts: dict[str, Any] | None = None) -> None:
        g = self.game
        if team not in (1, 2):
            raise ValueError(f"goal: team {team} is not 1 or 2")
        if g.state != PLAYING:
            raise ValueError(f"goal: only in playing, not {g.state}")
        if g.phase == SHOOTOUT and team != g.kicking_team:
            raise ValueError(f"goal: team {team} is not taking the penalty shot")
        self._cancel_delay()
        index, other = team - 1, 2 - team
        illegal = self.illegal_communication[index]
        difference = self.profile.mercy_rule_score_difference
        mercy = (g.phase != SHOOTOUT and not illegal and difference > 0
                 and g.score[index] + 1 >= g.score[other] + difference)
        if g.phase != SHOOTOUT and not mercy:
            self._fork(round(self.profile.delay_after_goal_s * 1000), "delay after goal")
        facts = dict(facts or {})
        if illegal:
            self._decide("goal_not_counted", team, 0, g.phase,
                         f"{reason}; team {team} has illegal communication", source, facts)
        else:
            g.score[index] += 1
            self._decide("goal", team, 0, g.phase, reason, source,
                         {**facts, "score": [g.score[0], g.score[1]]})
        if self._delay is not None and illegal:
            self._delay.game.score[index] = g.score[index]
        if mercy:
            self._decide("mercy_rule", team, 0, "", f"score difference {difference} reached", source,
                         {"score": [g.score[0], g.score[1]]})
            self._stop_penalty_timers()
            g.phase = SECOND_HALF
            self._finish_half("mercy rule", source)
        elif g.phase != SHOOTOUT:
            self._start_set_play("kick_off", 3 - team, "kick-off for the other team after the goal",
                                 source, ball=(0.0, 0.0), keep_delay=True)
        else:
            g.shot_mask[index] |= 1 << max(g.penalty_shot[index] - 1, 0)
            self._finish_penalty_shot("goal from the penalty shot", source)

    def timeout(self, team: int = 0, source: str = "manual") -> None:
        """A timeout for ``team`` (1, 2) or a referee timeout (0)."""
        g = self.game
        if team not in (0, 1, 2):
            raise ValueError(f"timeout: team {team} is not 0, 1 or 2")
        if g.state in (PLAYING, FINISHED):
            raise ValueError(f"timeout: not possible in {g.state}")
        if g.phase == SHOOTOUT and g.state not in (INITIAL, TIMEOUT):
            raise ValueError("timeout: in the shoot-out only before a penalty shot")
        if g.set_play not in (NO_SET_PLAY, "kick_off"):
            raise ValueError(f"timeout: not during a {g.set_play}")
        if team and self.timeout_budget[team - 1] <= 0:
            raise ValueError(f"timeout: team {team} has no timeout left")
        self._cancel_delay()
        self._stop_penalty_timers()
        facts: dict[str, Any] = {}
        if g.phase != SHOOTOUT:
            if team:
                g.kicking_team = 3 - team
            if self._rewind_ms:
                g.primary_ms += self._rewind_ms
                facts["clock_rewound_s"] = self._rewind_ms / 1000
            self._rewind_ms = None
        duration = round((self.profile.timeout_s if team else self.profile.referee_timeout_s) * 1000)
        if g.state == TIMEOUT or (g.state == INITIAL and g.phase == SECOND_HALF and g.secondary_ms is not None):
            g.secondary_ms = (g.secondary_ms or 0) + duration
        else:
            g.secondary_ms = duration
        g.secondary_kind = "timeout"
        self._switch_half_ms = None
        g.set_play = NO_SET_PLAY
        self._auto = None
        if team:
            self.timeout_budget[team - 1] -= 1
        self._decide("timeout", team, 0, "team" if team else "referee",
                     f"timeout for {'team ' + str(team) if team else 'the referee'}", source,
                     {**facts, "duration_s": duration / 1000})
        self._enter(TIMEOUT, "timeout", source)

    def end_timeout(self, source: str = "manual") -> None:
        g = self.game
        if g.state != TIMEOUT:
            raise ValueError("end timeout: no timeout is running")
        self._cancel_delay()
        g.secondary_ms, g.secondary_kind = None, ""
        self._hold = False
        if g.phase == SHOOTOUT:
            self._enter(INITIAL, "the timeout is over", source)
            self._auto = ("penalty_shot", round(self.profile.referee.penalty_shot_prepare_s * 1000))
        else:
            self._start_sequence("the timeout is over", source)

    def global_game_stuck(self, reason: str = "manual", source: str = "manual",
                          facts: dict[str, Any] | None = None) -> None:
        g = self.game
        if g.state != PLAYING or g.phase == SHOOTOUT:
            raise ValueError("global game stuck: only in playing")
        self._decide("global_game_stuck", 0, 0, "", reason, source, facts or {})
        self._start_set_play("kick_off", 0, f"dropped ball: {reason}", source, ball=(0.0, 0.0))

    def finish_half(self, reason: str = "manual", source: str = "manual") -> None:
        g = self.game
        if g.phase == SHOOTOUT or g.state not in (PLAYING, READY, SET):
            raise ValueError(f"finish half: not possible in {g.state} ({g.phase})")
        self._finish_half(reason, source)

    def add_extra_time(self, source: str = "manual") -> None:
        g = self.game
        if g.phase == SHOOTOUT or g.state == PLAYING or g.primary_ms + 60_000 >= self.times.half_ms:
            raise ValueError("extra time: not possible now")
        g.primary_ms += 60_000
        for index in range(2):
            if not self.illegal_communication[index]:
                self.message_allowance[index] += self.profile.messages_per_team_per_extra_minute
        self._decide("extra_time", 0, 0, "60", "one minute of extra time", source,
                     {"message_allowance": list(self.message_allowance)})

    def start_penalty_shootout(self, force: bool = False, source: str = "manual") -> None:
        g = self.game
        if g.phase != SECOND_HALF or g.state != FINISHED or (g.score[0] != g.score[1] and not force):
            raise ValueError("penalty shoot-out: only after a tied second half")
        self._cancel_delay()
        self.penalties.clear()
        self.shootout_selection = {}
        g.phase = SHOOTOUT
        g.set_play = NO_SET_PLAY
        g.kicking_team = 1
        g.primary_ms, g.secondary_ms, g.secondary_kind = 0, None, ""
        g.penalty_shot, g.shot_mask = [0, 0], [0, 0]
        self._game_over = False
        self._hold = False
        self._decide("penalty_shootout", 0, 0, "", "the penalty shoot-out starts", source, {})
        self._enter(INITIAL, "penalty shoot-out", source)
        self._auto = ("penalty_shot", round(self.profile.referee.penalty_shot_prepare_s * 1000))

    # ======================================================================= internals
    def _now(self) -> int:
        return self.now_ms if self.now_ms is not None else 0

    def _check_robot(self, team: int, player: int) -> None:
        if team not in (1, 2) or not 1 <= player <= self.config.players[team - 1]:
            raise ValueError(f"robot {team}.{player} is not in this "
                             f"{self.config.players[0]}v{self.config.players[1]} game")

    def _decide(self, kind: str, team: int, player: int, detail: str, reason: str, source: str,
                facts: dict[str, Any]) -> None:
        self.decisions.append(GcDecision(self._now(), kind, team, player, detail, reason, source,
                                         _jsonable(facts)))

    def _enter(self, state: str, reason: str, source: str) -> None:
        self.game.state = state
        self.state_since_ms = self._now()
        self._decide("state", 0, 0, state, reason, source,
                     {"phase": self.game.phase, "set_play": self.game.set_play,
                      "kicking_team": self.game.kicking_team})

    def _teleport(self, team: int, player: int, pose: Pose2D, reason: str) -> None:
        self._requests.append(TeleportRobot(team, player, pose))
        self.referee.forget(team, player, pose)
        self._decide("placement", team, player, "robot", reason, "referee",
                     {"pose": [pose.x_mm, pose.y_mm, pose.theta_rad]})

    def place_ball(self, x_mm: float, y_mm: float, reason: str, kicking_team: int = 0,
                   clear_robots: bool = True) -> None:
        """Place the ball (a ``PlaceBall`` request) and move robots off the spot."""
        self._requests.append(PlaceBall(float(x_mm), float(y_mm)))
        self.referee.ball_placed((x_mm, y_mm))
        self._decide("placement", 0, 0, "ball", reason, "referee", {"ball": [x_mm, y_mm]})
        if clear_robots:
            for (team, player), pose in self.referee.clear_spot((x_mm, y_mm), kicking_team):
                self._teleport(team, player, pose, "moved away from the placed ball")

    def _cancel_delay(self) -> None:
        if self._delay is not None:
            self._delay = None

    def _fork(self, delay_ms: int, reason: str) -> None:
        if delay_ms > 0:
            self._delay = _Delay(self.game.copy(), self._now() + delay_ms, reason)
            self._decide("delay", 0, 0, self.game.state,
                         f"{reason}: the broadcast keeps {self.game.state} for {delay_ms / 1000:g} s",
                         "timer", {"until_ms": self._now() + delay_ms})

    def _broadcast_game(self) -> _Game:
        return self._delay.game if self._delay is not None else self.game

    def _primary_runs(self, game: _Game) -> bool:
        if game.phase == SHOOTOUT:
            return game.state == PLAYING
        if game.state == PLAYING:
            return True
        if game.state in (READY, SET):
            return not self.profile.long_game and (game.clock_started or
                                                    self.profile.clock_runs_in_first_ready_set)
        return False

    def _penalty_runs(self, pen: _RobotPenalty) -> bool:
        if pen.name == "illegal_motion_in_standby":
            return self.game.state == PLAYING
        return self.game.state in (READY, PLAYING)

    def _advance(self, dt: int) -> None:
        """Let ``dt`` ms of sim time pass (in the state the game was in)."""
        if dt <= 0:
            return
        g = self.game
        if self._primary_runs(g):
            g.primary_ms -= dt
            g.clock_started = True
            if self._rewind_ms is not None and g.state in (READY, SET):
                self._rewind_ms += dt
        expired = []
        for key, pen in self.penalties.items():
            if pen.remaining_ms and self._penalty_runs(pen):
                pen.remaining_ms = max(0, pen.remaining_ms - dt)
                if pen.remaining_ms == 0 and pen.name in EXPIRING_PENALTIES:
                    expired.append(key)
        if self._delay is not None:
            delayed = self._delay.game
            if self._now() >= self._delay.until_ms:
                self._delay = None
            else:
                if self._primary_runs(delayed):
                    delayed.primary_ms -= dt
                    delayed.clock_started = True
                if delayed.secondary_ms is not None:
                    delayed.secondary_ms -= dt
                    if delayed.secondary_kind == "set_play" and delayed.secondary_ms <= 0:
                        delayed.secondary_ms, delayed.secondary_kind = None, ""
                        delayed.set_play, delayed.kicking_team = NO_SET_PLAY, 0
        # count every timer down first, then act on the ones that ran out (timers started
        # by those actions count from the next step)
        secondary_out = ""
        if g.secondary_ms is not None:
            g.secondary_ms -= dt
            if g.secondary_ms <= 0:
                secondary_out = g.secondary_kind
        switch_out = False
        if self._switch_half_ms is not None:
            self._switch_half_ms -= dt
            switch_out = self._switch_half_ms <= 0
        auto_out = ""
        if self._auto is not None and not self._hold:
            call, left = self._auto
            self._auto = (call, left - dt)
            if left - dt <= 0:
                self._auto, auto_out = None, call
        if secondary_out == "ready" and g.state == READY:
            self._wait_for_set_play("the ready time is over", "timer")
        elif secondary_out == "set_play" and g.state == PLAYING:
            self._finish_set_play("the set play time is over", "timer")
        if switch_out and not self._hold and self._switch_half_ms is not None:
            self._switch_half()
        if auto_out:
            self._run_auto(auto_out)
        for team, player in expired:
            if (team, player) in self.penalties:
                self.unpenalize(team, player, reason="the penalty time is over", source="timer")

    def _run_auto(self, call: str) -> None:
        g = self.game
        if call == "ready_call" and g.state == STANDBY:
            self._start_set_play("kick_off", g.kicking_team, "the referee calls ready", "referee")
        elif call == "whistle" and g.state == SET:
            if g.phase == SHOOTOUT:
                self._free_penalty_shot("the referee whistles the penalty shot")
            else:
                self._free_set_play("the referee whistles")
        elif call == "penalty_shot" and g.phase == SHOOTOUT and g.state in (INITIAL, FINISHED):
            if g.state == INITIAL or self._next_shot_allowed():
                self._wait_for_penalty_shot("the next penalty shot")

    def _automatic_calls(self) -> None:
        g = self.game
        if self._hold:
            return
        if (g.phase == SECOND_HALF and g.state == INITIAL and g.secondary_kind == "half_time"
                and g.secondary_ms is not None and g.secondary_ms <= 0):
            self._start_sequence("the half-time break is over", "timer")
        elif g.state == TIMEOUT and g.secondary_ms is not None and g.secondary_ms <= 0:
            self.end_timeout(source="timer")

    def _check_clock(self) -> None:
        g = self.game
        if g.phase == SHOOTOUT:
            if g.state == PLAYING and g.primary_ms <= 0:
                self._finish_penalty_shot("the penalty shot time is over", "timer")
        elif g.state in (READY, SET, PLAYING) and g.primary_ms <= 0:
            self._finish_half("the half is over", "timer")

    def _start_sequence(self, reason: str, source: str) -> None:
        """From Initial or a timeout: (Standby, then) Ready for the kick-off."""
        g = self.game
        g.set_play = NO_SET_PLAY
        if g.state not in (INITIAL, TIMEOUT):
            return
        if g.secondary_kind in ("half_time", "timeout"):
            g.secondary_ms, g.secondary_kind = None, ""
        if self.profile.has_standby:
            self._enter(STANDBY, reason, source)
            self._auto = ("ready_call", round(self.profile.referee.standby_s * 1000))
        else:
            self._start_set_play("kick_off", g.kicking_team, reason, source)

    def _stop_penalty_timers(self, keep_standby_motion: bool = False) -> None:
        for pen in self.penalties.values():
            if keep_standby_motion and pen.name == "illegal_motion_in_standby":
                continue
            pen.remaining_ms = None

    def _start_set_play(self, kind: str, team: int, reason: str, source: str,
                        ball: tuple[float, float] | None = None,
                        facts: dict[str, Any] | None = None, keep_delay: bool = False) -> None:
        g = self.game
        if not keep_delay:
            self._cancel_delay()
        if g.state != PLAYING:
            self._stop_penalty_timers(keep_standby_motion=kind == "kick_off")
        params = self.profile.set_play(kind)
        ready_ms = self.times.kick_off_ready_ms if kind == "kick_off" else round((params.ready_s or 0) * 1000)
        g.set_play = kind
        g.kicking_team = team
        self.set_play_since_ms = self._now()
        self._auto = None
        self._decide("set_play", team, 0, kind, reason, source,
                     {"state_before": g.state, "kicking_team": team, **(facts or {})})
        if ready_ms > 0:
            g.secondary_ms, g.secondary_kind = ready_ms, "ready"
            self._rewind_ms = 0
            self._enter(READY, f"{kind}: {reason}", source)
        else:
            g.secondary_ms, g.secondary_kind = round(params.duration_s * 1000), "set_play"
        self.referee.on_set_play()
        if ball is not None:
            self.place_ball(ball[0], ball[1], f"{kind} for team {team}", kicking_team=team)

    def _wait_for_set_play(self, reason: str, source: str) -> None:
        g = self.game
        g.secondary_ms, g.secondary_kind = None, ""
        self._enter(SET, reason, source)
        self._auto = ("whistle", self.times.set_ms)
        self.referee.on_set()

    def _free_set_play(self, reason: str) -> None:
        g = self.game
        if g.state != SET:
            return
        if g.set_play == NO_SET_PLAY:
            g.set_play = "kick_off"
        self._cancel_delay()
        self._fork(round(self.profile.delay_after_playing_s * 1000), "delay after playing")
        duration = round(self.profile.set_play(g.set_play).duration_s * 1000)
        if duration > 0:
            g.secondary_ms, g.secondary_kind = duration, "set_play"
        else:
            g.secondary_ms, g.secondary_kind = None, ""
            g.set_play = NO_SET_PLAY
        self._rewind_ms = None
        self.set_play_since_ms = self._now()
        self._enter(PLAYING, reason, "referee")
        self.referee.on_set_play()

    def _finish_set_play(self, reason: str, source: str) -> None:
        g = self.game
        kind, team = g.set_play, g.kicking_team
        g.secondary_ms, g.secondary_kind = None, ""
        g.set_play = NO_SET_PLAY
        g.kicking_team = 0
        self._decide("set_play_finished", team, 0, kind, reason, source, {})

    def _finish_half(self, reason: str, source: str) -> None:
        g = self.game
        self._cancel_delay()
        self._stop_penalty_timers()
        g.secondary_ms, g.secondary_kind = None, ""
        self._rewind_ms = None
        self._auto = None
        g.set_play = NO_SET_PLAY
        self._decide("half", 0, 0, g.phase, f"end of the {g.phase.replace('_', ' ')}: {reason}",
                     source, {"score": [g.score[0], g.score[1]]})
        self._enter(FINISHED, reason, source)
        if g.phase == FIRST_HALF:
            break_ms = round(self.profile.half_time_break_s * 1000)
            g.secondary_ms, g.secondary_kind = break_ms, "half_time"
            self._switch_half_ms = break_ms // 2
        elif (self.profile.referee.penalty_shootout_if_tied and g.score[0] == g.score[1]
              and g.phase == SECOND_HALF):
            self.start_penalty_shootout(source="referee")
        else:
            self._game_over = True
            self._decide("game_over", 0, 0, "", reason, source, {"score": [g.score[0], g.score[1]]})

    def _switch_half(self) -> None:
        g = self.game
        self._switch_half_ms = None
        for (team, player) in list(self.penalties):
            del self.penalties[(team, player)]
            self._decide("unpenalize", team, player, "", "half-time", "timer", {})
        self.plus_x_team = 3 - self.plus_x_team
        g.phase = SECOND_HALF
        g.kicking_team = 3 - self.first_kick_off_team
        g.primary_ms = self.times.half_ms
        g.clock_started = False
        g.set_play = NO_SET_PLAY
        self._decide("half", 0, 0, "switch", "sides switch at half-time", "timer",
                     {"plus_x_team": self.plus_x_team})
        self._enter(INITIAL, "second half", "timer")
        self.place_ball(0.0, 0.0, "second half", clear_robots=False)
        for team, player in self.config.robots():
            pose = placement.sideline_pose(self.defend_sign(team), player, self.field)
            self._teleport(team, player, pose, "to the touchline of the own half for the second half")

    # ----------------------------------------------------------------------- shoot-out
    def _next_shot_allowed(self) -> bool:
        g = self.game
        last = g.kicking_team
        nxt = 3 - last
        shots = self.profile.penalty_shots
        diff = g.score[last - 1] - g.score[nxt - 1]
        if g.penalty_shot[nxt - 1] < shots:
            remaining_next = shots - g.penalty_shot[nxt - 1]
            remaining_last = shots - g.penalty_shot[last - 1]
            return diff <= remaining_next and -diff <= remaining_last
        if g.penalty_shot[nxt - 1] < shots + self.profile.sudden_death_penalty_shots:
            return last == 1 or diff == 0
        return False

    def _wait_for_penalty_shot(self, reason: str) -> None:
        g = self.game
        if g.state == FINISHED:
            g.kicking_team = 3 - g.kicking_team
        k = g.kicking_team
        g.primary_ms = round(self.profile.penalty_shot_s * 1000)
        g.secondary_ms, g.secondary_kind = None, ""
        g.penalty_shot[k - 1] += 1
        side = self.profile.referee.penalty_shootout_goal_side
        self.plus_x_team = k if side > 0 else 3 - k
        count = self.config.players[k - 1]
        strikers = list(range(2, count + 1)) or [1]
        striker = strikers[(g.penalty_shot[k - 1] - 1) % len(strikers)]
        keeper = 1
        self.shootout_selection = {k: striker, 3 - k: keeper}
        self._decide("penalty_shot", k, striker, str(g.penalty_shot[k - 1]), reason, "referee",
                     {"keeper": [3 - k, keeper], "goal_side": side})
        self._enter(SET, reason, "referee")
        self._auto = ("whistle", self.times.set_ms)
        f = self.field
        mark = f.penalty_mark(side)
        self.place_ball(mark[0], mark[1], "penalty shot", clear_robots=False)
        striker_x = side * (f.half_length_mm - f.penalty_area_depth_mm - 100.0)
        self._teleport(k, striker, Pose2D(striker_x, 0.0, 0.0 if side > 0 else math.pi),
                       "striker of the penalty shot")
        self._teleport(3 - k, keeper, Pose2D(side * f.half_length_mm, 0.0, math.pi if side > 0 else 0.0),
                       "goalkeeper of the penalty shot")
        for team, player in self.config.robots():
            if self.shootout_selection.get(team) != player:
                pose = placement.removal_pose(self.defend_sign(team), player, 0.0, f)
                self._teleport(team, player, pose, "substitute in the penalty shoot-out")

    def _free_penalty_shot(self, reason: str) -> None:
        self._cancel_delay()
        self._fork(round(self.profile.delay_after_playing_s * 1000), "delay after playing")
        self._enter(PLAYING, reason, "referee")
        self.referee.on_set_play()

    def _finish_penalty_shot(self, reason: str, source: str) -> None:
        g = self.game
        self._cancel_delay()
        self._stop_penalty_timers()
        self._enter(FINISHED, reason, source)
        if self._next_shot_allowed():
            self._auto = ("penalty_shot", round(self.profile.referee.penalty_shot_prepare_s * 1000))
        else:
            self._game_over = True
            self._decide("game_over", 0, 0, "", "the penalty shoot-out is decided", source,
                         {"score": [g.score[0], g.score[1]]})

    # ----------------------------------------------------------------------- inputs
    def _count_messages(self, inp: GcInput) -> None:
        state, phase = self._count_state
        if state not in BUDGET_COUNTED_STATES or phase == SHOOTOUT:
            return
        sizes = getattr(inp, "team_message_sizes", None) or []  # proposed GcInput field
        for index in range(2):
            count = max(0, int(inp.team_messages_sent[index])) if index < len(inp.team_messages_sent) else 0
            if index < len(sizes) and len(sizes[index]) == count:
                for size in sizes[index]:
                    self.count_team_message(index + 1, int(size))
            else:  # no sizes (or not for every message): count only
                for _ in range(count):
                    self.count_team_message(index + 1)

    def count_team_message(self, team: int, size: int | None = None) -> None:
        """One team message of ``team`` in a counted state (``size`` in bytes when known)."""
        index = team - 1
        left = self.message_allowance[index] - self.messages_used[index]
        oversize = size is not None and size > self.profile.max_message_bytes
        self.messages_used[index] += 1
        if left <= 0 or oversize:
            g = self.game
            first = not self.illegal_communication[index]
            self.illegal_communication[index] = True
            g.score[index] = 0
            if self._delay is not None:
                self._delay.game.score[index] = 0
            if first:
                why = (f"message of {size} bytes (at most {self.profile.max_message_bytes})"
                       if oversize else f"message beyond the budget of {self.message_allowance[index]}")
                self._decide("illegal_communication", team, 0, "oversize" if oversize else "budget",
                             f"{why}: score 0, later goals do not count", "referee",
                             {"messages_used": self.messages_used[index], "size": size})

    def _receive_returns(self, inp: GcInput) -> None:
        for packet in inp.return_packets:
            try:
                data = decode_return_data(packet.payload)
            except WireError:
                self.rejected_return_packets += 1
                continue
            team = self._team_index(data.team_num)
            if (team is None or team != packet.team or data.player_num != packet.player
                    or data.player_num > self.config.players[team - 1]):
                self.rejected_return_packets += 1
                continue
            self.last_heard_ms[(team, data.player_num)] = inp.sim_time_ms
            self.last_return[(team, data.player_num)] = data

    def note_return(self, data: ReturnData, now_ms: int | None = None) -> bool:
        """Return data that came another way (the UDP bridge); False when it names no
        robot of this game."""
        team = self._team_index(data.team_num)
        if team is None or not 1 <= data.player_num <= self.config.players[team - 1]:
            self.rejected_return_packets += 1
            return False
        self.last_heard_ms[(team, data.player_num)] = self._now() if now_ms is None else now_ms
        self.last_return[(team, data.player_num)] = data
        return True

    def _team_index(self, team_number: int) -> int | None:
        for index, number in enumerate(self.config.team_numbers, start=1):
            if number == team_number:
                return index
        return None

    def _wire_penalty(self, team: int, number: int) -> tuple[Penalty, int]:
        name = self.penalty_of(team, number)
        if name == "none":
            return Penalty.NONE, 0
        if name == "substitute":
            return Penalty.SUBSTITUTE, 0
        pen = self.penalties[(team, number)]
        secs = 0 if pen.remaining_ms is None else min(255, max(0, math.ceil(pen.remaining_ms / 1000)))
        return PENALTY_IDS[name], secs

    def _signature(self) -> tuple:
        """What the broadcast shows but the clocks, budgets and penalty seconds: a change
        of it sends a packet at once."""
        b = self._broadcast_game()
        return (b.phase, b.state, _WIRE_SET_PLAY[b.set_play], b.kicking_team, tuple(b.score),
                tuple(b.penalty_shot), tuple(b.shot_mask), self.plus_x_team,
                tuple(sorted((key, pen.name) for key, pen in self.penalties.items())),
                tuple(sorted(self.shootout_selection.items())))

    def _wire_goalkeeper(self, team: int) -> int:
        if self.game.phase == SHOOTOUT:
            if team == self.game.kicking_team:
                return 0
            return self.shootout_selection.get(team, 0)
        return self.goalkeeper[team - 1]


def _clamp_i16(value: int) -> int:
    return min(max(value, -32768), 32767)


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, float):
        return round(value, 3) if math.isfinite(value) else None
    return value
