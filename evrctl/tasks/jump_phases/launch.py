"""Calibrate (test hop), tilt, launch and fly: the jump measured before it is made.

Geometry, in multiples of ``d`` relative to the seated, upright camera (``x`` toward the
gap, the line at ``(1, -phi_b)``; ``theta`` the launch angle from the vertical, ``s`` and
``c`` its sine and cosine):

* the **tilt** rotates the body about its ankle axis, ``l`` below the camera: the camera
  moves to ``(l s, -l (1 - c))`` and pitches down by ``theta``. Vision reads
  ``tan(beta - theta)``, ``beta`` the line's angle below the horizontal, so
  ``tan beta = (phi_b - l (1 - c)) / (1 - l s)`` gives ``l`` (:func:`tilt_shift`); a
  plant that declares ``tilt_axis_height`` (fraction of its stroke) gives it directly.
  When the line lies along the camera's path (``phi_b`` near ``tan(theta/2)``) vision
  cannot see the shift: a ``"tilt_unobserved"`` finding.
* the **push** moves the camera ``e_T`` along the tilted axis and leaves it with speed
  ``v`` along it (both measured by the test hop, in ``d`` and ``d``/s);
* the **flight** is ballistic (``g/d = kappa``) until first foot contact, the legs held
  at their end stop by a small command (so a leg that is not damped in flight does not
  spring back): the camera is then ``e_land c`` above its tilted seated height, with
  ``e_land`` the camera height at first contact of the vertical test hop.

Aiming the camera at the line at first contact gives the flight time
``t_f = sqrt(2 c (1/s - l - e_land) / kappa)`` and the speed
``v = (1 - (l + e_T) s) / (s t_f)`` (:func:`needed_speed`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from evrctl._results import ResultDisplay
from evrctl.exceptions import EvrError, InfeasibleJump
from evrctl.tasks.jump_phases.control import Tracker, min_jerk, seat, track, wait_still
from evrctl.tasks.jump_phases.driver import Abort, Recorder
from evrctl.tasks.jump_phases.identify import Finding, finite_or_none, widen
from evrctl.tasks.jump_phases.stroke import StrokeMeasurement

if TYPE_CHECKING:
    from collections.abc import Sequence

    from evrctl.identification.impulse import ImpulseEstimate
    from evrctl.synthesis.jump import JumpPlan

__all__ = [
    "BUMP_FRACTION",
    "FAR_CORRECTION",
    "HOLD_FRACTION",
    "HOP_BAND",
    "LAUNCH_DIRECTION_STD",
    "LAUNCH_SPEED_STD",
    "MAX_TILT_STD",
    "SUSPECT_DIRECTION_STD",
    "SUSPECT_HOPS",
    "SUSPECT_HOP_BAND",
    "Calibration",
    "ExtensionBump",
    "HopMeasurement",
    "LaunchPlanner",
    "TiltMeasurement",
    "bump_shift",
    "calibrate",
    "fit_flight",
    "fly",
    "landing_point",
    "landing_std",
    "launch",
    "needed_speed",
    "planned_speed",
    "record_bump",
    "replay_bump",
    "test_hop",
    "tilt",
    "tilt_shift",
    "timed_hop",
]

FloatArray = NDArray[np.float64]

#: Command holding the legs at their end stop in flight, as a fraction of ``g_b``.
HOLD_FRACTION = 0.1
#: A test hop's correction within this band ends the hops (the launch is then planned
#: from them, :func:`planned_speed`).
HOP_BAND = 0.08
#: The band for a suspect push (the identification's model contradicted, a
#: ``model_mismatch``, or a correction beyond :data:`FAR_CORRECTION`): the push is then
#: shaped on a wrong actuator model and its speed is not proportional to the planned one
#: (measured on the hidden configuration: after corrections of 0.94, scaling landed
#: 5-13 % long), so hops go on until the correction is small, and two hops give the
#: speed's slope (:func:`planned_speed`).
SUSPECT_HOP_BAND = 0.02
#: Test hops at most for a suspect push.
SUSPECT_HOPS = 5
#: A correction beyond this (the plan's speed off by more than 20 %) makes the push
#: suspect even when the identification raised no finding (measured on the hidden
#: configuration: corrections of 0.61, 0.83, 0.94 in three hops, then 11 % long).
FAR_CORRECTION = 0.2
#: Assumed accuracy of the settled tilt (rad): ``set_tilt`` of the protocol.
TILT_ACCURACY = math.radians(0.1)
#: Relative accuracy of the tilted extension as ``cos(theta)`` times the upright one when
#: the upright commands are replayed scaled (:func:`replay_bump`): measured 1.2 % on a
#: foreign jumper (heavy feet, soft stops), where the bump's ``l`` then moved by 0.03.
EXTENSION_SCALE_ACCURACY = 0.015
#: Largest 1-sigma of the tilt's forward shift (fraction of the distance) for which the
#: vision measurement is used; beyond it (the line along the camera's path) it is not.
MAX_TILT_STD = 0.06


@dataclass(frozen=True, repr=False)
class HopMeasurement(ResultDisplay):
    """A vertical test hop, measured by vision (multiples of ``d``, seconds).

    Attributes
    ----------
    v_plan : float
        Planned launch speed (embodied units/s).
    t_push_end : float
        End of the push (legs switched off), s.
    speed : float
        Measured vertical speed at ``t_push_end`` of the flight parabola (``d``/s).
    push_height : float
        Height of the parabola at ``t_push_end`` above the seated camera (``d``).
    gravity : float
        Measured ``g/d`` (1/s^2), the parabola's curvature.
    rms : float
        RMS residual of the parabola (``d``).
    n_frames : int
        Frames in the fit.
    speed_needed : float
        Launch speed along the tilted axis that puts the camera on the line at first
        contact (``d``/s), from :func:`needed_speed`.
    landing_height : float
        Camera height at the hop's first foot contact above the seated camera (``d``);
        NaN when no contact was seen.
    gravity_std : float
        1-sigma of ``gravity`` (from the parabola's residuals).
    source : {"vision", "contact"}
        ``"contact"``: the line left the image in flight; the hop was timed by the
        contact flag (:func:`timed_hop`), ``gravity`` is the identified ``g/d``.
    preload_rise : float
        Rise of the reading (``d``) while the seated body was pre-loaded at 0.98 of the
        identified weight before the push; NaN when not read. A rise well above the
        seat's compliance means the identified ``g/b`` is too large (see
        :data:`PRELOAD_RISE_LIMIT`).
    fit_cov : tuple of tuple of float
        Covariance of the parabola's ``(push_height, speed, gravity)`` (as
        ``gravity_std``: residuals, quantisation, structure); empty for a hop timed by
        the contact flag.
    landing_time : float
        First foot contact after ``t_push_end`` (s); NaN when no contact was seen.
    push_stroke : float
        The push's planned displacement along the axis (embodied units); NaN when not
        recorded.

    Examples
    --------
    >>> h = HopMeasurement(33.0, 1.0, 2.1, 0.13, 3.27, 0.002, 60, 2.2)
    >>> round(h.correction, 4)
    1.0476
    """

    v_plan: float
    t_push_end: float
    speed: float
    push_height: float
    gravity: float
    rms: float
    n_frames: int
    speed_needed: float
    landing_height: float = math.nan
    gravity_std: float = math.nan
    source: str = "vision"
    preload_rise: float = math.nan
    fit_cov: tuple[tuple[float, ...], ...] = ()
    landing_time: float = math.nan
    push_stroke: float = math.nan

    @property
    def correction(self) -> float:
        """Factor applied to the planned launch speed: ``speed_needed / speed``."""
        return self.speed_needed / self.speed

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dictionary."""
        f = finite_or_none
        return {"v_plan": self.v_plan, "t_push_end": self.t_push_end, "speed": self.speed,
                "push_height": self.push_height, "gravity": self.gravity, "rms": f(self.rms),
                "n_frames": self.n_frames, "speed_needed": self.speed_needed,
                "correction": self.correction, "landing_height": f(self.landing_height),
                "gravity_std": f(self.gravity_std), "source": self.source,
                "preload_rise": f(self.preload_rise),
                "fit_cov": [[f(x) for x in row] for row in self.fit_cov],
                "landing_time": f(self.landing_time), "push_stroke": f(self.push_stroke)}


