"""Stroke: find the top of the leg travel by a slow closed-loop climb, then settle mid-way.

The climb runs the embodied PID with a reference rising at ``climb_speed`` (multiples
of ``d`` per second). The top is where the body stops following it -- by vision (the
reading no longer rises, on average) or, when the plant declares leg position sensing
(``leg_extension``, a fraction of the stroke), where the legs reach their end. When the
line leaves the image before the top (a line far below the camera at a short distance),
the climb stops at the top of the *visible* range and comes back into view; with leg
sensing the whole stroke in multiples of ``d`` still follows from the readings against
the leg extension (the camera height is linear in it).

The first climb runs on the lift's rough scale (its ``d`` can be 50 % off), and a loop
that far from its tuning can stall on the way up, which vision cannot tell from the
stop. Once the oscillation has identified the body, :func:`recheck_stroke` climbs again
with the tuned loop and keeps the higher top when it is clearly higher.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from evrctl._validation import check_scalar
from evrctl.tasks.jump_phases.control import Tracker, min_jerk, track
from evrctl.tasks.jump_phases.driver import Abort, Recorder
from evrctl.tasks.jump_phases.lift import LiftEstimate, SeatReading

__all__ = ["StrokeMeasurement", "bandwidth", "find_stroke", "move_to", "recheck_stroke"]


@dataclass(frozen=True)
class StrokeMeasurement:
    """The leg travel in multiples of ``d``.

    Attributes
    ----------
    phi_bottom : float
        Seated reading.
    stroke : float
        Whole stroke (multiples of ``d``): the push may use it.
    usable : float
        Part of the stroke in which the line stays in the image (``<= stroke``): the
        oscillation stays inside it.
    method : str
        ``"vision"`` (the reading stopped rising), ``"legs"`` (leg position sensing),
        ``"visible range"`` (the line left the image first; the stroke is what was
        seen), or ``"vision, re-checked"`` (the tuned loop's second climb rose higher
        than the first: see :func:`recheck_stroke`).

    Examples
    --------
    >>> s = StrokeMeasurement(0.0, 0.166, 0.166, "vision")
    >>> round(s.mid, 3)
    0.083
    """

    phi_bottom: float
    stroke: float
    usable: float
    method: str

    @property
    def mid(self) -> float:
        """Middle of the usable stroke (above the seated reading)."""
        return 0.5 * self.usable


def bandwidth(kappa: float, stroke: float, c: float) -> float:
    """PID bandwidth (rad/s) in units of gravity: ``c sqrt(kappa / stroke)`` in [0.4, 3].

    The demanded accelerations then stay a fixed fraction of ``g`` whatever ``g``, ``d``
    or the actuator (``sqrt(kappa / stroke)`` is the stroke's free-fall rate).

    Examples
    --------
    >>> round(bandwidth(3.27, 0.15, 0.35), 3)
    1.634
    """
    return min(max(c * math.sqrt(kappa / max(stroke, 1e-9)), 0.4), 3.0)


def _top_by_vision(hist: list[tuple[float, float]], t: float) -> bool:
    """The reference runs away from a body that no longer rises: neither on average nor
    at its highest over the last 0.25 s against the 0.25 s before.

    The highest reading matters on a coarse image: a body that dipped and climbs again
    at one pixel step per window has equal medians, but it is above its earlier highest
    (measured: 100 px, a step of 0.02 d at 3 m, a dip at the start of the climb read as
    the top at a third of the stroke, and the identification then failed at the stop).
    The body must also be held (the last 0.25 s within 0.01 or 1.5 pixel steps) near
    the highest reading of the climb: a loop that overshoots and falls back stops rising
    too (measured on the same body: a fall from 0.12 to 0.06 read as the top), and so
    does one swinging between hops off a bouncy stop (another body: two steps of five).

    Examples
    --------
    >>> stalled = [(0.01 * k, 0.1) for k in range(50)]
    >>> dip = [0.04] * 5 + [0.02] * 35 + [0.04] * 8 + [0.06] * 2  # equal medians
    >>> climb = [(0.01 * k, v) for k, v in enumerate(dip)]
    >>> over = [0.02 * min(k // 2, 6) for k in range(24)] + [0.1, 0.08] + [0.06] * 34
    >>> fell = [(0.01 * k - 0.1, v) for k, v in enumerate(over)]  # overshoot, fall back
    >>> _top_by_vision(stalled, 0.49), _top_by_vision(climb, 0.49), _top_by_vision(fell, 0.49)
    (True, False, False)
    """
    recent = [v for (tt, v) in hist if tt > t - 0.25]
    before = [v for (tt, v) in hist if t - 0.5 < tt <= t - 0.25]
    if not (before and recent):
        return False
    med = float(np.median(recent))
    if not (med <= float(np.median(before)) + 0.005 and max(recent) <= max(before) + 0.005):
        return False
    # held, at its highest: a loop that overshoots and falls back also stops rising, and
    # one that swings between hops off a bouncy stop reads no higher for a while. Both
    # tolerances grow with the reading's noise (measured: with 0.3 px of edge noise and
    # a fixed 1.5-step tolerance, 2 of 34 climbs found no top)
    tol = max(0.01, 1.5 * _step(hist))
    sig = _noise(recent + before)
    return (max(recent) - min(recent) <= tol + 6.0 * sig
            and med >= max(v for _, v in hist) - tol - 4.0 * sig)


def _noise(values: list[float]) -> float:
    """1-sigma of a reading's noise from successive differences (robust: their median
    absolute value; 0 for a noise-free quantised reading that mostly repeats)."""
    d = np.abs(np.diff(np.asarray(values, dtype=np.float64)))
    return float(1.4826 * np.median(d) / math.sqrt(2.0)) if d.size else 0.0


def _step(hist: list[tuple[float, float]]) -> float:
    """Smallest step between the distinct readings of the last 240 frames (a pixel step
    of a quantised image; 0 when fewer than two values were seen)."""
    steps = np.diff(np.unique(np.round([v for _, v in hist[-240:]], 9)))
    return float(steps.min()) if steps.size else 0.0


#: With leg sensing, vision's top is taken only from this leg extension up: below it the
#: climb stalled (a detuned loop; measured: a stall at 0.4 of the stroke read as the top
#: spoilt the identification, 83 % off, and the launch missed).
LEGS_NOT_AT_TOP = 0.9


def _climb_top(rec: Recorder, hist: list[tuple[float, float]], legs: list[tuple[float, float]],
               t: float, y: float, ref: float, t_c: float, y0: float) -> str:
    """One usable frame of a climb (reading ``y``, reference ``ref``, started at ``t_c``
    from ``y0``): ``"legs"`` (leg sensing at its end), ``"vision"`` (the reference runs
    away from a body that no longer rises, and the legs, when sensed, are near their
    end) or ``""``; records the frame."""
    hist.append((t, y))
    ext = rec.leg_extension()
    if ext is not None:
        legs.append((ext, y))
        if ext >= 0.98 and t - t_c >= 0.3:
            return "legs"
        if ext < LEGS_NOT_AT_TOP:  # the legs say the body stalled short of its stop
            return ""
    # risen by 0.03 d, or after 1.5 s by two pixel steps: at 8 m the whole stroke is
    # 0.0625 d and the climb starts 0.02-0.03 below its top (measured: no top found
    # within 20 s once a hop off the feet no longer counted as the top)
    if ref - y < 0.03 or t - t_c < 0.6:
        return ""
    if y < y0 + 0.03 - 1e-6 and (t - t_c < 4.0 or y < y0 + 2.0 * _step(hist) - 1e-6):
        return ""
    return "vision" if _top_by_vision(hist, t) else ""


def find_stroke(rec: Recorder, ctl: Tracker, seat_r: SeatReading, lift_r: LiftEstimate, *,
                climb_speed: float, max_time: float = 20.0) -> StrokeMeasurement:
    """Phase "stroke": climb until the top, measure the stroke, settle at mid-stroke.

    Bounded by ``max_time`` (the climb) and by the recovery's own bound when the line
    left the image; raises :class:`Abort` ``"no top"`` or ``"lost"``.

    Examples
    --------
    >>> from evrctl.hardware import MujocoJumper
    >>> rec = Recorder(MujocoJumper(), max_dropout=0.15)
    >>> _ = rec.reset(0)
    >>> from evrctl.tasks.jump_phases.lift import lift, read_seat
    >>> s0 = read_seat(rec); lf = lift(rec, s0, u_start=2.0, doubling=0.5, rise=0.06)
    >>> ctl = Tracker(lf.distance, lf.hover, bandwidth(lf.kappa, 0.15, 0.35), 0.1, 1 / 60)
    >>> st = find_stroke(rec, ctl, s0, lf, climb_speed=0.12)
    >>> st.method, abs(st.stroke - 0.5 / 3) < 0.01          # 0.5 m in multiples of 3 m
    ('vision', True)
    """
    rec.begin("stroke")
    phi_b = seat_r.phi_bottom
    v_c = climb_speed
    y0 = rec.last_phi - phi_b if math.isfinite(rec.last_phi) else 0.0
    t_c = rec.t
    hist: list[tuple[float, float]] = []
    legs: list[tuple[float, float]] = []  # (extension, reading) pairs
    found = {"how": ""}
    t_lost: list[float] = []
    # a body that hits a soft, bouncy stop fast leaves the ground: the apex of that hop
    # is no top (measured at 100 px: it read 8 pixel steps for a stroke of 6), so frames
    # off its feet are left out and the top is read with the feet down for 0.3 s (a
    # plant that never reports contact: every frame counts)
    feet = {"seen": False, "off": -math.inf}
    off_feet: list[float] = []

    def climb(t: float) -> tuple[float, float, float, float]:
        return y0 + v_c * (t - t_c), v_c, 0.0, 0.0

    def at_top(t: float, y: float | None) -> bool:
        obs = rec.last_obs
        if obs is not None and obs.contact:
            feet["seen"] = True
        elif feet["seen"]:
            feet["off"] = t
            if obs is not None and obs.frame_time is not None:
                off_feet.append(float(obs.frame_time))
            return False
        if y is None:  # a lost frame
            t_lost.append(t)
            climbed = bool(hist) and max(v for _, v in hist) >= y0 + 0.03
            if t - (hist[-1][0] if hist else t_c) > rec.max_dropout:
                if climbed:
                    found["how"] = "left the image"
                    return True
                raise Abort("lost", f"target lost during 'stroke' at t = {t:.3f} s "
                            f"({rec.lost_reason})")
            return False
        how = _climb_top(rec, hist, legs, t, y, climb(t)[0], t_c, y0)
        found["how"] = how if t - feet["off"] > 0.3 else ""
        return bool(found["how"])

    rec.watch_dropout = False
    track(rec, ctl, climb, max_time, phi_b=phi_b, stop=at_top)
    if not found["how"]:
        raise Abort("no top", f"the top of the stroke was not found within {max_time:g} s")
    if found["how"] == "left the image":
        usable = _recover_view(rec, ctl, hist, lift_r, phi_b)
        stroke, method = usable, "visible range"
        full = _stroke_from_legs(legs) if legs else None
        if full is not None and full > stroke:  # the legs tell the whole stroke
            stroke, method = full, "legs"
    else:
        full = _stroke_from_legs(legs) if found["how"] == "legs" else None
        stroke = full if full is not None else _top_reading(rec, off_feet) - phi_b
        usable, method = stroke, found["how"]
        ctl.reset(lift_r.hover)
    if not (stroke > 0 and usable > 0):
        raise Abort("no top", f"measured stroke {stroke:.4g} is not positive")
    rec.watch_dropout = True
    move_to(rec, ctl, 0.5 * usable, phi_b=phi_b, speed=v_c)
    rec.end()
    return StrokeMeasurement(phi_b, stroke, usable, method)


#: A second climb's top must exceed the first by this fraction of the stroke to replace it
#: (a soft stop pressed by a stiffer loop gives a little more; a stall gives far less).
RECHECK_MARGIN = 0.1
#: Longest time off its feet (s) that is a bounce at the stop (a light body hops there).
OFF_FEET_TIME = 0.15


def recheck_stroke(rec: Recorder, ctl: Tracker, stroke: StrokeMeasurement, *,
                   climb_speed: float, max_time: float = 20.0) -> StrokeMeasurement:
    """Phase "stroke check": climb again with the identified loop; the higher top if clear.

    Only a stroke found by vision is re-checked (leg sensing and the visible range do not
    depend on the loop), and only on an identification that raised no finding (the
    caller's decision: a wrong scale presses the body off its feet at the top). The
    climb is the same as :func:`find_stroke`'s, from the present reading, bounded by
    the time to climb five of the first strokes and 0.1 ``d`` (a stall can read a third
    of the stroke) and by ``max_time``; with leg sensing it also ends where the legs do
    (method ``"legs"``). A top higher by more than ``RECHECK_MARGIN`` of the stroke
    replaces the first (method ``"vision, re-checked"``). The first measurement stands
    otherwise, and when the line leaves the image, when the contact flag stays down
    longer than ``OFF_FEET_TIME`` (the body was pressed off its feet) or when no top is
    seen. The body is left at the mid-stroke of the result.

    Examples
    --------
    >>> from evrctl.hardware import MujocoJumper
    >>> rec = Recorder(MujocoJumper(), max_dropout=0.15)
    >>> _ = rec.reset(0)
    >>> from evrctl.tasks.jump_phases.lift import lift, read_seat
    >>> s0 = read_seat(rec); lf = lift(rec, s0, u_start=2.0, doubling=0.5, rise=0.06)
    >>> ctl = Tracker(lf.distance, lf.hover, bandwidth(lf.kappa, 0.15, 0.35), 0.1, 1 / 60)
    >>> first = find_stroke(rec, ctl, s0, lf, climb_speed=0.12)
    >>> short = StrokeMeasurement(first.phi_bottom, 0.09, 0.09, "vision")  # a stalled climb
    >>> st = recheck_stroke(rec, ctl, short, climb_speed=0.12)
    >>> st.method, abs(st.stroke - 0.5 / 3) < 0.02               # within two pixel steps
    ('vision, re-checked', True)
    """
    v_c = check_scalar(climb_speed, "climb_speed", positive=True)
    if stroke.method != "vision":
        return stroke
    rec.begin("stroke check")
    phi_b, S = stroke.phi_bottom, stroke.stroke
    y0 = rec.last_phi - phi_b if math.isfinite(rec.last_phi) else stroke.mid
    t_c = rec.t
    hist: list[tuple[float, float]] = []
    legs: list[tuple[float, float]] = []
    found = {"how": ""}

    def climb(t: float) -> tuple[float, float, float, float]:
        return y0 + v_c * (t - t_c), v_c, 0.0, 0.0

    airborne: list[float] = []  # since when the contact flag is down

    def at_top(t: float, y: float | None) -> bool:
        if rec.last_obs is not None and not rec.last_obs.contact:
            airborne.append(t)
            if t - airborne[0] > OFF_FEET_TIME:  # pressed off its feet, not a bounce
                found["how"] = "off its feet"
                return True
        else:
            airborne.clear()
        if y is None:
            if t - (hist[-1][0] if hist else t_c) > rec.max_dropout:
                found["how"] = "lost"
                return True
            return False
        found["how"] = _climb_top(rec, hist, legs, t, y, climb(t)[0], t_c, y0)
        return bool(found["how"])

    watch = rec.watch_dropout
    rec.watch_dropout = False
    bound = min(max_time, 1.5 + max(5.0 * S + 0.1 - y0, 0.0) / v_c)
    track(rec, ctl, climb, bound, phi_b=phi_b, stop=at_top)
    result = stroke
    if found["how"] == "lost":  # keep the first; back into view
        bound_back = 2.0 + 4.0 * math.sqrt(2.0 * max(S, 0.01) / (0.1 * max(
            ctl.hover / max(ctl.distance, 1e-9), 1e-6)))
        _sink_into_view(rec, ctl, bound_back)
    elif found["how"] in ("vision", "legs"):
        full = _stroke_from_legs(legs) if found["how"] == "legs" else None
        top = full if full is not None else _top_reading(rec) - phi_b
        if top > (1.0 + RECHECK_MARGIN) * S:
            result = StrokeMeasurement(phi_b, top, top, "legs" if full is not None
                                       else "vision, re-checked")
    if found["how"] != "lost":
        ctl.reset(ctl.hover)
    rec.watch_dropout = watch
    move_to(rec, ctl, result.mid, phi_b=phi_b, speed=v_c)
    rec.end()
    return result


def _sink_into_view(rec: Recorder, ctl: Tracker, bound: float) -> None:
    """Hold 0.9 of the hover command until three frames in a row are usable again."""
    t0 = rec.t
    n_seen = 0
    while n_seen < 3:
        obs = rec.to_frame(0.9 * ctl.hover)
        if rec.t - t0 > bound:
            raise Abort("lost", f"the line left the image at the top of the stroke and was "
                        f"not seen again within {bound:.3g} s")
        if obs.frame_time is not None:
            n_seen = n_seen + 1 if math.isfinite(rec.last_phi) else 0
    ctl.reset(0.9 * ctl.hover)


def _top_reading(rec: Recorder, off_feet: list[float] | None = None) -> float:
    """The reading at the top: pushed against its stop the body rests there (the most
    frequent reading of the last 0.6 s, when one repeats) or bounces off it (then the
    upper quartile: a light body hops at its stop, a heavy leg is dragged up). Frames at
    the times ``off_feet`` (the body off the ground) are left out."""
    t_top, p_top = rec.frames_between(rec.t - 0.6, rec.t)
    if off_feet:
        keep = ~np.isin(np.round(t_top, 9), np.round(np.asarray(off_feet), 9))
        if keep.any():
            p_top = p_top[keep]
    if p_top.size == 0:
        raise Abort("no top", "no usable frame at the top of the stroke")
    vals, counts = np.unique(np.round(p_top, 5), return_counts=True)
    if counts.max() >= 3:
        return float(vals[np.argmax(counts)])
    return float(np.quantile(p_top, 0.75))


def _stroke_from_legs(pairs: list[tuple[float, float]]) -> float | None:
    """Whole stroke from (extension, reading) pairs: the slope of reading on extension."""
    a = np.asarray(pairs)
    m = (a[:, 0] > 0.1) & (a[:, 0] < 1.0)
    if m.sum() < 8 or np.ptp(a[m, 0]) < 0.15:
        return None
    slope = float(np.polyfit(a[m, 0], a[m, 1], 1)[0])
    return slope if slope > 0 and math.isfinite(slope) else None


def _recover_view(rec: Recorder, ctl: Tracker, hist: list[tuple[float, float]],
                  lift_r: LiftEstimate, phi_b: float) -> float:
    """The line left the image near the top: sink back into view; the usable stroke.

    Holds 0.9 of the hover command (the body decelerates at a tenth of gravity and
    falls back) until three frames in a row are usable again, within a bound from the
    lift's ``g/d`` and the height climbed (plus an absolute cap).
    """
    top_seen = max(v for _, v in hist)
    kappa = max(lift_r.kappa, 1e-6)
    _sink_into_view(rec, ctl, 2.0 + 4.0 * math.sqrt(2.0 * max(top_seen, 0.01) / (0.1 * kappa)))
    # a margin below the last reading seen (the line's image leaves the frame there)
    return 0.9 * top_seen


def move_to(rec: Recorder, ctl: Tracker, target: float, *, phi_b: float, speed: float,
            min_time: float = 0.8, settle: float = 0.6) -> None:
    """Minimum-jerk move of the body from its reading to ``target`` (above ``phi_b``)."""
    y_now = rec.last_phi - phi_b if math.isfinite(rec.last_phi) else target
    t_m = rec.t
    T_move = max(min_time, 2.0 * abs(y_now - target) / speed)
    track(rec, ctl, lambda t: min_jerk(t, t_m, t_m + T_move, y_now, target), T_move + settle,
          phi_b=phi_b)
