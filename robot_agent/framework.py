"""The module framework of the robot stack (B-Human's MODULE/REQUIRES/PROVIDES in Python).

* A :class:`Module` declares the representation types it ``REQUIRES`` and ``PROVIDES``
  and has one ``Parameters`` block (a frozen msgspec Struct with defaults, unknown keys
  rejected). Its :meth:`Module.provide` reads its inputs from an :class:`Inputs` view
  (which refuses anything not in ``REQUIRES``) and returns the provided representations,
  in ``PROVIDES`` order (a single one may be returned bare).
* A :class:`Scheduler` orders the modules of one cycle (motion, cognition) topologically
  from those declarations. Representations it does not provide itself must be declared
  as the cycle's inputs (what the hardware layer or the other cycle provides). It
  rejects two providers of one type, a missing provider, and dependency cycles.
* Every module is timed per run in CPU time of the robot's thread (``time.thread_time``:
  other processes on the same cores do not inflate it), used for timing only.
* Debug outputs: a module lists its ``DEBUG_OUTPUTS``; it computes one only when
  :meth:`Module.debug_requested` says someone subscribed, then :meth:`Module.debug`
  publishes it into the shared :class:`DebugChannel`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, TypeVar

import msgspec
from msgspec import Struct

from match_runtime.config import MatchConfig
from match_runtime.field import FIELD, FieldDimensions

T = TypeVar("T")


class ParameterError(ValueError):
    """A parameter block that does not validate: names the key, the module and the file."""


class SchedulerError(ValueError):
    """A module graph that cannot run: duplicate or missing provider, cycle, bad output."""


class NoParameters(Struct, frozen=True, forbid_unknown_fields=True):
    """The parameter block of a module without parameters."""


# --------------------------------------------------------------------------- debug outputs
class DebugChannel:
    """Subscriptions to debug outputs ("Module.key") and the values published for them."""

    def __init__(self) -> None:
        self._subscribed: set[str] = set()
        self._values: dict[str, Any] = {}
        self._known: set[str] = set()

    def declare(self, names: Iterable[str]) -> None:
        self._known.update(names)

    @property
    def available(self) -> frozenset[str]:
        return frozenset(self._known)

    def subscribe(self, name: str) -> None:
        if self._known and name not in self._known:
            raise KeyError(f"no debug output {name!r}; available: {', '.join(sorted(self._known))}")
        self._subscribed.add(name)

    def unsubscribe(self, name: str) -> None:
        self._subscribed.discard(name)

    def is_requested(self, name: str) -> bool:
        return name in self._subscribed

    def publish(self, name: str, value: Any) -> None:
        if name in self._subscribed:
            self._values[name] = value

    def take(self) -> dict[str, Any]:
        """The values published since the last call."""
        values, self._values = self._values, {}
        return values


# --------------------------------------------------------------------------- modules
@dataclass(frozen=True)
class ModuleContext:
    """What a module knows about the robot it runs on (a priori knowledge, no state)."""

    team: int
    player: int
    config: MatchConfig
    field: FieldDimensions = FIELD
    debug: DebugChannel | None = None


class Inputs:
    """Read-only view of the blackboard restricted to a module's REQUIRES."""

    __slots__ = ("_board", "_allowed", "_module")

    def __init__(self, board: Mapping[type, Any], allowed: Iterable[type], module: str) -> None:
        self._board = board
        self._allowed = allowed if isinstance(allowed, frozenset) else frozenset(allowed)
        self._module = module

    def __getitem__(self, kind: type[T]) -> T:
        if kind not in self._allowed:
            raise KeyError(f"{self._module} reads {kind.__name__}, which is not in its REQUIRES")
        return self._board[kind]

    def values(self) -> dict[type, Any]:
        return {kind: self._board[kind] for kind in self._allowed}