@dataclass(frozen=True, repr=False)
class TiltMeasurement(ResultDisplay):
    """The camera's displacement caused by the launch tilt (multiples of ``d``).

    Attributes
    ----------
    axis_height, axis_height_std : float
        Height ``l`` of the camera above the tilt axis and its 1-sigma.
    phi_tilted : float
        Mean reading once tilted.
    source : str
        ``"vision"`` (the static readings before and after the tilt),
        ``"vision+extension"`` (combined with the tilted replay of an upright extension,
        :func:`bump_shift`), ``"declared"`` (the plant's ``tilt_axis_height``) or ``"none"``.

    Examples
    --------
    >>> t = TiltMeasurement(0.1, 0.002, -0.35, "vision", math.radians(20))
    >>> round(t.forward, 4), round(t.drop, 4)
    (0.0342, 0.006)
    """

    axis_height: float
    axis_height_std: float
    phi_tilted: float
    source: str
    angle: float

    @property
    def forward(self) -> float:
        """Forward shift of the camera ``l sin(theta)``."""
        return self.axis_height * math.sin(self.angle)

    @property
    def drop(self) -> float:
        """Drop of the camera ``l (1 - cos(theta))``."""
        return self.axis_height * (1.0 - math.cos(self.angle))

    def to_dict(self) -> dict[str, float | str]:
        """JSON-safe dictionary."""
        return {"axis_height": self.axis_height, "axis_height_std": self.axis_height_std,
                "phi_tilted": self.phi_tilted, "source": self.source,
                "forward": self.forward, "drop": self.drop}


def fit_flight(t: FloatArray, phi: FloatArray, t_off: float,
               quantization: object = "auto") -> tuple[float, float, float, float, float]:
    """Parabola ``phi = a0 + a1 s + a2 s^2``, ``s = t - t_off``: (a0, a1, c, rms, std of c).

    The 1-sigma of the curvature ``c`` combines the residuals' (their variance scaled by
    ``(1 + rho) / (1 - rho)``, ``rho`` their lag-one autocorrelation: a camera that
    sways in flight leaves correlated residuals, and white-noise error bars then
    understate the error of ``c``; measured on AR(1) errors, this covers 92 % of fits
    at ``rho = 0.5`` against 79 % without, 80 % against 53 % at 0.8), the structured
    quantisation of the readings
    (:func:`~evrctl.identification.impulse.quantization_std`; ``quantization`` as
    there) and a structure check: the change of ``c`` when a cubic term is fitted too.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 0.5, 30)
    >>> [round(v, 6) for v in fit_flight(t, 0.1 + 2.0 * t - 1.5 * t * t, 0.0)[:3]]
    [0.1, 2.0, 3.0]
    """
    a0, a1, c, rms, c_std, _ = _flight_fit(t, phi, t_off, quantization)
    return a0, a1, c, rms, c_std


def _flight_fit(t: FloatArray, phi: FloatArray, t_off: float, quantization: object,
                ) -> tuple[float, float, float, float, float, FloatArray]:
    """:func:`fit_flight` and the covariance of ``(a0, a1, c)`` from the same three parts
    (the residuals', the quantisation's and the cubic's change of each at ``s = 0``)."""
    s = t - t_off
    A = np.column_stack([np.ones_like(s), s, s * s])
    coef, *_ = np.linalg.lstsq(A, phi, rcond=None)
    r = phi - A @ coef
    rms = float(np.sqrt(np.mean(r * r)))
    dof = max(t.size - 3, 1)
    to_c = np.diag([1.0, 1.0, -2.0])  # (a0, a1, a2) -> (a0, a1, c)
    try:
        rr = float(r @ r)
        rho = min(max(float(r[1:] @ r[:-1]) / rr, 0.0), 0.9) if rr > 0 else 0.0
        cov = to_c @ np.linalg.inv(A.T @ A) @ to_c * (rr / dof * (1.0 + rho) / (1.0 - rho))
        from evrctl.identification.impulse import quantization_std

        W = to_c @ np.linalg.pinv(A)  # rows: each parameter's weights on the readings
        fitted = A @ coef

        def q_var(w: FloatArray) -> float:
            return quantization_std(w, phi, fitted, quantization) ** 2  # type: ignore[arg-type]

        qv = [q_var(W[i]) for i in range(3)]
        for i in range(3):
            cov[i, i] += qv[i]
            for j in range(i + 1, 3):  # var(w_i + w_j) = var_i + var_j + 2 cov_ij
                cij = 0.5 * (q_var(W[i] + W[j]) - qv[i] - qv[j])
                cov[i, j] += cij
                cov[j, i] += cij
        if t.size >= 8:
            s_m = float(s.mean())
            A3 = np.column_stack([A, (s - s_m) ** 3])
            k = np.linalg.lstsq(A3, phi, rcond=None)[0]
            # the cubic's value, slope and curvature at s = 0, against the parabola's
            dev = np.array([k[0] - k[3] * s_m ** 3, k[1] + 3.0 * k[3] * s_m * s_m,
                            -2.0 * (k[2] - 3.0 * k[3] * s_m)]) - to_c @ coef
            # the curvature's check as before: the change of the quadratic coefficient
            dev[2] = 2.0 * float(k[2] - coef[2])
            cov += np.outer(dev, dev)
        c_std = math.sqrt(max(float(cov[2, 2]), 0.0))
    except (np.linalg.LinAlgError, EvrError):
        c_std, cov = math.inf, np.full((3, 3), math.inf)
    return float(coef[0]), float(coef[1]), float(-2.0 * coef[2]), rms, c_std, cov


def needed_speed(kappa: float, e_T: float, e_land: float, theta: float,
                 axis_height: float = 0.0) -> tuple[float, float]:
    """Launch speed along the tilted axis (``d``/s) and flight time to land on the line.

    See the module docstring: ``kappa = g/d``, ``e_T`` the push along the axis,
    ``e_land`` the leg extension at first contact (camera above its seated height,
    along the axis), ``axis_height`` the camera's height above the tilt axis.

    Examples
    --------
    >>> v, tf = needed_speed(3.27, 0.15, 0.166, math.radians(20))
    >>> round(v, 3), round(tf, 3)
    (2.203, 1.259)
    """
    s, co = math.sin(theta), math.cos(theta)
    arg = 2.0 * co * (1.0 / s - axis_height - e_land) / kappa
    if not (arg > 0 and math.isfinite(arg)):
        raise Abort("infeasible", "the landing height is above the launch parabola")
    tf = math.sqrt(arg)
    v = (1.0 - (axis_height + e_T) * s) / (s * tf)
    if not v > 0:
        raise Abort("infeasible", "the tilted body already reaches past the line")
    return v, tf


#: 1-sigma (rad) of the launch direction about the body's axis, which the vertical test
#: hop cannot calibrate: on 184 jumpers (simulation truth: 128 foreign, 26 default, 30
#: hidden, identification not contradicted) the camera left 0.77 deg steeper to 0.19 deg
#: shallower than the tilted body's axis (rms 0.22-0.24 deg foreign, mean -0.2 deg; 0.07-
#: 0.09 deg on our own body): the feet give under the push's horizontal reaction.
LAUNCH_DIRECTION_STD = math.radians(0.25)
#: The same when the identification's model is contradicted (a ``model_mismatch``): the
#: push is shaped on a wrong actuator model (measured on 19 such jumpers: rms 0.6 deg,
#: -0.4 to +1.2 deg).
SUSPECT_DIRECTION_STD = math.radians(0.6)
#: Relative 1-sigma of the tilted push's speed against the last vertical hop's, per
#: planned speed (measured on 168 jumpers: rms 0.09-0.19 %, 0.28 % with a contradicted
#: model; -0.74 to +0.92 %).
LAUNCH_SPEED_STD = 0.003


def landing_point(v: float, kappa: float, e_T: float, e_land: float, theta: float,
                  axis_height: float = 0.0, direction: float | None = None) -> float:
    """Camera's forward position at first contact (multiples of ``d``): the flight of
    :func:`needed_speed` at speed ``v`` (``d``/s) leaving along ``direction`` (default:
    the axis, ``theta``); NaN when it never comes down to the landing height.

    Examples
    --------
    >>> v, tf = needed_speed(3.27, 0.15, 0.166, math.radians(20))
    >>> round(landing_point(v, 3.27, 0.15, 0.166, math.radians(20)), 9)
    1.0
    """
    s, c = math.sin(theta), math.cos(theta)
    a = theta if direction is None else direction
    vx, vz = v * math.sin(a), v * math.cos(a)
    disc = vz * vz - 2.0 * kappa * (e_land - e_T) * c
    if not (disc >= 0 and kappa > 0):
        return math.nan
    return (axis_height + e_T) * s + vx * (vz + math.sqrt(disc)) / kappa


