"""Reproduce the paper's Tables 1 and 2 (touching and clearing accuracy) on the Rover.

Paper set-up: 1536x864 camera, 120 degrees, 30 fps, 0.1 s command latency, target
15 cm; Table 1 varies the initial distance (50 ... 350 cm) and b; Table 2 the target
width (3.75, 7.5, 15 cm) and the opening width (12.5, 25, 37.5 cm) at 150 cm. Each
trial touches the target twice (panned left and right); the body width is the sum of
the two extents (the paper's observable width, 19.1 cm), the target width error is
taken over both touches. Openings use ``clear`` on a rover without a pan turning
radius (body 25.4 cm) and also check the decision. Truth is read only here, after the
runs.

Run::

    python benchmarks/table_touch.py                  # image render, 5 trials per cell
    python benchmarks/table_touch.py --render projected --trials 2
    python benchmarks/table_touch.py --estimator paper     # the paper's pipeline, same runs

Prints mean absolute errors (%) next to the paper's values and the acceptance limit
(half the paper's value).
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import time
from typing import Any

import numpy as np

DIST = [0.5, 0.75, 1.0, 1.5, 2.25, 3.5]
BS = [0.5, 1.0, 2.0]
MIN_DIST = {0.5: 0.5, 1.0: 0.75, 2.0: 1.5}
PAPER_T1_TARGET: dict[float, list[float | None]] = {0.5: [1.00, 0.61, 1.37, 4.62, 7.42, 20.80],
                   1.0: [None, 0.66, 1.17, 3.05, 5.91, 3.61],
                   2.0: [None, None, None, 14.87, 7.00, 6.53]}
PAPER_T1_BODY: dict[float, list[float | None]] = {0.5: [4.51, 6.08, 5.33, 2.33, 7.19, 21.28],
                 1.0: [None, 6.00, 6.90, 3.16, 11.52, 6.08],
                 2.0: [None, None, None, 12.30, 2.01, 3.66]}
WIDTHS = [0.0375, 0.075, 0.15]
OPENINGS = [0.125, 0.25, 0.375]
PAPER_T2_TARGET = {0.5: [13.00, 11.45, 5.45], 1.0: [5.25, 6.91, 1.10], 2.0: [14.79, 36.85, 13.15]}
PAPER_T2_OPEN = {0.5: [8.22, 2.21, 3.16], 1.0: [7.03, 2.91, 2.20], 2.0: [16.99, 14.96, 17.52]}
PAPER_T2_BODY = {0.5: [19.88, 4.74, 4.14], 1.0: [21.39, 8.98, 5.69], 2.0: [12.57, 20.66, 10.07]}


def touch_trial(job: tuple[float, float, float, int, Any, Any]) -> dict[str, Any]:
    """Left and right touches of one trial; errors in percent."""
    from evrctl.hardware.rover import Rover
    from evrctl.tasks.touch import touch

    b, dist, width, seed, render, estimator = job
    tw, ext, truth_ext, status, speeds = [], [], [], [], []
    for i, side in enumerate(("left", "right")):
        s = 1000 * seed + 17 * i + int(100 * dist) + int(1000 * width)
        rover = Rover(b=b, distance=dist, target_width=width, approach=side, render=render,
                      seed=s)
        res = touch(rover, seed=s, estimator=estimator)
        status.append(res.status)
        tw.append(res.target_width)
        ext.append(res.body_extent)
        truth_ext.append(rover.body_extent / b)
        speeds.append(res.contact_speed)
    body = ext[0] + ext[1]
    body_true = truth_ext[0] + truth_ext[1]
    return {
        "b": b, "dist": dist, "width": width, "status": status,
        "target_err": [100.0 * abs(w * b / width - 1.0) for w in tw],
        "body_err": 100.0 * abs(body / body_true - 1.0),
        "speed": speeds,
    }


def open_trial(job: tuple[float, float, int, Any]) -> dict[str, Any]:
    """One clearing trial on an opening (body 25.4 cm, no pan turning radius)."""
    from evrctl.hardware.rover import Rover
    from evrctl.tasks.clear import clear

    b, ow, seed, render = job
    s = 5000 + 1000 * seed + int(1000 * ow)
    rover = Rover(b=b, distance=1.5, target="opening", opening_width=ow, pan_radius=0.0,
                  render=render, seed=s)
    res = clear(rover, body_width=0.254 / b, seed=s)
    final = rover.step([0.0, 0.0]).truth
    return {"b": b, "ow": ow, "status": res.status,
            "err": 100.0 * abs(res.opening_width * b / ow - 1.0),
            "fits": res.fits, "truth_fits": 0.254 < ow, "passed": bool(final["passed"]),
            "collided": bool(final["collided"])}


def _cell(v: float | None, limit: float | None) -> str:
    if v is None:
        return f"{'-':>16}"
    mark = "" if limit is None else (" ok" if v <= limit else " XX")
    return f"{v:>13.3f}{mark:3}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--render", choices=("image", "projected"), default="image")
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--estimator", choices=("batch", "paper"), default="batch",
                    help="paper: the paper's pipeline (3 s window, u as acceleration) as a "
                         "baseline")
    args = ap.parse_args()
    t0 = time.perf_counter()
    est = args.estimator
    t1_jobs = [(b, d, 0.15, k, args.render, est) for b in BS for d in DIST
               if d >= MIN_DIST[b] for k in range(args.trials)]
    t2_jobs = [(b, 1.5, w, k, args.render, est) for b in BS for w in WIDTHS if w != 0.15
               for k in range(args.trials)]
    o_jobs = [(b, ow, k, args.render) for b in BS for ow in OPENINGS for k in range(args.trials)]
    with mp.get_context("fork").Pool(args.processes) as pool:
        r1 = pool.map(touch_trial, t1_jobs + t2_jobs, chunksize=1)
        r2 = pool.map(open_trial, o_jobs, chunksize=1)
    wall = time.perf_counter() - t0

    def agg(rows: list[dict[str, Any]], key: str) -> float:
        vals: list[float] = []
        for r in rows:
            v = r[key]
            vals.extend(v if isinstance(v, list) else [v])
        return float(np.mean(vals)) if vals else math.nan

    n_fail = sum(1 for r in r1 for s in r["status"] if s != "ok")
    worst_ratio = 0.0
    print(f"estimator={est}, render={args.render}, {args.trials} trials per cell, "
          f"wall {wall:.0f} s, "
          f"{len(r1) * 2} touches ({n_fail} not ok), {len(r2)} clearing runs")
    print("\nTable 1: mean abs error (%) ours | paper | limit (paper/2)")
    t1: list[tuple[str, str, dict[float, list[float | None]]]] = [
        ("target width", "target_err", PAPER_T1_TARGET), ("body width", "body_err", PAPER_T1_BODY)]
    for title, key, paper in t1:
        print(f"\n{title:<14}" + "".join(f"{int(d * 100):>10} cm" for d in DIST))
        for b in BS:
            ours, pap = [], []
            for j, d in enumerate(DIST):
                rows = [r for r in r1 if r["b"] == b and r["dist"] == d and r["width"] == 0.15]
                p = paper[b][j]
                v = agg(rows, key) if rows and p is not None else None
                ours.append(_cell(v, None if p is None else p / 2))
                pap.append(f"{'-' if p is None else f'{p:.2f}':>13}   ")
                if v is not None and p is not None:
                    worst_ratio = max(worst_ratio, v / (p / 2))
            print(f"b={b:<4} ours  " + "".join(ours))
            print(f"{'':6} paper " + "".join(pap))
    print("\nTable 2 (150 cm): mean abs error (%) ours | paper")
    hdr = "".join(f"{w * 100:>12.2f} cm" for w in WIDTHS)
    print(f"\n{'target width':<14}{hdr}")
    t2: list[tuple[str, dict[float, list[float]], str]] = [
        ("target_err", PAPER_T2_TARGET, "target"), ("body_err", PAPER_T2_BODY, "body")]
    for key, paper2, title in t2:
        print(f"-- {title} width error")
        for b in BS:
            ours, pap = [], []
            for j, w in enumerate(WIDTHS):
                rows = [r for r in r1 if r["b"] == b and r["dist"] == 1.5 and r["width"] == w]
                v = agg(rows, key)
                p = paper2[b][j]
                ours.append(_cell(v, p / 2))
                pap.append(f"{p:>13.2f}   ")
                worst_ratio = max(worst_ratio, v / (p / 2))
            print(f"b={b:<4} ours  " + "".join(ours))
            print(f"{'':6} paper " + "".join(pap))
    print(f"\n{'opening width':<14}" + "".join(f"{o * 100:>12.1f} cm" for o in OPENINGS))
    n_dec = n_ok = 0
    for b in BS:
        ours, pap = [], []
        for j, ow in enumerate(OPENINGS):
            rows = [r for r in r2 if r["b"] == b and r["ow"] == ow]
            v = agg(rows, "err")
            p = PAPER_T2_OPEN[b][j]
            ours.append(_cell(v, p / 2))
            pap.append(f"{p:>13.2f}   ")
            worst_ratio = max(worst_ratio, v / (p / 2))
            for r in rows:
                n_dec += 1
                good = r["fits"] == r["truth_fits"] and (r["passed"] == r["truth_fits"])
                n_ok += int(good and not r["collided"])
        print(f"b={b:<4} ours  " + "".join(ours))
        print(f"{'':6} paper " + "".join(pap))
    sp = [s for r in r1 for s in r["speed"] if math.isfinite(s)]
    print(f"\nclearing decisions correct and carried out (passed iff fits, no collision): "
          f"{n_ok}/{n_dec}")
    print(f"measured approach speed before contact (embodied units/s, commanded 0.3): "
          f"mean {np.mean(sp):.3f}, min {np.min(sp):.3f}, max {np.max(sp):.3f}")
    print(f"worst cell: ours / limit = {worst_ratio:.3f} (<= 1 passes; limit = paper / 2)")


if __name__ == "__main__":
    main()
