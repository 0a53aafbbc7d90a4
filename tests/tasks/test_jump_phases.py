"""The jump's phases, each against the plant protocol, and the task's safety contract.

Ground truth is read only after a phase ran (never by it). Bodies from the foreign-jumper
family (:func:`evrctl.hardware.mujoco_jumper.foreign_body`) break our own assumptions:
soft seats, tall cameras, undamped legs, the line far below the camera.
"""

from __future__ import annotations

import importlib
import math
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from evrctl.exceptions import ArgumentError, ArgumentTypeError, PlantError
from evrctl.hardware.base import Observation
from evrctl.hardware.mujoco_jumper import MujocoJumper, foreign_body
from evrctl.tasks import jump_phases as jp

task = importlib.import_module("evrctl.tasks.jump")


def _seat_and_lift(plant: MujocoJumper) -> tuple[jp.Recorder, jp.SeatReading, jp.LiftEstimate]:
    rec = jp.Recorder(plant, max_dropout=0.15)
    rec.reset(0)
    seat_r = jp.read_seat(rec)
    return rec, seat_r, jp.lift(rec, seat_r, u_start=2.0, doubling=0.5, rise=0.06)


# ----------------------------------------------------------------------------- lift
def test_ramp_fit_separates_a_compliant_seat_from_lift_off() -> None:
    te, th = 0.72, 2.0
    t = np.arange(0.0, 3.2, 1 / 60)
    x = np.clip((t - th) / te, 0.0, None)
    seat_term = 0.004 * (np.exp(np.minimum(t, th) / te) - 1.0)  # rises with the command
    y = seat_term + 3.27 * te**2 * (np.expm1(x) - x - 0.5 * x * x)
    y = np.round(y / 0.003) * 0.003  # quantised
    kappa, t_h, beta, _ = jp.ramp_fit(t, y, te, 0.0)
    assert t_h == pytest.approx(th, abs=0.05)
    assert kappa == pytest.approx(3.27, rel=0.1)
    assert beta > 0
    # the first change of the reading happens a second before lift-off
    assert t[np.argmax(y > 0)] < th - 0.8


@pytest.mark.parametrize("soft", [0.004, 0.03])
def test_lift_off_is_decided_from_the_dynamics(soft: float) -> None:
    # a soft seat (MuJoCo's default limit softness is 0.02 s) rises ~1 cm with the force
    # long before lift-off; a detector of "any change" reported 2-12 for a hover of 49
    with MujocoJumper(limit_time_constant=soft, distance=1.5) as plant:
        rec, _seat_r, lf = _seat_and_lift(plant)
        hover = 9.81 * 10.0 / 2.0
    assert lf.hover == pytest.approx(hover, rel=0.1)
    assert lf.kappa == pytest.approx(9.81 / 1.5, rel=0.8)  # rough by design (<= 1.6x)
    assert [p[0] for p in rec.phases] == ["lift"]


def test_two_lift_ramps_that_disagree_keep_the_softer_loop() -> None:
    # foreign body 100055 at 100 px (five pixel rows during the fast ramp, a compliant
    # seat): the fast ramp's fit gave g/d 0.157 against 7.4, the loop tuned on it was
    # 47x too stiff and threw the body out of view during the climb ("lost"). The slow
    # ramp's 14.75 disagrees by more than 3x: the larger is kept
    with MujocoJumper(distance=1.939143576459813, tau=0.13650495743794283, resolution=100,
                      gravity=14.355994856799594, gain=1.497200978621734, render="projected",
                      quantization_offset=-0.058070588545962254, seed=1,
                      **foreign_body(100055)) as plant:  # type: ignore[arg-type]
        rec = jp.Recorder(plant, max_dropout=0.15)
        rec.reset(1)
        lf = jp.lift(rec, jp.read_seat(rec), u_start=2.0, doubling=0.5, rise=0.06)
    assert 7.4 / 3.0 < lf.kappa < 3.0 * 7.4


# --------------------------------------------------------------------------- stroke
def test_stroke_by_leg_sensing() -> None:
    body = {"camera_height": 0.4, "foot_length": 0.7, "leg_sensing": True,
            "limit_time_constant": 0.02}
    with MujocoJumper(**body) as plant:  # type: ignore[arg-type]
        rec, seat_r, lf = _seat_and_lift(plant)
        ctl = jp.Tracker(lf.distance, lf.hover, jp.bandwidth(lf.kappa, 0.15, 0.35), 0.1, 1 / 60)
        st = jp.find_stroke(rec, ctl, seat_r, lf, climb_speed=0.12)
    assert st.method == "legs"
    assert st.stroke == pytest.approx(0.5 / 3.0, rel=0.03)
    assert st.usable == st.stroke