def landing_std(kappa: float, e_T: float, e_land: float, theta: float, axis_height: float,
                *, axis_std: float, kappa_rel: float = 0.0, speed_rel: float = 0.0,
                speed_with_kappa: bool = False, hop: HopMeasurement | None = None,
                suspect: bool = False, scaling_rel: float = 0.0) -> dict[str, float]:
    """1-sigma of the landing point (fraction of ``d``) of the planned launch, by part.

    The launch of :func:`needed_speed` lands on the line; each error moves the landing by
    its sensitivity (central differences of :func:`landing_point`) times its 1-sigma,
    the parts taken independent (``"total"``: their root sum of squares):

    * ``"tilt"``: the camera's forward shift, ``axis_std sin theta``;
    * ``"hop"``, given the vision ``hop`` whose parabola gave ``kappa`` and ``e_T``
      (and ``e_land`` when it is this hop's landing height): the parabola's
      ``(push_height, speed, gravity)`` with its covariance ``hop.fit_cov``, through
      the plan (the speed needed from them, scaled by the hop's measured speed) -- their
      errors are correlated and partly cancel;
    * otherwise ``"gravity"`` (relative 1-sigma ``kappa_rel`` of ``g/d``; with
      ``speed_with_kappa`` the realised speed scales with it, as when a hop timed by the
      contact flag gave the speed from the identified ``g/d``) and ``"speed"`` (the
      realised speed's ``speed_rel``);
    * ``"scaling"``: a suspect push planned from two hops (:func:`planned_speed`), the
      relative difference ``scaling_rel`` of the two ways to scale them (their secant
      and the last hop alone), taken as the 1-sigma of the realised speed;
    * the two the vertical hop cannot see: ``"direction"``
      (:data:`LAUNCH_DIRECTION_STD`, or :data:`SUSPECT_DIRECTION_STD` when ``suspect``:
      the identification's model is contradicted) and ``"push"``
      (:data:`LAUNCH_SPEED_STD`).

    Examples
    --------
    >>> b = landing_std(3.27, 0.15, 0.166, math.radians(20), 0.1, axis_std=0.01,
    ...                 kappa_rel=0.002, speed_rel=0.001)
    >>> round(b["tilt"], 5), b["total"] > b["tilt"]
    (0.00342, True)
    """
    v, _ = needed_speed(kappa, e_T, e_land, theta, axis_height)

    def x(v_r: float, k: float = kappa, dd: float = 0.0) -> float:
        return landing_point(v_r, k, e_T, e_land, theta, axis_height, theta + dd)

    h = 1e-5
    v_slope = abs(x(v * (1 + h)) - x(v * (1 - h))) / (2.0 * h)
    parts = {"tilt": abs(axis_std) * math.sin(theta)}
    cov = np.asarray(hop.fit_cov, dtype=np.float64) if hop is not None else np.zeros(0)
    if hop is not None and cov.shape == (3, 3) and np.all(np.isfinite(cov)):
        p0 = np.array([hop.push_height, hop.speed, hop.gravity])
        s_c = hop.landing_time
        own_landing = math.isfinite(s_c) and abs(hop.landing_height - e_land) < 1e-12

        def planned(p: FloatArray) -> float:  # landing when the plan rests on ``p``
            el = p[0] + p[1] * s_c - 0.5 * p[2] * s_c * s_c if own_landing else e_land
            v_p, _ = needed_speed(float(p[2]), float(p[0]), float(el), theta, axis_height)
            return x(v_p * hop.speed / float(p[1]))

        g = np.zeros(3)
        for i in range(3):
            dp = np.zeros(3)
            dp[i] = h * max(abs(p0[i]), 1e-3)
            g[i] = (planned(p0 + dp) - planned(p0 - dp)) / (2.0 * dp[i])
        parts["hop"] = math.sqrt(max(float(g @ cov @ g), 0.0))
    else:
        kv = 1.0 if speed_with_kappa else 0.0
        parts["gravity"] = abs(x(v * (1 + kv * h), kappa * (1 + h))
                               - x(v * (1 - kv * h), kappa * (1 - h))) / (2.0 * h) * abs(kappa_rel)
        parts["speed"] = v_slope * abs(speed_rel)
    parts["direction"] = abs(x(v, dd=h) - x(v, dd=-h)) / (2.0 * h) * (
        SUSPECT_DIRECTION_STD if suspect else LAUNCH_DIRECTION_STD)
    parts["push"] = v_slope * LAUNCH_SPEED_STD
    if scaling_rel:
        parts["scaling"] = v_slope * abs(scaling_rel)
    parts["total"] = math.sqrt(sum(p * p for p in parts.values()))
    return parts


@dataclass
class LaunchPlanner:
    """Plans the push (:func:`~evrctl.synthesis.plan_jump`) on the identified lag.

    ``stroke_e`` (embodied units) shrinks when a slow launch cannot cover it in the
    push duration with ``u >= 0``.
    """

    estimate: ImpulseEstimate
    stroke_e: float
    duration: float
    dt: float
    u_max: float | None = None
    _model: object = field(default=None, repr=False)

    def plan(self, v: float, bias: float) -> JumpPlan:
        """The push for launch speed ``v`` (embodied) above the gravity ``bias``."""
        from evrctl.synthesis.jump import plan_jump

        if self._model is None:
            self._model = self.estimate.to_model()
        lim_u = None if self.u_max is None else self.u_max - bias
        if lim_u is not None and lim_u <= 0:
            raise InfeasibleJump(f"u_max={self.u_max:g} does not exceed the gravity bias "
                                 f"{bias:.4g}")
        return plan_jump(self._model, v, self.stroke_e, self.duration, self.dt,  # type: ignore[arg-type]
                         u_max=lim_u)

    def fit_stroke(self, v: float, bias: float) -> bool:
        """Shorten the push's displacement if ``v / 1.1`` cannot be reached; True if it did.

        Margin both ways: a test-hop correction may ask for a slower or faster launch.
        """
        try:
            self.plan(v / 1.1, bias)
        except InfeasibleJump as exc:
            lo = exc.achievable
            if self.u_max is None and lo is not None and lo > v / 1.1:
                self.stroke_e *= 0.9 * (v / 1.1) / lo
                return True
            raise
        self.plan(v * 1.1, bias)
        return False


@dataclass(frozen=True)
class Calibration:
    """Result of phase "calibrate": the launch speed to plan, the hops and the landing."""

    v_plan: float
    v_identified: float
    hops: tuple[HopMeasurement, ...]
    e_land: float
    kappa: float
    push: float  # push displacement along the axis (multiples of d)
    estimate: ImpulseEstimate  # checked against the hop (consistent distance, 1-sigma)
    findings: tuple[Finding, ...]
    #: the push was taken as shaped on a wrong model (see :data:`SUSPECT_HOP_BAND`)
    suspect: bool = False


def _push(rec: Recorder, plan: JumpPlan, bias: float, hold: float) -> float:
    """Execute the push above ``bias``, switch the legs off, hold them extended in flight."""
    for uk in plan.u[:-1]:
        rec.step(bias + float(uk))
    rec.set_legs(False)
    t_T = rec.t
    # a few milliseconds later (the legs reach their stop) a small command holds them
    # at the stop in flight: the landing posture does not depend on the legs' damping
    rec.hold(0.0, 0.02)
    rec.set_legs(True)
    rec.step(hold)
    return t_T


