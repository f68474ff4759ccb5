"""Manual game-controller commands (``spl gc`` and the dashboard), as msgspec Structs.

They are tagged like ``SetGameState`` so that they can join the ``ControlRequest`` union and
``GcInput.commands`` (proposed: ``commands: list[SetGameState | GcCommand]``). Each maps to
one pure method of ``GameControllerRules`` (``apply`` dispatches); an illegal command raises
``ValueError`` with the reason and changes nothing.

Teams are 1 and 2 (team 1 first), players 1..20.
"""

from __future__ import annotations

from msgspec import Struct


class GcPenalize(Struct, tag=True, frozen=True):
    """Penalize a robot. ``penalty``: a name of ``game_controller.profile.PENALTY_NAMES``
    (``illegal_position`` becomes ``illegal_position_in_set`` in Set)."""

    team: int
    player: int
    penalty: str
    reason: str = "manual"


class GcUnpenalize(Struct, tag=True, frozen=True):
    """Unpenalize a robot at once (also before its time is over); a removed robot is
    placed at its return position."""

    team: int
    player: int


class GcSetPlay(Struct, tag=True, frozen=True):
    """Call a set play for ``team``: ``kick_in``, ``goal_kick``, ``corner_kick``,
    ``pushing_free_kick``, ``penalty_kick`` (in Playing), or ``kick_off`` (from Initial,
    Standby or a timeout; ``team`` 0 for a dropped ball). The ball is placed at
    (``x_mm``, ``y_mm``) when both are given."""

    kind: str
    team: int
    x_mm: float | None = None
    y_mm: float | None = None


class GcBallFree(Struct, tag=True, frozen=True):
    """End the running set play ("ball free")."""


class GcGoal(Struct, tag=True, frozen=True):
    """A goal for ``team`` (as if the referee saw it)."""

    team: int


class GcTimeout(Struct, tag=True, frozen=True):
    """A timeout taken by ``team`` (1 or 2), or a referee timeout (``team`` 0)."""

    team: int = 0


class GcEndTimeout(Struct, tag=True, frozen=True):
    """End the running timeout now: the game goes on with the kick-off sequence."""


class GcGlobalGameStuck(Struct, tag=True, frozen=True):
    """Global game stuck: a dropped ball (kick-off for nobody)."""


class GcFinishHalf(Struct, tag=True, frozen=True):
    """End the current half (or the game) now."""


class GcAddExtraTime(Struct, tag=True, frozen=True):
    """One minute of extra time (and 60 more team messages for each team)."""


class GcStartPenaltyShootout(Struct, tag=True, frozen=True):
    """Start the penalty shoot-out (after the second half; ``force`` also when not tied)."""

    force: bool = False


GcCommand = (GcPenalize | GcUnpenalize | GcSetPlay | GcBallFree | GcGoal | GcTimeout
             | GcEndTimeout | GcGlobalGameStuck | GcFinishHalf | GcAddExtraTime
             | GcStartPenaltyShootout)
