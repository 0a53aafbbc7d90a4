"""The jump task on jumpers that are not ours: the paper's sweep on the foreign-jumper family.

Every run is one cell of the paper's jumping sweep (distance 1-4 m, lag 0.05-0.2 s,
resolution 100/200/300/600, oscillation time 6/8/10/15 s, gravity 0.5-2 g, actuator
gain 0.5-2x, one factor at a time and random combinations) on a *random member* of a
family of plants, with several pixel-quantisation offsets per cell:

``--family foreign`` (default)
    :func:`evrctl.hardware.mujoco_jumper.foreign_body`: soft leg stops, a camera 0.1-0.6 m
    above the ankle, legs that spring back in flight, the line up to 0.6 m below the
    camera, long feet, other masses / stroke / servo / field of view, the leg force cut
    or decaying when switched off, leg position sensing present or not.
``--family hidden``
    Our own jumper in the issue's hidden configuration: weak gravity (1.62, 3.71 or
    4.9 m/s^2) with a large gain (1.5-2) and a slow lag (0.15-0.2 s), distances 1-6 m;
    plus the cells ``--distance 8`` (default and weak gravity), far outside what the
    oscillation can measure.
``--family default``
    Our own jumper, the one-factor sweep only.

The task never sees the family; ground truth is read only after the run
(:func:`evrctl.tasks.jump.evaluate_jump`). Printed: landed %, aim error per resolution
class, distance and gravity errors with their 1-sigma coverage (``|error| <= 2 sigma``),
status counts and every exception that left ``jump()`` (there must be none), the
predicted landing's 1-sigma and its coverage, then the issue's acceptance criterion by
criterion (:func:`acceptance`); ``--check`` exits with status 1 when one is not met.

    python benchmarks/foreign_jump.py [--family foreign|hidden|default] [--jobs 2]
        [--offsets 3] [--combos 42] [--render projected|image] [--csv FILE] [--quick]
        [--latency FRAMES] [--edge-noise PX] [--drop-rate P] [--check]

``--latency``, ``--edge-noise`` and ``--drop-rate`` put a camera worse than the plant's
between the task and every plant (:class:`CameraFaults`): a dead time the task does not
know, Gaussian edge noise on the quantised reading, dropped frames.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time
import traceback
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

DEFAULTS: dict[str, Any] = {"distance": 3.0, "tau": 0.1, "resolution": 200,
                            "oscillation_time": 10.0, "gravity": 9.81, "gain": 1.0}
SWEEP: list[tuple[str, list[Any]]] = [
    ("distance", [1.0, 2.0, 3.0, 4.0]),
    ("tau", [0.05, 0.1, 0.15, 0.2]),
    ("resolution", [100, 200, 300, 600]),
    ("oscillation_time", [6.0, 8.0, 10.0, 15.0]),
    ("gravity", [0.5 * 9.81, 9.81, 1.5 * 9.81, 2.0 * 9.81, 1.62, 3.71]),
    ("gain", [0.5, 1.0, 1.5, 2.0]),
]
PLANT_KEYS = ("distance", "tau", "resolution", "gravity", "gain")


def _combo(rng: np.random.Generator) -> dict[str, Any]:
    """A random combination of the sweep's factors (within the paper's ranges)."""
    return {"distance": float(rng.uniform(1.0, 4.0)), "tau": float(rng.uniform(0.05, 0.2)),
            "resolution": int(rng.choice([100, 200, 300, 600])),
            "oscillation_time": float(rng.choice([6.0, 8.0, 10.0, 15.0])),
            "gravity": float(9.81 * np.exp(rng.uniform(np.log(0.5), np.log(2.0)))),
            "gain": float(np.exp(rng.uniform(np.log(0.5), np.log(2.0))))}


def _hidden(rng: np.random.Generator) -> dict[str, Any]:
    """The issue's hidden configuration on our own jumper."""
    return {"distance": float(rng.uniform(1.0, 6.0)), "tau": float(rng.uniform(0.15, 0.2)),
            "resolution": 200, "oscillation_time": 10.0,
            "gravity": float(rng.choice([1.62, 3.71, 4.905])),
            "gain": float(rng.uniform(1.5, 2.0))}


