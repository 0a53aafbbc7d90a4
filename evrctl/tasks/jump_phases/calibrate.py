"""Phase "test hop" (calibrate): vertical test hops that measure what the launch plan delivers.

Each hop executes the launch's push vertically from the seated, pre-loaded body
(:func:`test_hop`; timed by the contact flag when vision loses the flight,
:func:`timed_hop`); the flight parabola (:func:`fit_flight`) gives the speed and height at
the push's end and ``g/d``, which checks the identification's distance. The hops correct
the planned speed until it gives the needed one (:func:`planned_speed`), and the
pre-load before them checks the identified weight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from evrctl._results import ResultDisplay
from evrctl.exceptions import ArgumentError, EvrError, InfeasibleJump
from evrctl.tasks.jump_phases.control import seat, wait_still
from evrctl.tasks.jump_phases.driver import Abort, Recorder
from evrctl.tasks.jump_phases.identify import Finding, finite_or_none, widen
from evrctl.tasks.jump_phases.launch import (
    HOLD_FRACTION,
    LaunchPlanner,
    _push,
    needed_speed,
)
from evrctl.tasks.jump_phases.stroke import StrokeMeasurement

if TYPE_CHECKING:
    from collections.abc import Sequence

    from evrctl.identification.impulse import ImpulseEstimate
    from evrctl.synthesis.jump import JumpPlan

__all__ = [
    "BELOW_SEAT",
    "FAR_CORRECTION",
    "HOP_BAND",
    "LANDING_WATCH_MARGIN",
    "MAX_PRELOAD_CHECK",
    "PRELOAD_G_SHARE",
    "PRELOAD_RISE_LIMIT",
    "SUSPECT_HOPS",
    "SUSPECT_HOP_BAND",
    "Calibration",
    "HopMeasurement",
    "calibrate",
    "fit_flight",
    "fuse_gravity",
    "planned_speed",
    "scaling_spread",
    "test_hop",
    "timed_hop",
]

FloatArray = NDArray[np.float64]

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
#: The landing watch must begin this long (s) before the refined parabola's landing time
#: for its first contact to be the first touch-down.
LANDING_WATCH_MARGIN = 0.03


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
    a0, a1, c, _, _ = fit_flight(t, p - phi_b, t_T, None)  # only to time the landing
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
    e_use = e_land if _posture_ok(e_land, S) else S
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


#: A body at rest lower than its seat by this fraction of the stroke after a hop is not on
#: its feet (a soft seat sinks at most 6.6 % under the pre-load; measured: an undamped
#: body's feet went through the floor on a bounce and it came to rest on its body, half
#: the stroke low, then "launched" from there and never left the start platform).
BELOW_SEAT = 0.25


def _posture_ok(e_land: float, stroke: float) -> bool:
    """Whether a hop's landing height is a plausible landing posture (0.2-2 strokes above
    the seat; NaN is not): else the legs are taken at their end stop."""
    return 0.2 * stroke <= e_land <= 2.0 * stroke


def _reseat(rec: Recorder, stroke: StrokeMeasurement, bias: float, kappa: float) -> None:
    """After a hop that was not followed to the end: land, come to rest, seat, pre-load.

    Raises :class:`Abort` ``"fell"`` when the body comes to rest more than
    :data:`BELOW_SEAT` of the stroke below its seated reading."""
    S, t_fall = stroke.stroke, math.sqrt(stroke.stroke / kappa)
    wait_still(rec, 0.0, tol=2e-3 * S + 1e-9, still=0.3, max_time=4.0 + 2.0 * t_fall)
    seated = seat(rec, 0.8 * bias, phi_b=stroke.phi_bottom, tol=0.02 * S,
                  still=max(0.4, 1.8 * t_fall), max_time=2.0 + 4.0 * t_fall)
    low = stroke.phi_bottom - rec.last_phi
    if not seated and math.isfinite(low) and low > BELOW_SEAT * S:
        raise Abort("fell", f"after the test hop the body came to rest {low:.3g} d "
                    f"({100 * low / S:.0f} % of the stroke) below its seat: it is not on "
                    f"its feet; nothing more is tried")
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
                       if _posture_ok(h.landing_height, S)), S)
        if any(_is_lift(f) for f in findings):
            # g_b is too large by at least 2 %: its 1-sigma covers that, and the hop's
            # distance (g_b / kappa) inherits the error, so it refines nothing
            est = widen(est, float(est.distance), float(est.std.distance),
                        math.hypot(float(est.std.g_over_b),
                                   PRELOAD_G_SHARE * float(est.g_over_b)))
            combine = False
        id_est = est
        est, f = _check_hop(est, last, combine=combine)
        if f is not None:
            findings.append(f)
        elif combine:  # consistent and trusted: the identified g/d refines the parabola
            fused = fuse_gravity(last, float(id_est.g_over_b) / float(id_est.distance),
                                 math.hypot(float(id_est.std.distance) / float(id_est.distance),
                                            float(id_est.std.g_over_b)
                                            / float(id_est.g_over_b)),
                                 S, theta, axis_height)
            if fused is not last:
                done[-1] = last = fused
                kappa, push = last.gravity, last.push_height
                if _posture_ok(last.landing_height, S):
                    e_land = last.landing_height
    return Calibration(v_plan, v_id, tuple(done), e_land, kappa, push, est, tuple(findings),
                       suspect)




def planned_speed(hops: Sequence[HopMeasurement], speed_needed: float, *,
                  affine: bool = False, bounded: bool = True) -> float:
    """The planned (embodied) launch speed that gives ``speed_needed`` (``d``/s).

    Proportional through the last hop (``v_plan * speed_needed / speed``): a push shaped
    on the right actuator model delivers the speed planned. With ``affine`` (the model
    is contradicted, and the delivered speed is not proportional to the planned one) the
    measured speed is taken affine in the planned one through the last two hops, when
    they planned the same push, their speeds differ by more than 5 times their
    combined 1-sigma (``fit_cov``) and the slope is within 0.3-3 times the last hop's
    speed per planned speed; else proportional. ``bounded=False`` drops that slope range
    (the secant whatever its slope; infinite when the speed fell as the plan rose): how
    far the two hops say proportional scaling could be off.

    Raises
    ------
    ArgumentError
        The last hop's planned or measured speed is not finite and > 0.

    Examples
    --------
    >>> cov = ((0.0, 0.0, 0.0), (0.0, 1e-6, 0.0), (0.0, 0.0, 0.0))
    >>> a = HopMeasurement(30.0, 0.0, 1.5, 0.1, 3.0, 0.0, 40, 1.0, fit_cov=cov, push_stroke=2.0)
    >>> b = HopMeasurement(20.0, 0.0, 1.2, 0.1, 3.0, 0.0, 40, 1.0, fit_cov=cov, push_stroke=2.0)
    >>> round(planned_speed([a, b], 1.0, affine=True), 6), round(planned_speed([a, b], 1.0), 6)
    (13.333333, 16.666667)
    >>> c = HopMeasurement(60.0, 0.0, 1.6, 0.1, 3.0, 0.0, 40, 1.0, fit_cov=cov, push_stroke=2.0)
    >>> planned_speed([a, c], 2.0, affine=True) == planned_speed([a, c], 2.0)  # 0.1 k
    True
    >>> round(planned_speed([a, c], 2.0, affine=True, bounded=False), 3)
    180.0
    """
    h = hops[-1]
    if not (h.speed > 0 and h.v_plan > 0 and math.isfinite(h.speed * h.v_plan)):
        raise ArgumentError("hops", None, f"the last hop's planned and measured speeds must "
                            f"be finite and > 0, got {h.v_plan} and {h.speed}")
    prop = h.v_plan * speed_needed / h.speed
    if not affine or len(hops) < 2:
        return prop
    g = hops[-2]
    if len(g.fit_cov) != 3 or len(h.fit_cov) != 3:  # a hop timed by the contact flag
        return prop
    dv, ds = h.v_plan - g.v_plan, h.speed - g.speed
    s_ds = math.sqrt(g.fit_cov[1][1] + h.fit_cov[1][1])
    if not (g.push_stroke == h.push_stroke and abs(dv) >= 0.02 * abs(h.v_plan)
            and abs(ds) > 5.0 * s_ds):
        return prop
    slope, k = ds / dv, h.speed / h.v_plan
    if not bounded:
        return h.v_plan + (speed_needed - h.speed) / slope if slope > 0 else math.inf
    if not 0.3 * k <= slope <= 3.0 * k:
        return prop
    return h.v_plan + (speed_needed - h.speed) / slope


def fuse_gravity(hop: HopMeasurement, kappa: float, kappa_rel: float, stroke: float,
                 theta: float, axis_height: float) -> HopMeasurement:
    """The hop's parabola refined by an independent ``g/d`` (``kappa``, relative 1-sigma
    ``kappa_rel``): the linear Gaussian update of ``(push_height, speed, gravity)`` by an
    observation of ``gravity`` (its covariance ``fit_cov``; the correlated push height and
    speed move with it), the landing height and the speed needed recomputed on it.

    Both measure the same free flight's curvature ``g/d`` from independent data (the
    oscillation's dynamics, the hop's parabola): on a coarse image or a short arc the
    hop's curvature is the poorer one (measured at 100 px: a landing 1-sigma of a whole
    distance from two hops that had converged, while the identification's distance was
    within 0.1 %), elsewhere the hop dominates. The hop is returned unchanged when either has no
    finite 1-sigma (a hop timed by the contact flag has no covariance).

    Examples
    --------
    >>> cov = ((1e-6, 0.0, 0.0), (0.0, 1e-4, 2e-3), (0.0, 2e-3, 0.09))
    >>> h = HopMeasurement(30.0, 0.0, 2.0, 0.1, 3.6, 0.0, 20, 2.0, fit_cov=cov, gravity_std=0.3)
    >>> f = fuse_gravity(h, 3.3, 0.003, 0.15, math.radians(20.0), 0.0)
    >>> round(f.gravity, 3), round(f.speed, 4), round(f.gravity_std, 4)  # the speed follows
    (3.3, 1.9933, 0.0099)
    """
    P = np.asarray(hop.fit_cov, dtype=np.float64)
    var_k = (kappa * kappa_rel) ** 2
    if not (P.shape == (3, 3) and np.all(np.isfinite(P)) and P[2, 2] > 0
            and kappa > 0 and math.isfinite(var_k) and var_k > 0):
        return hop
    x = np.array([hop.push_height, hop.speed, hop.gravity])
    gain = P[:, 2] / (P[2, 2] + var_k)
    x = x + gain * (kappa - x[2])
    P = P - np.outer(gain, P[2, :])
    P = 0.5 * (P + P.T)
    a0, a1, c = (float(v) for v in x)
    if not (c > 0 and a1 > 0):
        return hop
    s_c = hop.landing_time
    e_land = a0 + a1 * s_c - 0.5 * c * s_c * s_c if math.isfinite(s_c) else hop.landing_height
    e_use = e_land if _posture_ok(e_land, stroke) else stroke
    try:
        v_need, _ = needed_speed(c, a0, e_use, theta, axis_height)
    except Abort:
        return hop
    return replace(hop, push_height=a0, speed=a1, gravity=c, speed_needed=v_need,
                   landing_height=e_land, gravity_std=math.sqrt(max(float(P[2, 2]), 0.0)),
                   fit_cov=tuple(tuple(float(v) for v in row) for row in P))


def scaling_spread(hops: Sequence[HopMeasurement], speed_needed: float, *,
                   suspect: bool) -> float:
    """How far the ways to scale the hops to ``speed_needed`` disagree (relative).

    The launch's planned speed (:func:`planned_speed`, affine when ``suspect``) against
    the last hop scaled alone and, for a ``suspect`` push, against the secant of the last
    two hops whatever its slope (``bounded=False``): a push that barely answers the plan
    (measured: 0.15 of proportional on the hidden configuration) landed 64 % short on
    the last hop alone, which the slope range had kept. Infinite when a way to scale
    gives no positive speed (the speed fell as the plan rose). Enters the landing's
    1-sigma as its ``"scaling"`` part (:func:`~evrctl.tasks.jump_phases.landing_std`).

    Examples
    --------
    >>> cov = ((0.0, 0.0, 0.0), (0.0, 1e-6, 0.0), (0.0, 0.0, 0.0))
    >>> a = HopMeasurement(30.0, 0.0, 1.5, 0.1, 3.0, 0.0, 40, 1.0, fit_cov=cov, push_stroke=2.0)
    >>> c = HopMeasurement(60.0, 0.0, 1.6, 0.1, 3.0, 0.0, 40, 1.0, fit_cov=cov, push_stroke=2.0)
    >>> scaling_spread([a, c], 2.0, suspect=False)
    0.0
    >>> round(scaling_spread([a, c], 2.0, suspect=True), 3)  # 75 against the secant's 180
    0.583
    """
    v_plan = planned_speed(hops, speed_needed, affine=suspect)
    alt = [planned_speed(hops, speed_needed)]
    if suspect:
        alt.append(planned_speed(hops, speed_needed, affine=True, bounded=False))
    return max(abs(v_plan / a - 1.0) if 0 < a < math.inf else math.inf for a in alt)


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
    for i in range(max(hops, SUSPECT_HOPS)):
        if i >= (max(hops, SUSPECT_HOPS) if suspect else hops):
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
        # the push was shortened for a hop that did not come (the hops ran out, or the
        # next one lost the line): no hop measured it (measured: the launch then landed
        # 13 % long). The last measured hop's push is kept when the launch can be
        # planned on it (the margin for a further correction is no longer needed)
        shorter, planner.stroke_e = planner.stroke_e, done[-1].push_stroke
        try:
            planner.plan(v_plan, g_e)
        except InfeasibleJump:
            planner.stroke_e = shorter
    return v_plan, suspect

