"""Seat and lift: the seated reading, then the hover command from the dynamics of lift-off.

Under an exponential command ramp ``u = u0 exp((t - t0) / Te)`` a first-order lag passes
the ramp with a constant gain, so once the body is free its height (multiples of ``d``)
follows ``kappa Te^2 (e^x - 1 - x - x^2/2)``, ``x = (t - t_h)/Te``, ``kappa = g/d``,
whatever the lag. A *compliant seat* (a soft leg stop, MuJoCo's default joint-limit
softness) lets the seated body rise quasi-statically with the command long before
lift-off: a term proportional to the command that stops growing at lift-off. Lift-off is
therefore decided from the dynamics -- the reading *accelerating* with the command, the
cubic onset of the free motion -- by fitting both terms with ``t_h`` on a grid
(:func:`ramp_fit`), never from the first change of the reading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from evrctl.tasks.jump_phases.control import seat
from evrctl.tasks.jump_phases.driver import Abort, Recorder

__all__ = ["LiftEstimate", "SeatReading", "lift", "ramp_fit", "read_seat"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SeatReading:
    """The seated reading ``phi_bottom`` and the readings' spread while seated.

    Examples
    --------
    >>> SeatReading(0.1, 0.002).threshold
    0.006
    """

    phi_bottom: float
    noise: float

    @property
    def threshold(self) -> float:
        """A change of the reading clearly above its noise (``3 x`` the spread)."""
        return max(3.0 * self.noise, 1e-9)


@dataclass(frozen=True)
class LiftEstimate:
    """What the slow lift told: hover command, ``g/d`` and a first embodied distance.

    Attributes
    ----------
    t_lift : float
        Lift-off time of the first (fast) ramp (s).
    hover : float
        Hover command (plant units), from the second, slow ramp.
    kappa : float
        ``g/d`` (1/s^2) from the free rise of the first ramp.
    distance : float
        ``hover / kappa``: the first embodied distance.
    t_detect : float
        When the reading first left the seated value (s); before ``t_lift`` on a
        compliant seat.
    seat_rise : float
        Quasi-static rise of the seat up to lift-off (multiples of ``d``): the seat's
        compliance (0 for a rigid stop).

    Examples
    --------
    >>> LiftEstimate(1.2, 49.0, 3.27, 15.0, 1.25, 0.0).distance
    15.0
    """

    t_lift: float
    hover: float
    kappa: float
    distance: float
    t_detect: float
    seat_rise: float = 0.0


def read_seat(rec: Recorder, baseline_time: float = 0.1) -> SeatReading:
    """Phase "seat": hold zero for ``baseline_time`` and read the seated ``phi``.

    Raises :class:`Abort` (``"lost"``) when no frame is usable (the line not visible).

    Examples
    --------
    >>> from evrctl.hardware import MujocoJumper
    >>> rec = Recorder(MujocoJumper(quantization_offset=0.0), max_dropout=0.15)
    >>> _ = rec.reset(0)
    >>> s = read_seat(rec)
    >>> abs(s.phi_bottom) < 0.01, s.noise
    (True, 0.0)
    """
    t0 = rec.t
    rec.hold(0.0, baseline_time)
    _, p_b = rec.frames_between(t0, rec.t)
    if p_b.size == 0:
        raise Abort("lost", "no usable frame while seated: the line is not visible")
    phi_b = float(np.median(p_b))
    return SeatReading(phi_b, float(np.max(np.abs(p_b - phi_b))))


def ramp_fit(ts: FloatArray, ys: FloatArray, te: float, t_ramp: float, *,
             t_lo: float | None = None, step: float = 0.002) -> tuple[float, float, float, float]:
    """Lift-off of an exponential ramp: ``(kappa, t_h, seat_gain, rss)``.

    Model (``x = (t - t_h)_+ / Te``, ``s = t - t_ramp``)::

        y = a + beta * exp(min(s, t_h - t_ramp) / Te) + kappa Te^2 (e^x - 1 - x - x^2/2)

    -- a seat compliance proportional to the command until lift-off, then the free rise;
    linear least squares in ``(a, beta >= 0, kappa > 0)`` for every ``t_h`` of a grid
    (coarse, then ``step`` around the best).

    Examples
    --------
    >>> import numpy as np
    >>> te, th = 0.7, 1.5
    >>> t = np.arange(0.0, 2.6, 1 / 60)
    >>> x = np.clip((t - th) / te, 0, None)
    >>> y = 0.002 * np.exp(np.minimum(t, th) / te) + 3.0 * te**2 * (np.expm1(x) - x - x * x / 2)
    >>> k, t_h, beta, _ = ramp_fit(t, y, te, 0.0)
    >>> round(k, 3), round(t_h, 3), round(beta, 4)
    (3.0, 1.5, 0.002)
    """
    lo = float(ts[0]) if t_lo is None else t_lo
    hi = float(ts[-1])
    if not hi > lo:
        return math.nan, hi, 0.0, math.inf

    def solve(grid: FloatArray) -> tuple[float, float, float, float]:
        th = grid[:, None]
        x = np.clip((ts[None, :] - th) / te, 0.0, None)
        f = te * te * (np.expm1(x) - x - 0.5 * x * x)  # (G, N)
        g = np.exp((np.minimum(ts[None, :], th) - t_ramp) / te)
        best = (math.nan, float(grid[-1]), 0.0, math.inf)
        cols_sets = ((f, g), (f, None))  # with and without the seat's compliance
        for ff, gg in cols_sets:
            # normal equations of [1, g, f] per grid point (3x3, vectorised)
            one = np.ones_like(f)
            cols = [one, ff] if gg is None else [one, gg, ff]
            k = len(cols)
            G = np.empty((grid.size, k, k))
            b = np.empty((grid.size, k))
            for i in range(k):
                b[:, i] = (cols[i] * ys).sum(axis=1)
                for j in range(i, k):
                    G[:, i, j] = G[:, j, i] = (cols[i] * cols[j]).sum(axis=1)
            ok = np.abs(np.linalg.det(G)) > 1e-300
            coef = np.full((grid.size, k), np.nan)
            coef[ok] = np.linalg.solve(G[ok], b[ok][..., None])[..., 0]
            pred = sum(coef[:, i, None] * cols[i] for i in range(k))
            rss = ((ys[None, :] - pred) ** 2).sum(axis=1)
            kap = coef[:, -1]
            beta = coef[:, 1] if gg is not None else np.zeros(grid.size)
            valid = ok & (kap > 0) & (beta >= 0) & np.isfinite(rss)
            if valid.any():
                i = int(np.argmin(np.where(valid, rss, np.inf)))
                if rss[i] < best[3]:
                    best = (float(kap[i]), float(grid[i]), float(beta[i]), float(rss[i]))
        return best

    coarse = np.arange(lo, hi, max(10 * step, (hi - lo) / 400))
    if coarse.size == 0:
        coarse = np.array([lo])
    k0, t0, _, _ = solve(coarse)
    if not math.isfinite(k0):
        return math.nan, hi, 0.0, math.inf
    w = 2.0 * max(10 * step, (hi - lo) / 400)
    return solve(np.arange(max(lo, t0 - w), min(hi, t0 + w), step))


def _climb(rec: Recorder, seat_r: SeatReading, *, u0: float, te: float, rise: float,
           max_time: float, what: str) -> tuple[FloatArray, FloatArray, float, float | None]:
    """Exponential ramp from ``u0`` until the body has risen ``rise``: frames and t0."""
    t0 = rec.t
    ts: list[float] = []
    ys: list[float] = []
    first: float | None = None
    n_after = 0
    while True:
        u = u0 * math.exp((rec.t - t0) / te)
        obs = rec.to_frame(u)
        if rec.t - t0 > max_time:
            raise Abort("no lift", f"the body did not lift {what}within {max_time:.3g} s "
                        f"(command {u:.4g}); is the line visible and the legs enabled?")
        if obs.frame_time is None or not math.isfinite(rec.last_phi):
            continue
        y = rec.last_phi - seat_r.phi_bottom
        ts.append(float(obs.frame_time))
        ys.append(y)
        if first is None and y > seat_r.threshold:
            first = float(obs.frame_time)
        if first is not None:
            n_after += 1
            if y >= rise and n_after >= 6:
                return np.asarray(ts), np.asarray(ys), t0, first


#: The two lift ramps' ``g/d`` disagreeing by more than this factor: the larger is kept.
RAMP_DISAGREEMENT = 3.0


def lift(rec: Recorder, seat_r: SeatReading, *, u_start: float, doubling: float, rise: float,
         max_time: float = 15.0, lag_guess: float = 0.1) -> LiftEstimate:
    """Phase "lift": raise the force exponentially until the body lifts (seen by vision).

    A fast ramp (doubling time ``doubling``) until the body has risen ``rise``
    (multiples of ``d``) gives ``kappa = g/d`` and a first lift-off time (:func:`ramp_fit`);
    the legs then switch off, the body is re-seated, and a slow ramp from 3/4 of that
    hover command gives the hover command precisely (its own lift-off fit). When the two
    ramps' ``g/d`` disagree by more than ``RAMP_DISAGREEMENT`` the larger is kept
    (a loop tuned on too large a ``g/d`` is too soft, not unstable). Every ramp
    stops after ``max_time`` (an :class:`Abort` ``"no lift"``).

    Examples
    --------
    >>> from evrctl.hardware import MujocoJumper
    >>> rec = Recorder(MujocoJumper(limit_time_constant=0.02), max_dropout=0.15)
    >>> _ = rec.reset(0)
    >>> lf = lift(rec, read_seat(rec), u_start=2.0, doubling=0.5, rise=0.06)
    >>> abs(lf.hover / 49.05 - 1) < 0.05          # g m / 2 legs (the soft seat rose first)
    True
    """
    rec.begin("lift")
    rec.watch_dropout = True
    te = doubling / math.log(2.0)
    ts, ys, t0, first = _climb(rec, seat_r, u0=u_start, te=te, rise=rise, max_time=max_time,
                               what="")
    kappa, t_h, beta, _ = ramp_fit(ts, ys, te, t0, t_lo=t0)
    if not (kappa > 0 and math.isfinite(kappa)):
        raise Abort("no lift", "could not fit the lift motion")
    hover = u_start * math.exp((t_h - t0) / te) / (1.0 + lag_guess / te)
    seat_rise = beta * (math.exp((t_h - t0) / te) - 1.0)
    # legs off: the body falls back onto its seat; then lift again, gently, from 3/4 of
    # the hover estimate with a slow ramp. Wait until it is *seated* (the seated reading,
    # within the lift threshold and the seat's compliance), not merely still: the body
    # bounces on its seat, and a quantised reading near the top of a bounce looks still
    rec.set_legs(False)
    t_fall = math.sqrt(2.0 * max(rise, 1e-6) / kappa)
    seat(rec, 0.0, phi_b=seat_r.phi_bottom, tol=seat_r.threshold + 1e-6, still=0.15,
         max_time=3.0 + 10.0 * t_fall)
    rec.set_legs(True)
    te2 = 1.5 / math.log(2.0)
    t1 = rec.t
    # frames of the first 0.2 s follow the seat's step response to 3/4 of hover: skipped
    ts2, ys2, t1, _ = _climb(rec, seat_r, u0=0.75 * hover, te=te2,
                             rise=max(0.5 * rise, seat_rise + 0.02), max_time=max_time,
                             what="again ")
    keep = ts2 >= t1 + 0.2
    if keep.sum() >= 8:
        k2, t_h2, _, _ = ramp_fit(ts2[keep], ys2[keep], te2, t1, t_lo=t1)
        if k2 > 0 and math.isfinite(k2):
            hover = 0.75 * hover * math.exp((t_h2 - t1) / te2) / (1.0 + lag_guess / te2)
            if max(kappa / k2, k2 / kappa) > RAMP_DISAGREEMENT:
                # a few pixel rows and a compliant seat leave the fast ramp's fit
                # ambiguous (measured: g/d 47x too small at 100 px, a loop that much too
                # stiff threw the body out of view): keep the larger g/d, whose error
                # detunes the loop toward less gain
                kappa = max(kappa, k2)
    rec.end()
    return LiftEstimate(t_lift=t_h, hover=hover, kappa=kappa, distance=hover / kappa,
                        t_detect=first if first is not None else t_h, seat_rise=seat_rise)
