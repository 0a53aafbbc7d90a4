"""``evrctl jump``: jump a gap of unknown width (the MuJoCo jumper, or your plant).

Runs :func:`evrctl.tasks.jump` on :class:`~evrctl.hardware.MujocoJumper` (rendered
images and a colour threshold by default, ``MUJOCO_GL=egl`` set when unset;
``--render projected`` is the fast analytic camera) or, with ``--plant MODULE:FACTORY``,
on a plant you supply (:func:`evrctl.cli.make_plant`: the factory receives those of
``distance gravity tau b resolution fps render seed`` its signature accepts), evaluates
it against the plant's ground truth (:func:`evrctl.tasks.evaluate_jump`), prints a
report, and with ``--plot`` writes the figure (:func:`evrctl.plotting.plot_jump`). Exit
status 0 on a landing on the far platform (or a launched jump on a plant without ground
truth), 1 on a miss or a safe abort, 2 on bad arguments.

``--json`` prints schema ``evrctl.jump/2``: :meth:`~evrctl.tasks.jump.JumpResult.to_dict`
(``status``, ``message``, ``findings``, ``model_mismatch``, ``estimates``, ``lift``,
``rounds``, ``test_hops``, ``tilt``, ``plan``, ``outcome``, ``phases``, ``timing``, ...)
with every relative figure in percent -- ``outcome.landing.aim_error_percent``,
``rounds[].relative_std_percent``, ``errors_percent`` (top level) -- the embodied gravity
named ``g_over_b``, and ``command``, ``inputs`` (the options as given; ``b`` is the
unknown leg gain, the ``truth.b`` it is compared with), ``units`` and ``truth``
(top level; ``{}`` without ground truth).
"""

from __future__ import annotations

import argparse
import math
import os
from typing import Any

from evrctl.cli._common import (
    DEFAULT_RENDER,
    add_deprecated,
    add_output_arguments,
    check_plot_path,
    error,
    parse_resolution,
    print_json,
    progress_enabled,
    save_figure,
)
from evrctl.exceptions import ArgumentError, EvrError

__all__ = ["BODY_MASS", "SCHEMA", "UNITS", "add_arguments", "report", "run"]

#: Schema of ``evrctl jump --json``.
SCHEMA = "evrctl.jump/2"

#: Body mass of the MuJoCo jumper (kg): its leg gain is ``b body_mass / 2``.
BODY_MASS = 10.0

#: Units of the jump report.
UNITS = {
    "distance": "embodied units of the leg command (metres / b)",
    "g_over_b": "embodied units of the leg command (m/s^2 / b)",
    "tau": "s",
    "stroke": "multiples of the distance d to the line",
    "landing.position": "m (ground truth, camera at first foot contact)",
    "aim_error_percent": "percent of the distance (+ = long)",
    "plan.aim_std": "fraction of the distance (the predicted landing's 1-sigma; also its "
                    "parts plan.aim_std_*)",
    "errors_percent": "percent of the true value",
    "time": "s (plant clock)",
}

