"""Shared machinery of the touching and clearing behaviours (private).

Everything here talks to a :class:`~evrctl.hardware.base.Plant` through ``reset`` /
``step`` and reads only what a real robot has: the frames' ``phi``, ``features``
(``"center"``), ``lost`` and ``frame_time``, the plant's ``contact`` flag and the
commands the task itself issued (``obs.u_applied`` is the command in effect during a
step, i.e. our own command after the adapter's latency handling). ``obs.truth`` is
never read.

Measurement model (the whole oscillation, batch)
------------------------------------------------
The paper's unbiased estimator, eq. (embodieddoubleintestunbiased), regresses
``Phi_W(t) = x(t0)/d + (t - t0) v(t0)/d + (b/d) ∬u``. On a velocity-controlled robot the
acceleration is *emulated* (Methods, "Hardware"): the adapter integrates the command
with a leak, ``s' = u - leak s`` (``s`` = speed set-point / ``b``, computable from our
own commands), and the chassis follows the set-point through its own velocity loop.
We therefore use the regressor ``X(t) = ∫ L_tau[s]``, the camera displacement per unit
gain produced by our commands, where ``L_tau`` is a first-order lag of unknown time
constant ``tau`` (the velocity loop, the paper's lagged actuator, eq.
(slidingadaptiveproblem) with one exponential basis function). For a fixed ``tau`` the
problem stays linear in ``(x0/d, v0/d, b/d)``; ``tau`` is found by a bounded scalar
search on the residual (variable projection). ``leak = 0`` and ``tau = 0`` give back
eq. (embodieddoubleintestunbiased) exactly. Every frame of the measurement phase is
used (the paper's sliding 3 s window is kept for the timeline figure).

Measurement phase and approach
------------------------------

The measurement phase oscillates open loop, then fits the whole phase in batch
(:func:`evrctl.tasks._common.fit_measurement`); when the relative 1-sigma of ``d/b`` is
above a target the oscillation continues for whole periods (adaptive excitation, like
the bees of the paper's Discussion) up to a time limit.

The approach is the paper's PD on embodied position, eq. (bcancelsdoubleint):
measured in embodied units ``z = Phi_W |d/b|`` the plant is ``z'' = ±u`` whatever ``b``,
so :class:`~evrctl.synthesis.pid.EmbodiedPID` with ``kp = 1``, ``kd = 2.5`` and a
0.15 s derivative filter, tracking a set-point that ramps toward the goal at the safe
embodied speed, behaves the same on every robot. The same loop centres the target
laterally (``center * z`` is the lateral offset in embodied units). The adapter's leak
is cancelled by feed-forward from our own commands, so the emulated actuator is an
exact integrator.
"""

from __future__ import annotations

import math
import sys
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from evrctl.exceptions import ArgumentError, EvrError
from evrctl.hardware.base import Observation, Plant
from evrctl.synthesis.pid import EmbodiedPID

__all__: list[str] = []

FloatArray = NDArray[np.float64]

#: The paper's excitation amplitude: 25 cm position amplitude for b = 1 at 1/3 Hz.
PAPER_AMPLITUDE = 0.25 * (2.0 * math.pi / 3.0) ** 2
PAPER_PERIOD = 3.0
PAPER_DURATION = 10.0


def check_positive(name: str, value: float, *, allow_zero: bool = False) -> float:
    """Validate a finite positive (or non-negative) scalar argument."""
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise ArgumentError(name, None, f"{name} must be a number, got {value!r}") from exc
    ok = math.isfinite(x) and (x >= 0.0 if allow_zero else x > 0.0)
    if not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise ArgumentError(name, None, f"{name} must be finite and {bound}, got {value!r}")
    return x


