"""Uncalibrated jump across a gap of unknown width (the paper's MuJoCo experiment).

The robot knows neither the gap (3 m), its mass (10 kg), the actuator's gain and lag,
nor gravity. It lifts itself, finds its stroke, oscillates for 10 s while watching a red
line on the far platform, identifies the distance, gravity and its leg actuator in
embodied units, calibrates its launch with a vertical test hop, and jumps.

    python examples/jump_demo.py [--render image] [--plot jump.png]
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

from evrctl.hardware import MujocoJumper
from evrctl.tasks import evaluate_jump, jump


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--render", choices=("projected", "image"), default="projected")
    ap.add_argument("--distance", type=float, default=3.0)
    ap.add_argument("--gravity", type=float, default=9.81)
    ap.add_argument("--plot", default=None)
    a = ap.parse_args()
    with MujocoJumper(distance=a.distance, gravity=a.gravity, render=a.render, seed=0) as plant:
        result = jump(plant, seed=0)          # reads only frames and its own commands
        result = evaluate_jump(result)        # ground truth, after the run
    print(result.summary())
    if a.plot:
        import matplotlib

        matplotlib.use("Agg")
        result.plot().savefig(a.plot, dpi=110)
        print(f"figure written to {a.plot}")


if __name__ == "__main__":
    main()