#: The options a ``--plant`` factory may receive (those its signature accepts).
PLANT_OPTIONS = ("distance", "gravity", "tau", "b", "resolution", "fps", "render", "seed")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``evrctl jump``.

    Examples
    --------
    >>> p = argparse.ArgumentParser(); add_arguments(p)
    >>> a = p.parse_args(["--b", "0.3", "--excitation-time", "6"])
    >>> a.b, a.excitation_time, a.render, a.resolution
    (0.3, 6.0, 'image', [200])
    """
    g = parser.add_argument_group("plant (MuJoCo jumper; unknown to the robot)")
    g.add_argument("--plant", metavar="MODULE:FACTORY", default=None,
                   help="run on a plant you supply: FACTORY(**options) returns a "
                        "JumpingPlant (it receives those of the options below its signature "
                        "accepts); default: the MuJoCo jumper")
    g.add_argument("--b", type=float, default=0.2,
                   help="unknown input gain b of the legs (acceleration per unit command; "
                        f"the jumper's leg gain is b x {BODY_MASS:g} kg / 2)")
    add_deprecated(g, "--gain", dest="b", replacement="--b", type=float,
                   convert=lambda gain: 2.0 * float(gain) / BODY_MASS,
                   note=f"b = 2 gain / {BODY_MASS:g} kg")
    g.add_argument("--distance", type=float, default=3.0, help="gap to the line (m)")
    g.add_argument("--gravity", type=float, default=9.81, help="gravity (m/s^2)")
    g.add_argument("--tau", type=float, default=0.1, help="leg actuator lag (s)")
    g.add_argument("--resolution", type=int, nargs="+", default=[200], metavar="PX",
                   help="image size W [H] in pixels (the jumper's camera is square: one "
                        "number)")
    g.add_argument("--fps", type=float, default=60.0, help="frame rate (1/s)")
    g.add_argument("--render", choices=("image", "projected"), default=DEFAULT_RENDER,
                   help="image: MuJoCo rendering and a colour threshold (as a camera gives "
                        "them); projected: the analytic camera, about 6x faster")
    g.add_argument("--seed", type=int, default=0, help="seed (quantisation offset)")
    t = parser.add_argument_group("task")
    t.add_argument("--excitation-time", type=float, default=10.0,
                   help="duration T of the measurement oscillation (s)")
    add_deprecated(t, "--oscillation-period", dest="excitation_time",
                   replacement="--excitation-time", type=float,
                   note="it is the oscillation's duration")
    t.add_argument("--frequency", type=float, default=1.0,
                   help="oscillation frequency (Hz)")
    t.add_argument("--no-test-hop", action="store_true", help="skip the vertical test hop")
    t.add_argument("--model", choices=("first_order", "basis"), default="first_order",
                   help="actuator model of the identification")
    t.add_argument("--aim-tolerance", type=float, default=3.0, metavar="PERCENT",
                   help="landing tolerance (percent of the distance): a predicted landing "
                        "2-sigma above it is a landing_uncertain finding")
    t.add_argument("--max-aim-std", type=float, default=50.0, metavar="PERCENT",
                   help="do not launch when the predicted landing's 1-sigma exceeds this "
                        "(percent of the distance; status 'uncertain')")
    add_output_arguments(parser, json_help=(
        f"print one JSON report (schema {SCHEMA}: status, findings, model_mismatch, "
        "estimates with 1-sigma, plan, outcome.landing.{position,aim_error_percent}, "
        "success, inputs, units, truth, errors_percent)"))


def _inputs(args: argparse.Namespace) -> dict[str, Any]:
    res = parse_resolution(args.resolution, square=True)[0]
    return {"distance": args.distance, "gravity": args.gravity, "tau": args.tau, "b": args.b,
            "resolution": res, "fps": args.fps, "render": args.render, "seed": args.seed,
            "excitation_time": args.excitation_time, "frequency": args.frequency,
            "test_hop": not args.no_test_hop, "model": args.model, "plant": args.plant,
            "aim_tolerance_percent": args.aim_tolerance,
            "max_aim_std_percent": args.max_aim_std}


def _plant(args: argparse.Namespace, inputs: dict[str, Any]) -> Any:
    from evrctl.hardware.base import JumpingPlant

    if not (math.isfinite(args.b) and args.b > 0.0):
        raise ArgumentError("b", None, f"--b must be finite and > 0, got {args.b}")
    opts = {k: inputs[k] for k in PLANT_OPTIONS}
    if args.plant:
        from evrctl.cli import make_plant

        plant = make_plant(args.plant, opts)
    else:
        from evrctl.hardware.mujoco_jumper import MujocoJumper

        b = opts.pop("b")
        plant = MujocoJumper(gain=b * BODY_MASS / 2.0, body_mass=BODY_MASS, **opts)
    if not isinstance(plant, JumpingPlant):
        raise ArgumentError("plant", None, f"{args.plant}() returned a {type(plant).__name__}, "
                            "not a JumpingPlant (reset, step, set_tilt, set_legs_enabled, "
                            "close, dt, n_inputs)")
    return plant


def run(args: argparse.Namespace) -> int:
    """Run ``evrctl jump``; returns the exit status.

    Without ground truth (a ``--plant`` that reports none) a launched jump exits 0.
    """
    from evrctl.tasks._progress import SimTimeBar
    from evrctl.tasks.jump import evaluate_jump, jump

    os.environ.setdefault("MUJOCO_GL", "egl")
    prog = "evrctl jump"
    try:
        if args.plot:
            check_plot_path(args.plot)
        inputs = _inputs(args)
        plant = _plant(args, inputs)
    except (EvrError, TypeError, ValueError) as exc:
        return error(prog, str(exc))
    # plant time of a default run: 29.5 s (10 s oscillation, g = 9.81); longer runs wait
    # at 99 % (the bar never goes back) and the end completes it
    expected = 15.5 + args.excitation_time + 4.0 * math.sqrt(9.81 / max(args.gravity, 0.1))
    bar = SimTimeBar(expected, "jump", enabled=progress_enabled(args))

    def progress(t: float, phase: str) -> None:
        bar.set_description(f"jump: {phase}", refresh=False)
        bar.update(max(t - bar.n, 0.0))

    try:
        with plant:
            res = jump(plant, oscillation_time=args.excitation_time, frequency=args.frequency,
                       test_hop=not args.no_test_hop, model=args.model, seed=args.seed,
                       aim_tolerance=args.aim_tolerance / 100.0,
                       max_aim_std=args.max_aim_std / 100.0, progress=progress)
            res = evaluate_jump(res)
    except EvrError as exc:
        return error(prog, str(exc))
    finally:
        bar.close()
    if args.plot:
        save_figure(res.plot, args.plot)
    if args.json:
        print_json(report(res, inputs))
    else:
        print(text_report(res, inputs))
        if args.plot:
            print(f"figure written to {args.plot}")
    if res.outcome is None:
        return 0 if res.launched and res.evaluation and "no ground truth" in res.evaluation else 1
    return 0 if res.outcome.success else 1


def _percent(x: Any) -> float | None:
    return None if x is None else 100.0 * float(x)


def report(res: Any, inputs: dict[str, Any]) -> dict[str, Any]:
    """The JSON report (schema :data:`SCHEMA`) of a :class:`~evrctl.tasks.jump.JumpResult`.

    :meth:`JumpResult.to_dict <evrctl.tasks.jump.JumpResult.to_dict>` with the relative
    figures in percent, the embodied gravity named ``g_over_b``, ``truth`` and
    ``errors_percent`` at the top level, and ``command``, ``inputs``, ``units``.
    """
    doc = dict(res.to_dict())
    est = doc.get("estimates")
    if isinstance(est, dict) and "gravity" in est and "g_over_b" not in est:
        doc["estimates"] = {("g_over_b" if k == "gravity" else k): v for k, v in est.items()}
    doc["rounds"] = [{(k + "_percent" if k == "relative_std" else k):
                      (_percent(v) if k == "relative_std" else v) for k, v in r.items()}
                     for r in doc.get("rounds", [])]
    truth: dict[str, Any] = {}
    errs: dict[str, Any] = {}
    out = doc.get("outcome")
    if isinstance(out, dict):
        out = dict(out)
        truth = dict(out.pop("truth", {}) or {})
        errs = {("g_over_b" if k == "gravity" else k): _percent(v)
                for k, v in (out.pop("errors", {}) or {}).items()}
        landing = dict(out.get("landing") or {})
        if "aim_error" in landing:
            landing["aim_error_percent"] = _percent(landing.pop("aim_error"))
        out["landing"] = landing
        doc["outcome"] = out
    return {**doc, "schema": SCHEMA, "command": "jump", "inputs": inputs, "units": UNITS,
            "truth": truth, "errors_percent": errs}


def text_report(res: Any, inputs: dict[str, Any]) -> str:
    """The text report: estimates against truth, test hop, plan, findings, landing."""
    lines = [f"evrctl jump: {res.status} -- {res.message}"]
    o = res.outcome
    tr = o.truth if o is not None else {}
    est = res.estimate
    if est is not None:
        from evrctl.plotting import format_uncertain

        def row(name: str, v: float, s: float | None, key: str) -> str:
            true = (f"   (true {tr[key]:.5g}, {100 * (v / tr[key] - 1):+.2f} %)"
                    if tr.get(key) else "")
            return f"  {name:<16s}{format_uncertain(v, s):>22s}{true}"
        lines.append("estimated (embodied units of the leg command):")
        lines.append(row("distance", est.distance, est.std.distance, "d_embodied"))
        lines.append(row("gravity g/b", est.g_over_b, est.std.g_over_b, "g_embodied"))
        if est.tau is not None:
            lines.append(row("lag tau (s)", est.tau, est.std.tau, "tau"))
    if res.stroke is not None:
        lines.append(f"  {'stroke':<16s}{res.stroke:>22.4f} d")
    for h in res.hops:
        lines.append(f"test hop: measured v' = {h.speed:.4f} d/s, g/d = {h.gravity:.4f} 1/s^2, "
                     f"launch correction x{h.correction:.4f}")
    if res.launch:
        lv = res.launch
        lines.append(f"planned launch: {math.degrees(lv['angle']):.0f} deg, v = "
                     f"{lv['v_launch']:.4f} (identification alone "
                     f"{lv['v_launch_identified']:.4f}), push stroke {lv['stroke']:.4f}, "
                     f"bias {lv['bias']:.4f}, flight {lv['flight_time']:.3f} s")
        if "aim_std" in lv:
            lines.append(f"predicted landing: on the line +- {100 * lv['aim_std']:.2f} % of the "
                         f"distance (1-sigma)")
    lines.append("model mismatch: " + ("yes" if res.model_mismatch else "no"))
    for f in res.findings:
        lines.append(f"finding: {f}")
    if o is None:
        lines.append(res.evaluation or "no ground truth: outcome not evaluated")
    elif o.landing_position is not None:
        lines.append(f"landed at x = {o.landing_position[0]:.4f} m on the "
                     f"{o.landing_surface} (line at {o.distance:g} m): aim error "
                     f"{100 * (o.aim_error or 0.0):+.2f} % -> "
                     f"{'SUCCESS' if o.success else 'FAILURE'}")
    else:
        lines.append("no landing recorded -> FAILURE")
    lines.append(f"simulated {res.sim_time:.2f} s in {res.wall_time:.2f} s wall "
                 f"({inputs['render']} render)")
    return "\n".join(lines)
