"""A pure game-controller state machine on sim time (no I/O, no wall clock, no randomness).

First, simple version of the SPL rules:

* INITIAL until the first ``step`` (sim time 0), then READY for ``config.ready_s``, SET for
  ``config.set_s``, PLAYING with the kick-off for team 1.
* The game clock (``secsRemaining``) counts down from ``config.duration_s`` while the game
  runs (READY, SET, PLAYING, so a match of ``duration_s`` sim seconds, the length the
  runtime's ``MatchConfig.total_ticks`` covers, ends in FINISHED). When it reaches 0 the
  state becomes FINISHED.
* A goal while PLAYING scores, places the ball at the centre (``PlaceBall(0, 0)``) and
  goes to READY with the kick-off for the other team, then SET, then PLAYING again.
  Goals in any other state are ignored.
* The ball leaving the field while PLAYING is put back at once (no set play yet):

  - over a touchline: on that touchline at the exit x (clamped to the goal lines);
  - over a goal line: ``BALL_OUT_GOAL_LINE_INSET_MM`` (1000 mm) in front of that goal
    line, at the exit y clamped to +-``BALL_OUT_GOAL_LINE_MAX_Y_MM`` (2000 mm).

* A control packet (``RoboCupGameControlData`` v18, see ``game_controller.wire``) goes out
  on every tick with ``sim_time_ms % 500 == 0`` and on every tick the state changed
  (including a manual ``apply``); its packetNumber counts packets and wraps at 256.
* Team-message budget: 1200 per team, reduced by ``GcInput.team_messages_sent`` on ticks
  that start in STANDBY, READY, SET or PLAYING. The internal count may go negative; the
  wire shows it clamped at 0 (the sanctions for exceeding it belong to a later version).
* Return packets are decoded strictly; bad ones (malformed, or naming another team or
  player than the channel they came on, or a player number beyond the team size) are
  counted in ``rejected_return_packets``; good ones update ``last_heard_ms``.

Team identity: inside the simulator teams are 1 and 2 (team 1 first); on the wire they
are ``config.team_numbers``. ``GcInput.facts.goal_for_team``, ``SetGameState.kicking_team``
and the keys of ``last_heard_ms`` use 1 and 2.

Extension points for the full rules (set plays, penalties, budget sanctions): the step
runs ``_count_messages``, ``_receive_returns``, ``_advance_clock``, ``_on_facts`` (goal,
ball out), ``_timed_transitions`` and ``_check_clock`` in that order; every state change
goes through ``_enter``; the broadcast is built by ``control_data``.
"""

from __future__ import annotations

import math

from game_controller.wire import (
    KICKING_TEAM_NONE, MAX_NUM_PLAYERS, CompetitionPhase, ControlData, GamePhase, GameState,
    Penalty, ReturnData, RobotInfo, SetPlay, TeamColour, TeamInfo, WireError,
    decode_return_data, encode_control_data,
)
from match_runtime.config import MatchConfig
from match_runtime.field import FIELD, FieldDimensions
from match_runtime.messages import BallOut, GcAnswer, GcInput, PlaceBall, SetGameState

PACKET_PERIOD_MS = 500
INITIAL_MESSAGE_BUDGET = 1200
CONNECTED_WITHIN_MS = 2000  # the GameController shows a robot as connected if heard within 2 s
BALL_OUT_GOAL_LINE_INSET_MM = 1000.0
BALL_OUT_GOAL_LINE_MAX_Y_MM = 2000.0
COMPETITION_TYPE = 0
TEAM_COLOURS = ((TeamColour.BLUE, TeamColour.YELLOW), (TeamColour.RED, TeamColour.BLACK))

STATE_NAMES: dict[GameState, str] = {state: state.name.lower() for state in GameState}
STATES_BY_NAME: dict[str, GameState] = {name: state for state, name in STATE_NAMES.items()}
BUDGET_COUNTED_STATES = frozenset({GameState.STANDBY, GameState.READY, GameState.SET,
                                   GameState.PLAYING})
CLOCK_RUNNING_STATES = frozenset({GameState.READY, GameState.SET, GameState.PLAYING})


