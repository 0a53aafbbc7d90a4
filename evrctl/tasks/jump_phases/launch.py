"""Launch and fly: the flight model, the launch speed, its predicted landing, the push.

Geometry, in multiples of ``d`` relative to the seated, upright camera (``x`` toward the
gap, the line at ``(1, -phi_b)``; ``theta`` the launch angle from the vertical, ``s`` and
``c`` its sine and cosine):

* the **tilt** rotates the body about its ankle axis, ``l`` below the camera: the camera
  moves to ``(l s, -l (1 - c))`` and pitches down by ``theta``. Vision reads
  ``tan(beta - theta)``, ``beta`` the line's angle below the horizontal, so
  ``tan beta = (phi_b - l (1 - c)) / (1 - l s)`` gives ``l``
  (:func:`~evrctl.tasks.jump_phases.tilt_shift`); a plant that declares
  ``tilt_axis_height`` (fraction of its stroke) gives it directly. When the line lies
  along the camera's path (``phi_b`` near ``tan(theta/2)``) vision cannot see the
  shift: a ``"tilt_unobserved"`` finding.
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
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from evrctl.exceptions import InfeasibleJump
from evrctl.tasks.jump_phases.driver import Abort, Recorder

if TYPE_CHECKING:
    from evrctl.identification.impulse import ImpulseEstimate
    from evrctl.synthesis.jump import JumpPlan
    from evrctl.tasks.jump_phases.calibrate import HopMeasurement

__all__ = [
    "HOLD_FRACTION",
    "LAUNCH_DIRECTION_STD",
    "LAUNCH_SPEED_STD",
    "SUSPECT_DIRECTION_STD",
    "LaunchPlanner",
    "fly",
    "landing_point",
    "landing_std",
    "launch",
    "needed_speed",
]

FloatArray = NDArray[np.float64]

#: Command holding the legs at their end stop in flight, as a fraction of ``g_b``.
HOLD_FRACTION = 0.1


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
      errors are correlated and partly cancel; infinite when the covariance is not
      known (a fit that failed);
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
    if hop is not None and not (cov.shape == (3, 3) and np.all(np.isfinite(cov))):
        parts["hop"] = math.inf  # the parabola's errors are not known
    elif hop is not None:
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


def launch(rec: Recorder, plan: JumpPlan, bias: float, hold: float) -> None:
    """Phase "launch": the open-loop push above ``bias``, legs off, then held extended."""
    rec.begin("launch")
    _push(rec, plan, bias, hold)


def fly(rec: Recorder, flight_time: float, hold: float) -> None:
    """Phase "flight": hold the legs at their stop until after the predicted landing."""
    rec.begin("flight")
    rec.hold(hold, min(1.15 * flight_time + 0.15, 30.0))
    rec.end()
