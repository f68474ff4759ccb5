"""An XABSL-like option graph: options are state machines that call sub-options down to
basic skills, one activation path from the root per frame (Nao Devils 2011 report, ch. 4).

An option is a class; each of its states is a nested class decorated with ``state``
(``initial_state``, ``target_state``) that holds the state's ``transition`` (the decision:
return the name of the next state, or None to stay) and its ``action`` (call one
sub-option with parameters via ``f.call`` and/or set output symbols on ``f.outputs``).
A state declares where its transition may go (``to``) and what its action may call
(``calls``); the engine checks both at run time, so the graph is data that ``to_dot``
draws. An option's ``Params`` Struct declares its typed parameters with their defaults::

    class GoToBall(Option[Symbols, Requests]):
        \"\"\"Walk to the ball until it is within ``distance_mm``; then stand (done).\"\"\"

        class Params(OptionParams):
            distance_mm: float = 200.0

        @common_transition(to=("search",))
        def ball_lost(self, f):
            return "search" if not f.inputs.ball_seen else None

        @initial_state(to=("near",), calls=("walk",))
        class far:
            def transition(self, f):
                return "near" if f.inputs.ball_distance_mm < f.params.distance_mm else None

            def action(self, f):
                f.call("walk", speed_mmps=200.0)

        @target_state(to=("far",), calls=("stand",))
        class near:
            def transition(self, f):
                return "far" if f.inputs.ball_distance_mm > 2 * f.params.distance_mm else None

            def action(self, f):
                f.call("stand")

        @state(to=("far",), idle=True)
        class search:  # asked only once the common transition lets go (ball seen)
            def transition(self, f):
                return "far"

    class Walk(Option[Symbols, Requests]):
        \"\"\"Basic skill: a leaf that sets an output symbol.\"\"\"

        class Params(OptionParams):
            speed_mmps: float  # no default: every call must give it

        @initial_state
        class walking:
            def action(self, f):
                f.outputs.motion = ("walk", f.params.speed_mmps)

    graph = OptionGraph([GoToBall, Walk, Stand], root="go_to_ball")
    engine = OptionEngine(graph)
    path = engine.execute(symbols, requests, now_ms)  # list[ActiveOption], root first

Semantics (as XABSL): per frame an option evaluates its common transition and, only if
that returns None, its state's transition; at most one state change per option and
frame, then the action of the (new) state runs. ``f.state_time_ms`` counts from entering
the state, ``f.option_time_ms`` from the activation; an option that was not on the path
in the previous frame starts again in its initial state. ``f.action_done``: the sub-option
called in the previous frame ended that frame in a target state (False after a state
change). The option name defaults to the class name in snake_case (``name`` overrides it).
Time is the caller's sim time in ms; the engine keeps no other clock and no randomness.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, Generic, TypeVar

import msgspec
from msgspec import Struct

InputsT = TypeVar("InputsT")  # the input symbols (context) the options read
OutputsT = TypeVar("OutputsT")  # the output symbols object the options write

Decision = Callable[["Frame[Any, Any]"], "str | None"]
Action = Callable[["Frame[Any, Any]"], None]


class OptionGraphError(ValueError):
    """A graph that cannot run, or a decision or call that breaks its declarations."""


class OptionParams(Struct, frozen=True, forbid_unknown_fields=True):
    """Base of every option's ``Params``: typed fields with defaults (none: no parameters)."""


class ActiveOption(Struct, frozen=True):
    """One entry of the activation path (root first): the behaviour log of a frame."""

    option: str
    state: str
    params: Any  # the option's Params Struct (a JSON object once logged)
    state_time_ms: int
    option_time_ms: int


# --------------------------------------------------------------------------- declarations
class Option(Generic[InputsT, OutputsT]):
    """Base of every option. Subclasses declare ``Params``, states and optionally a
    common transition; they hold no run-time state (the engine does)."""

    name: ClassVar[str] = "option"
    Params: ClassVar[type[OptionParams]] = OptionParams

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "name" not in cls.__dict__:
            cls.name = re.sub(r"(?<!^)(?=[A-Z])", "_", cls.__name__).lower()


@dataclass(frozen=True, slots=True)
class _StateDecl:
    cls: type
    initial: bool
    target: bool
    idle: bool
    to: tuple[str, ...]
    calls: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class _CommonDecl:
    fn: Callable[..., str | None]
    to: tuple[str, ...]


def state(cls: type | None = None, *, initial: bool = False, target: bool = False,
          idle: bool = False, to: Iterable[str] = (), calls: Iterable[str] = ()) -> Any:
    """Declare a nested class as a state (bare ``@state`` or ``@state(...)``).

    ``to``: the states its transition may return; ``calls``: the options its action may
    call; ``target``: reaching it sets the caller's ``action_done``; ``idle``: it has no
    action (a state without an action must say so)."""

    def declare(klass: type) -> _StateDecl:
        return _StateDecl(klass, initial, target, idle, tuple(to), tuple(calls))

    return declare if cls is None else declare(cls)


