"""Behaviours that run on any Plant: touching, clearing (and jumping)."""

from __future__ import annotations

from evrctl.tasks.clear import ClearResult, clear
from evrctl.tasks.jump import JumpResult, evaluate_jump, jump
from evrctl.tasks.touch import Timeline, TouchResult, measure_body, touch

__all__ = [
    "ClearResult",
    "JumpResult",
    "Timeline",
    "TouchResult",
    "clear",
    "evaluate_jump",
    "jump",
    "measure_body",
    "touch",
]
