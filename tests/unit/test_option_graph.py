"""Option graph engine: transitions, common transitions, state and option time, parameters,
action_done, the activation path, the guards against bad graphs, determinism, DOT export."""

from __future__ import annotations

from dataclasses import dataclass, field

import msgspec
import pytest

from robot_agent.behaviour.option_graph import (
    ActiveOption,
    Frame,
    Option,
    OptionEngine,
    OptionGraph,
    OptionGraphError,
    OptionParams,
    common_transition,
    initial_state,
    state,
    target_state,
    to_dot,
)


@dataclass(frozen=True)
class Symbols:
    ball_distance_mm: float = 1000.0
    fallen: bool = False


@dataclass
class Requests:
    motion: tuple = ()
    leds: list[str] = field(default_factory=list)


F = Frame[Symbols, Requests]


class Root(Option[Symbols, Requests]):
    """Stand up when fallen; else play the ball, and celebrate once reached."""

    @common_transition(to=("get_up",))
    def fallen(self, f: F) -> str | None:
        return "get_up" if f.inputs.fallen else None

    @initial_state(to=("celebrate",), calls=("go_to_ball",))
    class play:
        def transition(self, f: F) -> str | None:
            return "celebrate" if f.action_done else None

        def action(self, f: F) -> None:
            f.call("go_to_ball")

    @state(to=("play",))
    class celebrate:
        def transition(self, f: F) -> str | None:
            return "play" if f.state_time_ms >= 500 else None

        def action(self, f: F) -> None:
            f.outputs.leds.append("green")

    @state(to=("play",), calls=("stand_up",))
    class get_up:
        def transition(self, f: F) -> str | None:
            return "play" if not f.inputs.fallen else None

        def action(self, f: F) -> None:
            f.call("stand_up")


class GoToBall(Option[Symbols, Requests]):
    class Params(OptionParams):
        distance_mm: float = 200.0
        speed_mmps: float = 250.0

    @initial_state(to=("near",), calls=("walk",))
    class far:
        def transition(self, f: F) -> str | None:
            return "near" if f.inputs.ball_distance_mm < f.params.distance_mm else None

        def action(self, f: F) -> None:
            f.call("walk", speed_mmps=f.params.speed_mmps)

    @target_state(to=("far",), calls=("stand",))
    class near:
        def transition(self, f: F) -> str | None:
            return "far" if f.inputs.ball_distance_mm > 2 * f.params.distance_mm else None

        def action(self, f: F) -> None:
            f.call("stand")


class Walk(Option[Symbols, Requests]):
    class Params(OptionParams):
        speed_mmps: float  # required

    @initial_state
    class walking:
        def action(self, f: F) -> None:
            f.outputs.motion = ("walk", f.params.speed_mmps)


class Stand(Option[Symbols, Requests]):
    @initial_state
    class standing:
        def action(self, f: F) -> None:
            f.outputs.motion = ("stand",)


class StandUp(Option[Symbols, Requests]):
    @initial_state
    class standing_up:
        def action(self, f: F) -> None:
            f.outputs.motion = ("stand_up",)


def caller(callee: str, *, name: str = "caller", declared: tuple[str, ...] | None = None,
           **params) -> type[Option[Symbols, Requests]]:
    """An option named ``name`` whose one state ``go`` calls ``callee`` with ``params``
    (declaring the calls ``declared``, by default just ``callee``)."""

    class Caller(Option[Symbols, Requests]):
        @initial_state(calls=(callee,) if declared is None else declared)
        class go:
            def action(self, f: F) -> None:
                f.call(callee, **params)

    Caller.name = name
    return Caller


OPTIONS = [Root, GoToBall, Walk, Stand, StandUp]
# a root that only plays the ball (no celebration taking go_to_ball off the path)
Chase = caller("go_to_ball", name="chase")


def make_engine(root: str = "root") -> OptionEngine[Symbols, Requests]:
    return OptionEngine(OptionGraph(OPTIONS + [Chase], root=root))


def step(engine: OptionEngine[Symbols, Requests], now_ms: int, **symbols) -> tuple[list, Requests]:
    out = Requests()
    path = engine.execute(Symbols(**symbols), out, now_ms)
    return path, out


def states(path: list[ActiveOption]) -> list[tuple[str, str]]:
    return [(entry.option, entry.state) for entry in path]


# --------------------------------------------------------------------------- behaviour
def test_first_frame_starts_every_option_in_its_initial_state():
    path, out = step(make_engine(), 0)
    assert states(path) == [("root", "play"), ("go_to_ball", "far"), ("walk", "walking")]
    assert out.motion == ("walk", 250.0)


