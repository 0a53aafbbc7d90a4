"""Plant adapters: the world the loop talks to (simulators, cameras, robots)."""

from __future__ import annotations

from evrctl.hardware.camera import PinholeCamera, Rectangle, horizontal_line
from evrctl.hardware.mujoco_jumper import Flight, MujocoJumper
from evrctl.hardware.opencv_camera import OpenCVCamera
from evrctl.hardware.robomaster import AccelerationEmulator, LinkStatus, RoboMasterEP
from evrctl.hardware.rover import Rover, body_extent
from evrctl.hardware.vision import (
    Measurement,
    TargetTracker,
    measure_line,
    measure_opening,
    measure_width,
)

__all__ = [
    "AccelerationEmulator",
    "Flight",
    "LinkStatus",
    "Measurement",
    "MujocoJumper",
    "OpenCVCamera",
    "PinholeCamera",
    "Rectangle",
    "RoboMasterEP",
    "Rover",
    "TargetTracker",
    "body_extent",
    "horizontal_line",
    "measure_line",
    "measure_opening",
    "measure_width",
]