def _seated_push(rec: Recorder, plan: JumpPlan, bias: float, kappa: float,
                 stroke: StrokeMeasurement, settle: float, refuse_lift: bool = True,
                 findings: list[Finding] | None = None) -> tuple[float, float]:
    """Seat (bounded by the stroke's free-fall time scale), pre-load, push.

    Returns ``t_T`` and the reading's rise during the pre-load (``d``; NaN when too few
    frames were seen). At 0.98 of the identified weight a body whose ``g/b`` was
    identified too large by more than 2 % floats off its seat: with ``refuse_lift`` (no
    hop has calibrated the push yet) a first pre-load lasts long enough for a ``g/b``
    4 % too large to lift the body by twice ``PRELOAD_RISE_LIMIT`` of the stroke (at
    most ``MAX_PRELOAD_CHECK`` s). A rise above that limit is a ``model_mismatch``
    appended to ``findings`` at once (once: a later step may lose the body; the hops
    still calibrate the push, measured: 9 of 11 such runs land within 2.2 %); within the
    pre-load right before the push (a ``g/b`` grossly too large) it raises
    :class:`_PreloadLifted` instead (a push planned on that model threw the body out of
    view or 87 % short). The larger rise is returned. The push itself always follows a
    seat and a pre-load of ``settle`` s, as the launch does: the hop calibrates the
    launch only when both start alike (measured: a 3 s pre-load before the hop alone
    moved one foreign body's landing from -0.35 to +11.9 %).
    """
    S = stroke.stroke
    t_fall = math.sqrt(S / kappa)  # the stroke's free-fall time scale (s)

    def seated_then_loaded(duration: float) -> float:
        seat(rec, 0.8 * bias, phi_b=stroke.phi_bottom, tol=0.02 * S,
             still=max(0.4, 1.8 * t_fall), max_time=2.0 + 4.0 * t_fall)
        _, p_seat = rec.frames_between(rec.t - 0.25, rec.t)
        rec.hold(0.98 * bias, duration)
        _, p_load = rec.frames_between(rec.t - min(0.25, 0.5 * duration), rec.t)
        return float(np.median(p_load) - np.median(p_seat)) \
            if p_seat.size >= 3 and p_load.size >= 3 else math.nan

    slow = math.nan
    if refuse_lift:
        # long enough for a g/b 4 % too large to rise twice the limit (slow at weak
        # gravity); then seated again, so that the push starts as the launch's will
        t_check = min(MAX_PRELOAD_CHECK,
                      math.sqrt(4.0 * PRELOAD_RISE_LIMIT * S / (0.02 * kappa)))
        if t_check > settle:
            slow = seated_then_loaded(t_check)
    rise = seated_then_loaded(settle)
    if refuse_lift and rise > PRELOAD_RISE_LIMIT * S:
        raise _PreloadLifted(rise, S)
    rise = max(rise, slow)
    if findings is not None and rise > PRELOAD_RISE_LIMIT * S and \
            not any(_is_lift(f) for f in findings):
        findings.append(Finding("model_mismatch", f"{_lift_message(rise, S)} (its 1-sigma "
                                f"is widened to {100 * PRELOAD_G_SHARE:.0f} %)"))
    return _push(rec, plan, bias, HOLD_FRACTION * bias), rise


_LIFTED = "the pre-load at 0.98 of the identified weight lifted the seated body"


def _lift_message(rise: float, S: float) -> str:
    return (f"{_LIFTED} by {rise:.3g} d ({100 * rise / S:.0f} % of the stroke) before a "
            f"test hop: the identified g/b is too large by at least 2 %")


def _is_lift(f: Finding) -> bool:
    """The finding of a pre-load that lifted the body."""
    return f.message.startswith(_LIFTED)


class _PreloadLifted(Abort):
    """The pre-load right before the first push lifted the seated body."""

    def __init__(self, rise: float, S: float) -> None:
        super().__init__("model_mismatch",
                         f"{_lift_message(rise, S)}, so no push is planned on it")


class _HopUnseen(Abort):
    """Too few frames of a test hop's flight (the line left the image): status "lost"."""

    def __init__(self, message: str) -> None:
        super().__init__("lost", message)


def test_hop(rec: Recorder, plan: JumpPlan, bias: float, v_plan: float, kappa: float,
             stroke: StrokeMeasurement, *, settle: float, theta: float,
             axis_height: float, quantization: object = None,
             prior: tuple[float, float] | None = None, refuse_lift: bool = True,
             findings: list[Finding] | None = None) -> HopMeasurement:
    """One vertical test hop: seat, pre-load, push, fly (legs held), fit the parabola.

    Every wait is bounded from ``kappa`` (the identified ``g/d``) and the stroke, with
    absolute caps; too few frames in flight raise :class:`Abort` (``"lost"``).
    ``quantization`` (the readings' quantum, or the plant's declared ``(period, rms)``)
    enters the 1-sigma of the measured ``g/d``. ``prior``: the earlier hops' ``g/d`` and
    its 1-sigma (see :func:`_shared_curvature`). ``refuse_lift``, ``findings``: the
    pre-load check of ``g/b`` (see :func:`_seated_push`).
    """
    S = stroke.stroke
    phi_b = stroke.phi_bottom
    hold = HOLD_FRACTION * bias
    t_T, rise = _seated_push(rec, plan, bias, kappa, stroke, settle, refuse_lift,
                             findings)
    v_pred = v_plan / (bias / kappa)  # embodied speed -> multiples of d per s
    t_fl = min(max(2.0 * v_pred / kappa, 0.1), 10.0)
    # watch the first part of the flight: half the predicted flight time, and at least
    # eight usable frames unless the hop has landed (bounded: the identification that
    # predicted it may be wrong)
    airborne = False
    while rec.t < t_T + 10.0:
        obs = rec.to_frame(hold)
        airborne = airborne or not obs.contact
        n = rec.frames_between(t_T + 0.03, rec.t)[0].size
        if (rec.t >= t_T + 0.5 * t_fl and n >= 8) or (airborne and obs.contact):
            break
    t, p = rec.frames_between(t_T + 0.03, rec.t)
    if t.size < 4:
        raise _HopUnseen(f"too few frames during the test hop ({t.size} usable)")
    a0, a1, c, _, _ = fit_flight(t, p - phi_b, t_T)
    if not (c > 0 and a1 > 0):
        c, a1 = kappa, max(v_pred, 1e-3)
    t_land = t_T + min(2.0 * a1 / c, 2.0 * max(t_fl, rec.t - t_T))
    rec.hold(hold, max(t_land - 0.08 - rec.t, 0.0))
    t, p = rec.frames_between(t_T + 0.03, t_land - 0.08)
    keep = (p - phi_b) > a0 + 0.25 * S
    t, p = t[keep], p[keep]
    if t.size < 6:
        raise _HopUnseen(f"too few frames during the test hop ({t.size} usable)")
    a0, a1, c, rms, c_std, cov = _flight_fit(t, p - phi_b, t_T, quantization)
    if not (c > 0 and a1 > 0):
        raise Abort("error", f"test hop not understood (g/d={c:.4g}, v={a1:.4g})")
    a0, a1, c, c_std_own = _shared_curvature(t - t_T, p - phi_b, (a0, a1, c, c_std), prior)
    if math.isfinite(c_std) and c_std_own < c_std:  # shared with earlier hops: smaller
        k = c_std_own / c_std
        cov = cov * np.outer([1.0, 1.0, k], [1.0, 1.0, k])
    c_std = c_std_own
    # first foot contact (stepped at the plant rate near the predicted landing): the
    # camera height then, from the parabola, is the landing posture's height
    t_end = t_land + 0.3
    e_land = s_c = math.nan
    # the watch began at the first fit's landing time; when the refined parabola lands
    # before it, the first touch may have come (and bounced off) unseen: the height of a
    # later touch is not the landing posture's (measured: legs half compressed, 0.07 d
    # against 0.19 d, and the launch landed 4.4 % short)
    late = rec.t > t_T + 2.0 * a1 / c - LANDING_WATCH_MARGIN
    first = True
    while rec.t < t_end:
        if rec.step(hold).contact:
            # in contact at the first step: it landed before the watch began (the
            # landing time was predicted late), so its height is not known
            if not (first or late):
                s_c = rec.t - 0.5 * rec.dt - t_T
                e_land = a0 + a1 * s_c - 0.5 * c * s_c * s_c
            break
        first = False
    e_use = e_land if 0.2 * S <= e_land <= 2.0 * S else S
    v_need, _ = needed_speed(c, a0, e_use, theta, axis_height)
    # land, come to rest, pre-load again (seated: a bounce would float under it)
    _reseat(rec, stroke, bias, kappa)
    return HopMeasurement(v_plan=v_plan, t_push_end=t_T, speed=a1, push_height=a0,
                          gravity=c, rms=rms, n_frames=int(t.size), speed_needed=v_need,
                          landing_height=e_land, gravity_std=c_std, preload_rise=rise,
                          fit_cov=tuple(tuple(float(x) for x in row) for row in cov),
                          landing_time=s_c)


def _shared_curvature(s: FloatArray, y: FloatArray, fit: tuple[float, float, float, float],
                      prior: tuple[float, float] | None) -> tuple[float, float, float, float]:
    """A hop's parabola with the curvature shared with the earlier hops, when consistent.

    Every hop flies under the same ``g/d``. A hop whose line left the image near the
    top of its arc has a few frames of the rising part only, and its own curvature is
    poor (measured: 8 frames, ``g/d`` 23 % off with a 1-sigma of 32 %), which also
    spoils the speed and the landing height read from it. When its ``g/d`` agrees with
    the earlier hops' ``prior`` within 3 sigma, the inverse-variance mean is used (its
    1-sigma the smaller of the two) and ``a0, a1`` are refitted with that curvature
    fixed; otherwise the hop stands alone.
    Returns ``(a0, a1, c, c_std)``.
    """
    c, c_std = fit[2], fit[3]
    if prior is None:
        return fit
    k, k_std = prior
    if not (k > 0 and 0 < k_std < math.inf and 0 < c_std < math.inf) or \
            abs(c - k) > 3.0 * math.hypot(c_std, k_std):
        return fit
    w_c, w_k = c_std ** -2, k_std ** -2
    # the 1-sigma claims no gain from averaging: the hops' errors are largely common
    # (the same body, the same pixels; measured, independent errors gave 89 % coverage)
    c_m, c_s = (w_c * c + w_k * k) / (w_c + w_k), min(c_std, k_std)
    A = np.column_stack([np.ones_like(s), s])
    coef = np.linalg.lstsq(A, y + 0.5 * c_m * s * s, rcond=None)[0]
    return float(coef[0]), float(coef[1]), float(c_m), float(c_s)