def test_transition_runs_the_new_states_action_in_the_same_frame():
    engine = make_engine("chase")
    step(engine, 0)
    path, out = step(engine, 20, ball_distance_mm=150.0)
    assert states(path) == [("chase", "go"), ("go_to_ball", "near"), ("stand", "standing")]
    assert out.motion == ("stand",)
    # near stays while the ball is within twice the distance (no transition back yet)
    path, _ = step(engine, 40, ball_distance_mm=350.0)
    assert states(path)[1] == ("go_to_ball", "near")
    path, out = step(engine, 60, ball_distance_mm=450.0)
    assert states(path)[1:] == [("go_to_ball", "far"), ("walk", "walking")]


def test_common_transition_is_checked_before_the_states_own_transition():
    engine = make_engine()
    step(engine, 0)
    path, out = step(engine, 20, fallen=True)
    assert states(path) == [("root", "get_up"), ("stand_up", "standing_up")]
    assert out.motion == ("stand_up",)
    # fallen and in get_up: the common transition holds it there (get_up's own
    # transition is not asked); once up, get_up's transition returns to play
    path, _ = step(engine, 40, fallen=True)
    assert states(path)[0] == ("root", "get_up") and path[0].state_time_ms == 20
    path, _ = step(engine, 60)
    assert states(path)[0] == ("root", "play")


def test_state_time_counts_from_entering_the_state():
    engine = make_engine("chase")
    times = []
    for now_ms, distance in [(0, 1000.0), (100, 1000.0), (250, 1000.0), (300, 100.0), (400, 100.0)]:
        path, _ = step(engine, now_ms, ball_distance_mm=distance)
        times.append((path[1].state, path[1].state_time_ms))
    assert times == [("far", 0), ("far", 100), ("far", 250), ("near", 0), ("near", 100)]


def test_option_time_runs_across_state_changes_and_restarts_on_reactivation():
    engine = make_engine()
    step(engine, 1000)
    path, _ = step(engine, 1300, ball_distance_mm=100.0)  # go_to_ball changes state
    assert (path[1].state, path[1].state_time_ms, path[1].option_time_ms) == ("near", 0, 300)
    assert path[0].option_time_ms == 300
    step(engine, 1400, fallen=True)  # go_to_ball leaves the path for one frame
    path, _ = step(engine, 1500, ball_distance_mm=100.0)
    # back on the path: restarted in its initial state, then its transition fires
    assert (path[1].state, path[1].option_time_ms) == ("near", 0)
    assert path[0].option_time_ms == 500  # the root never left the path


def test_an_option_that_left_the_path_restarts_in_its_initial_state():
    engine = make_engine()
    step(engine, 0)
    step(engine, 20, ball_distance_mm=100.0)  # go_to_ball: near
    step(engine, 40, ball_distance_mm=100.0, fallen=True)
    path, out = step(engine, 60, ball_distance_mm=300.0)  # near would hold at 300 mm
    assert states(path)[1] == ("go_to_ball", "far")
    assert out.motion == ("walk", 250.0)


def test_action_done_is_seen_the_frame_after_the_sub_option_reached_a_target_state():
    engine = make_engine()
    step(engine, 0)
    path, out = step(engine, 20, ball_distance_mm=100.0)
    assert states(path)[:2] == [("root", "play"), ("go_to_ball", "near")] and out.leds == []
    path, out = step(engine, 40, ball_distance_mm=100.0)
    assert states(path) == [("root", "celebrate")] and out.leds == ["green"]
    # celebrate calls nothing; after 500 ms play restarts go_to_ball, whose previous
    # frame on the path was long ago: it starts in far again, action_done is False
    path, _ = step(engine, 540, ball_distance_mm=1000.0)
    assert states(path)[:2] == [("root", "play"), ("go_to_ball", "far")]
    path, _ = step(engine, 560, ball_distance_mm=1000.0)
    assert states(path)[0] == ("root", "play")