class Module:
    """Base class of every module. Subclasses set the class attributes and ``provide``."""

    REQUIRES: ClassVar[tuple[type, ...]] = ()
    PROVIDES: ClassVar[tuple[type, ...]] = ()
    Parameters: ClassVar[type[Struct]] = NoParameters
    DEBUG_OUTPUTS: ClassVar[tuple[str, ...]] = ()

    def __init__(self, params: Any, context: ModuleContext) -> None:
        if not isinstance(params, self.Parameters):
            raise ParameterError(f"{self.name()}: parameters must be {self.Parameters.__name__}, "
                                 f"got {type(params).__name__}")
        self.params = params
        self.context = context

    @classmethod
    def name(cls) -> str:
        return cls.__name__

    @classmethod
    def debug_names(cls) -> tuple[str, ...]:
        return tuple(f"{cls.name()}.{key}" for key in cls.DEBUG_OUTPUTS)

    @classmethod
    def create(cls, context: ModuleContext, overrides: Mapping[str, Any] | None = None,
               source: str = "defaults") -> Module:
        return cls(load_parameters(cls.Parameters, overrides, cls.name(), source), context)

    def debug_requested(self, key: str) -> bool:
        debug = self.context.debug
        return debug is not None and debug.is_requested(f"{self.name()}.{key}")

    def debug(self, key: str, value: Any) -> None:
        if self.context.debug is not None:
            self.context.debug.publish(f"{self.name()}.{key}", value)

    def provide(self, inputs: Inputs) -> Any:
        raise NotImplementedError


# --------------------------------------------------------------------------- parameters
def merge_overrides(base: Any, overrides: Any) -> Any:
    """Nested parameter overrides merged key by key into the defaults (plain dicts)."""
    if isinstance(base, dict) and isinstance(overrides, Mapping):
        merged = dict(base)
        for key, value in overrides.items():
            merged[key] = merge_overrides(base[key], value) if key in base else value
        return merged
    return overrides


def load_parameters(kind: type[T], overrides: Mapping[str, Any] | None, module: str,
                    source: str = "defaults") -> T:
    """The defaults of ``kind`` with ``overrides`` merged in (nested blocks key by key).

    Strict: an unknown key, a value of the wrong type or one its ``__post_init__`` rejects
    is a ParameterError naming the source, the module and the key.
    """
    if overrides is not None and not isinstance(overrides, Mapping):
        raise ParameterError(f"{source}: {module}: expected an object of parameters, "
                             f"got {type(overrides).__name__}")
    try:
        defaults = kind()
    except TypeError as error:
        raise ParameterError(f"{module}: {kind.__name__} needs a default for every field "
                             f"({error})") from None
    if not overrides:
        return defaults
    merged = merge_overrides(msgspec.to_builtins(defaults), overrides)
    try:
        return msgspec.convert(merged, kind, strict=True)
    except msgspec.ValidationError as error:
        raise ParameterError(f"{source}: {module}: {error}") from None


# --------------------------------------------------------------------------- scheduling
@dataclass(frozen=True)
class ModuleTiming:
    last_ms: float
    mean_ms: float
    max_ms: float
    runs: int


class Stopwatch:
    """Accumulates run times (ms) of one piece of work outside a scheduler."""

    __slots__ = ("last_ms", "total_ms", "max_ms", "runs")

    def __init__(self) -> None:
        self.last_ms = self.total_ms = self.max_ms = 0.0
        self.runs = 0

    def add(self, elapsed_ms: float) -> None:
        self.last_ms = elapsed_ms
        self.total_ms += elapsed_ms
        self.max_ms = max(self.max_ms, elapsed_ms)
        self.runs += 1

    def timing(self) -> ModuleTiming:
        return ModuleTiming(self.last_ms, self.total_ms / max(self.runs, 1), self.max_ms, self.runs)


Recorder = Callable[[str, Mapping[type, Any], tuple[Any, ...]], None]


def _names(kinds: Iterable[type]) -> str:
    return ", ".join(kind.__name__ for kind in kinds)


