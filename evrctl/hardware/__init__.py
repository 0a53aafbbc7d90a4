"""Plant adapters: the world the loop talks to (simulators, cameras, robots)."""

from __future__ import annotations

from evrctl.hardware.camera import PinholeCamera, Rectangle, horizontal_line
from evrctl.hardware.opencv_camera import OpenCVCamera
from evrctl.hardware.robomaster import AccelerationEmulator, LinkStatus, RoboMasterEP
from evrctl.hardware.vision import (
    Measurement,
    TargetTracker,
    measure_line,
    measure_opening,
    measure_width,
)

__all__ = [
    "AccelerationEmulator",
    "LinkStatus",
    "Measurement",
    "OpenCVCamera",
    "PinholeCamera",
    "Rectangle",
    "RoboMasterEP",
    "TargetTracker",
    "horizontal_line",
    "measure_line",
    "measure_opening",
    "measure_width",
]