@pytest.mark.parametrize("guard", [False, True])
def test_with_leg_sensing_a_stalled_climb_is_not_the_top(
        guard: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    # foreign body 100018 (leg sensing, a soft seat), the task's own first phases: the
    # lift's scale left the climb's loop detuned, it stalled at 0.4 of the stroke and
    # vision took the stall for the top (guard off); the oscillation planned on that
    # stroke was too small to measure (distance 83 % off) and the launch missed. With
    # the guard the climb goes on until the legs reach their end
    if not guard:
        monkeypatch.setattr("evrctl.tasks.jump_phases.stroke.LEGS_NOT_AT_TOP", 0.0)
    with MujocoJumper(render="projected", quantization_offset=-0.4801658545300631, seed=1,
                      **foreign_body(100018)) as plant:  # type: ignore[arg-type]
        rec = jp.Recorder(plant, max_dropout=0.15)
        rec.reset(1)
        seat_r = jp.read_seat(rec)
        lf = jp.lift(rec, seat_r, u_start=2.0, doubling=0.5, rise=0.06)
        ctl = jp.Tracker(lf.distance, lf.hover, jp.bandwidth(lf.kappa, 0.15, 0.35), 0.1,
                         rec.frame_period())
        st = jp.find_stroke(rec, ctl, seat_r, lf, climb_speed=0.12)
    if guard:
        assert st.method == "legs"
        assert st.stroke == pytest.approx(0.5214 / 3.0, rel=0.05)
    else:
        assert st.method == "vision" and st.stroke < 0.6 * 0.5214 / 3.0


@pytest.mark.parametrize("sensing", [False, True])
def test_stroke_when_the_line_leaves_the_image(sensing: bool) -> None:
    # at 1 m the line 0.55 m below the camera leaves a 80 degree field of view 0.29 m
    # up the 0.5 m stroke: the search stops at the top of the visible range, comes back
    # into view, and (with leg sensing) still measures the whole stroke
    body = {"camera_height": 0.55, "foot_length": 0.8, "line_drop": 0.55, "fovy": 80.0,
            "leg_sensing": sensing}
    with MujocoJumper(distance=1.0, **body) as plant:  # type: ignore[arg-type]
        rec, seat_r, lf = _seat_and_lift(plant)
        ctl = jp.Tracker(lf.distance, lf.hover, jp.bandwidth(lf.kappa, 0.15, 0.35), 0.1, 1 / 60)
        st = jp.find_stroke(rec, ctl, seat_r, lf, climb_speed=0.12)
        seen = math.isfinite(rec.last_phi)
    visible = math.tan(math.radians(40.0)) - 0.55  # of the 0.5 m stroke, at d = 1
    assert seen and st.usable < visible
    assert st.usable > 0.5 * visible
    if sensing:
        assert st.method == "legs" and st.stroke == pytest.approx(0.5, rel=0.05)
    else:
        assert st.method == "visible range" and st.stroke == st.usable


def test_a_stalled_climb_is_found_by_the_identified_loop() -> None:
    # the default jumper at gain 1.5 (one of the paper's sweep cells): the lift's scale
    # is ~50 % off, the loop on it stalls at 0.09 d and vision takes the stall for the
    # stop (the launch then pushed over half the stroke: -1.07 % aim). With the
    # identified loop the second climb reaches the stop (0.167 d at d = 3 m).
    with MujocoJumper(gain=1.5, quantization_offset=-0.0596, seed=0) as plant:
        rec, seat_r, lf = _seat_and_lift(plant)
        ctl = jp.Tracker(lf.distance, lf.hover, jp.bandwidth(lf.kappa, 0.15, 0.35), 0.1, 1 / 60)
        first = jp.find_stroke(rec, ctl, seat_r, lf, climb_speed=0.12)
        assert first.method == "vision" and first.stroke < 0.12  # the stall
        b = 2 * 1.5 / 10.0  # the true gain: 2 legs x gain / body mass
        ctl.retune(3.0 / b, 9.81 / b, 0.1, ctl.omega)  # what the identification gives
        st = jp.recheck_stroke(rec, ctl, first, climb_speed=0.12)
        y = rec.last_phi - st.phi_bottom
        assert st.method == "vision, re-checked"
        assert st.stroke == pytest.approx(0.5 / 3.0, abs=0.015)  # two pixel steps
        assert y == pytest.approx(st.mid, abs=0.02)  # left at the new mid-stroke
        assert rec.phases[-1][0] == "stroke check"
        # a stroke found right stays as it was; one from leg sensing is not re-checked
        again = jp.recheck_stroke(rec, ctl, st, climb_speed=0.12)
        assert again.stroke == st.stroke
        legs = jp.StrokeMeasurement(st.phi_bottom, 0.1, 0.1, "legs")
        assert jp.recheck_stroke(rec, ctl, legs, climb_speed=0.12) is legs
        for bad in (0.0, -0.1, math.nan):  # a climb that never rises: a typed error
            with pytest.raises(ArgumentError, match="climb_speed"):
                jp.recheck_stroke(rec, ctl, st, climb_speed=bad)


# ------------------------------------------------------------------- launch geometry
def test_tilt_shift_inverts_the_projection() -> None:
    th = math.radians(20.0)
    for phi_b, ell in ((0.0, 0.05), (0.5, 0.3), (0.05, 0.18)):
        tb = (phi_b - ell * (1 - math.cos(th))) / (1 - ell * math.sin(th))
        phi_t = math.tan(math.atan(tb) - th)
        got, sens = jp.tilt_shift(phi_b, phi_t, th)
        assert got == pytest.approx(ell, abs=1e-9)
        assert sens > 0
    # the line along the camera's path (tan(theta/2) below): vision is blind to it
    _, sens = jp.tilt_shift(math.tan(th / 2), math.tan(math.atan(math.tan(th / 2)) - th), th)
    assert sens > 1e3


def test_static_tilt_shift_error_bars_where_the_line_lies_on_the_camera_path() -> None:
    from evrctl.tasks.jump_phases.tilt import _static_shift

    th, ell, sd = math.radians(20.0), 0.17, 2e-3
    s, c = math.sin(th), math.cos(th)

    def tilted(phi_b: float) -> float:
        tb = (phi_b - ell * (1 - c)) / (1 - ell * s)
        return math.tan(math.atan(tb) - th)

    # a regular geometry: l recovered, 1-sigma finite and covering a 1-sigma reading error
    _, l, sig = _static_shift(0.05, np.array([tilted(0.05)]), th, sd)
    assert l == pytest.approx(ell, abs=1e-9) and 0 < sig < 0.2
    _, l_off, _ = _static_shift(0.05, np.array([tilted(0.05) + sd]), th, sd)
    assert abs(l_off - ell) <= 2 * sig
    # the line near the camera's path (tan(theta/2) below): unresolvable, infinite 1-sigma
    # (the linearised one was finite, and 6x too small, on the foreign jumpers)
    pb = math.tan(th / 2) - 0.002
    _, _, sig = _static_shift(pb, np.array([tilted(pb)]), th, sd)
    assert sig == math.inf


def test_needed_speed_lands_the_camera_on_the_line() -> None:
    th, kappa, e_T, e_land, ell = math.radians(20.0), 3.27, 0.15, 0.17, 0.18
    v, tf = jp.needed_speed(kappa, e_T, e_land, th, ell)
    s, c = math.sin(th), math.cos(th)
    x = (ell + e_T) * s + v * s * tf
    z = -ell * (1 - c) + e_T * c + v * c * tf - 0.5 * kappa * tf * tf
    assert x == pytest.approx(1.0, abs=1e-12)
    assert z == pytest.approx(-ell * (1 - c) + e_land * c, abs=1e-12)
    with pytest.raises(jp.Abort):
        jp.needed_speed(kappa, e_T, 10.0, th)  # landing above the parabola


def test_landing_point_is_the_flight_needed_speed_plans() -> None:
    th, kappa, e_T, e_land, ell = math.radians(20.0), 3.27, 0.15, 0.17, 0.18
    v, _ = jp.needed_speed(kappa, e_T, e_land, th, ell)
    assert jp.landing_point(v, kappa, e_T, e_land, th, ell) == pytest.approx(1.0, abs=1e-12)
    # steeper by 0.25 deg: about 0.9 % short (the forward speed goes with sin theta,
    # which the longer flight of the steeper launch only partly makes up)
    short = jp.landing_point(v, kappa, e_T, e_land, th, ell, th - math.radians(0.25)) - 1.0
    assert -0.012 < short < -0.006
    assert math.isnan(jp.landing_point(0.1, kappa, e_T, 2.0, th))  # never comes down
    b = jp.landing_std(kappa, e_T, e_land, th, ell, axis_std=0.01, kappa_rel=0.002,
                       speed_rel=0.001)
    assert b["tilt"] == pytest.approx(0.01 * math.sin(th))
    assert b["direction"] == pytest.approx(abs(short) * jp.LAUNCH_DIRECTION_STD
                                           / math.radians(0.25), rel=0.05)
    parts = [v for k, v in b.items() if k != "total"]
    assert b["total"] == pytest.approx(math.sqrt(sum(p * p for p in parts)))
    assert math.isinf(jp.landing_std(kappa, e_T, e_land, th, ell, axis_std=math.inf)["total"])


def test_landing_error_bar_of_a_quantised_hop_covers_the_plan_it_gives() -> None:
    # a vertical hop seen at 200 px (1 % of d per row, a random row phase) plans the
    # launch: the landing error that its parabola's errors cause (through the push, the
    # speed, g/d and the landing height together) lies within 2 sigma of landing_std's
    # "hop" part in >= 90 % of hops, and the 1-sigma is not many times too large
    from evrctl.tasks.jump_phases.calibrate import _flight_fit

    th, ell = math.radians(20.0), 0.15
    kappa, v0, a0, e_land = 3.27, 2.2, 0.15, 0.17
    s_c = (v0 + math.sqrt(v0 * v0 - 2.0 * kappa * (e_land - a0))) / kappa
    t = np.arange(0.03, s_c - 0.08, 1.0 / 60.0)
    y = a0 + v0 * t - 0.5 * kappa * t * t
    keep = y > a0 + 0.25 * 0.17
    rng = np.random.default_rng(7)
    z = []
    for _ in range(200):
        dq = rng.uniform(-0.5, 0.5)
        meas = (np.round(y / 0.01 + dq) - dq) * 0.01 + rng.normal(0.0, 5e-4, t.size)
        b0, b1, c, _, c_std, cov = _flight_fit(t[keep], meas[keep], 0.0, "auto")
        el = b0 + b1 * s_c - 0.5 * c * s_c * s_c
        v_need, _ = jp.needed_speed(c, b0, el, th, ell)
        err = jp.landing_point(v_need * v0 / b1, kappa, a0, e_land, th, ell) - 1.0
        hop = jp.HopMeasurement(30.0, 0.0, b1, b0, c, 0.0, int(keep.sum()), v_need,
                                landing_height=el, gravity_std=c_std,
                                fit_cov=tuple(map(tuple, cov)), landing_time=s_c)
        sd = jp.landing_std(c, b0, el, th, ell, axis_std=0.0, hop=hop)["hop"]
        z.append(abs(err) / sd)
    assert np.mean(np.asarray(z) <= 2.0) >= 0.9
    assert np.median(z) > 0.2


def test_tilt_uses_the_declared_geometry() -> None:
    body = {"camera_height": 0.5, "foot_length": 0.8}
    with MujocoJumper(**body) as plant:  # type: ignore[arg-type]
        rec = jp.Recorder(plant, max_dropout=0.15)
        rec.reset(0)
        seat_r = jp.read_seat(rec)
        st = jp.StrokeMeasurement(seat_r.phi_bottom, 0.5 / 3.0, 0.5 / 3.0, "vision")
        meas, finding = jp.tilt(rec, st, 0.94 * 49.05, theta=math.radians(20.0), duration=2.0,
                                settle=0.6, reading_std=0.003)
        pitch = rec.last_obs.truth["body_pitch"]  # type: ignore[union-attr]
    assert meas.source == "declared" and finding is None
    assert meas.forward == pytest.approx(0.5 * math.sin(math.radians(20.0)) / 3.0, rel=0.01)
    assert math.degrees(pitch) == pytest.approx(20.0, abs=0.2)


# ---------------------------------------------------------------------- checks
def test_rounds_that_disagree_are_a_model_mismatch() -> None:
    from evrctl.tasks.jump_phases.identify import _round_findings

    rounds = [jp.AdaptiveRound(0, 0, 10, 0.02, 1.0, 21.3, 0.95, 21.3, 0.95),
              jp.AdaptiveRound(1, 10, 15, 0.03, 1.0, 20.9, 0.5, 20.2, 0.6),
              jp.AdaptiveRound(2, 15, 20, 0.03, 1.0, 19.0, 0.3, 16.4, 0.3)]
    f, spread = _round_findings(rounds)
    assert f is not None and f.kind == "model_mismatch" and "16.4" in f.message
    assert spread == pytest.approx(0.5 * (21.3 - 16.4))
    agree = [replace(r, own_distance=15.0 + 0.1 * r.index, own_std=0.2) for r in rounds]
    assert _round_findings(agree) == (None, 0.0)


def test_identification_checked_against_the_test_hop() -> None:
    from evrctl.identification import fit_impulse_response
    from evrctl.models import LaggedActuator
    from evrctl.tasks.jump_phases.calibrate import _check_hop

    t_u = np.arange(0.0, 8.0, 1e-3)
    u = 50.0 + 30.0 * np.sin(2 * np.pi * t_u)
    x = LaggedActuator(b=0.2, tau=0.1, gravity=9.81).simulate(t_u, u, [0.0, 0.0, 50.0]).outputs[0]
    rng = np.random.default_rng(0)
    est = fit_impulse_response(t_u[::17], x[::17] / 3.0 + rng.normal(0, 1e-3, 471), u, t_u)
    hop = jp.HopMeasurement(33.0, 1.0, 2.1, 0.13, 9.81 / 3.0, 0.002, 60, 2.2, 0.16, 0.003)
    # consistent, and the identification raised no finding: the inverse-variance mean,
    # dominated by the hop's far smaller 1-sigma
    ok, f = _check_hop(est, hop)
    assert f is None
    d_hop = est.g_over_b / hop.gravity
    s_hop = d_hop * math.hypot(hop.gravity_std / hop.gravity, est.std.g_over_b / est.g_over_b)
    w = np.array([est.std.distance ** -2, s_hop ** -2])
    assert ok.distance == pytest.approx((w @ [est.distance, d_hop]) / w.sum(), rel=1e-12)
    assert ok.std.distance == pytest.approx(w.sum() ** -0.5, rel=1e-12)
    assert ok.std.distance < min(est.std.distance, s_hop)
    assert ok.g_over_b == est.g_over_b
    # a flagged identification (its g_b may be biased beyond its 1-sigma) stands alone
    kept, f = _check_hop(est, hop, combine=False)
    assert f is None and kept is est
    liar = jp.HopMeasurement(33.0, 1.0, 2.1, 0.13, 9.81 / 4.5, 0.002, 60, 2.2, 0.16, 0.003)
    bad, f = _check_hop(est, liar)
    assert f is not None and f.kind == "model_mismatch"
    # the 1-sigma covers both
    d_hop = 49.05 / (9.81 / 4.5)
    assert bad.distance == pytest.approx(0.5 * (d_hop + est.distance), rel=1e-3)
    assert bad.std.distance >= 0.5 * abs(bad.distance - est.distance) * 2 * (1 - 1e-3)
    # g_b may be what is wrong (d_hop = g_b / kappa): its 1-sigma covers the same share
    d_liar = est.g_over_b / liar.gravity
    share = 0.5 * abs(est.distance - d_liar) / d_liar
    assert bad.g_over_b == est.g_over_b
    assert bad.std.g_over_b >= share * est.g_over_b
    # rounds that disagree widen g_b's 1-sigma by their own g_b's spread as well
    from evrctl.tasks.jump_phases.identify import _consistency

    rounds = [jp.AdaptiveRound(0, 0, 8, 0.02, 1.0, 15.0, 0.1, 15.0, 0.1, 48.0),
              jp.AdaptiveRound(1, 8, 12, 0.02, 1.0, 15.5, 0.1, 17.0, 0.1, 51.0)]
    wide, found = _consistency(est, rounds)
    assert [f.kind for f in found][:1] == ["model_mismatch"]
    assert wide.std.g_over_b >= 1.5 and wide.std.distance >= 1.0


def test_flight_fit_error_bars_cover_a_swaying_camera() -> None:
    # a parabola plus correlated (AR(1), rho = 0.5) reading errors, like a camera that
    # sways in flight: white-noise error bars on the curvature cover it in 79 % of hops;
    # scaled by the residuals' autocorrelation they cover it as promised (measured: 92 %;
    # at rho = 0.8, 80 % against 53 %)
    t = np.linspace(0.05, 0.6, 40)
    kappa = 3.27
    clean = 0.1 + 2.0 * t - 0.5 * kappa * t * t
    A = np.column_stack([np.ones_like(t), t, t * t])
    P = np.linalg.inv(A.T @ A)
    rng = np.random.default_rng(3)
    z, z_white = [], []
    for _ in range(300):
        e = np.empty(t.size)
        e[0] = rng.normal(0.0, 1e-3)
        for k in range(1, t.size):
            e[k] = 0.5 * e[k - 1] + rng.normal(0.0, 8.7e-4)
        _, _, c, _, c_std = jp.fit_flight(t, clean + e, 0.0, None)
        r = clean + e - A @ np.linalg.lstsq(A, clean + e, rcond=None)[0]
        white = 2.0 * math.sqrt(P[2, 2] * float(r @ r) / (t.size - 3))
        z.append(abs(c - kappa) / c_std)
        z_white.append(abs(c - kappa) / white)
    assert np.mean(np.asarray(z) <= 2.0) >= 0.9
    assert np.mean(np.asarray(z_white) <= 2.0) < 0.85
    # on a clean parabola with white noise the error bar stays that of the noise
    phi = clean + rng.normal(0.0, 1e-4, t.size)
    _, _, c, _, c_std = jp.fit_flight(t, phi, 0.0, None)
    white = 2.0 * 1e-4 * math.sqrt(P[2, 2])
    assert white / 2 <= c_std <= 2 * white


def test_a_short_hop_arc_shares_the_curvature_of_the_earlier_hops() -> None:
    from evrctl.tasks.jump_phases.calibrate import _shared_curvature

    # 8 frames of the rising part only (the line left the image near the top)
    kappa, v0, h0 = 4.905, 2.8, 0.3
    s = np.linspace(0.034, 0.15, 8)
    rng = np.random.default_rng(1)
    y = h0 + v0 * s - 0.5 * kappa * s * s + rng.normal(0.0, 2e-3, s.size)
    a0, a1, c, _, c_std = jp.fit_flight(s, y, 0.0, None)
    assert abs(c / kappa - 1) > 0.05 and c_std > 0.1 * kappa  # its own curvature is poor
    prior = (4.91, 0.03)
    _, b1, cm, cs = _shared_curvature(s, y, (a0, a1, c, c_std), prior)
    assert cm == pytest.approx(4.91, abs=0.01) and cs == pytest.approx(0.03)
    assert abs(b1 - v0) < abs(a1 - v0) and abs(b1 / v0 - 1) < 0.01
    # no prior, or one that disagrees beyond 3 sigma: the hop stands alone
    assert _shared_curvature(s, y, (a0, a1, c, c_std), None) == (a0, a1, c, c_std)
    far = (c + 4.0 * math.hypot(c_std, 0.03), 0.03)
    assert _shared_curvature(s, y, (a0, a1, c, c_std), far) == (a0, a1, c, c_std)


def test_waits_are_bounded_whatever_the_estimate(monkeypatch: pytest.MonkeyPatch) -> None:
    # g/d = 1.4e-15 once made the test hop's seating wait ~5e7 s long: every wait is
    # capped at MAX_WAIT (60 s; 3 s here to keep the test short)
    import evrctl.tasks.jump_phases.control as control

    monkeypatch.setattr(control, "MAX_WAIT", 3.0)
    with MujocoJumper() as plant:
        rec = jp.Recorder(plant, max_dropout=0.15)
        rec.reset(0)
        assert not jp.seat(rec, 60.0, phi_b=-1.0, tol=1e-6, still=0.4,
                           max_time=2.0 + 4.0 * math.sqrt(0.2 / 1.4e-15))
        assert rec.t <= 3.1
        t0 = rec.t
        jp.track(rec, jp.Tracker(15.0, 49.0, 1.0, 0.1, 1 / 60), lambda t: (0.0, 0, 0, 0),
                 math.inf, phi_b=0.0)
        assert rec.t - t0 <= 3.1


# --------------------------------------------------------------------- safety
class _Flaky:
    """A jumper whose steps fail after ``fail_at`` s (PlantError) or raise ``exc``."""

    def __init__(self, fail_at: float, exc: BaseException, stop_fails: int = 0) -> None:
        self.p = MujocoJumper()
        self.dt, self.n_inputs = self.p.dt, self.p.n_inputs
        self.fail_at, self.exc, self.stop_fails = fail_at, exc, stop_fails
        self.legs: list[bool] = []
        self.last_u: float | None = None

    def reset(self, seed: int | None = None) -> Observation:
        return self.p.reset(seed=seed)

    def step(self, u: Any) -> Observation:
        if self.p.t >= self.fail_at:
            if float(u) == 0.0 and self.stop_fails <= 0:
                self.last_u = 0.0
                return self.p.step(0.0)
            self.stop_fails -= 1
            raise self.exc
        self.last_u = float(u)
        return self.p.step(u)

    def set_tilt(self, angle: float) -> None:
        self.p.set_tilt(angle)

    def set_legs_enabled(self, enabled: bool) -> None:
        self.legs.append(bool(enabled))
        self.p.set_legs_enabled(enabled)

    def close(self) -> None:
        self.p.close()

    def __enter__(self) -> _Flaky:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def test_safe_stop_retries_and_ends_with_legs_off() -> None:
    plant = _Flaky(1.0, PlantError("link lost"), stop_fails=2)
    res = task.jump(plant, seed=0)  # type: ignore[arg-type]
    assert res.status == "plant error" and "link lost" in res.message
    assert plant.last_u == 0.0 and plant.legs[-1] is False
    assert len(res.stop_log) == 1 and "zero command failed" in res.stop_log[0]
    assert (not res.launched and res.lift is not None) or res.phases


def test_keyboard_interrupt_returns_the_partial_result() -> None:
    plant = _Flaky(6.0, KeyboardInterrupt())
    res = task.jump(plant, seed=0)  # type: ignore[arg-type]
    assert res.status == "interrupted" and "interrupted during" in res.message
    assert res.lift is not None and res.phases[0].name == "seat"
    assert plant.last_u == 0.0 and plant.legs[-1] is False


def test_unexpected_exceptions_are_a_status() -> None:
    plant = _Flaky(0.5, np.linalg.LinAlgError("SVD did not converge"))
    res = task.jump(plant, seed=0)  # type: ignore[arg-type]
    assert res.status == "error" and "LinAlgError" in res.message
    assert plant.last_u == 0.0 and plant.legs[-1] is False


def test_progress_accepts_a_bool() -> None:
    # jump(progress=False) raised "'bool' object is not callable"
    calls: list[tuple[float, str]] = []
    with MujocoJumper() as plant:
        for prog in (False, lambda t, name: calls.append((t, name))):
            res = task.jump(plant, seed=0, progress=prog, u_max=60.0, oscillation_time=6.0)
            assert res.status == "infeasible"
        with pytest.raises(ArgumentTypeError):
            task.jump(plant, progress="yes")  # type: ignore[arg-type]
    assert {n for _, n in calls} >= {"seat", "lift", "stroke", "oscillation"}


def test_progress_bar_ends_at_100_percent(capsys: pytest.CaptureFixture[str]) -> None:
    # jump(progress=True) left its bar at <= 99 % (it was never closed), even on success
    with MujocoJumper() as plant:
        res = task.jump(plant, seed=0, progress=True, u_max=60.0, oscillation_time=6.0)
    assert res.status == "infeasible"
    err = capsys.readouterr().err
    assert err.rstrip().splitlines()[-1].split("\r")[-1].split(":")[1].strip().startswith("100%")


# ------------------------------------------------------------------ evaluation
def test_evaluation_without_ground_truth_says_so() -> None:
    empty = Observation(t=1.0, u_applied=np.zeros(1))
    r = task.JumpResult("jumped", "m", (), np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0),
                        final_observation=empty)
    out = task.evaluate_jump(r)
    assert out.outcome is None and out.evaluation is not None
    assert out.evaluation.startswith("no ground truth")
    bad = replace(r, final_observation=replace(empty, truth={"flight": {"aim_error": 0.0}}))
    with pytest.raises(PlantError, match="landing_surface"):
        task.evaluate_jump(bad)
    good = replace(r, final_observation=replace(empty, truth={"flight": {
        "aim_error": 0.01, "landing_surface": "landing platform", "distance": 3.0,
        "landing_position": (3.03, 0.0, 4.5)}}))
    ev = task.evaluate_jump(good)
    assert ev.status == "landed" and ev.outcome is not None and ev.outcome.success


