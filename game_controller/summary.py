"""The game controller's part of the match summary (``summary["gc"]``), from decisions.

``GameControllerRules.summary()`` and ``GcSummaryBuilder`` (for the world, which only sees
``GcAnswer``s) both call ``build_summary``, so the two agree by construction.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from game_controller.decisions import GcDecision


def _seconds(ms: int) -> float:
    return round(ms / 1000, 3)


def build_summary(decisions: Iterable[GcDecision], *, final_state: str, phase: str,
                  score: tuple[int, int], budget_used: tuple[int, int],
                  budget_left: tuple[int, int], illegal_communication: tuple[bool, bool],
                  game_over: bool, profile: str) -> dict[str, Any]:
    penalties, set_plays, goals, not_counted = [], [], [], []
    for d in decisions:
        if d.kind == "penalty":
            penalties.append({"team": d.team, "player": d.player, "penalty": d.detail,
                              "penalty_id": d.facts.get("penalty_id"),
                              "sim_time": _seconds(d.sim_time_ms), "source": d.source})
        elif d.kind == "set_play":
            set_plays.append({"kind": d.detail, "team": d.team, "sim_time": _seconds(d.sim_time_ms),
                              "source": d.source})
        elif d.kind == "goal":
            goals.append({"team": d.team, "sim_time": _seconds(d.sim_time_ms), "phase": d.detail,
                          "source": d.source})
        elif d.kind == "goal_not_counted":
            not_counted.append({"team": d.team, "sim_time": _seconds(d.sim_time_ms), "reason": d.reason})
    return {
        "profile": profile,
        "final_state": final_state,
        "phase": phase,
        "game_over": game_over,
        "score": [score[0], score[1]],
        "penalties": penalties,
        "set_plays": set_plays,
        "goals": goals,
        "goals_not_counted": not_counted,
        "message_budget_used": [budget_used[0], budget_used[1]],
        "message_budget_left": [budget_left[0], budget_left[1]],
        "illegal_communication": [illegal_communication[0], illegal_communication[1]],
    }


class GcSummaryBuilder:
    """Accumulates ``GcAnswer``s (with the proposed fields ``decisions``, ``budget_used``,
    ``budget_left``, ``illegal_communication``, ``phase``, ``game_over``) into the summary."""

    def __init__(self, profile: str = "") -> None:
        self.profile = profile
        self.decisions: list[GcDecision] = []
        self.last: Any = None

    def add(self, answer: Any) -> None:
        self.decisions.extend(getattr(answer, "decisions", []) or [])
        self.last = answer

    def to_dict(self) -> dict[str, Any]:
        last = self.last
        get = (lambda name, default: getattr(last, name, default)) if last is not None \
            else (lambda name, default: default)
        return build_summary(
            self.decisions, final_state=get("state", "initial"), phase=get("phase", "first_half"),
            score=tuple(get("score", (0, 0))), budget_used=tuple(get("budget_used", (0, 0))),
            budget_left=tuple(get("budget_left", (0, 0))),
            illegal_communication=tuple(get("illegal_communication", (False, False))),
            game_over=bool(get("game_over", False)), profile=self.profile)
