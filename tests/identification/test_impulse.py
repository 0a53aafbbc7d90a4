"""Ground-truth tests of evrctl.identification.impulse (issue 4).

The data come from a closed-loop simulation of the paper's jumping measurement phase:
a :class:`~evrctl.models.LaggedActuator` (``b = 2 gain / 10 kg``) held by the paper's
PID (1 kHz, ``kp (e + ki ∫e + kd de/dt)``, kp 200, ki 0.01, kd 0.4, 2 ms derivative
filter, 0.1 s setpoint filter) oscillating at 1 Hz with 1/8 of a 0.5 m stroke, seen by a
200 px, 90° camera at 60 fps with pixel quantisation ``round(p + Δ) - Δ``.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.linalg import expm

from evrctl.identification.impulse import fit_impulse_response
from evrctl.models import LaggedActuator

FloatArray = NDArray[np.float64]
STROKE = 0.5


def closed_loop(
    *,
    tau: float = 0.1,
    gain: float = 1.0,
    gravity: float = 9.81,
    duration: float = 10.0,
    setpoint: Callable[[FloatArray], FloatArray] | None = None,
    dt: float = 1e-3,
    fps: float = 60.0,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, float]:
    """PID-held oscillation of the lagged leg; returns ``t_f, x_f, t_u, u, b``.

    The loop starts at mid-stroke in equilibrium (actuator state and integrator balance
    gravity); ``x`` is the displacement from mid-stroke, exact at the frame times.
    """
    b = 2.0 * gain / 10.0
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, b], [0.0, 0.0, -1.0 / tau]])
    B = np.array([[0.0, 0.0], [0.0, -gravity], [1.0 / tau, 0.0]])
    M = np.zeros((5, 5))
    M[:3, :3] = A
    M[:3, 3:] = B
    E = expm(M * dt)
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = E[:3, :3].tolist()
    (b00, c0), (b10, c1), (b20, c2) = E[:3, 3:].tolist()
    kp, ki, kd, t_d, t_s = 200.0, 0.01, 0.4, 2e-3, 0.1
    n = round(duration / dt)
    t_u = np.arange(n) * dt
    ref = (STROKE / 8.0) * np.sin(2 * np.pi * t_u) if setpoint is None else setpoint(t_u)
    u_hold = gravity / b
    x0, x1, x2 = 0.0, 0.0, u_hold
    integ = u_hold / (kp * ki)
    rf = d_state = e_prev = 0.0
    af, ad = float(np.exp(-dt / t_s)), float(np.exp(-dt / t_d))
    us = [0.0] * n
    for k, r in enumerate(ref.tolist()):
        rf = af * rf + (1 - af) * r
        e = rf - x0
        integ += e * dt
        d_state = ad * d_state + (1 - ad) * (e - e_prev) / dt
        e_prev = e
        uk = kp * (e + ki * integ + kd * d_state)
        us[k] = uk
        x0, x1, x2 = (
            a00 * x0 + a01 * x1 + a02 * x2 + b00 * uk + c0,
            a10 * x0 + a11 * x1 + a12 * x2 + b10 * uk + c1,
            a20 * x0 + a21 * x1 + a22 * x2 + b20 * uk + c2,
        )
    u = np.array(us)
    t_f = np.arange(0.0, duration - 1e-9, 1.0 / fps)
    tt = np.union1d(t_u, t_f)
    uu = u[np.clip(np.searchsorted(t_u, tt, side="right") - 1, 0, n - 1)]
    sim = LaggedActuator(b=b, tau=tau, g_b=gravity).simulate(tt, uu, [0.0, 0.0, u_hold])
    x_f = sim.outputs[0][np.searchsorted(tt, t_f)]
    return t_f, x_f, t_u, u, b


def camera(
    x_f: FloatArray,
    *,
    distance: float = 3.0,
    res: int = 200,
    offset: float = 0.0,
    noise_px: float = 0.0,
    relative: bool = True,
    seed: int = 0,
) -> FloatArray:
    """Normalised row of the red line: ``(round(p + Δ) - Δ - cy) / f``.

    Rows are taken to grow upwards with the camera height (phi increases when the legs
    push), the line is at the standing height (``STROKE / 2`` below mid-stroke).
    """
    f = ((res - 1) / 2) / np.tan(np.pi / 4)
    cy = (res - 1) / 2
    p = cy + f * (x_f + STROKE / 2) / distance
    if noise_px:
        p = p + np.random.default_rng(seed).normal(0.0, noise_px, p.size)
    pq = np.round(p + offset) - offset
    phi = (pq - cy) / f
    return phi - phi[0] if relative else phi


@lru_cache(maxsize=16)
def _loop(tau: float = 0.1, gain: float = 1.0, gravity: float = 9.81) -> tuple[
    FloatArray, FloatArray, FloatArray, FloatArray, float
]:
    return closed_loop(tau=tau, gain=gain, gravity=gravity)


OFFSETS = np.linspace(-0.5, 0.5, 26)


def _errors(
    distance: float = 3.0, tau: float = 0.1, gain: float = 1.0, gravity: float = 9.81,
    res: int = 200, offsets: FloatArray = OFFSETS, relative: bool = True,
) -> FloatArray:
    t_f, x_f, t_u, u, b = _loop(tau, gain, gravity)
    out = []
    for off in offsets:
        phi = camera(x_f, distance=distance, res=res, offset=float(off), relative=relative)
        est = fit_impulse_response(t_f, phi, u, t_u, model="first_order")
        out.append([est.distance / (distance / b) - 1, est.gravity / (gravity / b) - 1,
                    est.tau / tau - 1 if est.tau is not None else np.nan])
    return np.array(out)


# ------------------------------------------------------------------------ first order


def test_first_order_exact_without_quantisation() -> None:
    t_f, x_f, t_u, u, b = _loop()
    phi = 0.37 + x_f / 3.0
    est = fit_impulse_response(t_f, phi, u, t_u)
    assert est.distance == pytest.approx(3.0 / b, rel=1e-7)
    assert est.gravity == pytest.approx(9.81 / b, rel=1e-9)
    assert est.tau == pytest.approx(0.1, rel=1e-6)
    assert est.v0 == pytest.approx(0.0, abs=1e-6)
    assert est.offset == pytest.approx(0.37 * 3.0 / b + 0.0, rel=1e-6)
    assert est.fit_percent > 99.99
    model = est.to_model()
    assert isinstance(model, LaggedActuator)
    assert model.b == 1.0 and model.tau == pytest.approx(0.1, rel=1e-6)
    assert est.impulse_response.dc_gain() == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("relative", [True, False])
def test_first_order_defaults_averaged_over_offsets(relative: bool) -> None:
    err = _errors(relative=relative)
    mean = err.mean(axis=0)
    assert abs(mean[0]) < 0.01  # distance within 1 %
    assert abs(mean[1]) < 5e-4  # gravity within 0.05 %
    assert abs(mean[2]) < 0.03  # tau within 3 %
    assert np.abs(err[:, 0]).max() < 0.06
