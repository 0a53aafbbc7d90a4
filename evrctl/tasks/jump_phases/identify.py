"""Oscillate and identify, in rounds that are checked against each other.

The body oscillates at mid-stroke under the embodied PID (the reference's acceleration
fed forward) while commands (1 kHz) and frames are recorded; the record is fitted by
:func:`~evrctl.identification.fit_impulse_response` (eq. 23 (jumper identification)). While the
relative 1-sigma of the distance is above a target, another, more vigorous round runs
(adaptive excitation). Every round is also fitted **on its own data**: rounds whose
distances disagree beyond their 1-sigma are a ``model_mismatch`` finding, and the
1-sigma of the estimate is widened to cover the disagreement. The identification's own
structure check (the two halves of the window at the fitted lag, residual whiteness;
:attr:`ImpulseEstimate.validation <evrctl.identification.ImpulseEstimate.validation>`)
is a finding too. An oscillation whose swing is only a few pixels (a gap far wider than
the stroke: ``--distance 8``) is reported as beyond what the oscillation can measure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from evrctl._results import ResultDisplay
from evrctl.exceptions import EvrError
from evrctl.tasks.jump_phases.control import Tracker, min_jerk, track, wait_still
from evrctl.tasks.jump_phases.driver import Abort, Recorder
from evrctl.tasks.jump_phases.lift import LiftEstimate
from evrctl.tasks.jump_phases.stroke import StrokeMeasurement, bandwidth

if TYPE_CHECKING:
    from evrctl.identification.impulse import ImpulseEstimate

__all__ = [
    "MIN_SWING_STEPS",
    "STOP_MARGIN",
    "AdaptiveRound",
    "Finding",
    "Identification",
    "Oscillator",
    "clear_of_stops",
    "descend",
    "identify_window",
    "measure",
    "oscillation_limit",
    "widen",
]

FloatArray = NDArray[np.float64]

#: Fraction of the stroke: a reading this close to either end is taken as sitting on a stop.
STOP_MARGIN = 0.05
#: Peak-to-peak swing of the oscillation in pixel steps that its amplitude is raised to
#: (up to a quarter of the usable stroke) when the readings are quantised: measured, at
#: 100 px a stroke of six steps oscillated over 1.5 steps and the identification was
#: "not exciting" (relative 1-sigma 0.88); over three steps it measured ``d`` to 0.1 %.
MIN_SWING_STEPS = 4.0


@dataclass(frozen=True)
class Finding:
    """Something the task measured that contradicts its model or limits its result.

    ``kind`` is ``"model_mismatch"`` (data that contradict the model: rounds, halves
    or the test hop disagreeing beyond their 1-sigma), ``"beyond_range"`` (the gap is
    far outside what the oscillation can measure), ``"tilt_unobserved"`` (vision could
    not measure the tilt's camera displacement), ``"hop_unobserved"`` or
    ``"landing_uncertain"`` (the predicted landing's 2-sigma exceeds the aim tolerance).

    Examples
    --------
    >>> str(Finding("model_mismatch", "rounds disagree"))
    'model_mismatch: rounds disagree'
    """

    kind: str
    message: str

    def __str__(self) -> str:
        return f"{self.kind}: {self.message}"


@dataclass(frozen=True, repr=False)
class AdaptiveRound(ResultDisplay):
    """One round of the measurement oscillation and the estimate after it.

    Attributes
    ----------
    index : int
        0 for the first round.
    t_start, t_end : float
        Oscillation interval of this round (s).
    amplitude : float
        Oscillation amplitude (multiples of ``d``).
    frequency : float
        Oscillation frequency (Hz).
    distance, distance_std : float
        Embodied distance and its 1-sigma from all rounds so far.
    own_distance, own_std : float
        The same from this round's data alone (NaN when it could not be fitted).
    own_g_over_b : float
        The embodied gravity ``g/b`` from this round's data alone (NaN likewise).

    Examples
    --------
    >>> r = AdaptiveRound(0, 3.0, 13.0, 0.02, 1.0, 15.0, 0.06)
    >>> round(r.relative_std, 4)
    0.004
    """

    index: int
    t_start: float
    t_end: float
    amplitude: float
    frequency: float
    distance: float
    distance_std: float
    own_distance: float = math.nan
    own_std: float = math.nan
    own_g_over_b: float = math.nan

    @property
    def relative_std(self) -> float:
        """``distance_std / distance``."""
        return self.distance_std / abs(self.distance) if self.distance else math.inf

    def to_dict(self) -> dict[str, float | int | None]:
        """JSON-safe dictionary."""
        f = finite_or_none
        return {"index": self.index, "t_start": self.t_start, "t_end": self.t_end,
                "amplitude": self.amplitude, "frequency": self.frequency,
                "distance": self.distance, "distance_std": self.distance_std,
                "relative_std": self.relative_std, "own_distance": f(self.own_distance),
                "own_std": f(self.own_std), "own_g_over_b": f(self.own_g_over_b)}


@dataclass(frozen=True)
class Identification:
    """Result of phase "oscillate/identify": the estimate, its rounds and findings."""

    estimate: ImpulseEstimate
    rounds: tuple[AdaptiveRound, ...]
    findings: tuple[Finding, ...]
    swing: float  # peak-to-peak of the readings in the fitted window (multiples of d)
    quantum: float | None  # smallest step between readings (the pixel), when seen


def finite_or_none(x: float) -> float | None:
    """``x`` if finite, else ``None`` (JSON).

    Examples
    --------
    >>> finite_or_none(float("nan")) is None, finite_or_none(2.0)
    (True, 2.0)
    """
    return x if math.isfinite(x) else None


def oscillation_limit(kappa: float, omega: float, stroke: float, fraction: float) -> float:
    """Largest amplitude (phi) keeping the downward acceleration within ``fraction`` of g.

    Examples
    --------
    >>> round(oscillation_limit(3.27, 2 * math.pi, 0.166, 0.5), 4)
    0.0414
    """
    return min(fraction * kappa / (omega * omega), 0.25 * stroke)


class Oscillator:
    """The oscillation reference ``mid + env(t) A sin(omega (t - t0))`` and derivatives.

    ``env`` ramps from 0 to 1 over ``ramp`` seconds after every :meth:`restart`.

    Examples
    --------
    >>> osc = Oscillator(mid=0.08, amplitude=0.02, omega=2 * math.pi, t0=0.0)
    >>> [round(v, 4) for v in osc(0.25 + 1.0)]
    [0.1, 0.0, -0.7896, -0.0]
    """

    def __init__(self, mid: float, amplitude: float, omega: float, t0: float,
                 ramp: float = 0.5) -> None:
        self.mid, self.amplitude, self.omega, self.t0, self.ramp = mid, amplitude, omega, t0, ramp

    def restart(self, t0: float) -> None:
        """Start again from ``mid`` at ``t0`` (smoothly: the envelope ramps)."""
        self.t0 = t0

    def __call__(self, t: float) -> tuple[float, float, float, float]:
        a, w = self.amplitude, self.omega
        x = t - self.t0
        env = min(max(x / self.ramp, 0.0), 1.0)
        s, c = math.sin(w * x), math.cos(w * x)
        return (self.mid + env * a * s, env * a * w * c, -env * a * w * w * s,
                -env * a * w ** 3 * c)


def clear_of_stops(phi: FloatArray, phi_b: float, stroke: float) -> int:
    """Index of the first frame after the last one at a stop (0 when none is).

    While the body rests on (or bounces off) an end of its stroke a constraint force acts
    that eq. 23 (jumper identification) does not contain, so the identification window starts after
    the last frame within ``STOP_MARGIN`` (5 %) of the stroke of either end.

    Examples
    --------
    >>> import numpy as np
    >>> clear_of_stops(np.array([0.0, 0.1, 0.05, 0.06]), 0.0, 0.1)   # frame 1 at the top
    2
    """
    y = phi - phi_b
    m = STOP_MARGIN * stroke
    at_stop = np.flatnonzero((y <= m) | (y >= stroke - m))
    return int(at_stop[-1]) + 1 if at_stop.size else 0


def identify_window(rec: Recorder, t0: float, model: str, *, stroke: StrokeMeasurement,
                    t1: float | None = None) -> ImpulseEstimate:
    """Fit the frames and commands of ``[t0, t1]`` (from after the last stop contact)."""
    from evrctl.identification import fit_impulse_response

    t_end = rec.t if t1 is None else t1
    t, phi = rec.frames_between(t0, t_end)
    k = clear_of_stops(phi, stroke.phi_bottom, stroke.stroke)
    if k:
        t0 = float(t[k]) if k < t.size else t_end
        t, phi = t[k:], phi[k:]
    if t.size < 12:
        raise Abort("identification failed", f"only {t.size} usable frames clear of the "
                    f"stroke's ends in [{t0:.2f}, {t_end:.2f}] s: the body stayed at a stop "
                    "(or the line was lost)")
    t_u, u = rec.commands()
    m = (t_u >= t0 - 1e-9) & (t_u <= t_end)
    # a sensor that declares a position-periodic measurement error (a rendered camera's
    # sub-pixel bias) has it added to the 1-sigma, like quantisation ("auto")
    err = getattr(rec.plant, "measurement_error", None)
    return fit_impulse_response(t, phi, u[m], t_u[m], model=model,  # type: ignore[arg-type]
                                quantization=err if err is not None else "auto")


def widen(est: ImpulseEstimate, distance: float, std: float,
          g_std: float | None = None) -> ImpulseEstimate:
    """A copy of ``est`` with another distance and 1-sigma (gravity keeps its value).

    The embodied gravity ``g_b`` is the hover command in the embodied unit, which does not
    depend on the DC gain to first order, so its value is kept; its 1-sigma becomes
    ``g_std`` when given (a disagreement that ``g_b`` may explain as well).
    """
    sd = replace(est.std, distance=float(std))
    if g_std is not None:
        sd = replace(sd, g_over_b=float(max(g_std, est.std.g_over_b)))
    return replace(est, distance=float(distance), std=sd)


def _quantum(phi: FloatArray, plant: object) -> float | None:
    """The readings' quantum: the plant's declared error period, or a detected lattice."""
    from evrctl.identification.impulse import detect_quantum

    err = getattr(plant, "measurement_error", None)
    if isinstance(err, tuple) and len(err) == 2 and float(err[0]) > 0:
        return float(err[0])
    return detect_quantum(phi)


def _round_findings(rounds: list[AdaptiveRound]) -> tuple[Finding | None, float]:
    """Rounds (each on its own data) that disagree: a finding and the spread to cover."""
    own = [(r.own_distance, r.own_std) for r in rounds
           if math.isfinite(r.own_distance) and math.isfinite(r.own_std) and r.own_std > 0]
    if len(own) < 2:
        return None, 0.0
    worst = 0.0
    for i in range(len(own)):
        for j in range(i + 1, len(own)):
            z = abs(own[i][0] - own[j][0]) / math.hypot(own[i][1], own[j][1])
            worst = max(worst, z)
    vals = [d for d, _ in own]
    if worst <= 3.0:
        return None, 0.0
    txt = ", ".join(f"{d:.4g} +- {s:.2g}" for d, s in own)
    return (Finding("model_mismatch", f"the oscillation rounds disagree beyond their 1-sigma "
                    f"(distances {txt}; worst pair {worst:.1f} sigma)"),
            0.5 * (max(vals) - min(vals)))


def _far_off(ctl: Tracker, distance: float, tau: float) -> bool:
    """Whether the loop's scale or lag is off enough to retune it mid-oscillation.

    A retune restarts the PID (its derivative's memory included): measured, a 1-2 s
    transient that swung the body over 0.3-0.94 of the stroke against a planned
    0.375-0.625 (0.4-0.6 without it), onto the top stop at a 0.2 s lag. The PD on the
    double integrator tolerates a scale that is off by a factor of 1.5 (lower is merely
    slower), so the PID is only restarted beyond that; the feed-forward's scale and
    the lag's lead follow every estimate.
    """
    r = distance / ctl.distance if ctl.distance > 0 else math.inf
    return not 1 / 1.5 <= r <= 1.5


def measure(rec: Recorder, ctl: Tracker, stroke: StrokeMeasurement, lift_r: LiftEstimate, *,
            duration: float, frequency: float, amplitude: float, target_std: float,
            max_rounds: int, model: str) -> Identification:
    """Phases "oscillation" and "identify": adaptive rounds, each checked.

    The first oscillation is planned for half of the lift's ``g/d`` (it overestimates),
    so that the downward acceleration stays below half of gravity and the legs never
    need to pull (weak gravity: slower, not larger). After ``min(3 s, T/2)`` a
    preliminary identification retunes the loop. A round that cannot be fitted (the
    data broke the model: contact, a stop, the feet lifting) is followed by a gentler one
    on fresh data. Every round ends within its planned duration (no wait depends on an
    estimate).
    """
    rec.begin("oscillation")
    phi_b = stroke.phi_bottom
    t_s = rec.t
    q = _quantum(rec.frames()[1], rec.plant)
    osc = _first_oscillation(stroke, lift_r, frequency, amplitude, t_s, q)
    t_pre = min(3.0, 0.5 * duration)
    track(rec, ctl, osc, t_pre, phi_b=phi_b)
    tau_hat = _preliminary_retune(rec, ctl, t_s, model, stroke)
    track(rec, ctl, osc, duration - t_pre, phi_b=phi_b)
    rounds = _Rounds(rec, ctl, osc, stroke, model, duration, tau_hat, t_fit=t_s, t_r=t_s,
                     min_amplitude=_swing_floor(stroke.usable, q))
    best = rounds.run(max_rounds, target_std)
    rec.end()
    assert best is not None
    if not (best.distance > 0 and best.g_over_b > 0):
        raise Abort("identification failed",
                    f"non-physical estimate d={best.distance}, g_b={best.g_over_b}")
    best, findings = _consistency(best, rounds.rounds)
    _t, phi = rec.frames_between(float(best.time[0]), float(best.time[-1]))
    swing = float(np.ptp(phi)) if phi.size else 0.0
    q = _quantum(phi, rec.plant)
    findings += _range_findings(best, swing, q, len(rounds.rounds), target_std)
    return Identification(best, tuple(rounds.rounds), tuple(findings), swing, q)


def _swing_floor(usable: float, quantum: float | None) -> float:
    """Smallest amplitude: :data:`MIN_SWING_STEPS` pixel steps peak to peak, at most a
    quarter of the usable stroke (0 when the readings show no pixel lattice)."""
    if quantum is None or not (quantum > 0 and math.isfinite(quantum)):
        return 0.0
    return min(0.5 * MIN_SWING_STEPS * quantum, 0.25 * usable)


def _first_oscillation(stroke: StrokeMeasurement, lift_r: LiftEstimate, frequency: float,
                       amplitude: float, t0: float, quantum: float | None = None) -> Oscillator:
    """The first oscillation, planned for half of the lift's ``g/d``: no leg pulls.

    Its amplitude is ``amplitude`` times the usable stroke (weak gravity: at a lower
    frequency, then smaller), then raised on a coarse image towards the swing floor
    (:data:`MIN_SWING_STEPS` steps of ``quantum``, at most a quarter of the usable
    stroke) as far as the acceleration limit allows at that frequency: the floor never
    slows the oscillation (measured: raising the amplitude first at 1.62 m/s^2 slowed
    it to 0.25 Hz, where the limit left less amplitude than before)."""
    usable = stroke.usable
    kappa = lift_r.kappa / 2.0
    omega = 2.0 * math.pi * frequency
    A = amplitude * usable
    lim = oscillation_limit(kappa, omega, usable, 0.5)
    if A > lim:  # weak gravity: slow down first, then shrink
        omega = max(math.sqrt(0.5 * kappa / A), 2.0 * math.pi * 0.25)
        A = min(A, oscillation_limit(kappa, omega, usable, 0.5))
    A = max(A, min(_swing_floor(usable, quantum), oscillation_limit(kappa, omega, usable, 0.5)))
    return Oscillator(stroke.mid, A, omega, t0)


def _preliminary_retune(rec: Recorder, ctl: Tracker, t_s: float, model: str,
                        stroke: StrokeMeasurement) -> float:
    """Retune the loop on a preliminary fit since ``t_s``; the lag to assume (s)."""
    tau_hat = 0.1
    try:
        pre = identify_window(rec, t_s, model, stroke=stroke)
        if pre.distance > 0 and pre.g_over_b > 0 and pre.std.distance < 0.1 * pre.distance:
            tau_hat = float(pre.tau) if pre.tau is not None else 0.1
            far = _far_off(ctl, pre.distance, tau_hat)
            ctl.retune(pre.distance, pre.g_over_b, tau_hat,
                       bandwidth(pre.g_over_b / pre.distance, stroke.usable, 0.45),
                       rescale=far)
    except EvrError:  # keep the lift's scale; the full record decides
        pass
    return tau_hat


@dataclass
class _Rounds:
    """The adaptive rounds of the oscillation: what they share and what they found."""

    rec: Recorder
    ctl: Tracker
    osc: Oscillator
    stroke: StrokeMeasurement
    model: str
    duration: float  # of the first oscillation (s)
    tau_hat: float  # the lag to assume when a fit has none
    t_fit: float  # start of the record fitted (the first oscillation or a gentler one)
    t_r: float  # start of the current round
    min_amplitude: float = 0.0  # the swing floor on a coarse image (see _swing_floor)
    rounds: list[AdaptiveRound] = field(default_factory=list)
    best: ImpulseEstimate | None = None

    def run(self, max_rounds: int, target_std: float) -> ImpulseEstimate | None:
        """Fit, and oscillate again while the distance is uncertain; the best estimate."""
        for k in range(max_rounds):
            try:
                est = identify_window(self.rec, self.t_fit, self.model, stroke=self.stroke)
            except EvrError:
                if k == max_rounds - 1 and self.best is None:
                    raise
                if self.best is not None:  # a later round spoilt it: keep the best
                    break
                self._gentler()
                continue
            self._record(k, est)
            if self.rounds[-1].relative_std <= target_std or k == max_rounds - 1:
                break
            self._more_vigorous(est)
        return self.best

    def _gentler(self) -> None:
        """A gentler round on fresh data (half the amplitude, restarted smoothly)."""
        rec, osc = self.rec, self.osc
        osc.amplitude *= 0.5
        osc.restart(rec.t)
        self.t_fit = self.t_r = rec.t
        track(rec, self.ctl, osc, max(0.6 * self.duration, 5.0), phi_b=self.stroke.phi_bottom)

    def _own_fit(self, est: ImpulseEstimate) -> tuple[float, float, float]:
        """Distance, its 1-sigma and ``g/b`` from this round's data alone (NaN: unfittable)."""
        if self.t_r == self.t_fit:
            return float(est.distance), float(est.std.distance), float(est.g_over_b)
        try:
            own = identify_window(self.rec, self.t_r, self.model, stroke=self.stroke)
        except EvrError:
            return math.nan, math.nan, math.nan
        return float(own.distance), float(own.std.distance), float(own.g_over_b)

    def _record(self, k: int, est: ImpulseEstimate) -> None:
        """Record round ``k`` with the estimate so far; keep the most precise estimate."""
        own_d, own_s, own_g = self._own_fit(est)
        osc = self.osc
        self.rounds.append(AdaptiveRound(k, self.t_r, self.rec.t, osc.amplitude,
                                         osc.omega / (2 * math.pi), float(est.distance),
                                         float(est.std.distance), own_d, own_s, own_g))
        best = self.best
        if best is None or est.std.distance / est.distance <= \
                best.std.distance / best.distance:
            self.best = est

    def _more_vigorous(self, est: ImpulseEstimate) -> None:
        """Retune and run a more vigorous round (within a sixth of the stroke, no pull)."""
        osc, ctl, usable = self.osc, self.ctl, self.stroke.usable
        kap = est.g_over_b / est.distance
        osc.amplitude = min(1.5 * osc.amplitude, max(usable / 6.0, self.min_amplitude),
                            oscillation_limit(kap, osc.omega, usable, 0.6))
        tau = float(est.tau or self.tau_hat)
        ctl.retune(est.distance, est.g_over_b, tau, ctl.omega,
                   rescale=_far_off(ctl, est.distance, tau))
        self.t_r = self.rec.t
        track(self.rec, ctl, osc, 0.5 * self.duration, phi_b=self.stroke.phi_bottom)


def _consistency(best: ImpulseEstimate, rounds: list[AdaptiveRound]) -> tuple[
        ImpulseEstimate, list[Finding]]:
    """Rounds that disagree, a failed structure check: findings, the 1-sigma widened."""
    findings: list[Finding] = []
    f, spread = _round_findings(rounds)
    if f is not None:
        findings.append(f)
        # the rounds' g/b disagree too when the model is contradicted: cover their spread
        gs = [r.own_g_over_b for r in rounds if math.isfinite(r.own_g_over_b)]
        g_spread = 0.5 * (max(gs) - min(gs)) if len(gs) >= 2 else 0.0
        best = widen(best, best.distance, math.hypot(best.std.distance, spread),
                     math.hypot(best.std.g_over_b, g_spread))
    val = getattr(best, "validation", None)
    if val is not None and not val.ok:
        findings.append(Finding("model_mismatch", val.message))
        best = widen(best, best.distance, max(best.std.distance, val.spread))
    return best, findings


def _range_findings(best: ImpulseEstimate, swing: float, q: float | None, n_rounds: int,
                    target_std: float) -> list[Finding]:
    """``beyond_range`` when the swing is a few pixels or the distance stays uncertain."""
    if q is not None and swing < 2.5 * q:
        return [Finding("beyond_range", f"the oscillation moved the line by only "
                        f"{swing / q:.1f} pixel steps: the gap is far wider than the "
                        f"stroke, beyond what the oscillation can measure (the "
                        f"distance relies on the test hop)")]
    rel = best.std.distance / best.distance
    if rel > 2.5 * target_std:
        return [Finding("beyond_range", f"after {n_rounds} round(s) the distance "
                        f"has a relative 1-sigma of {100 * rel:.1f} % (target "
                        f"{100 * target_std:.1f} %): the oscillation cannot measure "
                        f"this gap well; the launch relies on the test hop")]
    return []


def descend(rec: Recorder, ctl: Tracker, est: ImpulseEstimate, stroke: StrokeMeasurement, *,
            speed: float, pre_load: float) -> None:
    """Phase "descend": back onto the seat, then a pre-load just below the hover command."""
    rec.begin("descend")
    d_e, g_e = float(est.distance), float(est.g_over_b)
    ctl.retune(d_e, g_e, float(est.tau) if est.tau is not None else 0.1, ctl.omega)
    phi_b = stroke.phi_bottom
    y_now = rec.last_phi - phi_b if math.isfinite(rec.last_phi) else stroke.mid
    t_d = rec.t
    T_down = max(1.0, 2.0 * stroke.mid / speed)
    track(rec, ctl, lambda t: min_jerk(t, t_d, t_d + T_down, y_now, -0.03 * stroke.stroke),
          T_down, phi_b=phi_b)
    rec.watch_dropout = False
    wait_still(rec, pre_load * g_e, tol=1e-3 * stroke.stroke + 1e-9, still=0.2, max_time=2.0)
    rec.end()
