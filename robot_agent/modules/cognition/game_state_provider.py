"""GameStateProvider: the game as the GameController broadcasts it, for this robot.

Decodes RoboCupGameControlData (game_controller.wire) received since the last cycle;
the latest valid packet for this robot's team wins. Malformed packets are counted and
ignored (logged once); packets of other games (neither team number is ours) are ignored.
"""

from __future__ import annotations

import logging

import msgspec

from game_controller import wire
from robot_agent.framework import Inputs, Module, ModuleContext
from robot_agent.representations import FrameInfo, GameControllerPackets, GameState

log = logging.getLogger(__name__)

_STATES = {wire.GameState.INITIAL: "initial", wire.GameState.READY: "ready",
           wire.GameState.SET: "set", wire.GameState.PLAYING: "playing",
           wire.GameState.FINISHED: "finished", wire.GameState.STANDBY: "standby"}


class GameStateProvider(Module):
    REQUIRES = (GameControllerPackets, FrameInfo)
    PROVIDES = (GameState,)

    def __init__(self, params: object, context: ModuleContext) -> None:
        super().__init__(params, context)
        numbers = context.config.team_numbers
        self.team_number = numbers[context.team - 1]
        self.opponent_number = numbers[2 - context.team]
        self.state = GameState()
        self.dropped = 0
        self.received = 0

    def provide(self, inputs: Inputs) -> GameState:
        packets = inputs[GameControllerPackets].packets
        if not packets:
            return self.state
        latest: wire.ControlData | None = None
        for packet in packets:
            try:
                data = wire.decode_control_data(packet)
            except wire.WireError as error:
                if self.dropped == 0:
                    log.warning("player %d.%d: dropping malformed game-controller packet: %s",
                                self.context.team, self.context.player, error)
                self.dropped += 1
                continue
            if any(team.team_number == self.team_number for team in data.teams):
                latest = data
                self.received += 1
        if latest is not None:
            self.state = self._from_wire(latest, inputs[FrameInfo].time_ms)
        elif self.dropped != self.state.dropped_packets:
            self.state = msgspec.structs.replace(self.state, dropped_packets=self.dropped)
        return self.state

    def _from_wire(self, data: wire.ControlData, time_ms: int) -> GameState:
        index = 0 if data.teams[0].team_number == self.team_number else 1
        own, opponent = data.teams[index], data.teams[1 - index]
        player = self.context.player
        robot = own.players[player - 1] if 1 <= player <= len(own.players) else wire.RobotInfo()
        if data.kicking_team == self.team_number:
            kicking = self.context.team
        elif data.kicking_team == self.opponent_number:
            kicking = 3 - self.context.team
        else:
            kicking = 0
        return GameState(
            state=_STATES[data.state], game_phase=data.game_phase.name.lower(),
            set_play=data.set_play.name.lower(), first_half=data.first_half,
            kicking_team=kicking, own_team_index=index, own_score=own.score,
            opponent_score=opponent.score, secs_remaining=data.secs_remaining,
            secondary_time=data.secondary_time, penalty=int(robot.penalty),
            secs_till_unpenalised=robot.secs_till_unpenalised,
            message_budget=own.message_budget, last_packet_ms=time_ms,
            packets_received=self.received, dropped_packets=self.dropped)

