"""Issue 14: typed validation of the synthesis functions; plan_jump limits and Ctrl-C."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from types import SimpleNamespace as NS

import numpy as np
import pytest

from evrctl import EmbodiedPID, embodied_kalman_filter, pid_from_bandwidth, plan_jump
from evrctl.exceptions import ArgumentError, ArgumentTypeError, EstimationError
from evrctl.synthesis.jump import MAX_INTERVALS


def _g(t: np.ndarray) -> np.ndarray:
    return np.exp(-np.asarray(t) / 0.1) / 0.1


def _estimate(**std: float) -> NS:
    s = {"d_over_b": 0.01, "x0_over_b": 0.01, "v0_over_b": 0.01, **std}
    return NS(d_over_b=2.0, x0_over_b=1.0, v0_over_b=0.0, std=NS(**s))


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -0.01])
def test_kalman_refuses_an_unknown_uncertainty(value: float) -> None:
    """A NaN or inf std.d_over_b was treated as a perfect estimate (R = 1e-4)."""
    with pytest.raises(ArgumentError, match=r"std\.d_over_b"):
        embodied_kalman_filter(_estimate(d_over_b=value), 1 / 30, phi_std=0.005)
    with pytest.raises(ArgumentError, match=r"std\.x0_over_b"):  # also when x0/P0 replace it
        embodied_kalman_filter(_estimate(x0_over_b=value), 1 / 30, phi_std=0.005,
                               x0=[1.0, 0.0], P0=np.eye(2))


def test_kalman_covariance_must_be_a_covariance() -> None:
    est = _estimate()
    for P0 in (-np.eye(2), [[1.0, 0.5], [-0.5, 1.0]], [[1.0, 2.0], [2.0, 1.0]]):
        with pytest.raises(ArgumentError, match="P0"):
            embodied_kalman_filter(est, 1 / 30, phi_std=0.005, P0=P0)
    kf = embodied_kalman_filter(est, 1 / 30, phi_std=0.005, P0=np.diag([1e-4, 0.0]))
    np.testing.assert_array_equal(kf.P, np.diag([1e-4, 0.0]))  # semi-definite is fine
    with pytest.raises(ArgumentTypeError, match="dt"):
        embodied_kalman_filter(est, True, phi_std=0.005)  # type: ignore[arg-type]
    with pytest.raises(ArgumentError, match="dt"):
        embodied_kalman_filter(est, 1e300, phi_std=0.005)  # dt**3 overflowed


def test_pid_options_are_typed() -> None:
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ArgumentError, match="tracking_time"):
            EmbodiedPID(1.0, 0.5, tracking_time=bad)
    with pytest.raises(ArgumentTypeError, match="kp"):
        EmbodiedPID(True)  # type: ignore[arg-type]
    with pytest.raises(ArgumentError, match="output_limits"):
        EmbodiedPID(1.0, output_limits=(float("nan"), 1.0))
    pid = EmbodiedPID(1.0, 0.5, dt=0.02)
    with pytest.raises(ArgumentTypeError, match="setpoint"):
        pid.update(True, 0.0)  # type: ignore[arg-type]
    with pytest.raises(ArgumentError, match="measurement"):
        pid.update(np.ones(2), np.ones(3))
    with pytest.raises(ArgumentError, match="setpoint"):
        pid.update(10**400, 0.0)
    # overdamped designs keep their asymptote (bandwidth = wn / (2 zeta) for large zeta)
    for zeta in (50.0, 5e3, 1e100):
        assert pid_from_bandwidth(1.0, zeta).kd == pytest.approx(4 * zeta * zeta - 1, rel=1e-9)


def test_plan_jump_refuses_problems_too_large() -> None:
    with pytest.raises(ArgumentError, match=str(MAX_INTERVALS)):
        plan_jump(_g, 33.8, 1.25, 0.25, 1e-6)  # 250,000 intervals: ran past 10 minutes
    with pytest.raises(ArgumentError, match="MAX_INTERVALS"):
        plan_jump(_g, 33.8, 1.25, 1e3, 1e-3)
    with pytest.raises(ArgumentError, match="intervals"):
        plan_jump(_g, 33.8, 1.25, 0.25, 1e-300)


def test_plan_jump_large_problem_is_certified_fast() -> None:
    """dt = 5e-5 (5,000 intervals) ran for minutes in a HiGHS fallback."""
    t0 = time.perf_counter()
    plan = plan_jump(_g, 33.8, 1.25, 0.25, 5e-5)
    assert time.perf_counter() - t0 < 20.0
    assert plan.solver == "pdas" and plan.stats["status"] == "KKT certified"
    assert plan.end_velocity == pytest.approx(33.8, rel=1e-9)
    assert plan.end_position == pytest.approx(1.25, rel=1e-9)
    coarse = plan_jump(_g, 33.8, 1.25, 0.25, 1e-3)  # the same optimum on a coarser grid
    assert np.max(plan.u) == pytest.approx(np.max(coarse.u), rel=0.05)


def test_plan_jump_time_limit() -> None:
    t0 = time.perf_counter()
    with pytest.raises(EstimationError) as info:
        plan_jump(_g, 33.8, 1.25, 0.25, 5e-5, solver="highs", time_limit=1.0)
    assert time.perf_counter() - t0 < 10.0
    assert "time limit" in str(info.value).lower() or info.value.status == "time limit"
    with pytest.raises(ArgumentError, match="time_limit"):
        plan_jump(_g, 20.0, 0.6, time_limit=-1.0)


@pytest.mark.skipif(os.name != "posix", reason="SIGINT delivery to a subprocess (POSIX)")
def test_plan_jump_is_interruptible() -> None:
    """Ctrl-C during a long CasADi solve (HiGHS, 5,000 intervals: ~80 s) ends the call.

    The signal is sent once the solve has started (the subprocess reports it), not after
    a fixed delay: on a loaded machine building the QP can take longer than any delay.
    """
    code = textwrap.dedent(
        """
        import signal, sys, numpy as np
        # Ctrl-C's default handler even when the test runs with SIGINT ignored: a
        # background job of a shell without job control inherits SIG_IGN, and Python then
        # installs no KeyboardInterrupt (measured: a CI run launched so failed here)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        import evrctl.synthesis.jump as J
        from evrctl import plan_jump
        solve = J._solve_interruptibly
        def reporting(*args, **kwargs):
            print("solving", flush=True)
            return solve(*args, **kwargs)
        J._solve_interruptibly = reporting
        g = lambda t: np.exp(-t / 0.1) / 0.1
        try:
            plan_jump(g, 33.8, 1.25, 0.25, 5e-5, solver="highs", time_limit=None)
        except KeyboardInterrupt:
            print("interrupted", flush=True)
            sys.exit(3)
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "solving"
        time.sleep(1.0)  # inside the solve
        assert proc.poll() is None
        t0 = time.perf_counter()
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=20.0)
        took = time.perf_counter() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
    assert rc == 3 and took < 2.0, (rc, took)
