"""Module framework: scheduler ordering and its errors, strict parameters, timing, debug."""

from __future__ import annotations

import json

import pytest
from msgspec import Struct

from match_runtime.config import MatchConfig
from robot_agent.framework import (
    DebugChannel,
    Inputs,
    Module,
    ModuleContext,
    ParameterError,
    Scheduler,
    SchedulerError,
    load_parameters,
)
from robot_agent.stack import RobotStack


class A(Struct, frozen=True):
    value: int = 0


class B(Struct, frozen=True):
    value: int = 0


class C(Struct, frozen=True):
    value: int = 0


class D(Struct, frozen=True):
    value: int = 0


class Sensor(Struct, frozen=True):
    value: int = 0


def _module(name: str, requires: tuple, provides: tuple, fn=None, debug: tuple = ()) -> type[Module]:
    def provide(self, inputs: Inputs):
        if fn is not None:
            return fn(self, inputs)
        total = sum(inputs[kind].value for kind in requires)
        outputs = tuple(kind(total + 1) for kind in provides)
        return outputs[0] if len(outputs) == 1 else outputs

    return type(name, (Module,), {"REQUIRES": requires, "PROVIDES": provides,
                                  "DEBUG_OUTPUTS": debug, "provide": provide})


CONTEXT = ModuleContext(team=1, player=2, config=MatchConfig())


def _make(*classes: type[Module]) -> list[Module]:
    return [cls.create(CONTEXT) for cls in classes]


def test_topological_order_follows_requires_not_declaration_order():
    modules = _make(_module("MakesC", (B,), (C,)), _module("MakesB", (A,), (B,)),
                    _module("MakesA", (Sensor,), (A,)), _module("MakesD", (A, C), (D,)))
    scheduler = Scheduler("cognition", modules, inputs=(Sensor,))
    assert scheduler.order == ("MakesA", "MakesB", "MakesC", "MakesD")
    board = {Sensor: Sensor(10)}
    scheduler.run(board)
    assert board[A] == A(11) and board[B] == B(12) and board[C] == C(13) and board[D] == D(25)


def test_independent_modules_keep_declaration_order():
    modules = _make(_module("Second", (Sensor,), (B,)), _module("First", (Sensor,), (A,)))
    assert Scheduler("motion", modules, inputs=(Sensor,)).order == ("Second", "First")


def test_two_providers_of_one_representation_are_rejected():
    modules = _make(_module("One", (), (A,)), _module("Two", (), (A,)))
    with pytest.raises(SchedulerError, match="A is provided by both One and Two"):
        Scheduler("cognition", modules, inputs=())


def test_a_module_providing_a_cycle_input_is_rejected():
    with pytest.raises(SchedulerError, match="Sensor is a cycle input and also provided by Fake"):
        Scheduler("motion", _make(_module("Fake", (), (Sensor,))), inputs=(Sensor,))


def test_missing_provider_is_rejected():
    with pytest.raises(SchedulerError, match="Needy requires B, which no module"):
        Scheduler("cognition", _make(_module("Needy", (B,), (A,))), inputs=(Sensor,))


def test_cycle_is_rejected_and_named():
    modules = _make(_module("Ma", (C,), (A,)), _module("Mb", (A,), (B,)), _module("Mc", (B,), (C,)))
    with pytest.raises(SchedulerError, match="dependency cycle") as error:
        Scheduler("cognition", modules, inputs=())
    text = str(error.value)
    for name in ("Ma", "Mb", "Mc", "requires"):
        assert name in text


def test_self_cycle_is_rejected():
    with pytest.raises(SchedulerError, match="dependency cycle"):
        Scheduler("cognition", _make(_module("Loop", (A,), (A, B))), inputs=())


def test_wrong_output_type_and_count_are_errors():
    wrong = _module("Wrong", (), (A,), fn=lambda self, inputs: B(1))
    with pytest.raises(SchedulerError, match="returned B where its PROVIDES lists A"):
        Scheduler("c", _make(wrong), inputs=()).run({})
    short = _module("Short", (), (A, B), fn=lambda self, inputs: (A(1),))
    with pytest.raises(SchedulerError, match="returned 1 representations"):
        Scheduler("c", _make(short), inputs=()).run({})


def test_missing_cycle_input_on_the_board_is_an_error():
    scheduler = Scheduler("c", _make(_module("Reads", (Sensor,), (A,))), inputs=(Sensor, B))
    with pytest.raises(SchedulerError, match="inputs missing on the blackboard: Sensor"):
        scheduler.run({})


def test_inputs_view_refuses_undeclared_reads():
    sneaky = _module("Sneaky", (Sensor,), (A,), fn=lambda self, inputs: A(inputs[B].value))
    with pytest.raises(KeyError, match="Sneaky reads B, which is not in its REQUIRES"):
        Scheduler("c", _make(sneaky), inputs=(Sensor, B)).run({Sensor: Sensor(), B: B()})