def initial_state(cls: type | None = None, **kwargs: Any) -> Any:
    """``state`` with ``initial=True``: where the option starts on each activation."""
    return state(cls, initial=True, **kwargs)


def target_state(cls: type | None = None, **kwargs: Any) -> Any:
    """``state`` with ``target=True``: the option's task is done while it is here."""
    return state(cls, target=True, **kwargs)


def common_transition(*, to: Iterable[str]) -> Callable[[Callable[..., str | None]], _CommonDecl]:
    """Declare an option's method ``(self, f) -> str | None`` as its common transition,
    checked before the state's own transition; ``to``: the states it may return."""
    return lambda fn: _CommonDecl(fn, tuple(to))


# --------------------------------------------------------------------------- compiled graph
@dataclass(frozen=True, slots=True)
class StateSpec:
    """A state as the engine runs it (bound functions) and ``to_dot`` draws it."""

    name: str
    initial: bool
    target: bool
    idle: bool
    to: frozenset[str]
    calls: frozenset[str]
    transition: Decision | None
    action: Action | None
    to_order: tuple[str, ...]  # ``to`` and ``calls`` in declaration order, for drawing
    calls_order: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class OptionSpec:
    """An option checked and compiled: its states, common transition and parameters."""

    name: str
    params_type: type[OptionParams]
    param_names: frozenset[str]
    default_params: OptionParams | None  # None: some parameter has no default
    states: Mapping[str, StateSpec]
    initial: str
    common: Decision | None
    common_to: tuple[str, ...]

    def make_params(self, given: dict[str, Any]) -> OptionParams:
        """The Params of a call, validated: unknown names and wrong types are errors."""
        if not given and self.default_params is not None:
            return self.default_params
        unknown = sorted(given.keys() - self.param_names)
        if unknown:
            raise OptionGraphError(
                f"option {self.name!r} has no parameter {unknown[0]!r} "
                f"(its parameters: {', '.join(sorted(self.param_names)) or 'none'})")
        try:
            return msgspec.convert(given, self.params_type)
        except msgspec.ValidationError as error:
            raise OptionGraphError(f"option {self.name!r}, parameters {given!r}: {error}") from None


_STATE_MEMBERS = frozenset({"transition", "action"})


def _compile_state(option: str, decl: _StateDecl) -> StateSpec:
    name = decl.cls.__name__
    where = f"option {option!r}, state {name!r}"
    unknown = [key for key in vars(decl.cls) if not key.startswith("__") and key not in _STATE_MEMBERS]
    if unknown:
        raise OptionGraphError(f"{where}: unknown member {unknown[0]!r} (a state has transition and action)")
    instance = decl.cls()
    transition = getattr(instance, "transition", None)
    action = getattr(instance, "action", None)
    if action is None and not decl.idle:
        raise OptionGraphError(f"{where} has no action: declare it idle=True if it is meant to do nothing")
    if action is not None and decl.idle:
        raise OptionGraphError(f"{where} is declared idle but has an action")
    if decl.calls and action is None:
        raise OptionGraphError(f"{where} declares calls {decl.calls} but has no action to call them")
    if decl.to and transition is None:
        raise OptionGraphError(f"{where} declares targets {decl.to} but has no transition")
    return StateSpec(name, decl.initial, decl.target, decl.idle, frozenset(decl.to),
                     frozenset(decl.calls), transition, action, decl.to, decl.calls)


def _compile_option(cls: type[Option[Any, Any]]) -> OptionSpec:
    if not (isinstance(cls, type) and issubclass(cls, Option)):
        raise OptionGraphError(f"{cls!r} is not an Option subclass")
    name = cls.name
    if not name.isidentifier():
        raise OptionGraphError(f"option name {name!r} is not an identifier")
    if not (isinstance(cls.Params, type) and issubclass(cls.Params, OptionParams)):
        raise OptionGraphError(f"option {name!r}: Params must subclass OptionParams")
    decls: dict[str, _StateDecl] = {}
    commons: dict[str, _CommonDecl] = {}
    for klass in reversed(cls.__mro__):
        for key, value in vars(klass).items():
            if isinstance(value, _StateDecl):
                decls[key] = value
            elif isinstance(value, _CommonDecl):
                commons[key] = value
    states = {spec.name: spec for spec in (_compile_state(name, decl) for decl in decls.values())}
    initial = [spec.name for spec in states.values() if spec.initial]
    if len(initial) != 1:
        raise OptionGraphError(f"option {name!r} needs exactly one initial state, has {initial or 'none'}")
    if len(commons) > 1:
        raise OptionGraphError(f"option {name!r} has more than one common transition: {sorted(commons)}")
    instance = cls()
    common = next(iter(commons.items()), None)
    common_fn = common[1].fn.__get__(instance) if common is not None else None
    common_to = common[1].to if common is not None else ()
    for source, targets in [(f"state {s.name!r}", s.to_order) for s in states.values()] + [
            ("the common transition", common_to)]:
        for target in targets:
            if target not in states:
                raise OptionGraphError(f"option {name!r}, {source}: transition to unknown state {target!r}")
    try:
        default_params: OptionParams | None = cls.Params()
    except TypeError:
        default_params = None
    return OptionSpec(name, cls.Params, frozenset(cls.Params.__struct_fields__), default_params,
                      states, initial[0], common_fn, common_to)