def test_action_done_reads_the_sub_option_called_in_the_previous_frame_only():
    seen = []

    class Watcher(Option[Symbols, Requests]):
        """Calls go_to_ball unless fallen; after a transition, looks on the other side."""

        @initial_state(to=("other",), calls=("go_to_ball",))
        class watch:
            def transition(self, f: F) -> str | None:
                return "other" if f.inputs.ball_distance_mm < 0.0 else None

            def action(self, f: F) -> None:
                seen.append(f.action_done)
                if not f.inputs.fallen:
                    f.call("go_to_ball")

        @state(calls=("go_to_ball",))
        class other:
            def action(self, f: F) -> None:
                seen.append(f.action_done)

    class Outer(Option[Symbols, Requests]):
        """Takes the watcher off the path while the ball is further than 5 m."""

        @initial_state(to=("away",), calls=("watcher",))
        class close:
            def transition(self, f: F) -> str | None:
                return "away" if f.inputs.ball_distance_mm > 5000.0 else None

            def action(self, f: F) -> None:
                f.call("watcher")

        @state(to=("close",), idle=True)
        class away:
            def transition(self, f: F) -> str | None:
                return "close" if f.inputs.ball_distance_mm <= 5000.0 else None

    engine = OptionEngine(OptionGraph([Outer, Watcher, GoToBall, Walk, Stand], root="outer"))
    frames = [(1000.0, False), (100.0, False), (100.0, False), (1000.0, False), (1000.0, False),
              (100.0, False), (100.0, True), (100.0, False), (100.0, False), (100.0, False),
              (9000.0, False), (100.0, False), (-1.0, False)]
    for now_ms, (distance, fallen) in enumerate(frames):
        engine.execute(Symbols(ball_distance_mm=distance, fallen=fallen), Requests(), now_ms)
    # near reached at frames 1 and 5 (seen one frame later); frame 6 calls nothing, so
    # frame 7 sees False; near again from frame 7; frame 10 takes the watcher off the
    # path, so frame 11 (restarted) sees False; frame 12 changed state: False
    assert seen == [False, False, True, True, False, False, True, False, True, True, False, False]


def test_while_the_common_transition_holds_the_states_own_transition_is_not_asked():
    class Hold(Option[Symbols, Requests]):
        @common_transition(to=("held",))
        def fallen(self, f: F) -> str | None:
            return "held" if f.inputs.fallen else None

        @initial_state(to=("free",), idle=True)
        class held:
            def transition(self, f: F) -> str | None:
                return "free"

        @state(to=("held",), idle=True)
        class free:
            def transition(self, f: F) -> str | None:
                return None

    engine = OptionEngine(OptionGraph([Hold], root="hold"))
    held = [engine.execute(Symbols(fallen=True), Requests(), t)[0].state for t in range(3)]
    assert held == ["held", "held", "held"]
    assert engine.execute(Symbols(), Requests(), 3)[0].state == "free"
    assert engine.execute(Symbols(fallen=True), Requests(), 4)[0].state == "held"


# --------------------------------------------------------------------------- parameters
def test_parameters_pass_down_with_defaults_filled_in():
    engine = OptionEngine(OptionGraph([caller("go_to_ball", distance_mm=500), GoToBall, Walk, Stand],
                                      root="caller"))
    path = engine.execute(Symbols(ball_distance_mm=450.0), Requests(), 0)
    assert path[1].params == GoToBall.Params(distance_mm=500.0, speed_mmps=250.0)
    assert path[1].state == "near"  # 450 mm is within the caller's 500 mm
    default_path, out = step(make_engine(), 0)
    assert default_path[1].params == GoToBall.Params()
    assert default_path[2].params == Walk.Params(speed_mmps=250.0)
    assert out.motion == ("walk", 250.0)


def _caller_of_walk(**params) -> OptionEngine[Symbols, Requests]:
    return OptionEngine(OptionGraph([caller("walk", **params), Walk], root="caller"))


def test_an_unknown_parameter_is_an_error_naming_option_and_parameter():
    with pytest.raises(OptionGraphError, match=r"option 'walk' has no parameter 'speed'"):
        _caller_of_walk(speed=1.0).execute(Symbols(), Requests(), 0)


def test_a_missing_or_mistyped_parameter_is_an_error():
    with pytest.raises(OptionGraphError, match=r"option 'walk'.*missing required field `speed_mmps`"):
        _caller_of_walk().execute(Symbols(), Requests(), 0)
    with pytest.raises(OptionGraphError, match=r"option 'walk'.*Expected `float`, got `str`"):
        _caller_of_walk(speed_mmps="fast").execute(Symbols(), Requests(), 0)


def test_a_root_with_required_parameters_is_rejected():
    with pytest.raises(OptionGraphError, match="root option 'walk' has parameters without defaults"):
        OptionGraph([Walk], root="walk")


# --------------------------------------------------------------------------- the path
def test_activation_path_is_plain_data_that_round_trips_through_json():
    engine = make_engine()
    step(engine, 0)
    path, _ = step(engine, 120)
    assert path == [
        ActiveOption("root", "play", Root.Params(), 120, 120),
        ActiveOption("go_to_ball", "far", GoToBall.Params(), 120, 120),
        ActiveOption("walk", "walking", Walk.Params(speed_mmps=250.0), 120, 120),
    ]
    assert engine.path is path
    decoded = msgspec.json.decode(msgspec.json.encode(path), type=list[ActiveOption])
    assert decoded[1] == ActiveOption("go_to_ball", "far", {"distance_mm": 200.0, "speed_mmps": 250.0},
                                      120, 120)