def build_cells(family: str, offsets: int, combos: int, seed: int) -> list[dict[str, Any]]:
    """Every run: factors, body (seed of the family member), quantisation offset."""
    rng = np.random.default_rng(seed)
    points: list[tuple[str, dict[str, Any]]] = []
    if family in ("foreign", "default"):
        for factor, values in SWEEP:
            for v in values:
                points.append((f"{factor}={v:g}", {**DEFAULTS, factor: v}))
        if family == "foreign":
            points += [("combination", {**DEFAULTS, **_combo(rng)}) for _ in range(combos)]
    else:
        points = [("hidden", _hidden(rng)) for _ in range(combos)]
        points += [("distance=8", {**DEFAULTS, "distance": 8.0}),
                   ("distance=8 weak", {**DEFAULTS, "distance": 8.0, "gravity": 3.71,
                                        "gain": 1.5, "tau": 0.15})]
    cells = []
    for k, (label, p) in enumerate(points):
        for j in range(offsets):
            cells.append({"label": label, "params": p, "body_seed": seed * 100_003 + k,
                          "offset": float(rng.uniform(-0.5, 0.5)), "trial": j,
                          "family": family})
    return cells


#: Simulated seconds after which the plant stops a run (a task that would hang).
SIM_LIMIT = 400.0


class _Limit:
    """Plant proxy: raises PlantError past :data:`SIM_LIMIT` simulated seconds.

    Without it a task whose wait depends on a wrong estimate hangs (the issue's
    g/d = 1.4e-15 made a seating wait of ~5e7 s): the plant stops it, and the run is
    counted as such.
    """

    def __init__(self, plant: Any) -> None:
        self._plant = plant

    def __getattr__(self, name: str) -> Any:
        return getattr(self._plant, name)

    def _check(self) -> None:
        from evrctl.exceptions import PlantError

        if self._plant.t > SIM_LIMIT:
            raise PlantError(f"simulated time limit {SIM_LIMIT:g} s reached (the task hung)")

    def step(self, u: Any) -> Any:
        self._check()
        return self._plant.step(u)

    def step_many(self, u: Any, n: int) -> Any:
        self._check()
        return self._plant.step_many(u, n)

    def __enter__(self) -> _Limit:
        return self

    def __exit__(self, *exc: object) -> None:
        self._plant.close()


class CameraFaults:
    """Plant proxy: a camera worse than the plant's, unknown to the task.

    Every frame's reading is the one ``latency`` frames earlier (a dead time the adapter
    does not know), plus Gaussian edge noise of ``noise`` pixel steps (``step``: the
    pixel in ``phi``), and a frame is dropped (``phi = None``, ``lost = "frame dropped"``)
    with probability ``drop``. Deterministic for a ``seed``.
    """

    def __init__(self, plant: Any, *, latency: int = 0, noise: float = 0.0,
                 drop: float = 0.0, step: float = 0.0, seed: int = 0) -> None:
        if not (latency >= 0 and noise >= 0 and step >= 0 and 0 <= drop < 1):
            raise ValueError(f"CameraFaults needs latency >= 0, noise >= 0, step >= 0 and "
                             f"0 <= drop < 1, got {latency}, {noise}, {step}, {drop}")
        self._plant, self._lat, self._sd, self._drop = plant, int(latency), noise * step, drop
        self._rng = np.random.default_rng(seed)
        self._past: list[tuple[Any, Any]] = []

    def __getattr__(self, name: str) -> Any:
        return getattr(self._plant, name)

    def _camera(self, obs: Any) -> Any:
        from dataclasses import replace

        if obs.frame_time is None:
            return obs
        self._past.append((obs.phi, obs.lost))
        phi, lost = (self._past[-1 - self._lat] if len(self._past) > self._lat
                     else (None, "camera starting"))
        if len(self._past) > self._lat + 1:
            del self._past[0]
        if phi is not None and self._sd > 0:
            phi = float(phi) + float(self._rng.normal(0.0, self._sd))
        if self._drop > 0 and self._rng.uniform() < self._drop:
            phi, lost = None, "frame dropped"
        return replace(obs, phi=phi, lost=None if phi is not None else lost)

    def step(self, u: Any) -> Any:
        return self._camera(self._plant.step(u))

    def step_many(self, u: Any, n: int) -> Any:
        return self._camera(self._plant.step_many(u, n))

    def __enter__(self) -> CameraFaults:
        return self

    def __exit__(self, *exc: object) -> None:
        self._plant.close()