class OptionGraph:
    """The options of one behaviour, checked: unique names, known states and callees,
    no recursion (no cycle of calls), a root callable without parameters."""

    def __init__(self, options: Iterable[type[Option[Any, Any]]], root: str) -> None:
        self.options: dict[str, OptionSpec] = {}
        for cls in options:
            spec = _compile_option(cls)
            if spec.name in self.options:
                raise OptionGraphError(f"two options are named {spec.name!r}")
            self.options[spec.name] = spec
        for spec in self.options.values():
            for st in spec.states.values():
                for callee in st.calls_order:
                    if callee not in self.options:
                        raise OptionGraphError(
                            f"option {spec.name!r}, state {st.name!r} calls unknown option {callee!r}")
        if root not in self.options:
            raise OptionGraphError(f"root option {root!r} is not in the graph")
        root_params = self.options[root].default_params
        if root_params is None:
            raise OptionGraphError(f"root option {root!r} has parameters without defaults")
        self.root = root
        self.root_params = root_params
        self._check_acyclic()

    def callees(self, option: str) -> list[str]:
        """The options ``option`` may call, in declaration order, each once."""
        names = (callee for st in self.options[option].states.values() for callee in st.calls_order)
        return list(dict.fromkeys(names))

    def _check_acyclic(self) -> None:
        done: set[str] = set()

        def visit(name: str, path: list[str]) -> None:
            if name in path:
                cycle = " -> ".join(path[path.index(name):] + [name])
                raise OptionGraphError(f"recursion: {cycle} (an option may not call itself on one path)")
            if name in done:
                return
            for callee in self.callees(name):
                visit(callee, path + [name])
            done.add(name)

        for name in self.options:
            visit(name, [])


# --------------------------------------------------------------------------- engine
class Frame(Generic[InputsT, OutputsT]):
    """What an option's transitions and actions see in the current frame: ``inputs``,
    ``outputs``, ``params``, ``state``, ``state_time_ms``, ``option_time_ms``,
    ``action_done``, and ``call`` (actions only). One per option, kept by the engine."""

    __slots__ = ("option", "state", "params", "inputs", "outputs", "action_done", "_engine",
                 "_entered_ms", "_activated_ms", "_last_frame", "_sub_done", "_acting", "_called")
    inputs: InputsT
    outputs: OutputsT

    def __init__(self, engine: OptionEngine[InputsT, OutputsT], spec: OptionSpec) -> None:
        self.option = spec.name
        self.state = spec.initial
        self.params: Any = spec.default_params
        self.action_done = False
        self._engine = engine
        self._entered_ms = 0
        self._activated_ms = 0
        self._last_frame = -2  # never active
        self._sub_done = False
        self._acting: StateSpec | None = None
        self._called = False

    @property
    def state_time_ms(self) -> int:
        """Sim ms since the option entered its current state."""
        return self._engine.now_ms - self._entered_ms

    @property
    def option_time_ms(self) -> int:
        """Sim ms since the option became active (it was not on the previous path)."""
        return self._engine.now_ms - self._activated_ms

    def call(self, option: str, **params: Any) -> None:
        """Run the sub-option ``option`` with ``params`` now (one per action, declared)."""
        acting = self._acting
        if acting is None:
            raise OptionGraphError(
                f"option {self.option!r} calls {option!r} outside a state's action")
        if self._called:
            raise OptionGraphError(f"option {self.option!r}, state {acting.name!r} calls a second "
                                   f"sub-option {option!r} in one frame (one activation path)")
        if option not in acting.calls:
            raise OptionGraphError(
                f"option {self.option!r}, state {acting.name!r} calls {option!r}, which it does not "
                f"declare (calls={acting.calls_order})")
        self._called = True
        engine = self._engine
        sub = engine.graph.options[option]
        engine._run(sub, sub.make_params(params))
        self._sub_done = sub.states[engine._frames[option].state].target


