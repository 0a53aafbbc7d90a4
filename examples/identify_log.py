"""
Identify a recorded log
=======================

``evrctl identify`` fits a log of your own robot (see the *Log format* page).  Here it
runs on the two logs shipped with evrctl, which the simulators recorded
(``examples/make_example_logs.py``): the rover's touching oscillation, fitted with the
unbiased double-integrator estimator (eq. (embodieddoubleintestunbiased)), and the
jumper's multisine oscillation, fitted with a first-order lag and gravity
(eq. (jumpingproblem)).  The same fits from a shell::

    evrctl identify evrctl/data/rover_touch.csv --controls evrctl/data/rover_touch_controls.csv
    evrctl identify evrctl/data/jumper_oscillation.npz --model first-order --plot fit.png

This example is fast already; ``--fast`` / ``EVRCTL_FAST=1`` changes nothing.
"""

from __future__ import annotations

import matplotlib.pyplot as plt

from evrctl.identify_cli import example_log, identify, load_log

# %%
# The rover: ``phi = Z / w`` of a 15 cm target, ``b = 2``.  Positive ``u`` drives toward
# the target (decreasing ``phi``), so the signed estimate of ``d/b`` is negative; its
# magnitude is the target's width in embodied units, 0.15 / 2 = 0.075.
rover = load_log(example_log("rover_touch.csv"), controls=example_log("rover_touch_controls.csv"))
fit = identify(rover, "double-integrator")
print(fit["estimate"].summary())
print(f"width: {abs(fit['estimate'].d_over_b):.5f} embodied units (truth 0.07500)")

# %%
# A 3 s sliding window, as on the robot: the estimate at every frame.
sliding = identify(rover, "double-integrator", window=3.0)["estimate"]
fig = sliding.plot()
plt.show()

# %%
# The jumper: distance 3 m and gravity 9.81 m/s^2 with ``b = 0.2`` are 15 and 49.05
# embodied units; the lag's time constant is 0.1 s.
jumper = load_log(example_log("jumper_oscillation.npz"))
est = identify(jumper, "first-order")["estimate"]
print(est.summary())
fig = est.plot()
plt.show()
