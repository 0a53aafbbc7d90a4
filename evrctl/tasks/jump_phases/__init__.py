"""The phases of the uncalibrated jump, each runnable (or replaceable) on its own.

:func:`evrctl.tasks.jump.jump` composes them in order; every phase talks to the plant
through a :class:`Recorder` (which records every command and frame and owns the safe
stop), takes typed inputs (the measurements of the phases before it) and returns a typed
measurement:

========================  =====================================  ==========================
phase                     function                               returns
========================  =====================================  ==========================
seat                      :func:`read_seat`                      :class:`SeatReading`
lift                      :func:`lift`                           :class:`LiftEstimate`
stroke                    :func:`find_stroke`                    :class:`StrokeMeasurement`
oscillate + identify      :func:`measure`                        :class:`Identification`
stroke check              :func:`recheck_stroke`                 :class:`StrokeMeasurement`
descend                   :func:`descend`                        (seated, pre-loaded)
calibrate (test hop)      :func:`calibrate` / :func:`test_hop`   :class:`Calibration`
tilt                      :func:`tilt`                           :class:`TiltMeasurement`
launch, flight            :func:`launch`, :func:`fly`            (open loop)
========================  =====================================  ==========================

Each phase has its own module (``lift``, ``stroke``, ``identify``, ``calibrate``,
``tilt``, ``launch``); ``driver`` holds the recorder and ``control`` the tracker and the
bounded waits. The phases and their results are exported here.

Units: ``phi`` in multiples of the distance ``d`` to the line (relative to nothing:
raw readings), commands in the plant's command unit, which the identification turns
into the *embodied* unit (eq. 17 (DC-gain scale)). Conventions the phases rely on are those
of :class:`~evrctl.hardware.base.JumpingPlant`.

Examples
--------
Run the first three phases on the MuJoCo jumper and look at the stroke:

>>> from evrctl.hardware import MujocoJumper
>>> from evrctl.tasks import jump_phases as jp
>>> rec = jp.Recorder(MujocoJumper(seed=0), max_dropout=0.15)
>>> _ = rec.reset(0)
>>> seat_r = jp.read_seat(rec)
>>> lf = jp.lift(rec, seat_r, u_start=2.0, doubling=0.5, rise=0.06)
>>> ctl = jp.Tracker(lf.distance, lf.hover, jp.bandwidth(lf.kappa, 0.15, 0.35), 0.1, 1 / 60)
>>> st = jp.find_stroke(rec, ctl, seat_r, lf, climb_speed=0.12)
>>> [p[0] for p in rec.phases], round(st.stroke * 3.0, 2)      # 0.5 m at d = 3 m
(['lift', 'stroke'], 0.5)
"""

from __future__ import annotations

from evrctl.tasks.jump_phases.calibrate import (
    FAR_CORRECTION,
    HOP_BAND,
    SUSPECT_HOP_BAND,
    SUSPECT_HOPS,
    Calibration,
    HopMeasurement,
    calibrate,
    fit_flight,
    planned_speed,
    scaling_spread,
    test_hop,
    timed_hop,
)
from evrctl.tasks.jump_phases.control import MAX_WAIT, Tracker, min_jerk, seat, track, wait_still
from evrctl.tasks.jump_phases.driver import Abort, Progress, Recorder
from evrctl.tasks.jump_phases.identify import (
    AdaptiveRound,
    Finding,
    Identification,
    Oscillator,
    clear_of_stops,
    descend,
    identify_window,
    measure,
    oscillation_limit,
)
from evrctl.tasks.jump_phases.launch import (
    HOLD_FRACTION,
    LAUNCH_DIRECTION_STD,
    LAUNCH_SPEED_STD,
    SUSPECT_DIRECTION_STD,
    LaunchPlanner,
    fly,
    landing_point,
    landing_std,
    launch,
    needed_speed,
)
from evrctl.tasks.jump_phases.lift import LiftEstimate, SeatReading, lift, ramp_fit, read_seat
from evrctl.tasks.jump_phases.stroke import (
    StrokeMeasurement,
    bandwidth,
    find_stroke,
    move_to,
    recheck_stroke,
)
from evrctl.tasks.jump_phases.tilt import (
    ExtensionBump,
    TiltMeasurement,
    bump_shift,
    tilt,
    tilt_shift,
)

__all__ = [
    "FAR_CORRECTION",
    "HOLD_FRACTION",
    "HOP_BAND",
    "LAUNCH_DIRECTION_STD",
    "LAUNCH_SPEED_STD",
    "MAX_WAIT",
    "SUSPECT_DIRECTION_STD",
    "SUSPECT_HOPS",
    "SUSPECT_HOP_BAND",
    "Abort",
    "AdaptiveRound",
    "Calibration",
    "ExtensionBump",
    "Finding",
    "HopMeasurement",
    "Identification",
    "LaunchPlanner",
    "LiftEstimate",
    "Oscillator",
    "Progress",
    "Recorder",
    "SeatReading",
    "StrokeMeasurement",
    "TiltMeasurement",
    "Tracker",
    "bandwidth",
    "bump_shift",
    "calibrate",
    "clear_of_stops",
    "descend",
    "find_stroke",
    "fit_flight",
    "fly",
    "identify_window",
    "landing_point",
    "landing_std",
    "launch",
    "lift",
    "measure",
    "min_jerk",
    "move_to",
    "needed_speed",
    "oscillation_limit",
    "planned_speed",
    "ramp_fit",
    "read_seat",
    "recheck_stroke",
    "scaling_spread",
    "seat",
    "test_hop",
    "tilt",
    "tilt_shift",
    "timed_hop",
    "track",
    "wait_still",
]
