"""Jump a gap of unknown width: seat, lift, stroke, oscillate, identify, hop, tilt, launch, fly.

:func:`jump` runs the paper's uncalibrated jumping procedure (Results and Methods,
"Uncalibrated jumping") on **any** :class:`~evrctl.hardware.base.JumpingPlant`, as a
sequence of named phases (:mod:`evrctl.tasks.jump_phases`; each can be run or replaced
on its own). It reads only the frames (``obs.phi``, ``obs.frame_time``, ``obs.lost``),
its own commands (``obs.u_applied``), the contact flag and the plant's declared optional
capabilities; it never reads ``obs.truth``. Ground truth enters only afterwards,
through :func:`evaluate_jump`.

Procedure (all in the robot's own units: ``phi`` in multiples of the distance ``d`` to
the line, commands in the embodied unit of the leg actuator)

1. **Seat** (:func:`~evrctl.tasks.jump_phases.read_seat`): the seated reading.
2. **Lift** (:func:`~evrctl.tasks.jump_phases.lift`): the command rises exponentially;
   lift-off is decided from the dynamics (the reading accelerating with the command,
   not any change: a compliant seat rises first), giving the hover command and ``g/d``.
3. **Stroke** (:func:`~evrctl.tasks.jump_phases.find_stroke`): a PID in embodied units
   climbs until the top (vision, or the plant's leg position sensing when declared;
   the top of the visible range when the line leaves the image), then settles mid-way.
4. **Oscillate / identify** (:func:`~evrctl.tasks.jump_phases.measure`): 1 Hz at
   amplitude ``S / 8`` (at least four pixel steps peak to peak, up to ``S / 4``) for
   ``oscillation_time`` (planned for half the lift's ``g/d``
   so the legs never pull), identification of distance, gravity and lag with 1-sigma
   (:func:`~evrctl.identification.fit_impulse_response`), adaptive rounds while the
   distance's relative 1-sigma exceeds ``target_std``; rounds fitted on their own data
   that disagree, or an identification that fails its own structure check, are a
   ``model_mismatch`` finding and widen the 1-sigma. A stroke found by vision is then
   climbed again with the identified loop when the identification raised no finding
   (:func:`~evrctl.tasks.jump_phases.recheck_stroke`): the first climb ran on the lift's
   rough scale and can stall short of the stop.
5. **Calibrate** (:func:`~evrctl.tasks.jump_phases.calibrate`, the test hop): seated,
   the planned push executed vertically; the flight parabola measures the launch speed,
   push height, ``g/d`` and the landing posture. The identification is checked against
   the hop's ``g/d`` (``model_mismatch`` beyond both uncertainties: the hop's distance is
   used and the 1-sigma covers both).
6. **Tilt** (:func:`~evrctl.tasks.jump_phases.tilt`): minimum-jerk to the launch angle,
   seated; the camera's displacement by the tilt is measured by vision (or declared).
7. **Launch / flight** (:func:`~evrctl.tasks.jump_phases.launch`,
   :func:`~evrctl.tasks.jump_phases.fly`): the push planned by
   :func:`~evrctl.synthesis.plan_jump` on the identified lag, scaled by the hop, in open
   loop; legs off, then held at their stop in flight.

Every wait and search is bounded from what was already measured with an absolute cap
(:data:`~evrctl.tasks.jump_phases.control.MAX_WAIT`); the task ends, whatever happens,
with a zero command and the legs off (:meth:`Recorder.safe_stop
<evrctl.tasks.jump_phases.driver.Recorder.safe_stop>`, retried and logged), and returns a
:class:`JumpResult` with a documented ``status`` -- never a traceback (``KeyboardInterrupt``:
status ``"interrupted"`` with the partial result).

Command line and JSON schema
----------------------------
``evrctl jump`` (:mod:`evrctl.cli.jump`) runs this task on
:class:`~evrctl.hardware.MujocoJumper` or on a plant you supply, and reports
:meth:`JumpResult.to_dict` (schema ``"evrctl.jump/1"``, stable keys; the command's
``--json`` report states its relative figures in percent):

* ``status``, ``message``, ``stroke`` (multiples of ``d``), ``stroke_method``;
* ``lift``: ``hover g_over_d distance t_lift`` (first, rough scale);
* ``estimates``: ``distance``, ``gravity``, ``tau`` each ``{"value", "std"}`` (1-sigma,
  embodied units, after the checks), ``fit_percent``, ``model``; ``identified_distance``
  (before the checks);
* ``rounds``: adaptive-excitation rounds;
  ``test_hops``: :class:`~evrctl.tasks.jump_phases.HopMeasurement` fields;
  ``tilt``: :class:`~evrctl.tasks.jump_phases.TiltMeasurement` fields;
* ``findings``: ``[{"kind", "message"}]``; ``model_mismatch`` (bool);
* ``plan``: ``angle`` (rad), ``v_launch``, ``v_launch_identified``, ``stroke``, ``bias``,
  ``flight_time``, ``duration``, ``peak_u``, ``solver``;
* ``outcome``: ``landed``, ``success``, ``landing.position`` (m, camera at first foot
  contact), ``landing.aim_error`` (fraction of the distance, + = long),
  ``landing.surface``, ``distance``, ``truth``, ``errors``; ``success`` repeated at top
  level; ``evaluation`` (a line; "no ground truth ..." without truth);
* ``phases``: ``[{"name", "t_start", "t_end"}]``; ``timing``: ``sim_time wall_time``;
  ``stop_log``.

Examples
--------
>>> from evrctl.hardware import MujocoJumper
>>> from evrctl.tasks.jump import evaluate_jump, jump
>>> with MujocoJumper(render="projected", seed=0) as plant:   # doctest: +SKIP
...     res = evaluate_jump(jump(plant, seed=0))
>>> res.status, abs(res.outcome.aim_error) < 0.03             # doctest: +SKIP
('landed', True)
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from evrctl._results import ResultDisplay
from evrctl.exceptions import (
    ArgumentError,
    ArgumentTypeError,
    EstimationError,
    EvrError,
    ExcitationError,
    InfeasibleJump,
    PlantError,
)
from evrctl.hardware.base import JumpingPlant, Observation
from evrctl.tasks._common import check_positive
from evrctl.tasks.jump_phases import (
    HOLD_FRACTION,
    Abort,
    AdaptiveRound,
    Calibration,
    Finding,
    HopMeasurement,
    LaunchPlanner,
    LiftEstimate,
    Progress,
    Recorder,
    StrokeMeasurement,
    TiltMeasurement,
    Tracker,
    bandwidth,
    calibrate,
    descend,
    find_stroke,
    fly,
    landing_std,
    launch,
    lift,
    measure,
    needed_speed,
    planned_speed,
    read_seat,
    recheck_stroke,
    scaling_spread,
    tilt,
)

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from evrctl.identification.impulse import ImpulseEstimate
    from evrctl.synthesis.jump import JumpPlan

__all__ = [
    "JumpOutcome",
    "JumpPhase",
    "JumpResult",
    "evaluate_jump",
    "jump",
]

FloatArray = NDArray[np.float64]
SCHEMA = "evrctl.jump/1"


# ------------------------------------------------------------------------- results
@dataclass(frozen=True)
class JumpPhase:
    """One phase of the timeline (plant clock, s).

    Examples
    --------
    >>> JumpPhase("lift", 0.0, 2.5).duration
    2.5
    """

    name: str
    t_start: float
    t_end: float

    @property
    def duration(self) -> float:
        """Length of the phase (s)."""
        return self.t_end - self.t_start


@dataclass(frozen=True, repr=False)
class JumpOutcome(ResultDisplay):
    """Evaluation against ground truth, filled by :func:`evaluate_jump` after the run.

    Attributes
    ----------
    landed : bool
        A flight from the start platform ended (first contact after take-off).
    success : bool
        First contact on the landing platform's top face.
    landing_position : tuple of float or None
        Body (camera) position at first foot contact (m).
    aim_error : float or None
        ``(landing x - line x) / distance`` (positive: overshoot).
    landing_surface : str or None
    distance : float
        True distance (m).
    truth : dict
        True embodied distance, gravity, lag and gain (``d_embodied``, ``g_embodied``,
        ``tau``, ``b``), for the estimate errors.
    errors : dict
        Relative errors of the estimates (``distance``, ``gravity``, ``tau``).

    Examples
    --------
    >>> o = JumpOutcome(True, True, (3.01, 0.0, 4.5), 0.0033, "landing platform", 3.0,
    ...                 {}, {})
    >>> o.to_dict()["landing"]["aim_error"]
    0.0033
    """

    _repr_brief = ("success", "aim_error", "landing_surface")

    landed: bool
    success: bool
    landing_position: tuple[float, float, float] | None
    aim_error: float | None
    landing_surface: str | None
    distance: float
    truth: dict[str, float]
    errors: dict[str, float]

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dictionary (``landing.position``, ``landing.aim_error``, ``success``)."""
        return {
            "landed": self.landed,
            "success": self.success,
            "landing": {
                "position": None if self.landing_position is None
                else [float(v) for v in self.landing_position],
                "aim_error": self.aim_error,
                "surface": self.landing_surface,
            },
            "distance": self.distance,
            "truth": dict(self.truth),
            "errors": dict(self.errors),
        }