def _prior(done: list[HopMeasurement]) -> tuple[float, float] | None:
    """The last hop's ``g/d`` and 1-sigma (already combined with the earlier ones)."""
    if not done:
        return None
    h = done[-1]
    return (h.gravity, h.gravity_std) if math.isfinite(h.gravity_std) else None


#: A pre-load rise above this fraction of the stroke is the body floating off its seat
#: (a soft seat's compliance gives about 2 % of the stroke; measured on the hidden
#: configuration: 20-83 % of the stroke where ``g/b`` was 3.9-15 % too large).
PRELOAD_RISE_LIMIT = 0.15
#: Longest check pre-load (s) before the first test hop.
MAX_PRELOAD_CHECK = 4.0
#: Relative 1-sigma given to ``g/b`` when the pre-load lifted the body (it is too large by
#: at least the 2 % below hover the pre-load is set at).
PRELOAD_G_SHARE = 0.03


def _check_hop(est: ImpulseEstimate, hop: HopMeasurement, *, combine: bool = True,
               ) -> tuple[ImpulseEstimate, Finding | None]:
    """The identification against the hop's ``g/d``: combined, or a model_mismatch.

    The hop measures ``kappa = g/d`` directly (the parabola's curvature in free flight,
    no actuator model); with the embodied gravity ``g_b`` (the hover command: a static
    balance, insensitive to the DC gain) it gives a second distance
    ``d_hop = g_b / kappa``. The identification's own distance ``1 / DC`` rests on the
    oscillation's dynamics, whose DC gain is its poorly excited direction (weak gravity
    with a large gain leaves it at 1-3 % while ``g_b`` is within 0.05 %).

    Consistent (within 3 sigma) and ``combine`` (the identification raised no
    ``model_mismatch`` and the pre-load did not lift the body, so ``g_b`` is trusted):
    the inverse-variance mean of the two, which is then dominated by the hop. Consistent
    otherwise: the identification stands (a ``g_b`` from a contradicted fit, or one the
    pre-load contradicts, can be biased beyond its 1-sigma, and
    ``d_hop`` inherits that bias). Inconsistent: their midpoint, the 1-sigma widened to
    cover both (that of ``g_b`` too, which may be what is wrong), and a
    ``model_mismatch`` finding.
    """
    d_id, s_id = float(est.distance), float(est.std.distance)
    g, s_g = float(est.g_over_b), float(est.std.g_over_b)
    if not (hop.gravity > 0 and math.isfinite(hop.gravity_std) and g > 0
            and math.isfinite(s_g)):
        return est, None
    d_hop = g / hop.gravity
    s_hop = d_hop * math.hypot(hop.gravity_std / hop.gravity, s_g / g)
    z = abs(d_id - d_hop) / math.hypot(s_id, s_hop)
    if z <= 3.0:
        if not (combine and s_hop > 0 and s_id > 0):
            return est, None
        w_id, w_hop = s_id ** -2, s_hop ** -2
        return widen(est, (w_id * d_id + w_hop * d_hop) / (w_id + w_hop),
                     (w_id + w_hop) ** -0.5), None
    # which one is wrong is not known (the hop's distance also leans on g_b): the
    # midpoint, with a 1-sigma covering both; the launch uses the hop's g/d itself
    std = math.sqrt(s_id ** 2 + s_hop ** 2 + (0.5 * (d_id - d_hop)) ** 2)
    # g_b may be what is wrong (d_hop = g_b / kappa): its 1-sigma covers the same share
    g_std = math.hypot(s_g, 0.5 * g * abs(d_id - d_hop) / d_hop)
    return widen(est, 0.5 * (d_id + d_hop), std, g_std), Finding(
        "model_mismatch", f"the identification (distance {d_id:.4g} +- {s_id:.2g}) disagrees "
        f"with the test hop's g/d (distance {d_hop:.4g} +- {s_hop:.2g}; {z:.1f} sigma): the "
        f"launch uses the hop's g/d; the distance is reported with a 1-sigma covering both")


def timed_hop(rec: Recorder, plan: JumpPlan, bias: float, v_plan: float, kappa: float,
              stroke: StrokeMeasurement, *, settle: float, theta: float,
              axis_height: float, findings: list[Finding] | None = None) -> HopMeasurement:
    """A vertical test hop timed by the contact flag, for a line that vision loses in flight.

    Where the line leaves the image before the top of the stroke, no frame sees the
    flight. The hop still lands where it took off (the legs held at their stop both
    times), so its take-off speed is ``kappa t_f / 2`` with ``t_f`` the time between the
    last and the first contact, stepped at the plant rate (``kappa`` the identified
    ``g/d``); its parabola's speed and height at the push's end follow with the take-off
    at the stroke's top. No ``g/d`` is measured (``gravity_std`` NaN) and the landing
    posture is the take-off's. Bounded: at most ``4 v/kappa`` (0.5-10 s) of flight.
    Raises :class:`_HopUnseen` when no clean flight was timed. ``findings``: the
    pre-load check of ``g/b`` (see :func:`_seated_push`).
    """
    S = stroke.stroke
    hold = HOLD_FRACTION * bias
    t_T, rise = _seated_push(rec, plan, bias, kappa, stroke, settle, findings=findings)
    v_pred = v_plan / (bias / kappa)
    t_max = rec.t + min(max(4.0 * v_pred / kappa, 0.5), 10.0)
    t_off = t_on = math.nan
    while rec.t < t_max:
        contact = rec.step(hold).contact
        if not contact and not math.isfinite(t_off):
            t_off = rec.t - 0.5 * rec.dt
        elif contact and math.isfinite(t_off):
            if rec.t - t_off < 0.05:  # a flicker at take-off, not a flight
                t_off = math.nan
                continue
            t_on = rec.t - 0.5 * rec.dt
            break
    _reseat(rec, stroke, bias, kappa)
    if not (math.isfinite(t_off) and math.isfinite(t_on)):
        raise _HopUnseen("no flight was timed by the contact flag")
    v_to = 0.5 * kappa * (t_on - t_off)
    s_to = t_off - t_T
    a1 = v_to + kappa * s_to
    a0 = S - a1 * s_to + 0.5 * kappa * s_to * s_to
    v_need, _ = needed_speed(kappa, a0, S, theta, axis_height)
    return HopMeasurement(v_plan=v_plan, t_push_end=t_T, speed=a1, push_height=a0,
                          gravity=kappa, rms=math.nan, n_frames=0, speed_needed=v_need,
                          source="contact", preload_rise=rise, landing_time=t_on - t_T)


def _reseat(rec: Recorder, stroke: StrokeMeasurement, bias: float, kappa: float) -> None:
    """After a hop that was not followed to the end: land, come to rest, seat, pre-load."""
    S, t_fall = stroke.stroke, math.sqrt(stroke.stroke / kappa)
    wait_still(rec, 0.0, tol=2e-3 * S + 1e-9, still=0.3, max_time=4.0 + 2.0 * t_fall)
    seat(rec, 0.8 * bias, phi_b=stroke.phi_bottom, tol=0.02 * S, still=max(0.4, 1.8 * t_fall),
         max_time=2.0 + 4.0 * t_fall)
    rec.hold(0.98 * bias, 0.3)


