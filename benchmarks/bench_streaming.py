"""Benchmark: SlidingWindowEstimator per frame vs re-solving the window every frame.

The stream of the paper's touching experiment: frames at 30 fps, commands at 50 Hz,
3 s window (90 frames), estimate every frame. The baseline is the paper's
implementation: keep the last 3 s of frames and commands, interpolate both onto a
uniform 90-sample grid, double-integrate the command by cumulative sums, form the
normal equations ``A^T A x = A^T phi`` and solve them by Cholesky — every frame
(timed with ``scipy.linalg.cho_factor/cho_solve`` and with ``np.linalg.cholesky``; the
faster one is the baseline). The streaming estimator does ``add_control`` /
``add_frame`` / ``estimate()`` (a full :class:`EmbodiedEstimate` with std and
excitation) per frame.

Run: ``python benchmarks/bench_streaming.py``.
"""

from __future__ import annotations

import math
import time
from collections import deque

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from evrctl import SlidingWindowEstimator

FPS = 30.0
RATE_U = 50.0
WINDOW = 3.0
SECONDS = 200.0
A = 0.25 * (2 * math.pi / 3) ** 2


def stream() -> list[tuple[int, float, float]]:
    """Interleaved (kind, t, value) events: 0 = command, 1 = frame."""
    w = 2 * math.pi / 3
    ev = [(0, k / RATE_U, A * math.cos(w * k / RATE_U)) for k in range(int(SECONDS * RATE_U))]
    ev += [
        (1, k / FPS + 1e-4, (1.5 + A / w**2 * (1 - math.cos(w * k / FPS))) / 0.15)
        for k in range(int(SECONDS * FPS))
    ]
    ev.sort(key=lambda e: (e[1], e[0]))
    return ev


def run_streaming(ev: list[tuple[int, float, float]], estimate: bool, std: bool = False) -> float:
    sw = SlidingWindowEstimator(window=WINDOW, expected_rate=FPS)
    add_c, add_f, est = sw.add_control, sw.add_frame, sw.estimate
    n = 0
    t0 = time.perf_counter()
    for kind, t, v in ev:
        if kind == 0:
            add_c(t, v)
        else:
            add_f(t, v)
            if estimate:
                e = est()
                if std and e is not None:
                    _ = e.std.d_over_b
            n += 1
    dt = time.perf_counter() - t0
    assert sw.estimate() is not None
    return dt / n


def run_baseline(ev: list[tuple[int, float, float]], solver: str) -> float:
    m = int(WINDOW * FPS)
    h = 1.0 / FPS
    tf: deque[float] = deque(maxlen=m)
    pf: deque[float] = deque(maxlen=m)
    tu: deque[float] = deque(maxlen=int(WINDOW * RATE_U) + 2)
    uu: deque[float] = deque(maxlen=int(WINDOW * RATE_U) + 2)
    n = 0
    t0 = time.perf_counter()
    for kind, t, v in ev:
        if kind == 0:
            tu.append(t)
            uu.append(v)
            continue
        tf.append(t)
        pf.append(v)
        n += 1
        if len(tf) < m:
            continue
        ta = np.fromiter(tf, float, m)
        grid = ta[-1] - h * np.arange(m - 1, -1, -1)
        pg = np.interp(grid, ta, np.fromiter(pf, float, m))
        ug = np.interp(grid, np.fromiter(tu, float, len(tu)), np.fromiter(uu, float, len(uu)))
        J = np.cumsum(np.cumsum(ug)) * (h * h)
        Am = np.column_stack([np.ones(m), grid - grid[-1], J])
        N = Am.T @ Am
        r = Am.T @ pg
        if solver == "scipy":
            x = cho_solve(cho_factor(N), r)
        else:
            L = np.linalg.cholesky(N)
            x = np.linalg.solve(L.T, np.linalg.solve(L, r))
        assert x.shape == (3,)
    return (time.perf_counter() - t0) / n


def main() -> None:
    ev = stream()
    run_streaming(ev[:2000], True)  # warm-up
    run_baseline(ev[:2000], "numpy")
    # interleave the configurations (the machine may be shared): best of 3 each
    cfg = {
        "full": lambda: run_streaming(ev, True),
        "std": lambda: run_streaming(ev, True, std=True),
        "ingest": lambda: run_streaming(ev, False),
        "scipy": lambda: run_baseline(ev, "scipy"),
        "numpy": lambda: run_baseline(ev, "numpy"),
    }
    best = dict.fromkeys(cfg, float("inf"))
    for _ in range(3):
        for k, f in cfg.items():
            best[k] = min(best[k], f())
    b_name = "scipy" if best["scipy"] < best["numpy"] else "numpy"
    b = best[b_name]
    n_fr = int(SECONDS * FPS)
    us = {k: v * 1e6 for k, v in best.items()}
    print(f"frames: {n_fr} at {FPS:g} fps, commands at {RATE_U:g} Hz, window {WINDOW:g} s")
    print(f"streaming, add + estimate() every frame:        {us['full']:.1f} µs/frame")
    print(f"streaming, add + estimate() + .std every frame: {us['std']:.1f} µs/frame")
    print(f"streaming, add only (estimate on demand):       {us['ingest']:.1f} µs/frame")
    print(f"re-solve 90-sample window by Cholesky (scipy):  {us['scipy']:.1f} µs/frame")
    print(f"re-solve 90-sample window by Cholesky (numpy):  {us['numpy']:.1f} µs/frame")
    print(
        f"ratio baseline ({b_name}) / streaming with estimate every frame: {b / best['full']:.1f}x"
    )
    print(
        f"ratio baseline ({b_name}) / streaming with estimate + std:       {b / best['std']:.1f}x"
    )
    print(f"ratio baseline ({b_name}) / streaming ingest only:  {b / best['ingest']:.1f}x")


if __name__ == "__main__":
    main()