def run(cell: dict[str, Any], render: str = "projected",
        faults: tuple[int, float, float] = (0, 0.0, 0.0)) -> dict[str, Any]:
    """Run one cell; never raises (an exception is a row with ``exception`` set).

    ``faults``: ``(latency frames, edge noise in pixel steps, drop probability)`` of a
    :class:`CameraFaults` proxy between the task and the plant (none by default)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from evrctl.hardware.mujoco_jumper import MujocoJumper, foreign_body
    from evrctl.tasks.jump import evaluate_jump, jump

    p = cell["params"]
    body = foreign_body(cell["body_seed"]) if cell["family"] == "foreign" else {}
    row: dict[str, Any] = {"label": cell["label"], "offset": cell["offset"],
                           "body_seed": cell["body_seed"], **p,
                           **{f"body.{k}": v for k, v in body.items()}}
    t0 = time.perf_counter()
    try:
        with _Limit(MujocoJumper(**{k: p[k] for k in PLANT_KEYS},  # type: ignore[arg-type]
                                 render=render, quantization_offset=cell["offset"],
                                 seed=cell["trial"], **body)) as plant:
            task_plant: Any = plant
            if any(faults):
                step = 2.0 * math.tan(math.radians(body.get("fovy", 90.0)) / 2.0) \
                    / p["resolution"]
                task_plant = CameraFaults(plant, latency=faults[0], noise=faults[1],
                                          drop=faults[2], step=step, seed=cell["trial"])
            res = evaluate_jump(jump(task_plant, oscillation_time=p["oscillation_time"],
                                     seed=cell["trial"]))
    except BaseException as exc:
        row.update(status="EXCEPTION", exception=f"{type(exc).__name__}: {exc}",
                   trace=traceback.format_exc(limit=3), wall=time.perf_counter() - t0)
        return row
    o = res.outcome
    est = res.estimate
    tr = o.truth if o is not None else {}
    row.update(status=res.status, message=res.message, exception="",
               # a jump that landed: a body that fell onto the platform (status "fell",
               # first contact there) or any run the task stopped is no landing
               success=bool(o is not None and o.success and res.status == "landed"),
               aim=(o.aim_error if o is not None and o.aim_error is not None else math.nan),
               wall=time.perf_counter() - t0, rounds=len(res.rounds), hops=len(res.hops),
               findings=";".join(getattr(f, "kind", str(f)) for f in getattr(res, "findings", ())),
               stroke_method=getattr(res, "stroke_method", None),
               preload_rise=max((h.preload_rise / res.stroke for h in res.hops
                                 if math.isfinite(h.preload_rise) and res.stroke),
                                default=math.nan),
               tilt=(f"{res.tilt.source}:{100 * res.tilt.forward:.1f}%"
                     if getattr(res, "tilt", None) is not None else ""),
               tilt_note=(res.tilt.note if getattr(res, "tilt", None) is not None else ""),
               true_shift=(100 * body.get("camera_height", 0.045) * math.sin(math.radians(20))
                           / p["distance"]),
               aim_std=float(res.launch.get("aim_std", math.nan)))
    for name, key, val, sd in (
            ("d", "d_embodied", est.distance if est else None, est.std.distance if est else None),
            ("g", "g_embodied", est.g_over_b if est else None, est.std.g_over_b if est else None)):
        if val is not None and key in tr and sd is not None:
            row[f"{name}_err"] = float(val) / tr[key] - 1.0
            row[f"{name}_z"] = (float(val) - tr[key]) / sd if sd > 0 else math.inf
        else:
            row[f"{name}_err"] = math.nan
            row[f"{name}_z"] = math.nan
    return row


def _run_star(args: tuple[dict[str, Any], str, tuple[int, float, float]]) -> dict[str, Any]:
    return run(*args)


def _pct(x: float) -> str:
    return "   n/a" if not math.isfinite(x) else f"{100 * x:+6.2f}"


def summarise(rows: list[dict[str, Any]], family: str) -> str:
    """The closing table: landing, aim, estimates, coverage, statuses, exceptions."""
    out = []
    n = len(rows)
    landed = sum(bool(r.get("success")) for r in rows)
    out.append(f"runs {n}; landed on the platform {landed}/{n} = {100 * landed / max(n, 1):.1f} %")
    for name, sel in (("resolution 100", lambda r: r["resolution"] == 100),
                      ("resolution >= 200", lambda r: r["resolution"] >= 200)):
        a = np.array([abs(r["aim"]) for r in rows if sel(r) and math.isfinite(r.get("aim",
                                                                                     math.nan))])
        lim = 0.06 if "100" in name and ">=" not in name else 0.03
        if a.size:
            out.append(f"|aim error| {name:<18s} n={a.size:3d}  median {100 * np.median(a):5.2f} %"
                       f"  p90 {100 * np.quantile(a, 0.9):5.2f} %  max {100 * a.max():6.2f} %"
                       f"  within {100 * lim:.0f} %: {int((a <= lim).sum())}/{a.size}")
    aims = [(r["aim"], r.get("aim_std", math.nan)) for r in rows
            if r.get("success") is not None and math.isfinite(r.get("aim", math.nan))]
    az = np.array([abs(a) / s if s > 0 else math.inf for a, s in aims
                   if not math.isnan(s)])
    if az.size:
        sd = np.array([s for _, s in aims if math.isfinite(s)])
        out.append(f"predicted landing 1-sigma: median {100 * np.median(sd):.2f} % of d, "
                   f"unknown (tilt not measured) in {int(az.size - sd.size)}; coverage |aim| "
                   f"<= 2 sigma: {int((az <= 2).sum())}/{az.size} = "
                   f"{100 * np.mean(az <= 2):.0f} %")
    for q in ("d", "g"):
        e = np.array([r[f"{q}_err"] for r in rows if math.isfinite(r.get(f"{q}_err", math.nan))])
        z = np.array([r[f"{q}_z"] for r in rows if math.isfinite(r.get(f"{q}_z", math.nan))])
        if e.size:
            name = "distance" if q == "d" else "gravity"
            ae = np.abs(e)
            out.append(f"{name:<8s} error: median |e| {100 * np.median(ae):5.2f} %, p90 "
                       f"{100 * np.quantile(ae, 0.9):6.2f} %, max {100 * ae.max():7.2f}"
                       f" %; within 3 %: {int((np.abs(e) <= 0.03).sum())}/{e.size}; 1-sigma "
                       f"coverage |e| <= 2 sigma: {int((np.abs(z) <= 2).sum())}/{z.size} = "
                       f"{100 * np.mean(np.abs(z) <= 2) if z.size else 0:.0f} %")
    if family == "hidden":
        ok = [r for r in rows if math.isfinite(r.get("d_err", math.nan))]
        good = sum(_distance_said(r) for r in ok)
        out.append(f"hidden class: |distance error| <= 3 % or model_mismatch: {good}/{len(ok)}")
        any_f = sum(abs(r["d_err"]) <= 0.03 or bool(r.get("findings")) for r in ok)
        out.append(f"hidden class: |distance error| <= 3 % or any finding (model_mismatch, "
                   f"beyond_range): {any_f}/{len(ok)}")
    c = Counter(r["status"] for r in rows)
    out.append("statuses: " + ", ".join(f"{k} {v}" for k, v in c.most_common()))
    f = Counter(x for r in rows for x in (r.get("findings") or "").split(";") if x)
    if f:
        out.append("findings: " + ", ".join(f"{k} {v}" for k, v in f.most_common()))
    hung = [r for r in rows if "time limit" in (r.get("message") or "")]
    out.append(f"runs the plant had to stop (the task would have hung): {len(hung)}")
    exc = [r for r in rows if r["status"] == "EXCEPTION"]
    out.append(f"uncaught exceptions: {len(exc)}")
    for r in exc:
        out.append(f"  {r['label']} body {r['body_seed']}: {r['exception']}")
    return "\n".join(out)


def _share(hits: int, n: int) -> str:
    return f"{hits}/{n}"


def _distance_said(r: dict[str, Any]) -> bool:
    """A hidden-class run whose distance is within 3 %, or whose result says it is not:
    a ``model_mismatch`` (finding or status), or at 8 m (beyond the class's 1-6 m and
    what the oscillation can measure) a ``beyond_range`` finding."""
    f = r.get("findings") or ""
    far = str(r.get("label", "")).startswith("distance=8") and "beyond_range" in f
    return (abs(r["d_err"]) <= 0.03 or "model_mismatch" in f or r["status"] == "model_mismatch"
            or far)


def acceptance(rows: list[dict[str, Any]], family: str) -> list[tuple[str, bool]]:
    """The issue's acceptance, criterion by criterion: ``(what was measured, met)``.

    Foreign family: >= 98 % land on the platform, every aim within 3 % at >= 200 px and
    6 % at 100 px, no uncaught exception, and the distance's and the landing's 1-sigma
    cover the error (``|e| <= 2 sigma``) in >= 90 % of runs. Hidden class: every distance
    within 3 % or a ``model_mismatch`` (the ``distance=8`` cells, beyond the class's 1-6 m
    and what the oscillation can measure, may say so instead: a ``beyond_range``
    finding), distance coverage >= 90 %. Default jumper: every run lands, within 1 % at
    >= 200 px.
    """
    n = len(rows)
    exc = sum(r["status"] == "EXCEPTION" for r in rows)
    out = [(f"uncaught exceptions: {exc}", exc == 0)]

    def aims(lim: float, sel: Any) -> tuple[int, int]:
        a = [abs(r.get("aim", math.nan)) for r in rows if sel(r)]
        return sum(x <= lim for x in a), len(a)

    def coverage(key: str, std: str | None = None) -> tuple[int, int]:
        if std is None:
            z = [abs(r[key]) for r in rows if math.isfinite(r.get(key, math.nan))]
        else:
            z = [abs(r["aim"]) / r[std] for r in rows if r.get(std, 0) > 0
                 and math.isfinite(r.get("aim", math.nan)) and r.get("success") is not None]
        return sum(x <= 2.0 for x in z), len(z)

    if family in ("foreign", "default"):
        landed = sum(bool(r.get("success")) for r in rows)
        need = 1.0 if family == "default" else 0.98
        out.append((f"landed {_share(landed, n)} (>= {100 * need:g} %)", landed >= need * n))
        lim = 0.01 if family == "default" else 0.03
        hit, m = aims(lim, lambda r: r["resolution"] >= 200)
        out.append((f"|aim| <= {100 * lim:g} % at >= 200 px: {_share(hit, m)}", hit == m))
    if family == "foreign":
        hit, m = aims(0.06, lambda r: r["resolution"] == 100)
        out.append((f"|aim| <= 6 % at 100 px: {_share(hit, m)}", hit == m))
        hit, m = coverage("aim", "aim_std")
        out.append((f"landing 2-sigma coverage {_share(hit, m)} (>= 90 %)", hit >= 0.9 * m))
    if family == "hidden":
        ok = [r for r in rows if math.isfinite(r.get("d_err", math.nan))]
        good = sum(_distance_said(r) for r in ok)
        out.append((f"distance within 3 % or model_mismatch: {_share(good, len(ok))}",
                    good == len(ok)))
    hit, m = coverage("d_z")
    out.append((f"distance 2-sigma coverage {_share(hit, m)} (>= 90 %)", hit >= 0.9 * m))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--family", choices=("foreign", "hidden", "default"), default="foreign")
    ap.add_argument("--render", choices=("projected", "image"), default="projected")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--offsets", type=int, default=3, help="quantisation offsets per cell")
    ap.add_argument("--combos", type=int, default=42, help="random combinations (hidden: runs)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quick", action="store_true", help="every 6th run only")
    ap.add_argument("--csv", help="write every row to this CSV file")
    ap.add_argument("--verbose", action="store_true", help="one line per run")
    ap.add_argument("--latency", type=int, default=0,
                    help="camera dead time in frames, unknown to the task")
    ap.add_argument("--edge-noise", type=float, default=0.0,
                    help="Gaussian reading noise in pixel steps")
    ap.add_argument("--drop-rate", type=float, default=0.0, help="share of frames dropped")
    ap.add_argument("--check", action="store_true",
                    help="exit with status 1 when a criterion of the acceptance is not met")
    a = ap.parse_args()
    cells = build_cells(a.family, a.offsets, a.combos, a.seed)
    if a.quick:
        cells = cells[::6]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=max(1, min(a.jobs, 2))) as ex:
        faults = (a.latency, a.edge_noise, a.drop_rate)
        rows = list(ex.map(_run_star, [(c, a.render, faults) for c in cells]))
    wall = time.perf_counter() - t0
    if a.verbose or len(rows) <= 40:
        for r in rows:
            body = (f" h={r.get('body.camera_height', 0):.2f} drop={r.get('body.line_drop', 0):.2f}"
                    f" lim={r.get('body.limit_time_constant', 0):.3f}"
                    f" fd={r.get('body.flight_damping', 0):.1f}" if a.family == "foreign" else "")
            print(f"{r['label']:<16s} d={r['distance']:.2f} g={r['gravity']:.2f} "
                  f"k={r['gain']:.2f} tau={r['tau']:.3f} res={r['resolution']:3d}{body} "
                  f"{r['status']:<22s} aim {_pct(r.get('aim', math.nan))} d "
                  f"{_pct(r.get('d_err', math.nan))} z {r.get('d_z', math.nan):+6.2f} "
                  f"{r.get('stroke_method') or ''} tilt {r.get('tilt') or ''} (true "
                  f"{r.get('true_shift', math.nan):.1f}%) {r.get('findings') or ''} "
                  f"{(r.get('message') or r.get('exception') or '')[:60]}")
    print(f"\nforeign_jump --family {a.family} --render {a.render} --offsets {a.offsets} "
          f"--combos {a.combos} --seed {a.seed}{' --quick' if a.quick else ''}"
          + (f" --latency {a.latency} --edge-noise {a.edge_noise:g} --drop-rate "
             f"{a.drop_rate:g}" if any(faults) else "") + ": "
          f"{len(rows)} runs in {wall:.0f} s")
    print(summarise(rows, a.family))
    verdict = acceptance(rows, a.family)
    for what, met in verdict:
        print(f"acceptance: {'met   ' if met else 'NOT met'} {what}")
    if a.csv:
        keys = sorted({k for r in rows for k in r if k != "trace"})
        with open(a.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=keys, extrasaction="ignore")
            w.writeheader()
            w.writerows(rows)
    if a.check and not all(met for _, met in verdict):
        sys.exit(1)


if __name__ == "__main__":
    main()