class OptionEngine(Generic[InputsT, OutputsT]):
    """Runs an option graph frame by frame for one robot and keeps each option's state."""

    def __init__(self, graph: OptionGraph) -> None:
        self.graph = graph
        self.now_ms = 0
        self.path: list[ActiveOption] = []
        self._frame = 0
        self._frames: dict[str, Frame[InputsT, OutputsT]] = {
            name: Frame(self, spec) for name, spec in graph.options.items()}
        self._inputs: Any = None
        self._outputs: Any = None
        self._root = graph.options[graph.root]

    def execute(self, inputs: InputsT, outputs: OutputsT, now_ms: int) -> list[ActiveOption]:
        """Run one frame from the root at sim time ``now_ms``: read ``inputs``, write
        ``outputs``; return the activation path, root first (also ``self.path``)."""
        if self._frame and now_ms < self.now_ms:
            raise OptionGraphError(f"time went back: {now_ms} ms after {self.now_ms} ms")
        self._frame += 1
        self.now_ms = now_ms
        self._inputs, self._outputs = inputs, outputs
        self.path = []
        self._run(self._root, self.graph.root_params)
        return self.path

    def _run(self, spec: OptionSpec, params: OptionParams) -> None:
        f = self._frames[spec.name]
        now = self.now_ms
        if f._last_frame != self._frame - 1:
            f.state = spec.initial
            f._entered_ms = f._activated_ms = now
            f._sub_done = False
        f._last_frame = self._frame
        f.params, f.inputs, f.outputs = params, self._inputs, self._outputs
        f.action_done, f._sub_done, f._acting = f._sub_done, False, None
        current = spec.states[f.state]
        target = None
        if spec.common is not None:
            target = spec.common(f)
            if target is not None and target != f.state and target not in spec.common_to:
                raise OptionGraphError(f"option {spec.name!r}: the common transition returned "
                                       f"{target!r}, not one of {spec.common_to}")
        if target is None and current.transition is not None:
            target = current.transition(f)
            if target is not None and target != f.state and target not in current.to:
                raise OptionGraphError(f"option {spec.name!r}, state {current.name!r}: the transition "
                                       f"returned {target!r}, not one of {current.to_order}")
        if target is not None and target != f.state:
            current = spec.states[target]
            f.state, f._entered_ms, f.action_done = target, now, False
        self.path.append(ActiveOption(spec.name, f.state, params, now - f._entered_ms,
                                      now - f._activated_ms))
        if current.action is not None:
            f._acting, f._called = current, False
            current.action(f)
            f._acting = None


# --------------------------------------------------------------------------- Graphviz
def _quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def _params_label(spec: OptionSpec) -> str:
    fields = msgspec.structs.fields(spec.params_type)
    return ", ".join(f.name + ("" if f.default is msgspec.NODEFAULT else f" = {f.default!r}")
                     for f in fields)


def to_dot(graph: OptionGraph) -> str:
    """The whole graph as Graphviz DOT text: an option is a cluster of its states (initial
    bold, target double-bordered, idle dotted), a state's declared transitions are edges,
    common transitions leave a diamond, and calls are blue edges into the callee's cluster."""
    lines = ["digraph option_graph {", "  compound=true;",
             "  node [shape=box, style=rounded, fontname=Helvetica];"]
    calls: list[str] = []
    for spec in graph.options.values():
        params = _params_label(spec)
        label = spec.name + (" (root)" if spec.name == graph.root else "") + (f"\n({params})" if params else "")
        lines += [f"  subgraph {_quote('cluster_' + spec.name)} {{", f"    label={_quote(label)};"]
        for st in spec.states.values():
            style = "rounded" + (",bold" if st.initial else "") + (",dotted" if st.idle else "")
            extra = ", peripheries=2" if st.target else ""
            lines.append(f"    {_quote(spec.name + '.' + st.name)} [label={_quote(st.name)}, "
                         f"style={_quote(style)}{extra}];")
        if spec.common is not None:
            common = _quote(spec.name + ".common")
            lines.append(f"    {common} [label=\"common\", shape=diamond];")
            lines += [f"    {common} -> {_quote(spec.name + '.' + t)} [style=dashed];" for t in spec.common_to]
        for st in spec.states.values():
            source = _quote(spec.name + "." + st.name)
            lines += [f"    {source} -> {_quote(spec.name + '.' + t)};" for t in st.to_order]
            for callee in st.calls_order:
                head = graph.options[callee]
                calls.append(f"  {source} -> {_quote(callee + '.' + head.initial)} "
                             f"[lhead={_quote('cluster_' + callee)}, color=blue];")
        lines.append("  }")
    return "\n".join(lines + calls + ["}", ""])