# ---------------------------------------------------------------------- regressor
def embodied_displacement(
    t_seg: FloatArray, ua: FloatArray, dt: float, leak: float, tau: float, tq: FloatArray
) -> FloatArray:
    """Camera displacement per unit gain at times ``tq`` produced by the commands.

    ``ua[j]`` is held on ``[t_seg[j], t_seg[j] + dt)``; the emulated speed set-point
    ``s_j = (1 - leak dt) s_{j-1} + dt ua_j`` is held over segment ``j`` and the velocity
    follows it through ``v' = (s - v)/tau`` (exact per segment), from rest at
    ``t_seg[0]``. O(N) recursive filters.
    """
    from scipy.signal import lfilter

    n = ua.size
    s = np.asarray(lfilter([dt], [1.0, -(1.0 - leak * dt)], ua), dtype=np.float64)
    if tau > 0.0:
        e = math.exp(-dt / tau)
        g = tau * (1.0 - e)
    else:
        e, g = 0.0, 0.0
    v_end = np.asarray(lfilter([1.0 - e], [1.0, -e], s), dtype=np.float64)
    v_start = np.empty(n)
    v_start[0] = 0.0
    v_start[1:] = v_end[:-1]
    dx = s * dt + (v_start - s) * g
    x_start = np.empty(n)
    x_start[0] = 0.0
    x_start[1:] = np.cumsum(dx)[:-1]
    j = np.clip(np.searchsorted(t_seg, tq, side="right") - 1, 0, n - 1)
    h = np.clip(tq - t_seg[j], 0.0, None)
    c = s[j]
    gh = tau * (-np.expm1(-h / tau)) if tau > 0.0 else np.zeros_like(h)
    out: FloatArray = x_start[j] + c * h + (v_start[j] - c) * gh
    return out


def embodied_velocity(
    t_seg: FloatArray, ua: FloatArray, dt: float, leak: float, tau: float, tq: float
) -> float:
    """Velocity per unit gain at time ``tq`` (numerical derivative of the regressor)."""
    h = 1e-4
    x = embodied_displacement(t_seg, ua, dt, leak, tau, np.array([tq - h, tq + h]))
    return float((x[1] - x[0]) / (2 * h))


@dataclass(frozen=True)
class BatchFit:
    """Least-squares fit of the measurement phase (see the module docstring).

    ``k`` is the signed ``b/d`` (per unit of the forward command), ``c0`` and ``c1`` the
    fitted ``Phi_W`` and its drift rate at ``t0``; ``cov`` the covariance of
    ``(c0, c1, k, tau)`` from the residuals.
    """

    k: float
    c0: float
    c1: float
    tau: float
    t0: float
    cov: FloatArray
    residual_rms: float
    n_frames: int
    min_eig: float
    leak: float

    @property
    def d_over_b(self) -> float:
        """Characteristic scale of vision in embodied units, ``|d/b|``."""
        return abs(1.0 / self.k)

    @property
    def d_over_b_std(self) -> float:
        """1-sigma of :attr:`d_over_b` (delta method)."""
        return math.sqrt(max(self.cov[2, 2], 0.0)) / self.k**2

    @property
    def initial_distance(self) -> float:
        """Camera-to-plane distance at ``t0`` in embodied units, ``c0 |d/b|``."""
        return self.c0 * self.d_over_b

    @property
    def initial_distance_std(self) -> float:
        """1-sigma of :attr:`initial_distance` (delta method over ``c0`` and ``k``)."""
        g = np.array([1.0 / abs(self.k), 0.0, -self.c0 * math.copysign(1.0, self.k) / self.k**2,
                      0.0])
        return float(math.sqrt(max(float(g @ self.cov @ g), 0.0)))


def _lstsq(a: FloatArray, y: FloatArray) -> tuple[FloatArray, float]:
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    r = y - a @ coef
    return np.asarray(coef, dtype=np.float64), float(r @ r)


