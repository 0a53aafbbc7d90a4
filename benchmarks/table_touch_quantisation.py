"""Target-width error of the unbiased estimator with pixel-quantised edges (touching setup).

Simulated measurement phase of the paper's touching experiment: camera 1536 px wide with a
120° horizontal field of view at 30 fps, a 15 cm target centred in the image, 10 s of the
paper's 1/3 Hz excitation ``u = 0.25 (2π/3)^2 cos(2π t / 3)`` (commands at 50 Hz, exact
zero-order-hold motion ``s'' = b u`` from rest), edges quantised to integer pixels with a
random sub-pixel offset per run (``round(p + Δ) - Δ``), ``Phi_W = fx / width_px``.
The estimate is :func:`evrctl.fit_unbiased` over the last 3 s (the paper's window) and
over the whole 10 s; the error is ``| |d/b| b / W - 1 |``, mean and max over 20 seeds.

Run: ``python benchmarks/table_touch_quantisation.py``.
"""

from __future__ import annotations

import numpy as np

from evrctl import DoubleIntegrator, fit_unbiased

W = 0.15
F = 1 / 3
A = 0.25 * (2 * np.pi * F) ** 2
FX = (1536 / 2) / np.tan(np.radians(60))
DISTANCES = (0.5, 0.75, 1.0, 1.5, 2.25, 3.5)
GAINS = (0.5, 1.0, 2.0)
SEEDS = 20


def simulate(b: float, z0: float) -> tuple[np.ndarray, ...]:
    t_u = np.arange(0.0, 11.0, 0.02)
    u = A * np.cos(2 * np.pi * F * t_u)
    tf = 0.01 + np.arange(300) / 30
    grid = np.union1d(t_u, tf)
    ug = u[np.searchsorted(t_u, grid, side="right") - 1]
    s = DoubleIntegrator(b=b).simulate(grid, ug).states[0, np.searchsorted(grid, tf)]
    return tf, z0 - s, t_u, u


def errors(b: float, z0: float, seed: int) -> tuple[float, float]:
    tf, Z, t_u, u = simulate(b, z0)
    off = np.random.default_rng(seed).uniform(-0.5, 0.5)
    half = FX * (W / 2) / Z
    width = (np.round(half + off) - off) - (np.round(-half + off) - off)
    phi = FX / width
    last = tf > tf[-1] - 3.0
    e3 = fit_unbiased(tf[last], phi[last], u, t_u).d_over_b
    e10 = fit_unbiased(tf, phi, u, t_u).d_over_b
    return abs(abs(e3) * b / W - 1), abs(abs(e10) * b / W - 1)


def main() -> None:
    print("target-width error (%), unbiased fit, quantised edges, 20 seeds: mean / max")
    head = "".join(f"{'b=' + format(b, 'g'):>26}" for b in GAINS)
    print(f"{'distance':>9} {'window':>7}{head}")
    tot3, tot10 = [], []
    for z0 in DISTANCES:
        rows = {3: "", 10: ""}
        for b in GAINS:
            e = np.array([errors(b, z0, s) for s in range(SEEDS)]) * 100
            tot3.append(e[:, 0])
            tot10.append(e[:, 1])
            rows[3] += f"{e[:, 0].mean():>15.3g} / {e[:, 0].max():>8.3g}"
            rows[10] += f"{e[:, 1].mean():>15.3g} / {e[:, 1].max():>8.3g}"
        print(f"{z0:>8.2f}m {'3 s':>7}{rows[3]}")
        print(f"{'':>9} {'10 s':>7}{rows[10]}")
    r = np.array([np.mean(a) / np.mean(c) for a, c in zip(tot10, tot3, strict=True)])
    print(
        f"whole-phase / 3 s mean error ratio per cell: median {np.median(r):.2f}, "
        f"cells where it falls: {(r < 1).sum()} of {r.size}"
    )
    print(
        "(a 3 s window at 3.5 m with b = 0.5 sees a 19 px target move 0.125 m: the quantised "
        "width is nearly constant, so d/b is unbounded)"
    )


if __name__ == "__main__":
    main()