def test_timings_per_module():
    scheduler = Scheduler("c", _make(_module("Ma", (), (A,)), _module("Mb", (A,), (B,))), inputs=())
    for _ in range(3):
        scheduler.run({})
    timings = scheduler.timings()
    assert list(timings) == ["Ma", "Mb"]
    assert all(t.runs == 3 and t.last_ms >= 0.0 and t.max_ms >= t.mean_ms >= 0.0
               for t in timings.values())


def test_recorder_sees_inputs_and_outputs():
    scheduler = Scheduler("c", _make(_module("Ma", (Sensor,), (A,))), inputs=(Sensor,))
    seen = []
    scheduler.recorder = lambda name, inputs, outputs: seen.append((name, inputs, outputs))
    scheduler.run({Sensor: Sensor(4)})
    assert seen == [("Ma", {Sensor: Sensor(4)}, (A(5),))]


def test_debug_outputs_are_computed_only_when_subscribed():
    calls = []

    def provide(self, inputs):
        if self.debug_requested("expensive"):
            calls.append(1)
            self.debug("expensive", 42)
        return A(0)

    cls = _module("Debuggy", (), (A,), fn=provide, debug=("expensive",))
    channel = DebugChannel()
    channel.declare(cls.debug_names())
    module = cls.create(ModuleContext(team=1, player=1, config=MatchConfig(), debug=channel))
    scheduler = Scheduler("c", [module], inputs=())
    scheduler.run({})
    assert calls == [] and channel.take() == {}
    channel.subscribe("Debuggy.expensive")
    scheduler.run({})
    assert calls == [1] and channel.take() == {"Debuggy.expensive": 42}
    with pytest.raises(KeyError, match="no debug output"):
        channel.subscribe("Debuggy.nothing")


# --------------------------------------------------------------------------- parameters
class Inner(Struct, frozen=True, forbid_unknown_fields=True):
    gain: float = 1.0
    limit: float = 5.0


class Params(Struct, frozen=True, forbid_unknown_fields=True):
    speed_mmps: float = 100.0
    inner: Inner = Inner(gain=2.0)
    count: int = 3

    def __post_init__(self) -> None:
        if self.speed_mmps <= 0:
            raise ValueError("speed_mmps must be > 0")


def test_parameters_default_and_merge_nested_blocks_key_by_key():
    assert load_parameters(Params, None, "M") == Params()
    merged = load_parameters(Params, {"inner": {"limit": 7}}, "M")
    assert merged.inner == Inner(gain=2.0, limit=7.0)  # the block's own default gain kept
    assert merged.speed_mmps == 100.0


@pytest.mark.parametrize("overrides, fragment", [
    ({"sped_mmps": 1.0}, "unknown field `sped_mmps`"),
    ({"inner": {"gian": 1.0}}, "unknown field `gian`"),
    ({"count": 2.5}, "Expected `int`"),
    ({"count": True}, "Expected `int`"),
    ({"speed_mmps": -1.0}, "speed_mmps must be > 0"),
])
def test_parameters_are_strict_and_name_module_and_file(overrides, fragment):
    with pytest.raises(ParameterError) as error:
        load_parameters(Params, overrides, "WalkThing", "robot_1_2.json")
    text = str(error.value)
    assert fragment in text and "WalkThing" in text and "robot_1_2.json" in text


def test_stack_parameter_file_is_strict(tmp_path):
    good = tmp_path / "good.json"
    good.write_text(json.dumps({"DortmundWalkProvider": {"walking": {"maxSpeedXForward": 0.2}},
                                "PerceptOracle": {"ball": {"max_range_mm": 3000.0}}}))
    stack = RobotStack(1, 2, 1, MatchConfig(), parameter_file=good)
    walk = next(m for m in stack.motion.modules if m.name() == "DortmundWalkProvider")
    assert walk.selector.walking.params.max_speed_x_forward == 0.2
    assert stack.hardware.perception.params.ball.max_range_mm == 3000.0
    assert stack.hardware.perception.params.ball.min_range_mm == 0.0  # other ball defaults kept

    bad_block = tmp_path / "bad_block.json"
    bad_block.write_text(json.dumps({"SimpleWalker": {}}))
    with pytest.raises(ParameterError, match="bad_block.json: unknown parameter block 'SimpleWalker'"):
        RobotStack(1, 2, 1, MatchConfig(), parameter_file=bad_block)

    bad_key = tmp_path / "bad_key.json"
    bad_key.write_text(json.dumps({"SelfLocator": {"start_std": 1.0}}))
    with pytest.raises(ParameterError, match=r"bad_key.json: SelfLocator: .*unknown field `start_std`"):
        RobotStack(1, 2, 1, MatchConfig(), parameter_file=bad_key)

    not_json = tmp_path / "broken.json"
    not_json.write_text("{")
    with pytest.raises(ParameterError, match="broken.json: not valid JSON"):
        RobotStack(1, 2, 1, MatchConfig(), parameter_file=not_json)
