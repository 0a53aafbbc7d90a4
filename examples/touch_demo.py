"""Uncalibrated touching and clearing on the simulated rover (the paper's Figs. 4-8).

The rover does not know its gain ``b``, its size, or the size of anything it sees. It
touches a target with its left and right sides to learn its width in the embodied
unit of its own action, then measures an opening, decides whether it fits, and drives
through (or stops in front). Ground truth is printed only for comparison, after each
run.

Run::

    python examples/touch_demo.py                 # fast projected render
    python examples/touch_demo.py --render image --b 2 --opening 0.22
"""

from __future__ import annotations

import argparse

import matplotlib

from evrctl.hardware.rover import Rover
from evrctl.tasks import clear, measure_body, touch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--b", type=float, default=1.0, help="the gain the robot does not know")
    ap.add_argument("--distance", type=float, default=1.5, help="target distance (m)")
    ap.add_argument("--opening", type=float, default=0.30, help="opening width (m)")
    ap.add_argument("--render", choices=("projected", "image"), default="projected")
    ap.add_argument("--plot", default="touch_demo.png", help="figure of the first touch")
    args = ap.parse_args()
    b = args.b

    # 1. one touch, with the paper's figures (measurement phase and approach)
    rover = Rover(b=b, distance=args.distance, approach="left", render=args.render,
                  pan_radius=0.0, seed=0)
    res = touch(rover, seed=0)
    print(res.summary())
    print(f"truth: target width {0.15 / b:.4g}, body extent {rover.body_extent / b:.4g} "
          f"(embodied units = metres / b)\n")
    matplotlib.use("Agg")
    res.plot(truth={"target_width": 0.15 / b, "body_extent": rover.body_extent / b}).savefig(
        args.plot, dpi=100)
    print(f"figure written to {args.plot}\n")

    # 2. the body hull from a left and a right touch (a turning-radius-free pan mount)
    hull = measure_body(lambda d: Rover(b=b, distance=0.75, approach=d, render=args.render,
                                        pan_radius=0.0, seed=1), ("left", "right"), seed=1)
    print(f"body width {hull.width(0.0):.4g} embodied units (truth {0.254 / b:.4g})\n")

    # 3. clear an opening
    gate = Rover(b=b, target="opening", opening_width=args.opening, render=args.render,
                 pan_radius=0.0, lateral_offset=0.05, seed=2)
    out = clear(gate, hull, seed=2)
    print(out.summary())
    final = gate.step([0.0, 0.0]).truth
    print(f"truth: opening {args.opening / b:.4g}, fits {0.254 < args.opening}, "
          f"passed {final['passed']}, collided {final['collided']}")


if __name__ == "__main__":
    main()