def calibrate(rec: Recorder, planner: LaunchPlanner, stroke: StrokeMeasurement, *,
              theta: float, settle: float, axis_height: float, hops: int = 3,
              enabled: bool = True, quantization: object = None,
              combine: bool = True, suspect: bool = False) -> Calibration:
    """Phase "test hop": plan from the identification, hop, correct, check (bounded).

    Without ``enabled`` (``test_hop=False``) the launch comes from the identification
    alone (legs assumed extended at landing, the push as planned). ``combine``: the
    identification raised no ``model_mismatch``, so a consistent hop refines its distance
    (see :func:`_check_hop`); a weakly excited oscillation (``beyond_range``) has a poor
    distance but a sound ``g/b``, which the pre-load checks: a body lifted by it is a
    ``model_mismatch`` and refines nothing. ``suspect``: the identification's model is
    contradicted, so the push it shapes is calibrated more closely (see :func:`_hops`).
    """
    est = planner.estimate
    d_e, g_e = float(est.distance), float(est.g_over_b)
    kappa = g_e / d_e
    S = stroke.stroke
    e_T0 = planner.stroke_e / d_e
    v0, _ = needed_speed(kappa, e_T0, S, theta, axis_height)
    v_plan = v0 * d_e
    if planner.fit_stroke(v_plan, g_e):
        v0, _ = needed_speed(kappa, planner.stroke_e / d_e, S, theta, axis_height)
        v_plan = v0 * d_e
    v_id = v_plan
    done: list[HopMeasurement] = []
    findings: list[Finding] = []
    e_land, push = S, planner.stroke_e / d_e
    if enabled:
        rec.begin("test hop")
        try:
            v_plan, suspect = _hops(rec, planner, stroke, done, findings, hops, v_plan, g_e,
                                    kappa,
                           settle=settle, theta=theta, axis_height=axis_height,
                           quantization=quantization, suspect=suspect)
        except Abort as a:  # what was found so far reaches the result
            own = [Finding("model_mismatch", str(a))] if isinstance(a, _PreloadLifted) else []
            a.findings = [*findings, *own, *a.findings]
            raise
        rec.end()
        if not done:
            return Calibration(v_plan, v_id, (), e_land, kappa, push, est, tuple(findings),
                               suspect)
        last = done[-1]
        kappa, push = last.gravity, last.push_height
        # the landing posture: the latest hop whose first contact was seen
        e_land = next((h.landing_height for h in reversed(done)
                       if 0.2 * S <= h.landing_height <= 2.0 * S), S)
        if any(_is_lift(f) for f in findings):
            # g_b is too large by at least 2 %: its 1-sigma covers that, and the hop's
            # distance (g_b / kappa) inherits the error, so it refines nothing
            est = widen(est, float(est.distance), float(est.std.distance),
                        math.hypot(float(est.std.g_over_b),
                                   PRELOAD_G_SHARE * float(est.g_over_b)))
            combine = False
        est, f = _check_hop(est, last, combine=combine)
        if f is not None:
            findings.append(f)
    return Calibration(v_plan, v_id, tuple(done), e_land, kappa, push, est, tuple(findings),
                       suspect)




def planned_speed(hops: Sequence[HopMeasurement], speed_needed: float, *,
                  affine: bool = False) -> float:
    """The planned (embodied) launch speed that gives ``speed_needed`` (``d``/s).

    Proportional through the last hop (``v_plan * speed_needed / speed``): a push shaped
    on the right actuator model delivers the speed planned. With ``affine`` (the model
    is contradicted, and the delivered speed is not proportional to the planned one) the
    measured speed is taken affine in the planned one through the last two hops, when
    they planned the same push, their speeds differ by more than 5 times their
    combined 1-sigma (``fit_cov``) and the slope is within 0.3-3 times the last hop's
    speed per planned speed; else proportional.

    Examples
    --------
    >>> cov = ((0.0, 0.0, 0.0), (0.0, 1e-6, 0.0), (0.0, 0.0, 0.0))
    >>> a = HopMeasurement(30.0, 0.0, 1.5, 0.1, 3.0, 0.0, 40, 1.0, fit_cov=cov, push_stroke=2.0)
    >>> b = HopMeasurement(20.0, 0.0, 1.2, 0.1, 3.0, 0.0, 40, 1.0, fit_cov=cov, push_stroke=2.0)
    >>> round(planned_speed([a, b], 1.0, affine=True), 6), round(planned_speed([a, b], 1.0), 6)
    (13.333333, 16.666667)
    """
    h = hops[-1]
    prop = h.v_plan * speed_needed / h.speed
    if not affine or len(hops) < 2:
        return prop
    g = hops[-2]
    dv, ds = h.v_plan - g.v_plan, h.speed - g.speed
    try:
        s_ds = math.sqrt(g.fit_cov[1][1] + h.fit_cov[1][1])
    except IndexError:  # a hop timed by the contact flag: no parabola
        return prop
    if not (g.push_stroke == h.push_stroke and abs(dv) >= 0.02 * abs(h.v_plan)
            and abs(ds) > 5.0 * s_ds):
        return prop
    slope, k = ds / dv, h.speed / h.v_plan
    if not 0.3 * k <= slope <= 3.0 * k:
        return prop
    return h.v_plan + (speed_needed - h.speed) / slope


def _hops(rec: Recorder, planner: LaunchPlanner, stroke: StrokeMeasurement,
          done: list[HopMeasurement], findings: list[Finding], hops: int, v_plan: float,
          g_e: float, kappa: float, *, settle: float, theta: float, axis_height: float,
          quantization: object, suspect: bool = False) -> tuple[float, bool]:
    """Up to ``hops`` test hops, each correcting the planned speed (:func:`planned_speed`)
    until the correction is within :data:`HOP_BAND`; for a ``suspect`` push (or once a
    correction is beyond :data:`FAR_CORRECTION`) up to :data:`SUSPECT_HOPS`, until it is
    within :data:`SUSPECT_HOP_BAND`. Appends to ``done`` and ``findings`` (among them
    the pre-load check's, :func:`_seated_push`). Returns the corrected planned speed and
    whether the push was taken as suspect."""
    for i in range(SUSPECT_HOPS):
        if i >= hops and not suspect:
            break
        push = planner.stroke_e
        try:
            h = test_hop(rec, planner.plan(v_plan, g_e), g_e, v_plan, kappa, stroke,
                         settle=settle, theta=theta, axis_height=axis_height,
                         quantization=quantization, prior=_prior(done),
                         refuse_lift=not done, findings=findings)
        except _HopUnseen as lost:
            # the hop flew the line out of the image: land and re-seat; then launch
            # from the earlier hops, or from a hop timed by the contact flag, or from
            # the identification alone, saying so
            _reseat(rec, stroke, g_e, kappa)
            basis = "the earlier hops"
            if not done:
                try:
                    done.append(replace(timed_hop(rec, planner.plan(v_plan, g_e), g_e, v_plan,
                                          kappa, stroke, settle=settle, theta=theta,
                                          axis_height=axis_height, findings=findings),
                                          push_stroke=push))
                    v_plan *= done[-1].correction
                    basis = ("a hop timed by the contact flag (its take-off speed from "
                             "the flight time and the identified g/d)")
                except _HopUnseen:
                    basis = "the identification alone"
            findings.append(Finding("hop_unobserved", f"{lost}: the line left the image "
                                    f"during the test hop; the launch uses {basis}"))
            break
        done.append(replace(h, push_stroke=push))
        # a plan this far off was shaped on a wrong model: its speed is not proportional
        suspect = suspect or abs(h.correction - 1.0) > FAR_CORRECTION
        v_plan = planned_speed(done, h.speed_needed, affine=suspect)
        band = SUSPECT_HOP_BAND if suspect else HOP_BAND
        # hop again when far off, or when the corrected launch needs a shorter push
        if not planner.fit_stroke(v_plan, g_e) and abs(h.correction - 1.0) <= band:
            break
    if done and planner.stroke_e != done[-1].push_stroke:
        # the hops ran out with a push shortened after the last one, which no hop
        # measured (measured: the launch then landed 13 % long); the last hop's push is
        # kept when the launch can be planned on it (the margin for a further correction
        # is no longer needed)
        shorter, planner.stroke_e = planner.stroke_e, done[-1].push_stroke
        try:
            planner.plan(v_plan, g_e)
        except InfeasibleJump:
            planner.stroke_e = shorter
    return v_plan, suspect


def tilt_shift(phi_b: float, phi_t: float, theta: float) -> tuple[float, float]:
    """Camera height above the tilt axis from the readings before and after the tilt.

    ``tan beta = tan(atan(phi_t) + theta) = (phi_b - l (1 - c)) / (1 - l s)`` solved for
    ``l``; returns ``(l, d l / d tan(beta))`` (the sensitivity, infinite when the line
    lies along the camera's path).

    Examples
    --------
    >>> th = math.radians(20)
    >>> tb = (0.0 - 0.2 * (1 - math.cos(th))) / (1 - 0.2 * math.sin(th))
    >>> l, _ = tilt_shift(0.0, math.tan(math.atan(tb) - th), th)
    >>> round(l, 6)
    0.2
    """
    s, c = math.sin(theta), math.cos(theta)
    T = math.tan(math.atan(phi_t) + theta)
    den = T * s - (1.0 - c)
    if abs(den) < 1e-12:
        return 0.0, math.inf
    num = T - phi_b
    # dl/dT = (den - num s) / den^2
    return num / den, abs((den - num * s) / (den * den))


