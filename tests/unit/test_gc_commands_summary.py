"""Manual commands (game_controller.commands), decision records and the summary block."""

from __future__ import annotations

from types import SimpleNamespace

import msgspec
from test_gc_support import CONFIG, ToyWorld, gc_input

from game_controller import commands as c
from game_controller.decisions import GcDecision
from game_controller.rules import GameControllerRules
from game_controller.summary import GcSummaryBuilder
from match_runtime.messages import BallOut, SetGameState


def test_commands_round_trip_as_a_tagged_union():
    union = SetGameState | c.GcCommand
    values = [c.GcPenalize(1, 2, "player_pushing"), c.GcUnpenalize(2, 1), c.GcSetPlay("kick_in", 1, 10.0, 3000.0),
              c.GcBallFree(), c.GcGoal(2), c.GcTimeout(0), c.GcEndTimeout(), c.GcGlobalGameStuck(),
              c.GcFinishHalf(), c.GcAddExtraTime(), c.GcStartPenaltyShootout(True), SetGameState("ready", 2)]
    for value in values:
        assert msgspec.msgpack.decode(msgspec.msgpack.encode(value), type=union) == value
        assert msgspec.json.decode(msgspec.json.encode(value), type=union) == value


def test_apply_dispatches_every_command():
    rules = GameControllerRules(CONFIG)
    rules.apply(SetGameState("playing"))
    rules.apply(c.GcSetPlay("kick_in", 2, 100.0, 3000.0))
    assert rules.set_play == "kick_in"
    rules.apply(c.GcBallFree())
    assert rules.set_play == "none"
    rules.apply(c.GcPenalize(1, 2, "player_pushing"))
    rules.apply(c.GcUnpenalize(1, 2))
    rules.apply(c.GcGoal(2))
    assert rules.score == [0, 1] and rules.state_name == "ready"
    rules.apply(c.GcTimeout(1))
    assert rules.state_name == "timeout"
    rules.apply(c.GcEndTimeout())
    assert rules.state_name == "ready"  # the custom profile has no Standby
    rules.apply(c.GcFinishHalf())
    assert rules.state_name == "finished"
    rules.apply(c.GcAddExtraTime()) if rules.secs_remaining + 60 < 30 else None
    sources = {d.source for d in rules.decisions if d.kind in ("penalty", "goal", "set_play", "timeout")}
    assert sources == {"manual"}
    answer = rules.step(gc_input(0))
    assert any(r.__class__.__name__ == "PlaceBall" for r in answer.requests)  # kick-in spot, kick-off


def test_decisions_drain_and_last_decisions():
    rules = GameControllerRules(CONFIG)
    rules.step(gc_input(0))
    first = rules.drain_decisions()
    assert [d.kind for d in first][:2] == ["set_play", "state"]
    assert rules.drain_decisions() == []
    rules.apply(SetGameState("playing"))
    answer_decisions = rules.step(gc_input(1, ball_out=BallOut("touchline", (0.0, 3100.0), 1)))
    assert answer_decisions is not None
    kinds = [d.kind for d in rules.last_decisions]
    assert kinds[0] == "state" and "set_play" in kinds and "placement" in kinds
    assert rules.drain_decisions() == rules.last_decisions
    encoded = msgspec.json.encode(rules.last_decisions)
    assert msgspec.json.decode(encoded, type=list[GcDecision]) == rules.last_decisions


def test_summary_fields_and_builder_agree():
    rules = GameControllerRules(CONFIG)
    world = ToyWorld(rules)
    world.add_default_robots()
    builder = GcSummaryBuilder(rules.profile.name)
    world.sent = [1, 0]

    def add(answer):
        left = rules.message_budget
        builder.add(SimpleNamespace(
            decisions=rules.last_decisions, state=answer.state, score=answer.score, phase=rules.phase,
            budget_used=tuple(rules.messages_used), budget_left=left,
            illegal_communication=tuple(rules.illegal_communication), game_over=rules.game_over))

    while rules.state_name != "playing":
        add(world.step())
    world.sent = [0, 0]
    add(world.step(ball_out=BallOut("touchline", (500.0, -3040.0), 2)))
    world.robots[(2, 2)].y = 3600.0
    add(world.step())
    world.ball = (4650.0, 0.0)
    add(world.step(goal=1))
    while rules.state_name != "finished":
        add(world.step())
    summary = rules.summary()
    assert builder.to_dict() == summary
    assert summary["final_state"] == "finished"
    assert summary["goals"] == [{"team": 1, "sim_time": summary["goals"][0]["sim_time"],
                                 "phase": "first_half", "source": "referee"}]
    assert [(p["team"], p["player"], p["penalty"]) for p in summary["penalties"]] == \
        [(2, 2, "leaving_the_field")]
    assert summary["penalties"][0]["penalty_id"] == 6
    kinds = [(s["kind"], s["team"]) for s in summary["set_plays"]]
    assert kinds[:2] == [("kick_off", 1), ("kick_in", 1)] and ("kick_off", 2) in kinds
    assert summary["message_budget_used"][0] == rules.messages_used[0] > 0
    assert summary["message_budget_used"][1] == 0
    assert summary["message_budget_left"] == [1200 - rules.messages_used[0], 1200]
    assert summary["illegal_communication"] == [False, False]