def fit_measurement(
    tf: FloatArray,
    phi: FloatArray,
    t_seg: FloatArray,
    ua: FloatArray,
    dt: float,
    *,
    leak: float,
    lag: float | None,
    lag_bounds: tuple[float, float] = (0.0, 0.5),
) -> BatchFit:
    """Batch fit over the whole measurement phase (``lag=None``: estimate ``tau``)."""
    from scipy.optimize import minimize_scalar

    t0 = float(tf[0])
    ones = np.ones_like(tf)

    def design(tau: float) -> FloatArray:
        x = embodied_displacement(t_seg, ua, dt, leak, tau, tf)
        return np.column_stack([ones, tf - t0, x])

    if lag is None:
        res = minimize_scalar(lambda tau: _lstsq(design(float(tau)), phi)[1],
                              bounds=lag_bounds, method="bounded",
                              options={"xatol": 1e-5})
        tau = float(res.x)
    else:
        tau = float(lag)
    a = design(tau)
    coef, rss = _lstsq(a, phi)
    n = phi.size
    # Jacobian including tau (numerical) for an honest covariance
    jac = np.empty((n, 4))
    jac[:, :3] = a
    if lag is None:
        h = max(1e-4, 1e-3 * tau)
        lo = max(tau - h, 0.0)
        hi = tau + h
        xd = (embodied_displacement(t_seg, ua, dt, leak, hi, tf)
              - embodied_displacement(t_seg, ua, dt, leak, lo, tf)) / (hi - lo)
        jac[:, 3] = coef[2] * xd
        p = 4
    else:
        jac[:, 3] = 0.0
        p = 3
    sigma2 = rss / max(n - p, 1)
    jtj = jac[:, :p].T @ jac[:, :p]
    cov = np.zeros((4, 4))
    try:
        cov[:p, :p] = sigma2 * np.linalg.inv(jtj)
    except np.linalg.LinAlgError:
        cov[:p, :p] = np.inf
    # excitation: Gram matrix of the column-normalised regressors
    norms = np.linalg.norm(a, axis=0)
    norms[norms == 0] = 1.0
    an = a / norms
    min_eig = float(np.linalg.eigvalsh(an.T @ an).min())
    return BatchFit(k=float(coef[2]), c0=float(coef[0]), c1=float(coef[1]), tau=tau, t0=t0,
                    cov=cov, residual_rms=math.sqrt(rss / max(n, 1)), n_frames=n,
                    min_eig=min_eig, leak=leak)


def sliding_estimates(
    tf: FloatArray, phi: FloatArray, t_seg: FloatArray, ua: FloatArray, dt: float,
    *, leak: float, tau: float, window: float,
) -> dict[str, FloatArray]:
    """The paper's sliding-window estimates at every frame (for the timeline figure).

    Returns ``t``, ``d_over_b``, ``distance`` and ``velocity`` (embodied units, NaN
    where the window is shorter than ``window``).
    """
    x = embodied_displacement(t_seg, ua, dt, leak, tau, tf)
    xd = np.gradient(x, tf) if tf.size > 1 else np.zeros_like(x)
    n = tf.size
    dob = np.full(n, np.nan)
    dist = np.full(n, np.nan)
    vel = np.full(n, np.nan)
    start = 0
    for i in range(n):
        while tf[i] - tf[start] > window:
            start += 1
        if tf[i] - tf[0] < window * 0.999 or i - start < 8:
            continue
        sl = slice(start, i + 1)
        tt = tf[sl] - tf[i]
        a = np.column_stack([np.ones_like(tt), tt, x[sl]])
        coef, _ = _lstsq(a, phi[sl])
        k = coef[2]
        if k == 0:
            continue
        db = abs(1.0 / k)
        dob[i] = db
        phi_fit = coef[0] + coef[2] * x[i]
        dist[i] = phi_fit * db
        vel[i] = (coef[1] + k * xd[i]) * db
    return {"t": tf.copy(), "d_over_b": dob, "distance": dist, "velocity": vel}


