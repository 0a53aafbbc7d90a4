"""
Regenerate the example logs shipped in ``evrctl/data``
======================================================

``evrctl identify`` ships two small logs recorded from the simulators, in the format of
the *Log format* page:

* ``rover_touch.csv`` + ``rover_touch_controls.csv`` — 10 s of the paper's touching
  oscillation, ``u = A cos(2 pi t / 3)`` with ``A = 0.25 (2 pi / 3)^2``, on the simulated
  rover with an ideal acceleration interface (``b = 2``, 15 cm target at 1.5 m, 30 fps
  camera, 50 Hz commands); ``phi = Z / w`` (1 / normalised width).  Ground truth:
  ``d/b = 0.15 / 2 = 0.075`` (signed ``b/d = -13.33``: positive ``u`` drives toward the
  target, decreasing ``phi``).
* ``jumper_oscillation.npz`` — the MuJoCo jumper's measurement oscillation about
  mid-stroke, a 0.2–1.6 Hz multisine (so that the basis model's DC gain is determined)
  held by a PID on the camera measurement (60 fps line row, 1 kHz force command).  Ground truth
  in embodied units: distance ``3 / 0.2 = 15``, gravity ``9.81 / 0.2 = 49.05``.

Run ``python examples/make_example_logs.py`` to rewrite them; with ``--fast`` (or
``EVRCTL_FAST=1``, as in the documentation build) it writes shorter logs to a temporary
directory instead.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

import evrctl as ev

FAST = "--fast" in sys.argv or os.environ.get("EVRCTL_FAST", "") not in ("", "0")
DATA = Path(tempfile.mkdtemp()) if FAST else Path(ev.__file__).resolve().parent / "data"


def rover_log(out: Path, duration: float = 10.0, seed: int = 3) -> None:
    """The touching oscillation of an ideal-acceleration rover (leak, lag, latency 0)."""
    amp, omega = 0.25 * (2 * math.pi / 3) ** 2, 2 * math.pi / 3
    rover = ev.Rover(b=2.0, distance=1.5, leak=0.0, tau=0.0, latency=0.0, seed=seed)
    obs = rover.reset(seed=seed)
    dt = rover.dt if hasattr(rover, "dt") else 0.02
    frames = [(obs.frame_time, obs.phi)]
    t_u, u = [], []
    for k in range(round(duration / dt)):
        cmd = amp * math.cos(omega * k * dt)
        t_u.append(k * dt)
        u.append(cmd)
        obs = rover.step([cmd, 0.0])
        if obs.phi is not None and obs.frame_time is not None:
            frames.append((obs.frame_time, obs.phi))
    rover.close()
    with (out / "rover_touch.csv").open("w") as fh:
        fh.write("# evrctl example log: simulated rover, touching oscillation (b = 2, target "
                 "0.15 m at 1.5 m); phi = Z / w\n# commands: rover_touch_controls.csv\n")
        fh.write("t,phi\n")
        for tf, p in frames:
            fh.write(f"{tf:.6f},{p:.9g}\n")
    with (out / "rover_touch_controls.csv").open("w") as fh:
        fh.write("t_u,u\n")
        for tk, uk in zip(t_u, u, strict=True):
            fh.write(f"{tk:.6f},{uk:.9g}\n")


FREQS = (0.2, 0.35, 0.6, 1.0, 1.6)  # Hz: a multisine, so the basis model's DC gain is pinned


def _reference(t: float, amp: float) -> tuple[float, float]:
    """Multisine position reference (Schroeder phases) and its derivative."""
    n = len(FREQS)
    r = rd = 0.0
    for k, f in enumerate(FREQS):
        ph = -math.pi * k * (k + 1) / n
        w = 2.0 * math.pi * f
        r += math.sin(w * t + ph) / n
        rd += w * math.cos(w * t + ph) / n
    return 1.15 * amp * r, 1.15 * amp * rd


def jumper_log(out: Path, duration: float = 12.0, seed: int = 0) -> None:
    """The jumper's multisine oscillation about mid-stroke, held by a PID on ``phi``.

    The PID acts on the camera measurement (``phi`` relative to the first frame, in
    multiples of ``d``) with the hover force as feed-forward: this script is the
    simulator side, it only has to produce a log a robot could have recorded.
    """
    plant = ev.MujocoJumper(seed=seed, render="projected")
    obs = plant.reset(seed=seed)
    phi0 = float(obs.phi)
    frames = [(0.0 if obs.frame_time is None else obs.frame_time, 0.0)]
    t_u, u = [], []
    kp, kd, ki, hover = 200.0, 60.0, 50.0, 10.0 * 9.81 / 2.0
    mid, amp, ramp = 0.25 / 3.0, 0.125 / 3.0, 2.0   # mid-stroke, 1/4 stroke (in d = 3 m)
    integ = last_phi = dphi = last_t = 0.0
    for k in range(round((ramp + duration) / plant.dt)):
        t = k * plant.dt
        if t < ramp:   # raised-cosine ramp to mid-stroke, then the oscillation
            r = mid * 0.5 * (1.0 - math.cos(math.pi * t / ramp))
            rd = mid * 0.5 * math.pi / ramp * math.sin(math.pi * t / ramp)
        else:
            r, rd = _reference(t - ramp, amp)
            r0, _ = _reference(0.0, amp)
            fade = min(1.0, (t - ramp) / 1.0)   # blend in over 1 s from the ramp's end
            r = mid + fade * (r - r0)
            rd = fade * rd
        e = r - last_phi
        cmd = max(hover + kp * e + kd * (rd - dphi) + ki * integ, 0.0)
        t_u.append(t)
        u.append(cmd)
        obs = plant.step(np.array([cmd]))
        if obs.phi is not None and obs.frame_time is not None:
            ph = float(obs.phi) - phi0
            h = obs.frame_time - last_t
            if h > 0.0:
                dphi = 0.7 * dphi + 0.3 * (ph - last_phi) / h
                integ += e * h
            last_phi, last_t = ph, obs.frame_time
            frames.append((obs.frame_time, ph))
    plant.close()
    f = np.asarray(frames)
    np.savez_compressed(out / "jumper_oscillation.npz", t=f[:, 0], phi=f[:, 1],
                        t_u=np.asarray(t_u), u=np.asarray(u))


if __name__ == "__main__" or FAST:
    rover_log(DATA, duration=4.0 if FAST else 10.0)
    jumper_log(DATA, duration=3.0 if FAST else 12.0)
    for p in sorted(DATA.glob("*_*.*")):
        print(f"{p.name}: {p.stat().st_size / 1024:.1f} kB")
