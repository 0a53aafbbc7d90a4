"""Identification: data -> embodied estimates."""

from __future__ import annotations

from evrctl.identification.impulse import ImpulseEstimate, ImpulseStd, fit_impulse_response

__all__ = [
    "ImpulseEstimate",
    "ImpulseStd",
    "fit_impulse_response",
]