# ------------------------------------------------------------ foreign jumpers
FOREIGN_FAST = [
    # (distance, body seed): a soft seat, undamped legs, the camera 0.42 m above the
    # ankle and the line 0.36 m below it, leg sensing; the camera 0.57 m up on a soft,
    # under-damped seat; the leg force decaying when switched off, no sensing; a short
    # camera without sensing far away
    (2.0, 0),
    (3.0, 4),
    (1.5, 18),
    (4.0, 11),
]


@pytest.mark.parametrize(("distance", "seed"), FOREIGN_FAST)
def test_foreign_jumpers_land_on_the_line(distance: float, seed: int) -> None:
    body = foreign_body(seed)
    with MujocoJumper(distance=distance, render="projected", seed=seed, **body) as plant:
        res = task.evaluate_jump(task.jump(plant, seed=seed))
    assert res.status == "landed", (body, res.message)
    o = res.outcome
    assert o is not None and o.aim_error is not None
    if res.tilt is not None and res.tilt.source in ("declared", "vision"):
        assert abs(o.aim_error) <= 0.03, (body, o.aim_error)
    assert abs(o.errors["distance"]) <= 2 * res.estimate.std.distance / res.estimate.distance \
        + 0.005  # type: ignore[union-attr]
    # the predicted landing's 1-sigma is stated, and covers the landing (3 sigma)
    sd = res.launch["aim_std"]
    assert 0.0 < sd < 0.05 and abs(o.aim_error) <= 3.0 * sd, (sd, o.aim_error)