def _f(x: Any) -> float | None:
    if x is None:
        return None
    v = float(x)
    return v if math.isfinite(v) else None


@dataclass(frozen=True, eq=False, repr=False)
class JumpResult(ResultDisplay):
    """Everything :func:`jump` did, measured and planned (and, once evaluated, the outcome).

    Attributes
    ----------
    status : str
        ``"jumped"`` (launched; :func:`evaluate_jump` turns it into ``"landed"`` or
        ``"missed"``), or why the task stopped safely: ``"lost"``, ``"no lift"``,
        ``"no top"``, ``"not exciting"``, ``"identification failed"``, ``"fell"`` (the
        body is no longer on its feet: it tipped over its toes during the tilted
        extension, or came to rest below its seat after a test hop; nothing more is
        tried),
        ``"model_mismatch"`` (the seated body floated off its seat under a pre-load below
        the identified weight before the first test hop: no push is planned on that
        model), ``"uncertain"`` (the predicted landing's 1-sigma exceeds ``max_aim_std``
        of :func:`jump`: the launch is planned but not made), ``"infeasible"``,
        ``"plant error"``, ``"error"`` (an unexpected failure:
        its type and message), or
        ``"interrupted"`` (``KeyboardInterrupt``: the partial result, the legs off).
        Whatever the status, the plant received a zero command and the legs were
        switched off last (:attr:`stop_log` records any failure of that sequence).
    message : str
        Human-readable explanation.
    phases : tuple of JumpPhase
        Timeline.
    t, phi : ndarray
        Frame times and readings (NaN where lost), relative to nothing (raw ``phi``).
    t_u, u : ndarray
        Every command as applied (one per plant step, held for ``dt``).
    phi_bottom, stroke : float or None
        Seated reading and the stroke (multiples of ``d``).
    lift : LiftEstimate or None
        Hover command, ``g/d`` and the first embodied distance from the lift.
    estimate : ImpulseEstimate or None
        The identification (embodied distance, gravity, lag with 1-sigma in ``.std``).
    rounds : tuple of AdaptiveRound
        The adaptive-excitation rounds.
    hops : tuple of HopMeasurement
        Test hops.
    plan : JumpPlan or None
        The launch plan executed (above the bias).
    findings : tuple of Finding
        What the task measured that contradicts its model or limits its result
        (``model_mismatch``: rounds, the window's halves or the test hop disagree beyond
        their 1-sigma -- the estimate's 1-sigma is then widened to cover it;
        ``beyond_range``: the gap is far outside what the oscillation can measure;
        ``tilt_unobserved``: vision could not measure the tilt's camera displacement;
        ``hop_unobserved``: the line left the image during the test hop, so the launch
        uses the earlier hops, a hop timed by the contact flag, or the identification
        alone, as the finding says; ``landing_uncertain``: the predicted landing's
        2-sigma exceeds the ``aim_tolerance`` of :func:`jump`).
    tilt : TiltMeasurement or None
        The camera's displacement by the launch tilt.
    stroke_method : str or None
        How the top of the stroke was found (``"vision"``, ``"legs"``, ``"visible
        range"``).
    identified_distance : float or None
        The identification's distance before the checks (the estimate may be the
        checked one).
    stop_log : tuple of str
        Failures of the safe-stop sequence (zero command, legs off), each retried.
    launch : dict
        Angle (rad), planned launch speed and stroke (embodied), bias, predicted flight
        time (s), the launch speed from the identification alone, and the predicted
        landing's 1-sigma as a fraction of the distance, ``aim_std`` (infinite when the
        tilt's shift is not known), with its parts ``aim_std_tilt``, ``aim_std_hop``
        (or ``aim_std_gravity`` and ``aim_std_speed`` without a hop seen by vision),
        ``aim_std_direction``, ``aim_std_push`` (and ``aim_std_scaling`` for a push
        planned on the secant of two hops)
        (:func:`~evrctl.tasks.jump_phases.landing_std`).
    outcome : JumpOutcome or None
        Ground-truth evaluation (only after :func:`evaluate_jump`).
    wall_time : float
        Wall-clock duration of the task (s).
    """

    status: str
    message: str
    phases: tuple[JumpPhase, ...]
    t: FloatArray
    phi: FloatArray
    t_u: FloatArray
    u: FloatArray
    phi_bottom: float | None = None
    stroke: float | None = None
    lift: LiftEstimate | None = None
    estimate: ImpulseEstimate | None = None
    rounds: tuple[AdaptiveRound, ...] = ()
    hops: tuple[HopMeasurement, ...] = ()
    plan: JumpPlan | None = None
    launch: dict[str, float] = field(default_factory=dict)
    outcome: JumpOutcome | None = None
    wall_time: float = 0.0
    final_observation: Observation | None = field(default=None, repr=False)
    findings: tuple[Finding, ...] = ()
    tilt: TiltMeasurement | None = None
    stroke_method: str | None = None
    identified_distance: float | None = None
    stop_log: tuple[str, ...] = ()
    evaluation: str | None = None

    _repr_fields = ("status", "message", "outcome", "estimate", "plan", "findings", "t", "u",
                    "wall_time")

    @property
    def model_mismatch(self) -> bool:
        """Whether a ``model_mismatch`` finding was made."""
        return any(f.kind == "model_mismatch" for f in self.findings)

    @property
    def launched(self) -> bool:
        """Whether the launch push was executed."""
        return self.status in ("jumped", "landed", "missed")

    @property
    def sim_time(self) -> float:
        """Plant time used (s)."""
        return float(self.phases[-1].t_end) if self.phases else 0.0

    def phase(self, name: str) -> JumpPhase | None:
        """The first phase called ``name``, if any."""
        for p in self.phases:
            if p.name == name:
                return p
        return None

    # ------------------------------------------------------------------ reports
    def summary(self) -> str:
        """Text report: estimates with 1-sigma, the plan, the hop and the outcome."""
        lines = [f"JumpResult: {self.status} -- {self.message}"]
        est = self.estimate
        if est is not None:
            sd = est.std
            lines.append(f"  distance (embodied)   {est.distance:10.4f} +- {sd.distance:.4f}")
            lines.append(f"  gravity g_b (embodied){est.g_over_b:10.4f} +- {sd.g_over_b:.4f}")
            if est.tau is not None:
                lines.append(f"  lag tau (s)           {est.tau:10.4f} +- {sd.tau or 0.0:.4f}")
        if self.stroke is not None:
            lines.append(f"  stroke (d)            {self.stroke:10.4f}")
        for r in self.rounds:
            lines.append(f"  round {r.index}: {r.t_end - r.t_start:5.2f} s at "
                         f"{r.frequency:.2f} Hz, amplitude {r.amplitude:.4f} d, rel. std "
                         f"{100 * r.relative_std:.2f} %")
        for h in self.hops:
            lines.append(f"  test hop: v'={h.speed:.4f} d/s (planned {h.v_plan:.3f}), g/d="
                         f"{h.gravity:.4f}, speed needed {h.speed_needed:.4f} d/s, "
                         f"correction x{h.correction:.4f}")
        if self.tilt is not None:
            lines.append(f"  tilt: camera {100 * self.tilt.forward:.2f} % of d forward "
                         f"({self.tilt.source})")
            if self.tilt.note:
                lines.append(f"  tilt note: {self.tilt.note}")
        for f in self.findings:
            lines.append(f"  finding: {f}")
        if self.launch:
            lv = self.launch
            lines.append(f"  launch: {math.degrees(lv['angle']):.1f} deg, v_launch "
                         f"{lv['v_launch']:.4f} (embodied), stroke {lv['stroke']:.4f}, bias "
                         f"{lv['bias']:.4f}, flight {lv['flight_time']:.3f} s")
            if "aim_std" in lv:
                parts = {k[8:]: v for k, v in lv.items() if k.startswith("aim_std_")}
                big = max(parts, key=lambda k: parts[k]) if parts else ""
                lines.append(f"  predicted landing: on the line +- {100 * lv['aim_std']:.2f} % "
                             f"of d (1-sigma; largest part: {big})")
        o = self.outcome
        if o is not None:
            if o.landing_position is not None:
                lines.append(f"  landing: x={o.landing_position[0]:.4f} m on {o.landing_surface}"
                             f", aim error {100 * (o.aim_error or 0.0):+.2f} % of "
                             f"{o.distance:g} m ({'success' if o.success else 'failure'})")
            else:
                lines.append("  landing: none recorded")
            for k, v in o.errors.items():
                lines.append(f"  error of {k:<8s} {100 * v:+.3f} %")
        if self.evaluation:
            lines.append(f"  evaluation: {self.evaluation}")
        for s in self.stop_log:
            lines.append(f"  safe stop: {s}")
        lines.append(f"  sim time {self.sim_time:.2f} s, wall time {self.wall_time:.2f} s")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dictionary (estimates with 1-sigma, plan, outcome, timeline)."""
        est = self.estimate
        estimates: dict[str, Any] | None = None
        if est is not None:
            estimates = {
                "distance": {"value": _f(est.distance), "std": _f(est.std.distance)},
                "gravity": {"value": _f(est.g_over_b), "std": _f(est.std.g_over_b)},
                "tau": {"value": _f(est.tau), "std": _f(est.std.tau)},
                "fit_percent": _f(est.fit_percent),
                "model": est.model,
            }
        plan = None
        if self.plan is not None:
            plan = {**{k: _f(v) for k, v in self.launch.items()},
                    "duration": self.plan.duration, "peak_u": float(np.max(self.plan.u)),
                    "solver": self.plan.solver}
        return {
            "schema": SCHEMA,
            "status": self.status,
            "message": self.message,
            "stroke": _f(self.stroke),
            "lift": None if self.lift is None else {
                "hover": self.lift.hover, "g_over_d": self.lift.kappa,
                "distance": self.lift.distance, "t_lift": self.lift.t_lift},
            "estimates": estimates,
            "rounds": [r.to_dict() for r in self.rounds],
            "test_hops": [h.to_dict() for h in self.hops],
            "plan": plan,
            "outcome": None if self.outcome is None else self.outcome.to_dict(),
            "success": None if self.outcome is None else self.outcome.success,
            "phases": [{"name": p.name, "t_start": p.t_start, "t_end": p.t_end}
                       for p in self.phases],
            "findings": [{"kind": f.kind, "message": f.message} for f in self.findings],
            "model_mismatch": self.model_mismatch,
            "tilt": None if self.tilt is None else self.tilt.to_dict(),
            "stroke_method": self.stroke_method,
            "identified_distance": _f(self.identified_distance),
            "evaluation": self.evaluation,
            "stop_log": list(self.stop_log),
            "timing": {"sim_time": self.sim_time, "wall_time": self.wall_time},
        }

    def plot(self) -> Figure:
        """Phases, ``phi`` and ``u`` against time, the estimate, the plan and the landing
        (:func:`evrctl.plotting.plot_jump`)."""
        from evrctl.plotting import plot_jump

        fig: Figure = plot_jump(self)
        return fig


# ---------------------------------------------------------------------------- task
@dataclass(frozen=True)
class _Options:
    theta: float
    T_osc: float
    f_osc: float
    amp: float
    T_push: float
    tgt: float
    max_rounds: int
    test_hop: bool
    model: str
    u0: float
    dbl: float
    v_c: float
    umax: float | None
    tilt_time: float
    aim_tol: float = 0.03
    max_aim_std: float | None = 0.5


@dataclass
class _State:
    """What the phases measured so far (the partial result if one of them stops)."""

    seat_phi: float | None = None
    lift: LiftEstimate | None = None
    stroke: StrokeMeasurement | None = None
    estimate: ImpulseEstimate | None = None
    identified: float | None = None
    rounds: tuple[AdaptiveRound, ...] = ()
    hops: tuple[HopMeasurement, ...] = ()
    tilt: TiltMeasurement | None = None
    plan: JumpPlan | None = None
    launch: dict[str, float] = field(default_factory=dict)
    findings: list[Finding] = field(default_factory=list)
    message: str = "launched"


def _as_progress(progress: bool | Progress | None) -> tuple[Progress | None, Callable[[], None]]:
    """``progress=True``: a bar on stderr; a callable is called as is.

    Returns the callable the recorder reports to and the function that ends the report
    (completes the bar at 100 % and releases the terminal line; nothing for a callable).
    """
    if progress is None or progress is False:
        return None, lambda: None
    if progress is True:
        from evrctl.tasks._common import progress_bar

        bar = progress_bar(True, 30.0, "jump")

        def show(t: float, name: str) -> None:
            bar.set_description(name, refresh=False)
            if t > bar.total:
                bar.total = round(t + 5.0, 1)
            bar.update(round(t, 1) - bar.n)

        return show, bar.close
    if callable(progress):
        return progress, lambda: None
    raise ArgumentTypeError("progress", f"progress must be a bool or a callable(t, phase), "
                            f"got {type(progress).__name__}")


def _procedure(rec: Recorder, o: _Options, st: _State, *, seed: int | None,
               reset: bool) -> None:
    """The phases in order; each result is kept in ``st`` as soon as it is measured."""
    if reset:
        rec.reset(seed)
    else:
        rec.to_frame(0.0)
    rec.set_tilt(0.0)
    rec.set_legs(True)
    rec.begin("seat")
    seat_r = read_seat(rec)
    st.seat_phi = seat_r.phi_bottom
    st.lift = lf = lift(rec, seat_r, u_start=o.u0, doubling=o.dbl, rise=0.06)
    ctl = Tracker(lf.distance, lf.hover, omega=bandwidth(lf.kappa, 0.15, 0.35), tau=0.1,
                  frame_period=rec.frame_period())
    st.stroke = stroke = find_stroke(rec, ctl, seat_r, lf, climb_speed=o.v_c)
    ident = measure(rec, ctl, stroke, lf, duration=o.T_osc, frequency=o.f_osc,
                    amplitude=o.amp, target_std=o.tgt, max_rounds=o.max_rounds,
                    model=o.model)
    st.identified = float(ident.estimate.distance)
    st.estimate, st.rounds = ident.estimate, ident.rounds
    st.findings.extend(ident.findings)
    est = ident.estimate
    d_e, g_e = float(est.distance), float(est.g_over_b)
    tau_e = float(est.tau) if est.tau is not None else 0.1
    if not ident.findings:  # a scale the loop can trust
        ctl.retune(d_e, g_e, tau_e, ctl.omega)
        st.stroke = stroke = recheck_stroke(rec, ctl, stroke, climb_speed=o.v_c)
    descend(rec, ctl, est, stroke, speed=o.v_c, pre_load=0.98)
    settle = max(0.6, 5.0 * tau_e)
    planner = LaunchPlanner(est, 0.9 * stroke.stroke * d_e, o.T_push, rec.dt, o.umax)
    err = getattr(rec.plant, "measurement_error", None)
    suspect = any(f.kind == "model_mismatch" for f in ident.findings)
    cal = calibrate(rec, planner, stroke, theta=o.theta, settle=settle, axis_height=0.0,
                    enabled=o.test_hop, quantization=err if err is not None else ident.quantum,
                    combine=not suspect, suspect=suspect)
    st.hops = cal.hops
    st.estimate = est = cal.estimate
    st.findings.extend(cal.findings)
    st.launch = {"angle": o.theta, "v_launch": cal.v_plan, "v_launch_identified": cal.v_identified,
                 "stroke": planner.stroke_e, "bias": math.cos(o.theta) * g_e,
                 "flight_time": math.nan}
    bias = math.cos(o.theta) * g_e
    res_rms = float(np.sqrt(np.mean(np.square(est.residuals[0][est.loss_mask]))))
    tilt_m, f = tilt(rec, stroke, bias, theta=o.theta, duration=o.tilt_time, settle=settle,
                     reading_std=res_rms, ctl=ctl, hover=g_e, kappa=cal.kappa)
    st.tilt = tilt_m
    if f is not None:
        st.findings.append(f)
    v_need, tf = needed_speed(cal.kappa, cal.push, cal.e_land, o.theta, tilt_m.axis_height)
    scaling = 0.0
    if cal.hops:  # the hops measured the speed the plan gives
        v_plan = planned_speed(cal.hops, v_need, affine=cal.suspect)
        scaling = scaling_spread(cal.hops, v_need, suspect=cal.suspect)
    else:
        v_plan = v_need * d_e
    plan = planner.plan(v_plan, bias)
    st.launch.update({"v_launch": v_plan, "flight_time": tf})
    sd = _predict_landing(st, cal, tilt_m, o, rec.dt, scaling)
    if o.max_aim_std is not None and not sd <= o.max_aim_std:
        raise Abort("uncertain", f"the predicted landing's 1-sigma is {100 * sd:.3g} % of the "
                    f"distance (more than max_aim_std {100 * o.max_aim_std:g} %): not launched")
    st.plan = plan
    launch(rec, plan, bias, HOLD_FRACTION * g_e)
    fly(rec, tf, HOLD_FRACTION * g_e)
    st.message = (f"launched at {math.degrees(o.theta):.0f} deg with v = {v_plan:.4g} "
                  f"(embodied); predicted flight {tf:.3f} s")


def _predict_landing(st: _State, cal: Calibration, tilt_m: TiltMeasurement, o: _Options,
                     dt: float, scaling: float) -> float:
    """The planned launch's landing 1-sigma (returned) and its parts into ``st.launch``;
    a ``landing_uncertain`` finding when its 2-sigma exceeds the aim tolerance."""
    suspect = cal.suspect or any(f.kind == "model_mismatch" for f in st.findings)
    budget = _landing_budget(cal, tilt_m, o.theta, dt, suspect, scaling)
    st.launch.update({f"aim_std_{k}" if k != "total" else "aim_std": v
                      for k, v in budget.items()})
    sd = budget["total"]
    if not sd <= 0.5 * o.aim_tol:  # NaN or infinite: not known either
        big = max((k for k in budget if k != "total"), key=lambda k: budget[k], default="")
        st.findings.append(Finding(
            "landing_uncertain", f"the predicted landing's 1-sigma is {100 * sd:.2f} % of the "
            f"distance (largest part: {big}): its 2-sigma exceeds the aim tolerance "
            f"{100 * o.aim_tol:g} %"))
    return sd


def _landing_budget(cal: Calibration, tilt_m: TiltMeasurement, theta: float,
                    dt: float, suspect: bool, scaling: float = 0.0) -> dict[str, float]:
    """The planned launch's landing 1-sigma (fraction of ``d``) by part
    (:func:`~evrctl.tasks.jump_phases.landing_std`) from what the phases measured.

    The last hop seen by vision gives ``g/d``, the push and the speed together (its
    parabola's covariance); a hop timed by the contact flag gives its speed from the
    identified ``g/d`` (the two errors move together, plus the flight time's step
    ``dt``); without a hop both rest on the identification's distance and gravity.
    ``suspect``: the push was shaped on a contradicted model; ``scaling``: the relative
    difference of the two ways to scale a suspect push's hops.
    """
    est = cal.estimate
    d, g = float(est.distance), float(est.g_over_b)
    d_rel, g_rel = float(est.std.distance) / d, float(est.std.g_over_b) / g
    id_kappa = math.hypot(d_rel, g_rel)
    h = cal.hops[-1] if cal.hops else None
    kw: dict[str, Any]
    if h is not None and h.source == "vision":
        kw = {"hop": h}
    elif h is not None:
        t_f = h.landing_time
        kw = {"kappa_rel": id_kappa, "speed_with_kappa": True,
              "speed_rel": dt / t_f if t_f > 0 else math.inf}
    else:
        kw = {"kappa_rel": id_kappa, "speed_rel": d_rel}
    try:
        return landing_std(cal.kappa, cal.push, cal.e_land, theta, tilt_m.axis_height,
                           axis_std=tilt_m.axis_height_std, suspect=suspect,
                           scaling_rel=scaling, **kw)
    except Abort:
        return {"total": math.nan}


def jump(
    plant: JumpingPlant,
    *,
    angle: float = 20.0,
    oscillation_time: float = 10.0,
    frequency: float = 1.0,
    amplitude: float = 0.125,
    push_duration: float = 0.25,
    target_std: float = 0.02,
    max_rounds: int = 3,
    test_hop: bool = True,
    model: str = "first_order",
    u_start: float = 2.0,
    ramp_doubling: float = 0.5,
    climb_speed: float = 0.12,
    max_dropout: float = 0.15,
    u_max: float | None = None,
    tilt_time: float = 2.0,
    aim_tolerance: float = 0.03,
    max_aim_std: float | None = 0.5,
    seed: int | None = None,
    reset: bool = True,
    progress: bool | Progress | None = None,
) -> JumpResult:
    """Jump the gap in front of ``plant`` without knowing its size, mass, strength or gravity.

    See the module docstring for the procedure and :mod:`evrctl.tasks.jump_phases` for
    the phases.

    Parameters
    ----------
    plant : JumpingPlant
        Any jumping plant (simulated or real); only frames, own commands, the contact
        flag and declared capabilities are read.
    angle : float, default 20
        Launch angle from the vertical (degrees; the ankle tilt).
    oscillation_time : float, default 10
        Duration ``T`` of the measurement oscillation (s), the paper's sweep variable.
    frequency : float, default 1
        Oscillation frequency (Hz); lowered automatically when the demanded downward
        acceleration would exceed half of gravity (weak gravity).
    amplitude : float, default 1/8
        Oscillation amplitude as a fraction of the measured (usable) stroke; raised, up
        to 1/4, on a coarse image so that the swing spans four pixel steps
        (``MIN_SWING_STEPS`` of ``evrctl.tasks.jump_phases.identify``).
    push_duration : float, default 0.25
        Launch push duration (s).
    target_std : float, default 0.02
        Relative 1-sigma of the embodied distance to reach before committing.
    max_rounds : int, default 3
        Oscillation rounds at most (adaptive excitation).
    test_hop : bool, default True
        Calibrate the launch with a vertical test hop.
    model : {"first_order", "basis"}
        Actuator model for :func:`~evrctl.identification.fit_impulse_response`.
    u_start : float, default 2
        First command of the lift ramp (plant units, well below the hover command).
    ramp_doubling : float, default 0.5
        Doubling time of the lift ramp (s).
    climb_speed : float, default 0.12
        Speed of the stroke search (multiples of ``d`` per s).
    max_dropout : float, default 0.15
        Longest tolerated gap without a usable frame in closed-loop phases (s).
    u_max : float, optional
        Largest leg command (plant units); the plan respects it.
    tilt_time : float, default 2
        Duration of the minimum-jerk tilt (s).
    aim_tolerance : float, default 0.03
        Landing tolerance (fraction of the distance): when the predicted landing's
        2-sigma (``launch["aim_std"]``) exceeds it, the result has a
        ``landing_uncertain`` finding (the jump is still made).
    max_aim_std : float or None, default 0.5
        Largest predicted landing 1-sigma (fraction of the distance) the task launches
        with; beyond it the task stops with status ``"uncertain"`` (the robot does not
        jump a gap it cannot place itself across). ``None``: always launch.
    seed : int, optional
        Passed to ``plant.reset``.
    reset : bool, default True
        Reset the plant first.
    progress : bool or callable, optional
        ``True``: a progress bar on stderr; a callable ``progress(t_plant, phase)`` is
        called at phase changes and about every 0.25 s of plant time.

    Returns
    -------
    JumpResult
        ``status == "jumped"`` after a launch; call :func:`evaluate_jump` for the outcome.

    Raises
    ------
    ArgumentError, ArgumentTypeError
        Invalid arguments (checked before the plant moves). Nothing else: every failure
        during the run is a status of the result.
    """
    theta = math.radians(check_positive("angle", angle))
    if not theta < math.pi / 2:
        raise ArgumentError("angle", None, f"angle must be < 90 degrees, got {angle}")
    amp = check_positive("amplitude", amplitude)
    if amp > 0.25:
        raise ArgumentError("amplitude", None, f"amplitude must be <= 1/4 of the stroke, got "
                            f"{amplitude}")
    if isinstance(max_rounds, bool) or not isinstance(max_rounds, (int, np.integer)):
        raise ArgumentTypeError("max_rounds", f"max_rounds must be an int, got "
                                f"{type(max_rounds).__name__}")
    if int(max_rounds) < 1:
        raise ArgumentError("max_rounds", None, f"max_rounds must be >= 1, got {max_rounds}")
    if model not in ("first_order", "basis"):
        raise ArgumentError("model", None, f"model must be 'first_order' or 'basis', got "
                            f"{model!r}")
    o = _Options(theta=theta, T_osc=check_positive("oscillation_time", oscillation_time),
                 f_osc=check_positive("frequency", frequency), amp=amp,
                 T_push=check_positive("push_duration", push_duration),
                 tgt=check_positive("target_std", target_std), max_rounds=int(max_rounds),
                 test_hop=bool(test_hop), model=model, u0=check_positive("u_start", u_start),
                 dbl=check_positive("ramp_doubling", ramp_doubling),
                 v_c=check_positive("climb_speed", climb_speed),
                 umax=None if u_max is None else check_positive("u_max", u_max),
                 tilt_time=check_positive("tilt_time", tilt_time),
                 aim_tol=check_positive("aim_tolerance", aim_tolerance),
                 max_aim_std=None if max_aim_std is None
                 else check_positive("max_aim_std", max_aim_std))
    drop = check_positive("max_dropout", max_dropout)
    prog, end_progress = _as_progress(progress)
    wall0 = time.perf_counter()
    rec = Recorder(plant, drop, prog)
    st = _State()
    try:
        status, message = _run_safely(rec, o, st, seed=seed, reset=reset)
        rec.end()
    finally:
        end_progress()
    t_u, u = rec.commands()
    t, phi = rec.frames()
    return JumpResult(
        status=status, message=message,
        phases=tuple(JumpPhase(n, a, b if math.isfinite(b) else rec.t) for n, a, b in rec.phases),
        t=t, phi=phi, t_u=t_u, u=u, phi_bottom=st.seat_phi,
        stroke=None if st.stroke is None else st.stroke.stroke, lift=st.lift,
        estimate=st.estimate, rounds=st.rounds, hops=st.hops, plan=st.plan,
        launch=st.launch, wall_time=time.perf_counter() - wall0,
        final_observation=rec.last_obs, findings=tuple(st.findings), tilt=st.tilt,
        stroke_method=None if st.stroke is None else st.stroke.method,
        identified_distance=st.identified, stop_log=tuple(rec.stop_log),
    )


_STATUS: tuple[tuple[type[BaseException], str, str], ...] = (
    (InfeasibleJump, "infeasible", "infeasible launch: "),
    (ExcitationError, "not exciting", "oscillation not exciting enough: "),
    (EstimationError, "identification failed", "identification failed: "),
    (PlantError, "plant error", "plant error: "),
)


def _run_safely(rec: Recorder, o: _Options, st: _State, *, seed: int | None,
                reset: bool) -> tuple[str, str]:
    """Run the procedure; every way it can end is a (status, message); always safe-stops."""
    status, message = "jumped", ""
    try:
        _procedure(rec, o, st, seed=seed, reset=reset)
        message = st.message
    except Abort as a:
        status, message = a.status, a.message
        st.findings.extend(a.findings)
    except KeyboardInterrupt:
        status, message = "interrupted", f"interrupted during {rec.phase!r}"
    except EvrError as exc:
        status, message = "error", f"{type(exc).__name__}: {exc}"
        for cls, s, prefix in _STATUS:
            if isinstance(exc, cls):
                status, message = s, prefix + str(exc)
                break
    except Exception as exc:  # a failure we did not foresee is still a safe stop
        status, message = "error", (f"unexpected {type(exc).__name__} during {rec.phase!r}: "
                                    f"{exc}")
    finally:
        rec.safe_stop()
    if st.plan is not None and status != "jumped":
        st.plan = None  # planned but not launched: the result reports no launch
    return status, message


# ---------------------------------------------------------------------- evaluation
def _field(obj: Any, name: str) -> Any:
    """``obj[name]`` for a mapping, ``obj.name`` otherwise; KeyError when absent."""
    if isinstance(obj, Mapping):
        return obj[name]
    try:
        return getattr(obj, name)
    except AttributeError:
        raise KeyError(name) from None


def evaluate_jump(result: JumpResult) -> JumpResult:
    """Fill :attr:`JumpResult.outcome` from the plant's ground truth (after the run).

    Reads ``truth`` of the last observation the task received (the task itself never
    reads it), in the format of :class:`~evrctl.hardware.base.JumpingPlant` ("Ground
    truth"): ``truth["flight"]`` is ``None`` (no flight from the start platform has
    landed) or has ``landing_position`` (camera ``(x, y, z)`` at first foot contact, m),
    ``landing_surface`` (str), ``aim_error`` (``(x - line x) / distance``), ``distance``
    (m) and optionally ``landed_on_platform`` (bool; default: the surface is
    ``"landing platform"``), as attributes or keys; optional ``d_embodied``,
    ``g_embodied``, ``tau`` give the estimate errors. The status becomes ``"landed"``
    or ``"missed"`` for a launched jump; other statuses are kept.

    A plant that reports no truth (an empty ``truth``, or no ``"flight"`` entry) gets
    ``outcome = None`` and :attr:`JumpResult.evaluation` saying so ("no ground truth").

    Parameters
    ----------
    result : JumpResult

    Returns
    -------
    JumpResult
        A copy with ``outcome`` and ``evaluation``.

    Raises
    ------
    PlantError
        The plant's truth has a ``flight`` that lacks a documented field or is not
        numeric.

    Examples
    --------
    >>> r = JumpResult("lost", "m", (), np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0))
    >>> evaluate_jump(r).evaluation
    'no ground truth: the task received no observation'
    """
    obs = result.final_observation
    if obs is None:
        return replace(result, evaluation="no ground truth: the task received no observation")
    tr = obs.truth
    if not tr:
        return replace(result, evaluation="no ground truth: the plant reports no truth "
                       "(obs.truth is empty); outcome not evaluated")
    if "flight" not in tr:
        return replace(result, evaluation="no ground truth: the plant's truth has no "
                       "'flight' entry (see evrctl.hardware.base.JumpingPlant); outcome not "
                       "evaluated")
    flight = tr["flight"]
    keys = ("d_embodied", "g_embodied", "tau", "b", "distance", "gravity")
    try:
        truth = {k: float(tr[k]) for k in keys if k in tr}
    except (TypeError, ValueError) as exc:
        raise PlantError(f"the plant's truth has a non-numeric entry: {exc}") from exc
    errors: dict[str, float] = {}
    est = result.estimate
    if est is not None:
        for name, key, val in (("distance", "d_embodied", est.distance),
                               ("gravity", "g_embodied", est.g_over_b),
                               ("tau", "tau", est.tau)):
            if key in truth and val is not None and truth[key]:
                errors[name] = float(val) / truth[key] - 1.0
    dist = truth.get("distance", math.nan)
    if flight is None:
        out = JumpOutcome(False, False, None, None, None, dist, truth, errors)
        text = "no flight from the start platform has landed"
    else:
        try:
            surface = str(_field(flight, "landing_surface"))
            pos = tuple(float(v) for v in _field(flight, "landing_position"))
            aim = float(_field(flight, "aim_error"))
            fdist = float(_field(flight, "distance"))
            try:
                on_top = bool(_field(flight, "landed_on_platform"))
            except KeyError:
                on_top = surface == "landing platform"
        except KeyError as exc:
            raise PlantError(f"the plant's truth['flight'] has no {exc.args[0]!r} (documented "
                             "in evrctl.hardware.base.JumpingPlant)") from None
        except (TypeError, ValueError) as exc:
            raise PlantError(f"the plant's truth['flight'] is malformed: {exc}") from exc
        if len(pos) != 3:
            raise PlantError(f"truth['flight'].landing_position must have 3 entries, got "
                             f"{len(pos)}")
        out = JumpOutcome(True, on_top, pos, aim, surface, fdist,  # type: ignore[arg-type]
                          truth, errors)
        text = f"first contact on the {surface}, aim error {100 * aim:+.2f} %"
    status = result.status
    if result.launched:
        status = "landed" if out.success else "missed"
    return replace(result, outcome=out, status=status, evaluation=text)