# ---------------------------------------------------------------------- recording
@dataclass
class Recorder:
    """Everything the task saw and did, step by step (mutable while running)."""

    dt: float
    t: list[float] = field(default_factory=list)
    u: list[tuple[float, float]] = field(default_factory=list)
    u_applied: list[float] = field(default_factory=list)
    phase: list[str] = field(default_factory=list)
    contact: list[bool] = field(default_factory=list)
    frame_t: list[float] = field(default_factory=list)
    phi: list[float] = field(default_factory=list)
    center: list[float] = field(default_factory=list)
    frame_phase: list[str] = field(default_factory=list)
    distance: list[float] = field(default_factory=list)
    setpoint: list[float] = field(default_factory=list)
    n_lost: int = 0
    last_lost: str | None = None
    last_good_time: float = 0.0

    def frame(self, obs: Observation, phase: str) -> bool:
        """Record a frame observation; True when it carries a usable ``phi``."""
        if not obs.has_frame:
            return False
        phi = obs.phi
        if phi is None or not np.isfinite(np.asarray(phi, dtype=np.float64)).all():
            self.n_lost += 1
            self.last_lost = obs.lost or "no measurement"
            return False
        ft = float(obs.frame_time) if obs.frame_time is not None else float(obs.t)
        self.frame_t.append(ft)
        self.phi.append(float(np.asarray(phi, dtype=np.float64).reshape(-1)[0]))
        self.center.append(float(obs.features.get("center", 0.0)))
        self.frame_phase.append(phase)
        self.distance.append(math.nan)
        self.setpoint.append(math.nan)
        self.last_good_time = float(obs.t)
        return True

    def control(self, obs: Observation, u: tuple[float, float], phase: str) -> None:
        """Record one step (the command we issued and the one in effect)."""
        self.t.append(float(obs.t))
        self.u.append(u)
        ua = np.asarray(obs.u_applied, dtype=np.float64).reshape(-1)
        self.u_applied.append(float(ua[0]) if ua.size else 0.0)
        self.phase.append(phase)
        self.contact.append(bool(obs.contact))

    def arrays(self, phase: str | None = None) -> tuple[FloatArray, FloatArray, FloatArray,
                                                        FloatArray]:
        """``(t_seg, ua, tf, phi)``; frames restricted to ``phase`` when given."""
        t_seg = np.asarray(self.t, dtype=np.float64) - self.dt
        ua = np.asarray(self.u_applied, dtype=np.float64)
        tf = np.asarray(self.frame_t, dtype=np.float64)
        phi = np.asarray(self.phi, dtype=np.float64)
        if phase is not None:
            m = np.asarray([p == phase for p in self.frame_phase], dtype=bool)
            tf, phi = tf[m], phi[m]
        return t_seg, ua, tf, phi