def test_a_test_hop_that_loses_the_line_falls_back_and_says_so() -> None:
    # foreign body 100003 at 1 m: the camera rises so far in the second test hop that the
    # line leaves the image; the task ended "lost" before, now it launches from the first
    # hop and reports a hop_unobserved finding
    body = foreign_body(100003)
    with MujocoJumper(distance=1.0, render="projected", resolution=200,
                      quantization_offset=0.04001120509646916, seed=0, **body) as plant:
        res = task.evaluate_jump(task.jump(plant, oscillation_time=10.0, seed=0))
    kinds = {f.kind for f in res.findings}
    assert "hop_unobserved" in kinds, (res.status, res.message, kinds)
    assert res.status == "landed", (res.status, res.message)
    assert res.outcome is not None and res.outcome.success


def test_a_flight_vision_never_sees_is_timed_by_the_contact_flag() -> None:
    # foreign body 100057 at 1.23 m: the line leaves the image below the top of the
    # stroke, so no frame sees any test hop. The launch from the identification alone
    # landed 9.9 % short; a hop timed by the contact flag gives its take-off speed
    body = foreign_body(100057)
    with MujocoJumper(distance=1.2312514255016163, tau=0.1232673840628286, resolution=300,
                      gravity=5.895628959656038, gain=1.0084432124505254, render="projected",
                      quantization_offset=-0.14664922185344131, seed=1,
                      **body) as plant:  # type: ignore[arg-type]
        res = task.evaluate_jump(task.jump(plant, oscillation_time=6.0, seed=1))
    assert [h.source for h in res.hops] == ["contact"]
    msgs = [f.message for f in res.findings if f.kind == "hop_unobserved"]
    assert msgs and "contact flag" in msgs[0]
    assert res.outcome is not None and res.outcome.success
    assert abs(res.outcome.aim_error) <= 0.03  # type: ignore[arg-type]