#: The landing watch must begin this long (s) before the refined parabola's landing time
#: for its first contact to be the first touch-down.
LANDING_WATCH_MARGIN = 0.03


#: Rise of the upright/tilted extension bump, as a fraction of the usable stroke.
BUMP_FRACTION = 0.45


@dataclass(frozen=True, repr=False)
class ExtensionBump(ResultDisplay):
    """An upright out-and-back extension, closed loop on vision, to replay tilted.

    ``chunks`` are the commands as applied (value, plant steps) from a frame; ``offsets``
    and ``height`` the frames' times after it and the camera's rise above its start
    (multiples of ``d``, measured upright: the reading's change).
    """

    chunks: tuple[tuple[float, int], ...]
    offsets: FloatArray
    height: FloatArray
    rise: float
    base: float


def record_bump(rec: Recorder, ctl: Tracker, stroke: StrokeMeasurement, hover: float,
                kappa: float, settle: float = 0.3) -> ExtensionBump | None:
    """Upright, seated: a gentle min-jerk rise by a fraction of the stroke and back.

    Tracked by vision (bounded: rise and return, each at most a tenth of ``g``); the
    commands are recorded to be replayed, scaled by ``cos(theta)``, once tilted: along a
    rigid axis the tilted extension is then ``cos(theta)`` times the upright one.
    Returns None when too few frames were seen. The pre-load is held for ``settle``
    seconds first (as before the tilted replay): the actuator's lag must start from the
    same state, else the open-loop replay drifts (measured: a 0.3 s hold left the
    actuator ~3 % of the weight short on a 0.1 s lag, and the tilted extension 12 %
    longer than ``cos theta`` times the upright one).
    """
    A = BUMP_FRACTION * min(stroke.stroke, stroke.usable)
    if not (A > 0 and kappa > 0 and math.isfinite(A * kappa)):
        return None
    T = min(max(0.6, 7.6 * math.sqrt(A / kappa)), 4.0)
    rec.hold(0.98 * hover, max(0.3, settle))
    _, p_b = rec.frames_between(rec.t - 0.25, rec.t)
    if p_b.size < 3:
        return None
    phi0 = float(np.median(p_b))
    y0 = phi0 - stroke.phi_bottom
    y1 = y0 - 0.03 * stroke.stroke
    ctl.reset(0.98 * hover)
    rec.to_frame(0.98 * hover)
    i0, t0 = len(rec.u_v), rec.t

    def ref(t: float) -> tuple[float, float, float, float]:
        if t < t0 + T:
            return min_jerk(t, t0, t0 + T, y0, y0 + A)
        return min_jerk(t, t0 + T, t0 + 2.0 * T, y0 + A, y1)

    track(rec, ctl, ref, 2.0 * T + 0.2, phi_b=stroke.phi_bottom)
    chunks = tuple(zip((float(u) for u in rec.u_v[i0:]), (int(n) for n in rec.u_n[i0:]),
                       strict=True))
    t_end = rec.t
    rec.hold(0.98 * hover, 0.5)
    t, p = rec.frames_between(t0 + 1e-9, t_end)
    if t.size < 10 or float(np.max(p)) - phi0 < 0.5 * A:
        return None
    seat(rec, 0.8 * hover, phi_b=stroke.phi_bottom, tol=0.02 * stroke.stroke, still=0.4,
         max_time=4.0)
    rec.hold(0.98 * hover, 0.3)
    return ExtensionBump(chunks, t - t0, p - phi0, A, phi0)


def replay_bump(rec: Recorder, bump: ExtensionBump, scale: float,
                start: float) -> tuple[FloatArray, FloatArray]:
    """Replay the bump's commands times ``scale`` from a frame (``start`` held until it);
    the frames (time after the start, reading)."""
    rec.to_frame(start)
    t0 = rec.t
    for u, n in bump.chunks:
        rec.hold(scale * u, n * rec.dt)
    t, p = rec.frames_between(t0 + 1e-9, rec.t)
    return t - t0, p


def bump_shift(phi_b: float, theta: float, ext: FloatArray, phi: FloatArray,
               reading_std: float) -> tuple[float, float]:
    """``l`` and its 1-sigma from tilted readings ``phi`` at extensions ``ext`` (along the axis).

    Each frame: ``tan(atan(phi) + theta) = (phi_b - l (1 - c) + E c) / (1 - (l + E) s)``,
    linear in ``l``; weighted least squares (reading errors of both the tilted frame and
    the upright one that gives ``E``), the 1-sigma inflated for repeated (quantised)
    readings and a poor fit, plus the errors common to all frames: the tilt, and the
    seated reading ``phi_b``, which also is the base of the upright rises ``E / c`` (its
    error then largely cancels), and the scale of ``E``
    (:data:`EXTENSION_SCALE_ACCURACY`).

    Examples
    --------
    >>> th = math.radians(20); s, c = math.sin(th), math.cos(th)
    >>> E = np.linspace(0.0, 0.05, 20)
    >>> T = (0.18 - 0.3 * (1 - c) + E * c) / (1 - (0.3 + E) * s)
    >>> l, _ = bump_shift(0.18, th, E, np.tan(np.arctan(T) - th), 1e-4)
    >>> round(l, 6)
    0.3
    """
    s, c = math.sin(theta), math.cos(theta)
    T = np.tan(np.arctan(phi) + theta)
    a = (1.0 - c) - T * s
    b = phi_b + ext * (c + T * s) - T
    D = 1.0 - ext * s
    sig_T = reading_std * (1.0 + T * T) / (1.0 + phi * phi)
    var = (D * sig_T) ** 2 + ((c + T * s) * c * math.sqrt(2.0) * reading_std) ** 2 + 1e-18
    w = 1.0 / var
    saa = float(np.sum(w * a * a))
    if not (saa > 0 and math.isfinite(saa)) or phi.size < 3:
        return 0.0, math.inf
    l = float(np.sum(w * a * b)) / saa
    r = b - l * a
    chi = float(np.sum(w * r * r)) / max(phi.size - 1, 1)
    n_eff = max(np.unique(np.round(phi, 7)).size, 2)
    stat = math.sqrt(max(chi, 1.0) * max(phi.size / n_eff, 1.0) / saa)
    # common to every frame: the seated reading (also the base of E) and the tilt
    k_pb = float(np.sum(w * a * (1.0 - c * (c + T * s)))) / saa
    k_th = float(np.sum(w * a * D * (1.0 + T * T))) / saa
    k_sc = float(np.sum(w * a * ext * (c + T * s))) / saa  # d l / d (relative scale of E)
    common = math.hypot(k_pb * reading_std, k_th * TILT_ACCURACY,
                        k_sc * EXTENSION_SCALE_ACCURACY)
    return l, math.hypot(stat, common)


def _static_shift(phi_b: float, p: FloatArray, theta: float,
                  reading_std: float) -> tuple[float, float, float]:
    """The tilted static reading and the shift ``l`` it gives, with its 1-sigma."""
    if not p.size:
        return math.nan, 0.0, math.inf
    phi_t = float(np.median(p))
    l_vis, sens = tilt_shift(phi_b, phi_t, theta)
    T = math.tan(math.atan(phi_t) + theta)
    # both readings are static: each carries its whole reading error (not averaged)
    sig_T = math.hypot((1.0 + T * T) * TILT_ACCURACY,
                       math.sqrt(2.0) * reading_std * (1.0 + T * T) / (1.0 + phi_t ** 2))
    # l = (T - phi_b) / (T s - (1 - c)) is far from linear where the line lies near the
    # camera's path (the denominator near zero): the 1-sigma from l at T -+ 2 sigma_T,
    # infinite when the denominator can change sign within them (measured: the
    # linearised 1-sigma was 6x too small there)
    s_, c_ = math.sin(theta), math.cos(theta)
    den = [(T + k * sig_T) * s_ - (1.0 - c_) for k in (-2.0, 0.0, 2.0)]
    if min(den) <= 0.0 <= max(den) or not math.isfinite(l_vis):
        return phi_t, l_vis, math.inf
    ends = [(T + k * sig_T - phi_b) / dk for k, dk in ((-2.0, den[0]), (2.0, den[2]))]
    return phi_t, l_vis, max(sens * sig_T, 0.5 * max(abs(e - l_vis) for e in ends))