class Scheduler:
    """Runs the modules of one cycle in dependency order and times each of them."""

    def __init__(self, cycle: str, modules: Sequence[Module], inputs: Iterable[type]) -> None:
        self.cycle = cycle
        self.inputs: frozenset[type] = frozenset(inputs)
        providers: dict[type, Module] = {}
        for module in modules:
            if len(set(module.PROVIDES)) != len(module.PROVIDES):
                raise SchedulerError(f"{cycle} cycle: {module.name()} lists a representation "
                                     f"twice in PROVIDES ({_names(module.PROVIDES)})")
            for kind in module.PROVIDES:
                if kind in self.inputs:
                    raise SchedulerError(f"{cycle} cycle: {kind.__name__} is a cycle input and "
                                         f"also provided by {module.name()}")
                if kind in providers:
                    raise SchedulerError(f"{cycle} cycle: {kind.__name__} is provided by both "
                                         f"{providers[kind].name()} and {module.name()}")
                providers[kind] = module
        for module in modules:
            for kind in module.REQUIRES:
                if kind not in providers and kind not in self.inputs:
                    raise SchedulerError(
                        f"{cycle} cycle: {module.name()} requires {kind.__name__}, which no "
                        f"module of the cycle provides and which is not a cycle input")
        # The inputs this cycle's modules actually read (checked on every run).
        self.read_inputs: frozenset[type] = frozenset(
            kind for module in modules for kind in module.REQUIRES if kind in self.inputs)
        ordered = self._order(modules, providers)
        self.modules: tuple[Module, ...] = tuple(ordered)
        self.provided: frozenset[type] = frozenset(providers)
        self._steps = [(module, frozenset(module.REQUIRES), module.PROVIDES) for module in ordered]
        count = len(ordered)
        self._last = [0.0] * count
        self._sum = [0.0] * count
        self._max = [0.0] * count
        self._runs = 0
        self.recorder: Recorder | None = None

    def _order(self, modules: Sequence[Module], providers: Mapping[type, Module]) -> list[Module]:
        """Kahn's algorithm, stable in declaration order; a leftover is a cycle."""
        depends: dict[int, set[int]] = {}
        index = {id(module): i for i, module in enumerate(modules)}
        for i, module in enumerate(modules):
            depends[i] = {index[id(providers[kind])] for kind in module.REQUIRES
                          if kind in providers}
        ordered: list[Module] = []
        done: set[int] = set()
        while len(done) < len(modules):
            ready = [i for i in range(len(modules)) if i not in done and depends[i] <= done]
            if not ready:
                raise SchedulerError(f"{self.cycle} cycle: dependency cycle "
                                     f"{self._describe_cycle(modules, providers, depends, done)}")
            done.add(ready[0])
            ordered.append(modules[ready[0]])
        return ordered

    @staticmethod
    def _describe_cycle(modules: Sequence[Module], providers: Mapping[type, Module],
                        depends: Mapping[int, set[int]], done: set[int]) -> str:
        start = next(i for i in range(len(modules)) if i not in done)
        path = [start]
        while True:
            step = min(j for j in depends[path[-1]] if j not in done)
            if step in path:
                loop = path[path.index(step):] + [step]
                break
            path.append(step)
        parts = [modules[loop[0]].name()]
        for a, b in zip(loop, loop[1:]):
            via = next(kind for kind in modules[a].REQUIRES
                       if kind in providers and providers[kind] is modules[b])
            parts.append(f"requires {via.__name__} from {modules[b].name()}")
        return " ".join(parts)

    @property
    def order(self) -> tuple[str, ...]:
        return tuple(module.name() for module in self.modules)

    def run(self, board: dict[type, Any]) -> None:
        """Run every module once; their outputs are written into ``board``."""
        missing = [kind for kind in self.read_inputs if kind not in board]
        if missing:
            raise SchedulerError(f"{self.cycle} cycle: inputs missing on the blackboard: "
                                 f"{_names(missing)}")
        clock = time.thread_time
        recorder = self.recorder
        for i, (module, requires, provides) in enumerate(self._steps):
            view = Inputs(board, requires, module.name())
            start = clock()
            outputs = module.provide(view)
            elapsed_ms = (clock() - start) * 1000.0
            if type(outputs) is not tuple:
                outputs = (outputs,)
            if len(outputs) != len(provides):
                raise SchedulerError(f"{module.name()} returned {len(outputs)} representations, "
                                     f"its PROVIDES lists {len(provides)}")
            for kind, value in zip(provides, outputs):
                if type(value) is not kind:
                    raise SchedulerError(f"{module.name()} returned {type(value).__name__} where "
                                         f"its PROVIDES lists {kind.__name__}")
                board[kind] = value
            if recorder is not None:
                recorder(module.name(), view.values(), outputs)
            self._last[i] = elapsed_ms
            self._sum[i] += elapsed_ms
            if elapsed_ms > self._max[i]:
                self._max[i] = elapsed_ms
        self._runs += 1

    def timings(self) -> dict[str, ModuleTiming]:
        """Last, mean and max run time per module (ms), in run order."""
        runs = max(self._runs, 1)
        return {module.name(): ModuleTiming(self._last[i], self._sum[i] / runs, self._max[i],
                                            self._runs)
                for i, module in enumerate(self.modules)}