class TaskAbort(Exception):
    """Internal: end the task with ``status`` and ``message`` (never escapes a task)."""

    def __init__(self, status: str, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message


class Driver:
    """Steps a plant, records, tracks the emulated speed and stops safely."""

    def __init__(self, plant: Plant, *, leak: float, max_blind: float,
                 progress: Any = None) -> None:
        self.plant = plant
        self.dt = float(plant.dt)
        self.leak = leak
        self.max_blind = max_blind
        self.rec = Recorder(dt=self.dt)
        self.speed = [0.0, 0.0]  # emulated speed set-point / b from our own commands
        self.progress = progress
        self.last: Observation | None = None

    def start(self, seed: int | None) -> Observation:
        obs = self.plant.reset(seed=seed)
        self.last = obs
        self.rec.last_good_time = float(obs.t)
        self.rec.frame(obs, "measure")
        return obs

    def step(self, u: tuple[float, float], phase: str) -> tuple[Observation, bool]:
        """Issue ``u``; return the observation and whether it carried a usable frame."""
        n_in = int(getattr(self.plant, "n_inputs", 2))
        cmd: list[float] = [u[0], u[1]][:max(n_in, 1)]
        if n_in > 2:
            cmd += [0.0] * (n_in - 2)
        obs = self.plant.step(np.asarray(cmd, dtype=np.float64))
        for i in range(2):
            self.speed[i] = self.speed[i] * (1.0 - self.leak * self.dt) + self.dt * u[i]
        if self.last is None:  # continuing without reset: the blind clock starts now
            self.rec.last_good_time = float(obs.t)
        self.rec.control(obs, u, phase)
        good = self.rec.frame(obs, phase)
        self.last = obs
        if self.progress is not None:
            bar = self.progress
            if bar.n + self.dt > bar.total:
                bar.total = round(bar.n + 1.0, 1)
            bar.update(self.dt)
        if not good and float(obs.t) - self.rec.last_good_time > self.max_blind:
            why = self.rec.last_lost or "no frames"
            status = "frames_dropped" if "drop" in why else "target_lost"
            raise TaskAbort(status, f"no usable frame for more than {self.max_blind:g} s "
                                    f"(last reason: {why}) during the {phase} phase")
        return obs, good

    def stop(self) -> None:
        """Zero the emulated speed (one braking step), then zero commands."""
        try:
            if any(abs(v) > 0 for v in self.speed):
                f = 1.0 - self.leak * self.dt
                brake = (-f * self.speed[0] / self.dt, -f * self.speed[1] / self.dt)
                self._raw(brake, "stop")
            for _ in range(max(1, round(0.5 / self.dt))):  # 0.5 s of zero commands
                self._raw((0.0, 0.0), "stop")
        except Exception:  # the stop must never raise
            pass

    def _raw(self, u: tuple[float, float], phase: str) -> None:
        n_in = int(getattr(self.plant, "n_inputs", 2))
        cmd = [u[0], u[1]][:max(n_in, 1)] + [0.0] * max(n_in - 2, 0)
        obs = self.plant.step(np.asarray(cmd, dtype=np.float64))
        for i in range(2):
            self.speed[i] = self.speed[i] * (1.0 - self.leak * self.dt) + self.dt * u[i]
        self.rec.control(obs, u, phase)
        self.rec.frame(obs, phase)


def paper_excitation(amplitude: float = PAPER_AMPLITUDE,
                     period: float = PAPER_PERIOD) -> Callable[[float], float]:
    """The paper's open-loop excitation ``u(t) = A cos(2 pi t / period)``."""
    w = 2.0 * math.pi / period

    def u(t: float) -> float:
        return amplitude * math.cos(w * t)

    return u


def progress_bar(enabled: bool, total: float, desc: str) -> Any:
    """A tqdm bar on stderr counting simulated seconds (or None)."""
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=round(total, 1), desc=desc, unit="s", file=sys.stderr, leave=False,
                bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} s sim [{elapsed}]")


def nan_to_none(x: float) -> float | None:
    """JSON-safe float."""
    return None if not math.isfinite(x) else float(x)


def list_json(a: FloatArray | list[float]) -> list[float | None]:
    """JSON-safe list (NaN -> None)."""
    return [nan_to_none(float(v)) for v in np.asarray(a, dtype=np.float64).ravel()]


# ---------------------------------------------------------------------- phases

@dataclass(frozen=True)
class MeasureOptions:
    """Options of the measurement phase."""

    excitation: Callable[[float], float]
    duration: float
    extend_step: float
    max_duration: float
    target_std: float
    lag: float | None
    min_frames: int = 20
    estimator: str = "batch"  # "batch" (whole phase, lagged regressor) or "paper"
    window: float = 3.0


def measure(driver: Driver, opts: MeasureOptions) -> BatchFit:
    """Oscillate open loop, fit the whole phase, extend while uncertain."""
    dt = driver.dt
    t_end = opts.duration
    k = 0
    fit: BatchFit | None = None
    while True:
        while k * dt < t_end - 1e-9:
            u = float(opts.excitation(k * dt))
            if not math.isfinite(u):
                raise TaskAbort("not_exciting", f"the excitation returned {u} at t = {k * dt:g} s")
            driver.step((u, 0.0), "measure")
            k += 1
        t_seg, ua, tf, phi = driver.rec.arrays("measure")
        if tf.size < opts.min_frames:
            raise TaskAbort("frames_dropped",
                            f"only {tf.size} usable frames in {t_end:g} s of oscillation")
        if not np.any(ua != 0.0):
            raise TaskAbort("not_exciting", "the oscillation is not exciting: it applied no "
                                            "command (u = 0), b/d is not identifiable")
        paper = opts.estimator == "paper"
        if paper:  # eq. (embodieddoubleintestunbiased) on the last window, u as acceleration
            keep = tf >= t_end - opts.window
            tf, phi = tf[keep], phi[keep]
            if tf.size < opts.min_frames:
                raise TaskAbort("frames_dropped", f"only {tf.size} usable frames in the window")
        try:
            fit = fit_measurement(tf, phi, t_seg, ua, dt, leak=0.0 if paper else driver.leak,
                                  lag=0.0 if paper else opts.lag)
        except (np.linalg.LinAlgError, ValueError, EvrError) as exc:
            raise TaskAbort("not_exciting", f"the fit of the oscillation failed: {exc}") from exc
        k_std = math.sqrt(max(fit.cov[2, 2], 0.0))
        if fit.min_eig < 1e-9 or not math.isfinite(k_std) or abs(fit.k) < 5.0 * k_std:
            raise TaskAbort(
                "not_exciting",
                f"the oscillation is not exciting: |b/d| = {abs(fit.k):.3g} with 1-sigma "
                f"{k_std:.3g} (needs > 5 sigma), min eigenvalue of the normalised Gram "
                f"matrix {fit.min_eig:.3g} (threshold 1e-9)")
        rel = fit.d_over_b_std / fit.d_over_b
        if paper or rel <= opts.target_std or t_end + opts.extend_step > opts.max_duration + 1e-9:
            return fit
        t_end += opts.extend_step