def test_a_landing_watch_that_began_late_does_not_give_the_landing_posture(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # foreign body 100048 (weakly damped legs): a hop's first fit predicted its landing
    # 0.09 s late, the feet touched and bounced before the watch began, and the second
    # touch (legs half compressed) was read as the landing posture, 0.07 d against 0.19 d:
    # the launch landed 4.4 % short. A watch that begins late now gives no posture: here
    # every watch is made late (the margin forced to 10 s), no hop gives a posture, and
    # the launch takes the legs at their end stop (held there in flight)
    monkeypatch.setattr(importlib.import_module("evrctl.tasks.jump_phases.calibrate"),
                        "LANDING_WATCH_MARGIN", 10.0)
    body = foreign_body(100048)
    with MujocoJumper(distance=2.263566442686866, tau=0.06588818550609868, resolution=200,
                      gravity=8.311458568944717, gain=1.3665970106819891, render="projected",
                      quantization_offset=0.022220027950808463, seed=0,
                      **body) as plant:  # type: ignore[arg-type]
        res = task.evaluate_jump(task.jump(plant, oscillation_time=10.0, seed=0))
    assert res.hops and all(math.isnan(h.landing_height) for h in res.hops)
    assert res.status == "landed", (res.status, res.message)
    assert abs(res.outcome.aim_error) <= 0.03  # type: ignore[union-attr,arg-type]


def test_planned_speed_is_the_secant_of_two_hops_on_the_same_push() -> None:
    cov = ((0.0, 0.0, 0.0), (0.0, 1e-6, 0.0), (0.0, 0.0, 0.0))

    def hop(v: float, speed: float, push: float = 3.0) -> jp.HopMeasurement:
        return jp.HopMeasurement(v, 0.0, speed, 0.1, 3.0, 0.0, 40, 1.0, fit_cov=cov,
                                 push_stroke=push)

    # measured speed affine in the planned one, 0.5 + 0.02 v: the secant finds v = 25
    # for a speed of 1.0, where scaling the last hop (v = 30, speed 1.1) gives 27.3
    a, b = hop(40.0, 1.3), hop(30.0, 1.1)
    prop = 30.0 / 1.1
    assert jp.planned_speed([a, b], 1.0, affine=True) == pytest.approx(25.0)
    assert jp.planned_speed([a, b], 1.0) == pytest.approx(prop)  # a model not contradicted
    assert jp.planned_speed([b], 1.0, affine=True) == pytest.approx(prop)
    # another push, planned speeds too close, speeds within 5 sigma, or a slope far from
    # the last hop's speed per planned speed: scaled through the last hop
    for other in (hop(40.0, 1.3, 4.0), hop(30.3, 1.2), hop(40.0, 1.1005), hop(31.0, 1.106)):
        assert jp.planned_speed([other, b], 1.0, affine=True) == pytest.approx(prop), other
    # a hop timed by the contact flag has no parabola: scaled through the last hop
    timed = replace(a, fit_cov=())
    assert jp.planned_speed([timed, b], 1.0, affine=True) == pytest.approx(prop)
    # a last hop whose speeds are not positive numbers is refused, not divided by
    for bad in (hop(30.0, 0.0), hop(30.0, math.nan), hop(0.0, 1.1), hop(math.inf, 1.1)):
        with pytest.raises(ArgumentError, match="finite and > 0"):
            jp.planned_speed([a, bad], 1.0, affine=True)


def test_landing_error_bar_of_a_failed_hop_fit_is_not_known() -> None:
    # a parabola whose covariance could not be computed (infinite) must not leave the
    # hop's part of the landing 1-sigma at zero
    th = math.radians(20.0)
    inf3 = ((math.inf,) * 3,) * 3
    hop = jp.HopMeasurement(30.0, 0.0, 2.2, 0.15, 3.27, 0.0, 40, 2.2, fit_cov=inf3)
    b = jp.landing_std(3.27, 0.15, 0.17, th, 0.1, axis_std=0.01, hop=hop)
    assert math.isinf(b["hop"]) and math.isinf(b["total"])
    assert math.isinf(jp.landing_std(3.27, 0.15, 0.17, th, 0.1, axis_std=0.01,
                                     hop=replace(hop, fit_cov=()))["total"])


def test_jump_refuses_bad_landing_tolerances_before_the_plant_moves() -> None:
    with MujocoJumper(render="projected") as plant:
        for kw in ({"aim_tolerance": 0.0}, {"aim_tolerance": math.nan},
                   {"max_aim_std": -0.1}, {"max_aim_std": math.inf}):
            with pytest.raises(ArgumentError):
                task.jump(plant, **kw)  # type: ignore[arg-type]
        assert plant._data.time == 0.0  # never reset nor stepped


def test_a_contradicted_model_hops_until_the_push_is_calibrated() -> None:
    # hidden configuration (1.62 m/s^2, gain 1.64, lag 0.16 s, 5.4 m): the identification
    # is contradicted (its halves disagree; the hop's g/d puts the distance 17x off), so
    # the push is shaped on a wrong actuator model and its speed is far from proportional
    # to the planned one (first correction x4.5). The hops go on until the correction is
    # within 2 % and the launch keeps the push they measured
    with MujocoJumper(distance=5.440591603295899, tau=0.16129347142086622, resolution=200,
                      gravity=1.62, gain=1.6441653785037889, render="projected",
                      quantization_offset=-0.07737160357521877, seed=0) as plant:
        res = task.evaluate_jump(task.jump(plant, oscillation_time=10.0, seed=0))
    assert res.model_mismatch and res.status == "landed", (res.status, res.message)
    assert len(res.hops) >= 3 and res.hops[0].correction > 1.0 + jp.FAR_CORRECTION
    assert abs(res.hops[-1].correction - 1.0) <= jp.SUSPECT_HOP_BAND
    assert res.launch["stroke"] == res.hops[-1].push_stroke
    assert abs(res.outcome.aim_error) <= 3.0 * res.launch["aim_std"]  # type: ignore[union-attr,arg-type]


def _hop(v_plan: float, speed: float) -> jp.HopMeasurement:
    cov = ((0.0, 0.0, 0.0), (0.0, 1e-6, 0.0), (0.0, 0.0, 0.0))
    return jp.HopMeasurement(v_plan, 0.0, speed, 0.1, 3.0, 0.0, 40, 1.0, fit_cov=cov,
                             push_stroke=2.0)


def test_hops_that_disagree_on_the_scaling_say_how_uncertain_the_landing_is() -> None:
    # a push shaped on a contradicted model: the speed answers the plan at 0.15 of
    # proportional (measured on the hidden configuration, 1.62 m/s^2, 5.4 m: planned
    # 175 -> 398 gave 0.304 -> 0.332 d/s against 0.69 needed). Scaled from the last hop
    # alone the launch landed 64 % short with a stated 1-sigma of 3.8 %; the secant of the
    # last two says proportional scaling is 3.9x off, which the landing's 1-sigma now
    # carries (and the launch is not made at the default max_aim_std)
    hops = [_hop(175.39, 0.3036), _hop(398.43, 0.3318)]
    assert jp.planned_speed(hops, 0.69, affine=True) == jp.planned_speed(hops, 0.69)
    spread = jp.scaling_spread(hops, 0.69, suspect=True)
    assert spread > 0.7
    assert jp.scaling_spread(hops, 0.69, suspect=False) == 0.0
    th = math.radians(20.0)
    sd = jp.landing_std(0.3, 0.02, 0.09, th, 0.0, axis_std=0.0, scaling_rel=spread)
    assert sd["scaling"] > 0.5 and sd["total"] > 0.5
    # proportional hops: no spread; a speed that fell as the plan rose: unknown
    assert jp.scaling_spread([_hop(30.0, 1.5), _hop(60.0, 3.0)], 2.0, suspect=True) < 1e-12
    assert jp.scaling_spread([_hop(30.0, 1.5), _hop(60.0, 1.2)], 2.0,
                             suspect=True) == math.inf


def test_a_launch_whose_landing_cannot_be_predicted_is_not_made() -> None:
    # foreign body 300047 at 100 px (1.54 m): two hops that converge (corrections 1.09,
    # 0.97) but whose parabolas are seen in so few coarse frames that the landing's
    # 1-sigma is 42 % of the distance (a whole distance before the identified g/d refined
    # the hop's). With max_aim_std=0.3 the task stays on the edge (status uncertain, a
    # zero command last); with max_aim_std=None it jumps
    kw: dict[str, Any] = dict(distance=1.5408626225292856, tau=0.1620290578474757,
                              resolution=100, gravity=10.764496128353363,
                              gain=1.7927314064445161, render="projected",
                              quantization_offset=-0.0987995046980309, seed=2,
                              **foreign_body(300047))
    with MujocoJumper(**kw) as plant:
        res = task.jump(plant, oscillation_time=15.0, seed=2, max_aim_std=0.3)
    assert res.status == "uncertain" and not res.launched, (res.status, res.message)
    assert res.launch["aim_std"] > 0.3 and "not launched" in res.message
    assert res.plan is None and res.u[-1] == 0.0
    assert any(f.kind == "landing_uncertain" for f in res.findings)
    with MujocoJumper(**kw) as plant:
        assert task.jump(plant, oscillation_time=15.0, seed=2, max_aim_std=None).launched


def test_a_preload_that_lifts_the_body_is_a_model_mismatch() -> None:
    # foreign body 400079 at 100 px (lag 0.19 s, gain 1.87): the weak oscillation left
    # g/b too large, and the pre-load at 0.98 of that weight floated the seated body 95 %
    # of its stroke up before the first hop. No push is planned on that model: the task
    # stops with status model_mismatch, says why, and ends with a zero command
    from evrctl.tasks.jump_phases.calibrate import PRELOAD_RISE_LIMIT, _is_lift

    with MujocoJumper(distance=2.5112710842903407, tau=0.18733318256338222, resolution=100,
                      gravity=13.570595171222745, gain=1.868591775879713, render="projected",
                      quantization_offset=-0.30191402580434257, seed=2,
                      **foreign_body(400079)) as plant:
        res = task.evaluate_jump(task.jump(plant, oscillation_time=10.0, seed=2))
    assert res.status == "model_mismatch", (res.status, res.message)
    assert "lifted the seated body" in res.message
    lifts = [f for f in res.findings if _is_lift(f)]
    assert len(lifts) == 1 and lifts[0].kind == "model_mismatch" and "pre-load" in lifts[0].message
    pct = float(lifts[0].message.split("(")[1].split(" %")[0])  # "... (95 % of the stroke)"
    assert pct > 100 * PRELOAD_RISE_LIMIT
    assert res.plan is None and res.u[-1] == 0.0


class _BlindFrom:
    """Plant proxy whose camera loses the line from plant time ``t_blind`` on."""

    def __init__(self, plant: MujocoJumper, t_blind: float) -> None:
        self._plant, self._t = plant, t_blind

    def __getattr__(self, name: str) -> Any:
        return getattr(self._plant, name)

    def _blind(self, obs: Observation) -> Observation:
        if obs.frame_time is not None and obs.frame_time >= self._t:
            return replace(obs, phi=None, features={}, lost="frame dropped")
        return obs

    def step(self, u: Any) -> Observation:
        return self._blind(self._plant.step(u))

    def step_many(self, u: Any, n: int) -> Observation:
        return self._blind(self._plant.step_many(u, n))


def test_findings_made_before_a_later_abort_reach_the_result() -> None:
    # foreign body 300066 at 100 px: the test hop contradicts the identification (a
    # model_mismatch finding). A camera that then goes blind during the tilt stops the
    # task (status lost); the finding made before is still in the result
    kw: dict[str, Any] = dict(distance=3.6541449474562264, tau=0.19997045424277976,
                              resolution=100, gravity=10.330574524110874,
                              gain=1.696311424463811, render="projected",
                              quantization_offset=0.445521065718931, seed=1,
                              **foreign_body(300066))
    with MujocoJumper(**kw) as plant:
        first = task.jump(plant, oscillation_time=6.0, seed=1)
    assert first.model_mismatch
    t_tilt = next(p.t_start for p in first.phases if p.name == "tilt")
    with MujocoJumper(**kw) as plant:
        res = task.jump(_BlindFrom(plant, t_tilt + 0.2), oscillation_time=6.0,  # type: ignore[arg-type]
                        seed=1)
    assert res.status == "lost" and not res.launched, (res.status, res.message)
    assert res.model_mismatch and res.u[-1] == 0.0
    assert [f.message for f in first.findings if f.kind == "model_mismatch"] == \
        [f.message for f in res.findings if f.kind == "model_mismatch"]


def test_the_extension_bump_sees_the_shift_where_the_static_reading_cannot() -> None:
    # line depth tan(theta/2) below the camera: the static reading does not move with l,
    # the readings along a known tilted extension do
    from evrctl.tasks.jump_phases import bump_shift, tilt_shift

    th = math.radians(20.0)
    s, c = math.sin(th), math.cos(th)
    p_b, l_true = math.tan(th / 2), 0.25
    tb = (p_b - l_true * (1 - c)) / (1 - l_true * s)
    _, sens = tilt_shift(p_b, math.tan(math.atan(tb) - th), th)
    assert sens > 1e3  # l is unobservable from the static reading
    E = np.linspace(0.0, 0.08, 40)
    T = (p_b - l_true * (1 - c) + E * c) / (1 - (l_true + E) * s)
    phi = np.tan(np.arctan(T) - th)
    l_hat, l_std = bump_shift(p_b, th, E, phi, 1e-4)
    # its 1-sigma (here mostly the 0.1 deg tilt accuracy) is finite and well below l
    assert abs(l_hat - l_true) < 1e-6 and l_std < 0.5 * l_true


# --------------------------------------------------------------- coarse images (100 px)
def _coarse_body(offset: float, seed: int) -> tuple[dict[str, Any], float]:
    # foreign body 300017 at 3 m and 100 px: a 0.37 m stroke is six pixel steps, and its
    # soft stop (0.03 s, damping ratio 0.37) bounces the body off its feet
    body = foreign_body(300017)
    q = 2.0 * math.tan(math.radians(body["fovy"]) / 2.0) / 100
    kw = dict(distance=3.0, resolution=100, render="projected", quantization_offset=offset,
              seed=seed, **body)
    return kw, q


def test_a_climb_that_dips_and_hops_at_its_stop_is_not_taken_for_the_top() -> None:
    # the climb's loop on the lift's scale dipped by two steps and climbed again: equal
    # medians read as the top at a third of the stroke. Then, at the stop, the body hopped
    # and the apex (8 steps for a stroke of 6) was the most frequent reading. Now the top
    # is where the body is held at its highest with its feet on the ground
    kw, q = _coarse_body(0.40190664157751577, 2)
    with MujocoJumper(**kw) as plant:
        res = task.jump(plant, oscillation_time=10.0, seed=2)
    assert res.stroke == pytest.approx(kw["stroke"] / 3.0, abs=1.01 * q), res.stroke
    assert res.u[-1] == 0.0


def test_on_a_coarse_image_the_oscillation_spans_four_pixel_steps() -> None:
    # the default amplitude (an eighth of the stroke) swung the line over 1.5 steps:
    # "not exciting" (relative 1-sigma 0.88). Raised to four steps (capped at a quarter
    # of the stroke) it measures the distance and the task lands
    from evrctl.tasks.jump_phases.identify import MIN_SWING_STEPS

    kw, q = _coarse_body(-0.33195829616724204, 0)
    with MujocoJumper(**kw) as plant:
        res = task.evaluate_jump(task.jump(plant, oscillation_time=10.0, seed=0))
    assert res.status == "landed", (res.status, res.message)
    A = res.rounds[0].amplitude
    assert A >= min(0.5 * MIN_SWING_STEPS * q, 0.25 * res.stroke) * 0.999
    assert A > res.stroke / 8.0 * 1.5
    assert res.outcome is not None and res.outcome.truth is not None
    assert abs(res.estimate.distance / res.outcome.truth["d_embodied"] - 1.0) < 0.03


def test_a_body_that_tips_over_in_the_tilted_extension_ends_the_task() -> None:
    # foreign body 300067 (short feet, a 0.57 m stroke, 1.16 m gap): the tilted replay of
    # the upright extension moved its centre of mass past its toes. Left to run, the
    # replay pushed the falling body onto the landing platform and the task went on (it
    # then reported "lost", or planned a launch on a body lying on the ground). The
    # replay now stops when the reading leaves the rigid prediction; the body still falls
    # (the tip starts below a pixel step), and the task ends there: status "fell"
    with MujocoJumper(distance=1.1590890245752654, tau=0.1382439733783688, resolution=100,
                      gravity=14.220631828251078, gain=1.834341269196477, render="projected",
                      quantization_offset=-0.30762480510330836, seed=1,
                      **foreign_body(300067)) as plant:
        res = task.jump(plant, oscillation_time=6.0, seed=1)
    assert res.status == "fell", (res.status, res.message)
    assert "tipped over its toes" in res.message and not res.launched
    assert res.plan is None and res.u[-1] == 0.0


def test_the_tip_guard_follows_a_rigid_tilted_extension() -> None:
    from evrctl.tasks.jump_phases.tilt import ExtensionBump, _tip_guard

    th = math.radians(20.0)
    off = np.linspace(0.0, 2.0, 121)
    h = 0.1 * np.sin(np.pi * off / 2.0) ** 2  # the upright rise (multiples of d)
    bump = ExtensionBump(((1.0, 10),), off, h, 0.1, 0.2)

    class _Rec:  # the guard reads the recent frames (their pixel lattice) and the plant
        def __init__(self) -> None:
            self.f_phi = list(np.round(np.linspace(0.0, 0.3, 300), 2))
            self.plant = None

    phi_t = -0.15
    guard = _tip_guard(bump, math.cos(th), th, phi_t, 1e-4, _Rec())  # type: ignore[arg-type]
    s, c = math.sin(th), math.cos(th)
    T0 = math.tan(math.atan(phi_t) + th)
    E = math.cos(th) * h
    rigid = np.tan(np.arctan((T0 + E * c) / (1.0 - E * s)) - th)
    assert all(guard(o, p) for o, p in zip(off, rigid, strict=True))
    # a body pitching forward reads lower: four pixel steps (0.01 each) below, three
    # frames in a row, is a tip; one such frame (noise) or two steps below is not
    assert guard(off[60], rigid[60] - 0.04) and guard(off[61], rigid[61])
    assert guard(off[60], rigid[60] - 0.02)
    assert guard(off[60], rigid[60] - 0.04) and guard(off[61], rigid[61] - 0.04)
    assert not guard(off[62], rigid[62] - 0.04)
    # a camera far above the ankle rises faster than the prediction: no tip
    assert guard(off[60], rigid[60] + 0.2 * E[60])


#: Hidden-configuration runs (our jumper; weak gravity, a large gain, a slow lag) whose
#: climb bounced off the top stop: vision read the apex of a hop off the feet as the top,
#: the stroke 14-45 % too long (0.14 d for 0.097), and the oscillation, the pre-load and
#: the pushes planned on it failed in turn (status model_mismatch, uncertain, lost, or a
#: landing 13-26 % off). The top is now read with the feet on the ground.
HOP_AT_THE_TOP = [
    (5.163220738266989, 0.18935491537443416, 1.62, 1.938242115405352, 0.07833591492627268, 0),
    (3.930615324063664, 0.17770452510866339, 1.62, 1.9048553879563888, 0.289154623705146, 1),
    (5.839630949623232, 0.15073531524826847, 1.62, 1.9905975200331723, -0.00342830620114698, 1),
    (4.596098864133701, 0.15079958647617858, 1.62, 1.756379361631039, 0.10284890524111634, 2),
    (5.009402893591539, 0.1961765079891735, 3.71, 1.6330651361461463, 0.07875850332350254, 1),
]


@pytest.mark.parametrize(("distance", "tau", "gravity", "gain", "offset", "seed"),
                         HOP_AT_THE_TOP)
def test_a_hop_off_the_feet_at_the_top_of_the_stroke_is_not_its_top(
        distance: float, tau: float, gravity: float, gain: float, offset: float,
        seed: int) -> None:
    with MujocoJumper(distance=distance, tau=tau, resolution=200, gravity=gravity, gain=gain,
                      render="projected", quantization_offset=offset, seed=seed) as plant:
        res = task.evaluate_jump(task.jump(plant, oscillation_time=10.0, seed=seed))
    step = 2.0 * math.tan(math.radians(90.0) / 2.0) / 200  # the default 90 deg field of view
    assert res.stroke is not None and res.stroke <= 0.5 / distance + step
    assert res.stroke >= 0.5 / distance - 2.5 * step
    assert res.status == "landed", (res.status, res.message)
    assert abs(res.outcome.aim_error) <= 0.02  # type: ignore[union-attr,arg-type]


def test_the_identified_gravity_refines_a_coarse_hop_and_not_a_sharp_one() -> None:
    from evrctl.tasks.jump_phases.calibrate import fuse_gravity

    th = math.radians(20.0)
    cov = ((1e-6, 0.0, 0.0), (0.0, 1e-4, 2e-3), (0.0, 2e-3, 0.09))  # g/d +- 0.3
    coarse = jp.HopMeasurement(30.0, 0.0, 2.0, 0.1, 3.6, 0.0, 20, 2.0, fit_cov=cov,
                               gravity_std=0.3, landing_time=1.2)
    f = fuse_gravity(coarse, 3.3, 0.003, 0.15, th, 0.0)
    assert f.gravity == pytest.approx(3.3, abs=0.002) and f.gravity_std < 0.011
    assert f.speed < coarse.speed  # correlated with the curvature: it moves with it
    s = 1.2
    assert f.landing_height == pytest.approx(f.push_height + f.speed * s - 0.5 * f.gravity * s * s)
    assert f.speed_needed == pytest.approx(jp.needed_speed(f.gravity, f.push_height,
                                                           f.landing_height, th)[0])
    sharp = replace(coarse, fit_cov=((1e-6, 0.0, 0.0), (0.0, 1e-6, 0.0), (0.0, 0.0, 1e-6)))
    g = fuse_gravity(sharp, 3.3, 0.05, 0.15, th, 0.0)  # a poor identification: no change
    assert g.gravity == pytest.approx(3.6, abs=1e-3)
    timed = replace(coarse, fit_cov=(), source="contact")  # no covariance: unchanged
    assert fuse_gravity(timed, 3.3, 0.003, 0.15, th, 0.0) is timed
