"""Benchmark of the simulated rover and the synthetic camera + vision path.

Prints, measured in this run:

* projected rover: control steps per second and the ratio against real time
  (50 steps per simulated second; target >= 50x);
* image rover: ratio against real time (a frame rendered and measured every 1/30 s);
* one 1536x864 frame: render, measure (tracker window / whole frame), in ms.

Run: ``python benchmarks/bench_rover.py``
"""

from __future__ import annotations

import math
import time

import numpy as np

from evrctl.hardware.camera import PinholeCamera, Rectangle
from evrctl.hardware.rover import TARGET_BGR, TARGET_HSV, Rover
from evrctl.hardware.vision import TargetTracker, measure_width

AMP, OMEGA = 0.25 * (2 * math.pi / 3) ** 2, 2 * math.pi / 3


def rover_ratio(render: str, seconds: float) -> tuple[float, float]:
    rover = Rover(distance=1.5, render=render, seed=0)  # type: ignore[arg-type]
    rover.reset(seed=0)
    n = round(seconds / rover.dt)
    u = [[AMP * math.cos(OMEGA * k * rover.dt), 0.0] for k in range(n)]
    t0 = time.perf_counter()
    for uk in u:
        rover.step(uk)
    wall = time.perf_counter() - t0
    return n / wall, seconds / wall


def best_ms(fn, repeat: int = 50) -> float:  # type: ignore[no-untyped-def]
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def main() -> None:
    sps, ratio = rover_ratio("projected", 60.0)
    print(f"projected rover: {sps:,.0f} steps/s  -> {ratio:,.0f}x real time (target >= 50x)")
    _, ratio_img = rover_ratio("image", 10.0)
    print(f"image rover (render + vision every frame): {ratio_img:,.1f}x real time")

    cam = PinholeCamera(1536, 864, fov=120.0, seed=0)
    lo, hi = TARGET_HSV
    for z in (0.5, 1.5, 3.5):
        rect = Rectangle(0.05, 0.0, z, 0.15, 0.2, TARGET_BGR)
        frame = cam.render([rect])
        tracker = TargetTracker("width", hsv_low=lo, hsv_high=hi, fx=cam.fx, cx=cam.cx)
        tracker.measure(frame)
        t_render = best_ms(lambda rect=rect: cam.render([rect]))
        t_track = best_ms(lambda frame=frame, tracker=tracker: tracker.measure(frame))
        t_full = best_ms(
            lambda frame=frame: measure_width(frame, hsv_low=lo, hsv_high=hi, fx=cam.fx,
                                              cx=cam.cx), repeat=15)
        print(
            f"1536x864 frame, 15 cm target at {z} m: render {t_render:.2f} ms, "
            f"measure (tracker window) {t_track:.2f} ms, render+measure "
            f"{t_render + t_track:.2f} ms; whole-frame measure {t_full:.2f} ms "
            f"(window speed-up {t_full / t_track:.0f}x)"
        )


if __name__ == "__main__":
    main()
