"""Behaviours that run on any Plant: touching, clearing (and jumping)."""

from __future__ import annotations

from evrctl.tasks.clear import ClearResult, clear
from evrctl.tasks.touch import Timeline, TouchResult, measure_body, touch

__all__ = [
    "ClearResult",
    "Timeline",
    "TouchResult",
    "clear",
    "measure_body",
    "touch",
]
