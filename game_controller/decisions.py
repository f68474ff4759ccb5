"""Decision records: every call of the game controller, with its reason and the facts used.

``GcDecision`` is a msgspec Struct so that it can travel inside ``GcAnswer`` (proposed field
``GcAnswer.decisions: list[GcDecision] = []``) and be recorded in the match log as JSON.

Kinds (``kind``) and what ``detail`` holds:

* ``state``: a state change (``detail`` the new state, e.g. ``"set"``);
* ``goal`` / ``goal_not_counted``: ``team`` scored (``detail`` the phase);
* ``set_play`` / ``set_play_finished``: ``detail`` the set play (``kick_off``, ``kick_in``,
  ``goal_kick``, ``corner_kick``, ``pushing_free_kick``, ``penalty_kick``); ``team`` 0 for a
  dropped ball (kick-off for nobody);
* ``penalty`` / ``unpenalize``: ``team``, ``player``, ``detail`` the penalty name
  (``facts["penalty_id"]`` the GameController3 id, ``facts["duration_s"]``);
* ``placement``: a ball placement or a robot moved (``detail`` ``"ball"`` or ``"robot"``);
* ``illegal_communication``: ``team`` sent an oversize message or one beyond its budget;
* ``half``, ``timeout``, ``mercy_rule``, ``game_over``, ``penalty_shot``, ``extra_time``,
  ``delay``: see the reason.
"""

from __future__ import annotations

from typing import Any

from msgspec import Struct


class GcDecision(Struct, frozen=True):
    sim_time_ms: int
    kind: str
    team: int = 0  # 1 or 2, 0 none
    player: int = 0  # 0 none
    detail: str = ""
    reason: str = ""
    source: str = "referee"  # "referee" (automatic), "timer", "manual"
    facts: dict[str, Any] = {}