def test_the_same_inputs_give_the_same_paths_and_outputs():
    script = [(0, 1000.0, False), (20, 150.0, False), (40, 150.0, False), (60, 150.0, True),
              (90, 900.0, False), (700, 900.0, False), (720, 100.0, False)]

    def run() -> bytes:
        engine = make_engine()
        frames = []
        for now_ms, distance, fallen in script:
            path, out = step(engine, now_ms, ball_distance_mm=distance, fallen=fallen)
            frames.append((path, out.motion, out.leds))
        return msgspec.json.encode(frames)

    first = run()
    assert first == run()
    assert b'"celebrate"' in first and b'"get_up"' in first


def test_time_may_not_go_back():
    engine = make_engine()
    step(engine, 100)
    step(engine, 100)  # a frame of no time is allowed
    with pytest.raises(OptionGraphError, match="time went back: 99 ms after 100 ms"):
        step(engine, 99)


# --------------------------------------------------------------------------- bad graphs
def test_a_transition_to_an_unknown_state_is_rejected_when_the_graph_is_built():
    class Bad(Option[Symbols, Requests]):
        @initial_state(to=("nowhere",), idle=True)
        class start:
            def transition(self, f: F) -> str | None:
                return None

    with pytest.raises(OptionGraphError, match=r"option 'bad', state 'start': transition to unknown state 'nowhere'"):
        OptionGraph([Bad], root="bad")

    class BadCommon(Option[Symbols, Requests]):
        @common_transition(to=("nowhere",))
        def common(self, f: F) -> str | None:
            return None

        @initial_state(idle=True)
        class start:
            pass

    with pytest.raises(OptionGraphError, match=r"the common transition: transition to unknown state 'nowhere'"):
        OptionGraph([BadCommon], root="bad_common")


def test_a_transition_to_an_undeclared_state_is_an_error_when_it_happens():
    class Sneaky(Option[Symbols, Requests]):
        @initial_state(to=("b",), idle=True)
        class a:
            def transition(self, f: F) -> str | None:
                return "c" if f.inputs.fallen else None

        @state(idle=True)
        class b:
            pass

        @state(idle=True)
        class c:
            pass

    engine = OptionEngine(OptionGraph([Sneaky], root="sneaky"))
    assert states(engine.execute(Symbols(), Requests(), 0)) == [("sneaky", "a")]
    with pytest.raises(OptionGraphError, match=r"option 'sneaky', state 'a': the transition returned 'c', not one of \('b',\)"):
        engine.execute(Symbols(fallen=True), Requests(), 1)


def test_an_undeclared_common_transition_target_is_an_error_when_it_happens():
    class Sneaky(Option[Symbols, Requests]):
        @common_transition(to=("a",))
        def common(self, f: F) -> str | None:
            return "b"

        @initial_state(idle=True)
        class a:
            pass

        @state(idle=True)
        class b:
            pass

    with pytest.raises(OptionGraphError, match=r"common transition returned 'b', not one of \('a',\)"):
        OptionEngine(OptionGraph([Sneaky], root="sneaky")).execute(Symbols(), Requests(), 0)


def test_calling_an_unknown_option_is_rejected_when_the_graph_is_built():
    with pytest.raises(OptionGraphError, match=r"option 'root', state 'get_up' calls unknown option 'stand_up'"):
        OptionGraph([Root, GoToBall, Walk, Stand], root="root")


def test_calling_an_undeclared_option_is_an_error_when_it_happens():
    graph = OptionGraph([caller("stand", declared=("walk",)), Walk, Stand], root="caller")
    with pytest.raises(OptionGraphError, match=r"state 'go' calls 'stand', which it does not declare"):
        OptionEngine(graph).execute(Symbols(), Requests(), 0)


def test_one_sub_option_per_action_and_calls_only_from_actions():
    class Twice(Option[Symbols, Requests]):
        @initial_state(calls=("walk", "stand"))
        class go:
            def action(self, f: F) -> None:
                f.call("stand")
                f.call("walk", speed_mmps=1.0)

    with pytest.raises(OptionGraphError, match="calls a second sub-option 'walk' in one frame"):
        OptionEngine(OptionGraph([Twice, Walk, Stand], root="twice")).execute(Symbols(), Requests(), 0)

    class FromTransition(Option[Symbols, Requests]):
        @initial_state(calls=("stand",))
        class go:
            def transition(self, f: F) -> str | None:
                f.call("stand")
                return None

            def action(self, f: F) -> None:
                f.call("stand")

    with pytest.raises(OptionGraphError, match="calls 'stand' outside a state's action"):
        OptionEngine(OptionGraph([FromTransition, Stand], root="from_transition")).execute(
            Symbols(), Requests(), 0)


