"""Plant adapters: the world the loop talks to (simulators, cameras, robots)."""

from __future__ import annotations

from evrctl.hardware.opencv_camera import OpenCVCamera
from evrctl.hardware.robomaster import AccelerationEmulator, LinkStatus, RoboMasterEP

__all__ = [
    "AccelerationEmulator",
    "LinkStatus",
    "OpenCVCamera",
    "RoboMasterEP",
]
