"""Benchmark: vectorised ``sliding_fit`` vs a loop of per-window least squares.

10^6 frames at 30 fps (9.3 h), 3 s window, commands on the frame clock. The naive
baselines are timed on a subsample of windows and scaled to 10^6:

* ``naive``: for every frame, build the window's regressors ``[1, t - t_e, ∬_{t_e} u]``
  exactly with :func:`evrctl.identification.signals.double_integral` and solve with
  ``np.linalg.lstsq`` (what one writes without the moment algebra);
* ``lstsq only``: the regressors of every window are sliced from precomputed global
  integrals (an affine shift, no integration in the loop) — only ``lstsq`` per window.

Run: ``python benchmarks/bench_sliding.py``.
"""

from __future__ import annotations

import time

import numpy as np

from evrctl import sliding_fit
from evrctl.identification.signals import double_integral, integrals

N = 1_000_000
FPS = 30.0
WINDOW = 3.0
SUB = 2000


def main() -> None:
    rng = np.random.default_rng(0)
    t = np.arange(N) / FPS
    u = 1.0966 * np.cos(2 * np.pi * t / 3) + 0.1 * rng.standard_normal(N)
    phi = 10.0 + 0.5 * double_integral(t, u, t, t0=0.0)[0] + 1e-3 * rng.standard_normal(N)

    sliding_fit(t[:100_000], phi[:100_000], u[:100_000], window=WINDOW)  # warm-up
    runs = []
    for _ in range(3):
        t0 = time.perf_counter()
        sf = sliding_fit(t, phi, u, window=WINDOW, expected_rate=FPS)
        runs.append(time.perf_counter() - t0)
    t_vec = float(np.median(runs))

    s_idx = np.searchsorted(t, t - WINDOW * (1 - 1e-9), side="right")
    frames = rng.choice(np.arange(200, N), SUB, replace=False)
    # naive: exact regressors per window + lstsq
    t0 = time.perf_counter()
    naive = np.empty(SUB)
    for j, e in enumerate(frames):
        s = s_idx[e]
        tw = t[s : e + 1]
        J = double_integral(t[s - 1 : e + 1], u[s - 1 : e + 1], tw, t0=t[e])[0]
        A = np.column_stack([np.ones_like(tw), tw - t[e], J])
        naive[j] = np.linalg.lstsq(A, phi[s : e + 1], rcond=None)[0][2]
    t_naive = (time.perf_counter() - t0) / SUB * N
    # lstsq only: regressors by an affine shift of global integrals
    I1 = integrals(t, u, t, t0=0.0, order=1)[0]
    I2 = double_integral(t, u, t, t0=0.0)[0]
    t0 = time.perf_counter()
    for e in frames:
        s = s_idx[e]
        tw = t[s : e + 1] - t[e]
        J = I2[s : e + 1] - I2[e] - I1[e] * tw
        A = np.column_stack([np.ones_like(tw), tw, J])
        np.linalg.lstsq(A, phi[s : e + 1], rcond=None)
    t_lsq = (time.perf_counter() - t0) / SUB * N

    err = np.max(np.abs(naive / sf.b_over_d[frames] - 1))
    print(
        f"sliding_fit over {N:,} frames: {t_vec:.2f} s median of 3 "
        f"({t_vec / N * 1e6:.2f} µs/frame; runs {', '.join(f'{r:.2f}' for r in runs)} s)"
    )
    print(f"naive loop (exact regressors + lstsq), scaled from {SUB} windows: {t_naive:.1f} s")
    print(f"lstsq-only loop (precomputed regressors), scaled: {t_lsq:.1f} s")
    print(f"ratio vs naive: {t_naive / t_vec:.0f}x; vs lstsq-only: {t_lsq / t_vec:.0f}x")
    print(f"max relative difference of b/d on the subsample: {err:.1e}")


if __name__ == "__main__":
    main()