def test_recursion_is_rejected():
    class Pong(Option[Symbols, Requests]):
        @initial_state(calls=("stand",))
        class back:
            def action(self, f: F) -> None:
                f.call("stand")

        @state(calls=("ping",))
        class again:
            def action(self, f: F) -> None:
                f.call("ping")

    with pytest.raises(OptionGraphError, match=r"recursion: ping -> pong -> ping"):
        OptionGraph([caller("pong", name="ping"), Pong, Stand], root="ping")
    with pytest.raises(OptionGraphError, match=r"recursion: selfish -> selfish"):
        OptionGraph([caller("selfish", name="selfish")], root="selfish")


def test_a_state_without_action_must_be_declared_idle():
    class Lazy(Option[Symbols, Requests]):
        @initial_state
        class nothing:
            pass

    with pytest.raises(OptionGraphError, match=r"option 'lazy', state 'nothing' has no action: declare it idle=True"):
        OptionGraph([Lazy], root="lazy")

    class Idle(Option[Symbols, Requests]):
        @initial_state(idle=True)
        class nothing:
            pass

    engine = OptionEngine(OptionGraph([Idle], root="idle"))
    out = Requests()
    assert states(engine.execute(Symbols(), out, 0)) == [("idle", "nothing")]
    assert out == Requests()


def test_an_option_needs_one_initial_state_and_an_idle_state_no_action():
    class NoStart(Option[Symbols, Requests]):
        @state(idle=True)
        class waiting:
            pass

    with pytest.raises(OptionGraphError, match="option 'no_start' needs exactly one initial state, has none"):
        OptionGraph([NoStart], root="no_start")

    class Busy(Option[Symbols, Requests]):
        @initial_state(idle=True)
        class waiting:
            def action(self, f: F) -> None:
                f.outputs.leds.append("red")

    with pytest.raises(OptionGraphError, match="state 'waiting' is declared idle but has an action"):
        OptionGraph([Busy], root="busy")


def test_typos_duplicates_and_a_missing_root_are_rejected():
    class Typo(Option[Symbols, Requests]):
        @initial_state
        class go:
            def actoin(self, f: F) -> None:
                pass

    with pytest.raises(OptionGraphError, match=r"unknown member 'actoin'"):
        OptionGraph([Typo], root="typo")
    with pytest.raises(OptionGraphError, match="two options are named 'stand'"):
        OptionGraph([Stand, Stand], root="stand")
    with pytest.raises(OptionGraphError, match="root option 'play' is not in the graph"):
        OptionGraph([Stand], root="play")


# --------------------------------------------------------------------------- Graphviz
def test_dot_export_has_every_option_state_transition_and_call():
    graph = OptionGraph(OPTIONS, root="root")
    dot = to_dot(graph)
    lines = [line.strip() for line in dot.splitlines()]
    assert lines[0] == "digraph option_graph {" and lines[-1] == "}"
    expected = {f'subgraph "cluster_{name}" {{' for name in ("root", "go_to_ball", "walk", "stand", "stand_up")}
    expected |= {
        'label="root (root)";',
        'label="go_to_ball\\n(distance_mm = 200.0, speed_mmps = 250.0)";',
        'label="walk\\n(speed_mmps)";',
        '"go_to_ball.far" [label="far", style="rounded,bold"];',
        '"go_to_ball.near" [label="near", style="rounded", peripheries=2];',
        '"go_to_ball.far" -> "go_to_ball.near";',
        '"go_to_ball.near" -> "go_to_ball.far";',
        '"root.common" [label="common", shape=diamond];',
        '"root.common" -> "root.get_up" [style=dashed];',
        '"root.play" -> "go_to_ball.far" [lhead="cluster_go_to_ball", color=blue];',
        '"go_to_ball.far" -> "walk.walking" [lhead="cluster_walk", color=blue];',
        '"root.get_up" -> "stand_up.standing_up" [lhead="cluster_stand_up", color=blue];',
    }
    assert expected - set(lines) == set()
    edges = [line for line in lines if "->" in line]
    assert len(edges) == 5 + 1 + 4  # state transitions, common transitions, calls
    assert dot.count("{") == dot.count("}")
