"""evrctl: control-systems toolbox for Embodied Visuomotor Representation.

An uncalibrated robot with one camera measures distances, sizes, actuator dynamics and
gravity in units implied by its own actions, and controls itself with them.
"""

from __future__ import annotations

from evrctl import exceptions, tasks
from evrctl.exceptions import (
    ArgumentError,
    ArgumentTypeError,
    EstimationError,
    EvrError,
    ExcitationError,
    InfeasibleJump,
    NonFiniteError,
    NonIncreasingTimeError,
    PlantError,
    ShapeError,
)
from evrctl.hardware import (
    MujocoJumper,
    OpenCVCamera,
    PinholeCamera,
    RoboMasterEP,
    Rover,
    TargetTracker,
)
from evrctl.identification import ImpulseEstimate, ImpulseStd, fit_impulse_response
from evrctl.models import (
    ConvolutionModel,
    DoubleIntegrator,
    ExponentialBasis,
    FIRBasis,
    ImpulseResponse,
    LaggedActuator,
    SimulationResult,
)
from evrctl.synthesis import (
    BodyHull,
    ClearanceDecision,
    EmbodiedPID,
    JumpPlan,
    LaunchVelocity,
    closed_loop,
    closed_loop_poles,
    embodied_kalman_filter,
    embodied_state_feedback,
    fits_through,
    launch_velocity,
    pid_from_bandwidth,
    plan_jump,
    safe_contact_speed,
)
from evrctl.tasks import ClearResult, TouchResult, measure_body

__version__ = "0.1.0"

__all__ = [
    "ArgumentError",
    "ArgumentTypeError",
    "BodyHull",
    "ClearResult",
    "ClearanceDecision",
    "ConvolutionModel",
    "DoubleIntegrator",
    "EmbodiedPID",
    "EstimationError",
    "EvrError",
    "ExcitationError",
    "ExponentialBasis",
    "FIRBasis",
    "ImpulseEstimate",
    "ImpulseResponse",
    "ImpulseStd",
    "InfeasibleJump",
    "JumpPlan",
    "LaggedActuator",
    "LaunchVelocity",
    "MujocoJumper",
    "NonFiniteError",
    "NonIncreasingTimeError",
    "OpenCVCamera",
    "PinholeCamera",
    "PlantError",
    "RoboMasterEP",
    "Rover",
    "ShapeError",
    "SimulationResult",
    "TargetTracker",
    "TouchResult",
    "__version__",
    "closed_loop",
    "closed_loop_poles",
    "embodied_kalman_filter",
    "embodied_state_feedback",
    "exceptions",
    "fit_impulse_response",
    "fits_through",
    "launch_velocity",
    "measure_body",
    "pid_from_bandwidth",
    "plan_jump",
    "safe_contact_speed",
    "tasks",
]
