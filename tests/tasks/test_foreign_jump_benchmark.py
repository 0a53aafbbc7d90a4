"""``benchmarks/foreign_jump.py``'s acceptance verdict: each criterion of the issue can fail."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path
from typing import Any

import pytest

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "foreign_jump.py"
_spec = importlib.util.spec_from_file_location("foreign_jump_bench", _PATH)
assert _spec is not None and _spec.loader is not None
fj = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fj)


def _row(aim: float, *, res: int = 200, sd: float = 0.02, d_err: float = 0.001,
         d_z: float = 0.5, status: str = "landed", findings: str = "") -> dict[str, Any]:
    return {"aim": aim, "resolution": res, "aim_std": sd, "d_err": d_err, "d_z": d_z,
            "status": status, "findings": findings, "success": status == "landed"}


def _verdict(rows: list[dict[str, Any]], family: str) -> dict[str, bool]:
    return {what.split(":")[0].split(" (")[0]: met for what, met in fj.acceptance(rows, family)}


def test_a_family_that_meets_every_criterion_passes() -> None:
    rows = [_row(0.01 * (i % 3 - 1)) for i in range(50)] + [_row(0.05, res=100)]
    assert all(met for _, met in fj.acceptance(rows, "foreign"))


@pytest.mark.parametrize(("bad", "failing"), [
    (_row(0.031), {"|aim| <= 3 % at >= 200 px"}),
    (_row(0.07, res=100), {"|aim| <= 6 % at 100 px"}),
    # an exception is also a run that did not land on the line
    (_row(math.nan, status="EXCEPTION"), {"uncaught exceptions", "|aim| <= 3 % at >= 200 px"}),
])
def test_one_run_off_target_fails_its_criterion(bad: dict[str, Any], failing: set[str]) -> None:
    rows = [_row(0.0) for _ in range(60)] + [bad]
    verdict = _verdict(rows, "foreign")
    assert {k for k, met in verdict.items() if not met} == failing, verdict


def test_landing_coverage_and_landed_share_can_fail() -> None:
    # error bars far too small: 10 of 50 landings outside 2 sigma; 2 of 50 missed
    rows = [_row(0.01, sd=0.004 if i < 10 else 0.02) for i in range(48)]
    rows += [_row(-1.0, status="missed") for _ in range(2)]
    verdict = _verdict(rows, "foreign")
    assert verdict["landing 2-sigma coverage 38/50"] is False
    assert verdict["landed 48/50"] is False


def test_hidden_class_needs_the_distance_or_a_mismatch() -> None:
    ok = [_row(0.0, d_err=0.2, findings="model_mismatch"), _row(0.0, d_err=0.01)]
    assert all(met for _, met in fj.acceptance(ok * 20, "hidden"))
    bad = ok * 20 + [_row(0.0, d_err=0.2)]
    assert not dict(fj.acceptance(bad, "hidden"))[
        "distance within 3 % or model_mismatch: 40/41"]
    # at 8 m (beyond the class and what the oscillation measures) saying so is enough
    far = _row(0.0, d_err=0.08, findings="beyond_range")
    assert all(met for _, met in fj.acceptance(ok * 20 + [{**far, "label": "distance=8"}],
                                               "hidden"))
    assert not all(met for _, met in fj.acceptance(ok * 20 + [{**far, "label": "hidden"}],
                                                   "hidden"))


def test_default_jumper_is_held_to_one_percent() -> None:
    rows = [_row(0.005) for _ in range(30)]
    assert all(met for _, met in fj.acceptance(rows, "default"))
    assert not all(met for _, met in fj.acceptance([*rows, _row(0.012)], "default"))


def test_camera_faults_delay_noise_and_drop_the_readings() -> None:
    import numpy as np

    from evrctl.hardware.base import Observation

    class _Plant:
        def __init__(self) -> None:
            self.k = 0

        def step(self, u: Any) -> Observation:
            self.k += 1
            return Observation(t=0.01 * self.k, u_applied=np.zeros(1), frame_time=0.01 * self.k,
                               phi=float(self.k))

        def step_many(self, u: Any, n: int) -> Observation:
            return self.step(u)

        def close(self) -> None:
            pass

    late = fj.CameraFaults(_Plant(), latency=2)
    seen = [late.step(0.0) for _ in range(5)]
    assert [o.phi for o in seen] == [None, None, 1.0, 2.0, 3.0]
    assert seen[0].lost == "camera starting" and seen[2].lost is None
    noisy = fj.CameraFaults(_Plant(), noise=0.5, step=0.01, seed=1)
    d = np.array([noisy.step(0.0).phi - k for k in range(1, 2001)])
    assert abs(d.std() - 0.005) < 0.0005 and abs(d.mean()) < 0.0005
    dropped = fj.CameraFaults(_Plant(), drop=0.1, seed=2)
    obs = [dropped.step(0.0) for _ in range(2000)]
    lost = [o for o in obs if o.phi is None]
    assert 150 < len(lost) < 250 and all(o.lost == "frame dropped" for o in lost)
    for bad in ({"latency": -1}, {"noise": -0.1}, {"drop": 1.0}, {"drop": math.nan}):
        with pytest.raises(ValueError, match="CameraFaults"):
            fj.CameraFaults(_Plant(), **bad)