@dataclass(frozen=True)
class ApproachOptions:
    """Options of the closed-loop approach."""

    speed: float
    goal: float  # embodied camera-to-plane distance at which the ramp ends
    kp: float
    kd: float
    derivative_filter: float
    lateral_sign: float
    contact: str  # "either", "sensor", "vision", "none"
    stall_time: float
    dwell: float
    extra_time: float
    lost_ok_below: float | None = None  # for clearing: losing the opening near it is expected
    lateral_goal: float = 0.0  # target centre this far to the camera's right (embodied)
    lateral_gains: tuple[float, float] = (2.25, 3.0)  # faster than forward: poles -1.5, -1.5
    centre_tolerance: float | None = None  # hold the distance until centred this well
    centre_timeout: float = 10.0


@dataclass(frozen=True)
class ApproachOutcome:
    """What the approach ended with."""

    reason: str  # "contact", "ramp_end", "lost_near"
    contact_time: float
    contact_by: str
    extent: float
    extent_sem: float
    speed: float
    last_distance: float


def _slope(ts: deque[float], zs: deque[float]) -> float:
    t = np.asarray(ts)
    z = np.asarray(zs)
    tc = t - t.mean()
    den = float(tc @ tc)
    return float(tc @ (z - z.mean()) / den) if den > 0 else 0.0


