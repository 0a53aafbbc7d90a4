"""Phase "tilt": turn the seated body to the launch angle and measure the camera's shift.

In multiples of ``d`` relative to the seated, upright camera (the geometry of
:mod:`evrctl.tasks.jump_phases.launch`): the tilt rotates the body about its ankle axis,
``l`` below the camera, so the camera moves to ``(l s, -l (1 - c))`` and pitches down by
``theta``. Vision reads ``tan(beta - theta)``, ``beta`` the line's angle below the
horizontal, so ``tan beta = (phi_b - l (1 - c)) / (1 - l s)`` gives ``l``
(:func:`tilt_shift`); an upright extension replayed tilted gives a second measurement
(:func:`record_bump`, :func:`bump_shift`); a plant that declares ``tilt_axis_height``
(fraction of its stroke) gives it directly. When the line lies along the camera's path
(``phi_b`` near ``tan(theta/2)``) vision cannot see the shift: a ``"tilt_unobserved"``
finding.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from evrctl._results import ResultDisplay
from evrctl.tasks.jump_phases.control import Tracker, min_jerk, seat, track, wait_still
from evrctl.tasks.jump_phases.driver import Abort, Recorder
from evrctl.tasks.jump_phases.identify import Finding, _quantum
from evrctl.tasks.jump_phases.stroke import StrokeMeasurement

__all__ = [
    "BUMP_FRACTION",
    "EXTENSION_SCALE_ACCURACY",
    "MAX_TILT_STD",
    "TILT_ACCURACY",
    "TIP_FRAMES",
    "TIP_STEPS",
    "ExtensionBump",
    "TiltMeasurement",
    "bump_shift",
    "record_bump",
    "replay_bump",
    "tilt",
    "tilt_shift",
]

FloatArray = NDArray[np.float64]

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
    angle : float
        The launch tilt (rad).
    note : str
        Why the tilted extension was not used, when it was tried and discarded (``""``
        otherwise), e.g. the body tipped over its toes.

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
    note: str = ""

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
                "forward": self.forward, "drop": self.drop, "note": self.note}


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


def replay_bump(rec: Recorder, bump: ExtensionBump, scale: float, start: float,
                guard: Callable[[float, float], bool] | None = None) -> tuple[
                    FloatArray, FloatArray, bool]:
    """Replay the bump's commands times ``scale`` from a frame (``start`` held until it);
    the frames (time after the start, reading) and whether it ran to its end.

    ``guard(offset, reading)`` is asked after every chunk with the newest frame; when it
    returns False the replay stops at once, the command at zero (the body sinks onto
    its seat), and the frames so far are returned.
    """
    rec.to_frame(start)
    t0 = rec.t
    n_seen = len(rec.f_t)
    for u, n in bump.chunks:
        rec.hold(scale * u, n * rec.dt)
        if guard is not None and len(rec.f_t) > n_seen:
            n_seen = len(rec.f_t)
            ph = rec.f_phi[-1]
            if math.isfinite(ph) and not guard(rec.f_t[-1] - t0, ph):
                t, p = rec.frames_between(t0 + 1e-9, rec.t)
                rec.hold(0.0, 0.3)
                return t - t0, p, False
    t, p = rec.frames_between(t0 + 1e-9, rec.t)
    return t - t0, p, True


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
    guard = _tip_guard(bump, scale, theta, phi_t, reading_std, rec)
    off, p, whole = replay_bump(rec, bump, scale, 0.98 * bias, guard)
    if whole:
        rec.hold(0.98 * bias, 0.5)
    try:
        seat(rec, 0.8 * bias, phi_b=phi_t, tol=0.02 * S, still=0.4, max_time=4.0)
        back = _still_frames(rec, 0.8 * bias, reading_std)
    except Abort as exc:  # the line left the image: the body is not on its seat
        if exc.status != "lost":
            raise
        back = np.zeros(0)
    home = bool(back.size) and abs(float(np.median(back)) - phi_t) <= \
        3.0 * reading_std + 0.01 * S
    if not whole:
        if not home:
            raise Abort("fell", "the body tipped over its toes during the tilted extension "
                        "and did not come back to its tilted seat (the extension was "
                        "stopped at once): nothing more is tried")
        return 0.0, math.inf, ("the body began to tip over its toes during the tilted "
                               "extension (stopped at once; it came back to its seat)")
    if not home:
        if not back.size:
            raise Abort("fell", "the line left the image after the tilted extension and "
                        "did not come back: the body is not on its tilted seat")
        return 0.0, math.inf, "the body did not return to its tilted seat after the extension"
    h = np.interp(off, bump.offsets, bump.height)
    keep = (off <= bump.offsets[-1]) & (h >= 0.25 * bump.rise)
    if int(keep.sum()) < 5:
        return 0.0, math.inf, "too few frames during the tilted extension"
    l_b, s_b = bump_shift(bump.base, theta, scale * h[keep], p[keep], reading_std)
    return l_b, s_b, ""


#: Deviation of the tilted extension's reading from the rigid prediction, in pixel steps
#: (or reading 1-sigmas), at which the replay is stopped: the body is tipping over its
#: toes. Measured: a body with short feet tipped at 0.2 m of extension, its reading 2
#: steps below the prediction at 23 deg and 4 at 25 deg; left to run, the replay pushed
#: it over onto the landing platform. The stop comes too late to save it: measured on
#: that body at 25.8, 24.7 and 23.6 deg (100, 200, 600 px), and it fell each time; its
#: tip starts near 20.1 deg, below a pixel step, and 5 % of the rise is allowed for the
#: replay's scale and timing.
TIP_STEPS = 2.5
#: Frames in a row that must read below the prediction: a tip persists, noise does not
#: (measured: with 0.3 px of edge noise at 600 px a single-frame test stopped the
#: extension of a body that was not tipping, and its shift went unmeasured).
TIP_FRAMES = 3


def _tip_guard(bump: ExtensionBump, scale: float, theta: float, phi_t: float,
               reading_std: float, rec: Recorder) -> Callable[[float, float], bool]:
    """Whether a tilted replay's reading is not below what a rigid body on its ankle stop
    would read: a body tipping forward pitches down and reads lower.

    The prediction is the tilted reading's change for the upright rise at the same time
    (scaled by ``scale``) with the camera's shift taken as zero, the smallest rise any
    shift gives (a camera ``l`` above the ankle rises faster, by about ``0.94 l s`` of
    the rise: 16 % at ``l`` = 0.5 ``d``, a body that a two-sided test took for a
    tip). The tolerance is :data:`TIP_STEPS` pixel steps (at least 4 reading
    1-sigmas) plus 5 % of the rise for the replay's scale and timing; a tip is
    :data:`TIP_FRAMES` frames in a row below it."""
    s, c = math.sin(theta), math.cos(theta)
    T0 = math.tan(math.atan(phi_t) + theta)
    q = _quantum(np.asarray(rec.f_phi[-600:], dtype=np.float64), rec.plant) or 0.0
    tol = max(TIP_STEPS * q, 4.0 * reading_std) + 0.05 * scale * bump.rise

    low = [0]  # frames in a row below the prediction

    def ok(offset: float, reading: float) -> bool:
        E = scale * float(np.interp(offset, bump.offsets, bump.height))
        T = (T0 + E * c) / (1.0 - E * s)
        low[0] = low[0] + 1 if reading < math.tan(math.atan(T) - theta) - tol else 0
        return low[0] < TIP_FRAMES

    return ok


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
        why = ""
    elif (math.isfinite(l_vis) and s_fwd <= MAX_TILT_STD
          and l_vis <= 4.0 * S + 2.0 * s_vis):
        # vision's value is an unbiased measurement (its 1-sigma covers the quantised
        # readings): used even when it is not significantly above zero, since assuming
        # no shift is a bias of the whole l sin(theta); clipped to the physical range
        meas = TiltMeasurement(min(max(l_vis, 0.0), 4.0 * S), s_vis, phi_t, source, theta,
                               why)
        if s_fwd > 0.03:
            finding = Finding("tilt_unobserved", f"vision resolves the camera's shift by the "
                              f"tilt only coarsely (1-sigma {100 * s_fwd:.1f} % of the "
                              f"distance; the line lies near the camera's path or the image "
                              f"is coarse): the measured shift is used{note}")
    else:
        # not resolved: no shift assumed (its 1-sigma says how much it could be)
        meas = TiltMeasurement(0.0, s_vis, phi_t, "none", theta, why)
        if s_fwd > 0.03:
            finding = Finding("tilt_unobserved", f"vision cannot resolve the camera's shift "
                              f"by the tilt (1-sigma {100 * s_fwd:.1f} % of "
                              f"the distance; the line lies along the camera's path or the "
                              f"image is coarse): none assumed{note}")
    return meas, finding