def _tilted_bump(rec: Recorder, bump: ExtensionBump, stroke: StrokeMeasurement, bias: float,
                 hover: float, *, theta: float, phi_t: float, settle: float,
                 reading_std: float) -> tuple[float, float, str]:
    """Replay the upright bump tilted; ``l`` and its 1-sigma from the tilted frames.

    The commands are scaled by ``bias / hover`` (``cos theta``): the extension along the
    tilted axis is then ``cos theta`` times the upright rise at the same time. The body
    must come back to the tilted seated reading (else it slid, rocked or the ankle gave
    way: the bump is discarded, infinite 1-sigma, and the reason returned).
    """
    S = stroke.stroke
    rec.hold(0.98 * bias, settle)  # at rest at 0.98 of the weight, as upright
    scale = bias / hover
    off, p = replay_bump(rec, bump, scale, 0.98 * bias)
    rec.hold(0.98 * bias, 0.5)
    seat(rec, 0.8 * bias, phi_b=phi_t, tol=0.02 * S, still=0.4, max_time=4.0)
    back = _still_frames(rec, 0.8 * bias, reading_std)
    if not back.size or abs(float(np.median(back)) - phi_t) > 3.0 * reading_std + 0.01 * S:
        return 0.0, math.inf, "the body did not return to its tilted seat after the extension"
    h = np.interp(off, bump.offsets, bump.height)
    keep = (off <= bump.offsets[-1]) & (h >= 0.25 * bump.rise)
    if int(keep.sum()) < 5:
        return 0.0, math.inf, "too few frames during the tilted extension"
    l_b, s_b = bump_shift(bump.base, theta, scale * h[keep], p[keep], reading_std)
    return l_b, s_b, ""


def _combine(l_vis: float, s_vis: float, l_b: float, s_b: float) -> tuple[float, float, str]:
    """Weighted mean of the static and the extension estimates of ``l`` (and its source)."""
    ok_v = math.isfinite(l_vis) and math.isfinite(s_vis) and s_vis > 0
    ok_b = math.isfinite(l_b) and math.isfinite(s_b) and s_b > 0
    if not ok_b:
        return l_vis, s_vis, "vision"
    if not ok_v:
        return l_b, s_b, "vision+extension"
    wv, wb = 1.0 / s_vis ** 2, 1.0 / s_b ** 2
    lm = (wv * l_vis + wb * l_b) / (wv + wb)
    sm = 1.0 / math.sqrt(wv + wb)
    if abs(l_vis - l_b) > 3.0 * math.hypot(s_vis, s_b):  # inconsistent: cover both
        sm = math.hypot(sm, 0.5 * abs(l_vis - l_b))
    return lm, sm, "vision+extension"


def _still_frames(rec: Recorder, u: float, reading_std: float) -> FloatArray:
    """Hold ``u`` until the reading is still (bounded), then 0.3 s more: its frames."""
    wait_still(rec, u, tol=2.0 * reading_std + 1e-6, still=0.3, max_time=3.0)
    t0 = rec.t
    rec.hold(u, 0.3)
    return rec.frames_between(t0, rec.t)[1]


def _still_reading(rec: Recorder, u: float, reading_std: float) -> float | None:
    """The median still reading at ``u`` (None when no frame was seen)."""
    p = _still_frames(rec, u, reading_std)
    return float(np.median(p)) if p.size else None


def tilt(rec: Recorder, stroke: StrokeMeasurement, bias: float, *, theta: float,
         duration: float, settle: float, reading_std: float, ctl: Tracker | None = None,
         hover: float | None = None, kappa: float | None = None) -> tuple[TiltMeasurement,
                                                                          Finding | None]:
    """Phase "tilt": minimum-jerk tilt seated, measure the camera's displacement by vision.

    ``reading_std`` is the 1-sigma of one reading (e.g. the identification's residual
    rms). Without declared geometry and given the tracker ``ctl``, the hover command and
    ``kappa`` (``g/d``), a gentle upright extension bump is recorded before the tilt and
    replayed tilted (:func:`record_bump`, :func:`bump_shift`): a second measurement of
    ``l`` whose sensitivity does not vanish where the static one does; the two are
    combined. The measured shift is used when its forward part is known to within
    :data:`MAX_TILT_STD` (1-sigma, of the distance; clipped to [0, 4 strokes]), else none is
    assumed. The pre-load is 0.8 of the tilted weight while tilting (a fast tilt of a tall body
    pushes it up along its legs; 0.98 let it float off its seat), then 0.98 for
    ``settle`` seconds before the push.
    """
    rec.begin("tilt")
    declared = getattr(rec.plant, "tilt_axis_height", None)
    S = stroke.stroke
    l_dec = float(declared) * S if isinstance(declared, (int, float)) and \
        math.isfinite(declared) and stroke.method != "visible range" else None
    bump = None
    if l_dec is None and ctl is not None and hover is not None and kappa is not None \
            and hover > 0:
        bump = record_bump(rec, ctl, stroke, hover, kappa, settle)
    # the upright reference at the pre-load the tilted reading will have (0.8 of the
    # weight): a soft seat sinks with its load, so the seated reading at zero command
    # (phi_bottom) sits lower by the whole sink, which the static estimate of l turns
    # into a bias of up to 10x its 1-sigma where the line lies near the camera's path
    phi_up = _still_reading(rec, 0.8 * bias / math.cos(theta), reading_std)
    n = max(round(duration * 50), 1)
    for i in range(1, n + 1):
        rec.set_tilt(min_jerk(i / n, 0.0, 1.0, 0.0, theta)[0])
        rec.hold(0.8 * bias, duration / n)
    # a tall body rocks on its feet past the stop before it settles: wait for the
    # reading to be still (bounded), then read it
    phi_ref = stroke.phi_bottom if phi_up is None else phi_up
    p = _still_frames(rec, 0.8 * bias, reading_std)
    phi_t, l_vis, s_vis = _static_shift(phi_ref, p, theta, reading_std)
    l_b, s_b, why = 0.0, math.inf, "" if bump is not None else "no extension measured"
    if bump is not None and hover is not None and math.isfinite(phi_t):
        l_b, s_b, why = _tilted_bump(rec, bump, stroke, bias, hover, theta=theta, phi_t=phi_t,
                                     settle=settle, reading_std=reading_std)
    l_vis, s_vis, source = _combine(l_vis, s_vis, l_b, s_b)
    meas, finding = _tilt_result(l_dec, l_vis, s_vis, phi_t, source, theta, S, why)
    rec.hold(0.98 * bias, settle)
    return meas, finding


def _tilt_result(l_dec: float | None, l_vis: float, s_vis: float, phi_t: float, source: str,
                 theta: float, S: float, why: str) -> tuple[TiltMeasurement, Finding | None]:
    """The measurement used (declared, measured, or none) and its finding."""
    # the shift's effect on the aim is its forward part l sin(theta): its 1-sigma
    s_fwd = s_vis * math.sin(theta)
    note = f"; {why}" if why and l_dec is None else ""
    finding: Finding | None = None
    if l_dec is not None:
        meas = TiltMeasurement(l_dec, 0.02 * l_dec, phi_t, "declared", theta)
    elif (math.isfinite(l_vis) and s_fwd <= MAX_TILT_STD
          and l_vis <= 4.0 * S + 2.0 * s_vis):
        # vision's value is an unbiased measurement (its 1-sigma covers the quantised
        # readings): used even when it is not significantly above zero, since assuming
        # no shift is a bias of the whole l sin(theta); clipped to the physical range
        meas = TiltMeasurement(min(max(l_vis, 0.0), 4.0 * S), s_vis, phi_t, source, theta)
        if s_fwd > 0.03:
            finding = Finding("tilt_unobserved", f"vision resolves the camera's shift by the "
                              f"tilt only coarsely (1-sigma {100 * s_fwd:.1f} % of the "
                              f"distance; the line lies near the camera's path or the image "
                              f"is coarse): the measured shift is used{note}")
    else:
        # not resolved: no shift assumed (its 1-sigma says how much it could be)
        meas = TiltMeasurement(0.0, s_vis, phi_t, "none", theta)
        if s_fwd > 0.03:
            finding = Finding("tilt_unobserved", f"vision cannot resolve the camera's shift "
                              f"by the tilt (1-sigma {100 * s_fwd:.1f} % of "
                              f"the distance; the line lies along the camera's path or the "
                              f"image is coarse): none assumed{note}")
    return meas, finding


def launch(rec: Recorder, plan: JumpPlan, bias: float, hold: float) -> None:
    """Phase "launch": the open-loop push above ``bias``, legs off, then held extended."""
    rec.begin("launch")
    _push(rec, plan, bias, hold)


def fly(rec: Recorder, flight_time: float, hold: float) -> None:
    """Phase "flight": hold the legs at their stop until after the predicted landing."""
    rec.begin("flight")
    rec.hold(hold, min(1.15 * flight_time + 0.15, 30.0))
    rec.end()