def approach(driver: Driver, fit: BatchFit, opts: ApproachOptions) -> ApproachOutcome:
    """Drive toward the plane at ``opts.speed`` until contact (or the ramp's end)."""
    rec = driver.rec
    dt = driver.dt
    db = fit.d_over_b
    sgn = math.copysign(1.0, fit.k)
    if not rec.phi:
        raise TaskAbort("target_lost", "no frame to start the approach from")
    z = rec.phi[-1] * db
    lat = rec.center[-1] * z
    z0 = z
    pid = EmbodiedPID(opts.kp, 0.0, opts.kd, derivative_filter=opts.derivative_filter,
                      setpoint_rate=opts.speed, derivative_on="error")
    pid_lat = EmbodiedPID(opts.lateral_gains[0], 0.0, opts.lateral_gains[1],
                          derivative_filter=opts.derivative_filter,
                          derivative_on="error")
    t_now = rec.t[-1] if rec.t else 0.0
    duration = max(z0 - opts.goal, 0.0) / opts.speed + opts.extra_time
    t_start = t_now
    if driver.progress is not None:
        driver.progress.total = round(t_now + duration + 1.0, 1)
        driver.progress.refresh()
    win_t: deque[float] = deque()
    win_z: deque[float] = deque()
    established = False
    contact_time = math.nan
    contact_by = ""
    speed_t: list[float] = []
    speed_z: list[float] = []
    post: list[float] = []
    # reference feed-forward: one step sets the emulated speed to the ramp's speed, so
    # the PD starts on its trajectory (the ramp's acceleration is an impulse)
    f = 1.0 - driver.leak * dt
    centring = opts.centre_tolerance is not None
    v_start = 0.0 if centring else opts.speed
    kick_fwd = (-sgn * v_start - f * driver.speed[0]) / dt
    kick_lat = -f * driver.speed[1] / dt
    centred_since = math.nan
    while True:
        if centring:
            tol = float(opts.centre_tolerance or 0.0)
            t_c = rec.t[-1] if rec.t else t_start
            if abs(lat - opts.lateral_goal) > tol:
                centred_since = math.nan
            elif not math.isfinite(centred_since):
                centred_since = t_c
            if (math.isfinite(centred_since) and t_c - centred_since >= 0.5) or (
                    t_c - t_start > opts.centre_timeout):
                centring = False
                t_start = t_c
                kick_fwd = (-sgn * opts.speed - f * driver.speed[0]) / dt
        u_y = float(pid.update(-z0 if centring else -opts.goal, -z, dt))
        u_l = float(pid_lat.update(opts.lateral_goal, lat, dt))
        u_fwd = -sgn * u_y + driver.leak * driver.speed[0]
        u_lat = -opts.lateral_sign * u_l + driver.leak * driver.speed[1]
        if kick_fwd or kick_lat:
            u_fwd, u_lat = u_fwd + kick_fwd, u_lat + kick_lat
            kick_fwd = kick_lat = 0.0
        phase = "contact" if math.isfinite(contact_time) else "approach"
        try:
            obs, good = driver.step((u_fwd, u_lat), phase)
        except TaskAbort:
            if opts.lost_ok_below is not None and z < opts.lost_ok_below:
                return ApproachOutcome("lost_near", math.nan, "", math.nan, math.nan,
                                       _speed(speed_t, speed_z), z)
            raise
        t = float(obs.t)
        if good:
            z = rec.phi[-1] * db
            lat = rec.center[-1] * z
            rec.distance[-1] = z
            rec.setpoint[-1] = -float(pid.state.setpoint) if pid.state.setpoint is not None \
                else math.nan
            ft = rec.frame_t[-1]
            if not math.isfinite(contact_time):
                win_t.append(ft)
                win_z.append(z)
                speed_t.append(ft)
                speed_z.append(z)
                while win_t and ft - win_t[0] > opts.stall_time:
                    win_t.popleft()
                    win_z.popleft()
                if len(win_t) >= 5 and ft - win_t[0] > 0.8 * opts.stall_time:
                    slope = _slope(win_t, win_z)
                    if slope < -0.5 * opts.speed:
                        established = True
                    elif (established and slope > -0.25 * opts.speed
                          and opts.contact in ("either", "vision")):
                        contact_time, contact_by = ft, "vision"
            elif ft >= contact_time:
                post.append(z)
        if not math.isfinite(contact_time) and obs.contact and opts.contact in ("either",
                                                                                 "sensor"):
            contact_time, contact_by = t, "sensor"
        if math.isfinite(contact_time) and t - contact_time >= opts.dwell and len(post) >= 3:
            arr = np.asarray(post)
            ext = float(np.median(arr))
            sem = float(1.2533 * arr.std() / math.sqrt(arr.size))
            return ApproachOutcome("contact", contact_time, contact_by, ext, sem,
                                   _speed(speed_t, speed_z, until=contact_time), z)
        if t - t_start > duration:
            if math.isfinite(contact_time):
                raise TaskAbort("no_contact", "contact detected but too few frames after it")
            return ApproachOutcome("ramp_end", math.nan, "", math.nan, math.nan,
                                   _speed(speed_t, speed_z), z)


def _speed(ts: list[float], zs: list[float], until: float | None = None) -> float:
    """Approach speed (embodied units/s) over the last second before ``until``."""
    if not ts:
        return math.nan
    t = np.asarray(ts)
    z = np.asarray(zs)
    end = t[-1] if until is None else until - 0.15
    m = (t <= end) & (t >= end - 1.0)
    if m.sum() < 3:
        return math.nan
    tc = t[m] - t[m].mean()
    return float(-(tc @ (z[m] - z[m].mean())) / (tc @ tc))
