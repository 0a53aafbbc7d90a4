"""The paper's one-factor jumping sweep (+ lunar and Martian gravity) through ``evrctl.tasks.jump``.

Each cell varies one factor from the defaults (d = 3 m, tau = 0.1 s, 200 px, T = 10 s,
g = 9.81, gain 1) and runs the whole uncalibrated task on the MuJoCo jumper; the table
reports the estimate errors (vs truth, after the run), the test-hop correction and the
aim error at first foot contact.

    python benchmarks/sweep_jump.py [--render projected|image] [--jobs 2] [--seed 0]
"""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

DEFAULTS: dict[str, Any] = {"distance": 3.0, "tau": 0.1, "resolution": 200, "T": 10.0,
                            "gravity": 9.81, "gain": 1.0}
SWEEP: list[tuple[str, list[Any]]] = [
    ("distance", [1.0, 2.0, 3.0, 4.0]),
    ("tau", [0.05, 0.1, 0.15, 0.2]),
    ("resolution", [100, 200, 300, 600]),
    ("T", [6.0, 8.0, 10.0, 15.0]),
    ("gravity", [0.5 * 9.81, 9.81, 1.5 * 9.81, 2.0 * 9.81, 1.62, 3.71]),
    ("gain", [0.5, 1.0, 1.5, 2.0]),
]


def run_cell(args: tuple[str, Any, str, int]) -> dict[str, Any]:
    factor, value, render, seed = args
    os.environ.setdefault("MUJOCO_GL", "egl")
    from evrctl.hardware.mujoco_jumper import MujocoJumper
    from evrctl.tasks.jump import evaluate_jump, jump

    p = dict(DEFAULTS)
    p[factor] = value
    t0 = time.perf_counter()
    with MujocoJumper(distance=p["distance"], gravity=p["gravity"], tau=p["tau"],
                      gain=p["gain"], resolution=int(p["resolution"]), render=render,
                      seed=seed) as plant:
        res = evaluate_jump(jump(plant, oscillation_time=p["T"], seed=seed))
    o = res.outcome
    hop = res.hops[-1].correction if res.hops else float("nan")
    return {
        "factor": factor, "value": value, "status": res.status,
        "aim": None if o is None or o.aim_error is None else o.aim_error,
        "success": bool(o is not None and o.success),
        "d_err": (o.errors.get("distance") if o else None),
        "g_err": (o.errors.get("gravity") if o else None),
        "tau_err": (o.errors.get("tau") if o else None),
        "hop": hop, "rounds": len(res.rounds), "wall": time.perf_counter() - t0,
        "message": res.message,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--render", default="projected", choices=("projected", "image"))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    cells = [(f, v, a.render, a.seed) for f, vals in SWEEP for v in vals]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=a.jobs) as ex:
        rows = list(ex.map(run_cell, cells))
    def pct(x: float | None) -> str:
        return "   n/a" if x is None else f"{100 * x:+6.2f}"

    print(f"one-factor jumping sweep ({a.render} render, seed {a.seed})")
    print(f"{'factor':<10s} {'value':>7s} {'status':<8s} {'aim %':>7s} {'d err %':>8s} "
          f"{'g err %':>8s} {'tau err %':>9s} {'hop x':>7s} {'rounds':>6s} {'wall s':>6s}")
    n_ok = 0
    worst: dict[str, float] = {}
    for r in rows:
        n_ok += r["success"]
        if r["aim"] is not None:
            key = "res100" if (r["factor"] == "resolution" and r["value"] == 100) else "others"
            worst[key] = max(worst.get(key, 0.0), abs(r["aim"]))
        print(f"{r['factor']:<10s} {r['value']:>7g} {r['status']:<8s} {pct(r['aim']):>7s} "
              f"{pct(r['d_err']):>8s} {pct(r['g_err']):>8s} {pct(r['tau_err']):>9s} "
              f"{r['hop']:7.4f} {r['rounds']:6d} {r['wall']:6.2f}")
        if not r["success"]:
            print(f"    -> {r['message']}")
    print(f"landed on the platform: {n_ok}/{len(rows)}; worst |aim error|: "
          + ", ".join(f"{k} {100 * v:.2f} %" for k, v in worst.items())
          + f"; total {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