class GameControllerRules:
    """Referee state machine: feed one ``GcInput`` per tick, get one ``GcAnswer``."""

    def __init__(self, config: MatchConfig, field: FieldDimensions = FIELD) -> None:
        self.config = config
        self.field = field
        self.state = GameState.INITIAL
        self.game_phase = GamePhase.NORMAL
        self.set_play = SetPlay.NONE
        self.first_half = True
        self.kicking_team = 1  # 1 or 2, 0 none
        self.score = [0, 0]  # team 1 first
        self.budget = [INITIAL_MESSAGE_BUDGET, INITIAL_MESSAGE_BUDGET]  # may go negative
        self.remaining_ms = round(config.duration_s * 1000)
        self.packet_number = 0  # number of the next packet
        self.rejected_return_packets = 0
        self.last_heard_ms: dict[tuple[int, int], int] = {}
        self.last_return: dict[tuple[int, int], ReturnData] = {}
        self.now_ms: int | None = None  # sim time of the last step
        self.state_since_ms: int | None = None  # None: set on the next step
        self._started = False
        self._changed = False
        self._requests: list[PlaceBall] = []

    # ----------------------------------------------------------------------- public
    def step(self, inp: GcInput) -> GcAnswer:
        self._requests = []
        self._count_messages(inp)
        self._receive_returns(inp)
        self._advance_clock(inp.sim_time_ms)
        if self.state_since_ms is None:
            self.state_since_ms = inp.sim_time_ms
        if not self._started:
            self._started = True
            self.kicking_team = 1
            self._enter(GameState.READY)
        self._on_facts(inp)
        self._timed_transitions()
        self._check_clock()
        packet = None
        if self._changed or inp.sim_time_ms % PACKET_PERIOD_MS == 0:
            packet = encode_control_data(self.control_data())
            self.packet_number = (self.packet_number + 1) % 256
        self._changed = False
        return GcAnswer(tick=inp.tick, control_packet=packet, requests=list(self._requests),
                        score=(self.score[0], self.score[1]), state=self.state_name)

    def apply(self, command: SetGameState) -> None:
        """Manual state change (set-ups, tests); takes effect at once, broadcast next step.

        ``command.kicking_team`` is 1 or 2, or 0 to keep the current kicking team.
        Raises ValueError for an unknown state name or kicking team.
        """
        try:
            state = STATES_BY_NAME[command.state.lower()]
        except (KeyError, AttributeError):
            raise ValueError(f"SetGameState: unknown state {command.state!r}; expected one "
                             f"of {', '.join(STATES_BY_NAME)}") from None
        if command.kicking_team not in (0, 1, 2):
            raise ValueError(f"SetGameState: kicking_team {command.kicking_team} is not 0, 1 or 2")
        if command.kicking_team:
            self.kicking_team = command.kicking_team
        self._started = True  # no automatic start after a manual command
        self._enter(state)

    @property
    def state_name(self) -> str:
        return STATE_NAMES[self.state]

    @property
    def message_budget(self) -> tuple[int, int]:
        return (self.budget[0], self.budget[1])

    @property
    def secs_remaining(self) -> int:
        return max(0, math.ceil(self.remaining_ms / 1000))

    def is_connected(self, team: int, player: int) -> bool:
        """Heard from within the last 2 s of sim time (as the GameController shows it)."""
        heard = self.last_heard_ms.get((team, player))
        return heard is not None and self.now_ms is not None and \
            self.now_ms - heard <= CONNECTED_WITHIN_MS

    def control_data(self) -> ControlData:
        """The broadcast for the current state (packet_number is that of the next packet)."""
        teams = []
        for index in range(2):
            count = self.config.players[index]
            players = tuple(RobotInfo(Penalty.NONE if number <= count else Penalty.SUBSTITUTE)
                            for number in range(1, MAX_NUM_PLAYERS + 1))
            field_colour, keeper_colour = TEAM_COLOURS[index]
            teams.append(TeamInfo(
                team_number=self.config.team_numbers[index],
                field_player_colour=field_colour,
                goalkeeper_colour=keeper_colour,
                goalkeeper=1,
                score=min(self.score[index], 255),
                penalty_shot=0,
                single_shots=0,
                message_budget=min(max(self.budget[index], 0), 65535),
                players=players,
            ))
        return ControlData(
            packet_number=self.packet_number,
            players_per_team=max(self.config.players),
            competition_phase=CompetitionPhase.ROUND_ROBIN,
            competition_type=COMPETITION_TYPE,
            game_phase=self.game_phase,
            state=self.state,
            set_play=self.set_play,
            first_half=self.first_half,
            kicking_team=(self.config.team_numbers[self.kicking_team - 1]
                          if self.kicking_team in (1, 2) else KICKING_TEAM_NONE),
            secs_remaining=min(self.secs_remaining, 32767),
            secondary_time=min(self._secondary_time(), 32767),
            teams=(teams[0], teams[1]),
        )

    # ----------------------------------------------------------------------- steps
    def _count_messages(self, inp: GcInput) -> None:
        if self.state not in BUDGET_COUNTED_STATES:
            return
        for index, sent in enumerate(inp.team_messages_sent[:2]):
            self.budget[index] -= sent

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

    def _advance_clock(self, now_ms: int) -> None:
        if self.now_ms is not None and self.state in CLOCK_RUNNING_STATES:
            self.remaining_ms -= max(0, now_ms - self.now_ms)
        self.now_ms = now_ms

    def _on_facts(self, inp: GcInput) -> None:
        if self.state != GameState.PLAYING:
            return
        facts = inp.facts
        if facts.goal_for_team in (1, 2):
            self._on_goal(facts.goal_for_team)
        elif facts.ball_out is not None:
            self._on_ball_out(facts.ball_out)

    def _on_goal(self, team: int) -> None:
        self.score[team - 1] += 1
        self.kicking_team = 3 - team
        self._requests.append(PlaceBall(0.0, 0.0))
        self._enter(GameState.READY)

    def _on_ball_out(self, out: BallOut) -> None:
        self._requests.append(self.ball_out_placement(out))

    def ball_out_placement(self, out: BallOut) -> PlaceBall:
        """Where the ball goes back after leaving the field (simple rule, see module doc)."""
        x, y = out.exit_field_mm
        half_length, half_width = self.field.half_length_mm, self.field.half_width_mm
        if out.line == "touchline":
            return PlaceBall(_clamp(x, -half_length, half_length),
                             math.copysign(half_width, y))
        if out.line == "goal_line":
            return PlaceBall(math.copysign(half_length - BALL_OUT_GOAL_LINE_INSET_MM, x),
                             _clamp(y, -BALL_OUT_GOAL_LINE_MAX_Y_MM, BALL_OUT_GOAL_LINE_MAX_Y_MM))
        raise ValueError(f"BallOut.line {out.line!r} is not 'touchline' or 'goal_line'")

    def _timed_transitions(self) -> None:
        while True:
            if self.state == GameState.READY and self._state_elapsed_ms() >= self._ready_ms:
                self._enter(GameState.SET)
            elif self.state == GameState.SET and self._state_elapsed_ms() >= self._set_ms:
                self._enter(GameState.PLAYING)
            else:
                return

    def _check_clock(self) -> None:
        if self.remaining_ms <= 0 and self.state in CLOCK_RUNNING_STATES:
            self._enter(GameState.FINISHED)

    # ----------------------------------------------------------------------- helpers
    def _enter(self, state: GameState) -> None:
        self.state = state
        self.state_since_ms = self.now_ms
        self._changed = True

    @property
    def _ready_ms(self) -> int:
        return round(self.config.ready_s * 1000)

    @property
    def _set_ms(self) -> int:
        return round(self.config.set_s * 1000)

    def _state_elapsed_ms(self) -> int:
        if self.now_ms is None or self.state_since_ms is None:
            return 0
        return self.now_ms - self.state_since_ms

    def _secondary_time(self) -> int:
        if self.state == GameState.READY:
            left = self._ready_ms - self._state_elapsed_ms()
        elif self.state == GameState.SET:
            left = self._set_ms - self._state_elapsed_ms()
        else:
            return 0
        return max(0, math.ceil(left / 1000))

    def _team_index(self, team_number: int) -> int | None:
        for index, number in enumerate(self.config.team_numbers, start=1):
            if number == team_number:
                return index
        return None


def _clamp(value: float, low: float, high: float) -> float:
    return min(max(value, low), high)
