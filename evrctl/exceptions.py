"""Exceptions raised by evrctl.

Every error evrctl raises derives from :class:`EvrError`, so ``except EvrError``
catches all of them. Argument problems additionally derive from the built-in
:class:`ValueError` or :class:`TypeError` so that generic code keeps working, and
they name the offending argument and, where there is one, the offending index.

Examples
--------
>>> import numpy as np
>>> from evrctl.exceptions import NonIncreasingTimeError
>>> err = NonIncreasingTimeError("t", 3, "t[3] = 0.1 is not greater than t[2] = 0.2")
>>> isinstance(err, ValueError), err.argument, err.index
(True, 't', 3)
"""

from __future__ import annotations

__all__ = [
    "ArgumentError",
    "ArgumentTypeError",
    "EstimationError",
    "EvrError",
    "ExcitationError",
    "InfeasibleJump",
    "NonFiniteError",
    "NonIncreasingTimeError",
    "PlantError",
    "ShapeError",
]


class EvrError(Exception):
    """Base class of every error raised by evrctl."""


class ExcitationError(EvrError):
    """The input does not excite the model enough for a unique estimate.

    Parameters
    ----------
    message : str
        Human-readable explanation; should state the measured figure and the threshold.
    figure : float, optional
        The measured excitation figure (e.g. the minimum eigenvalue of the normalised Gram
        matrix, or a predicted relative standard deviation).
    threshold : float, optional
        The threshold that ``figure`` failed to reach.
    """

    def __init__(self, message: str, figure: float | None = None, threshold: float | None = None):
        super().__init__(message)
        self.figure = figure
        self.threshold = threshold


class EstimationError(EvrError):
    """A solver failed or the estimation problem is infeasible.

    Parameters
    ----------
    message : str
        Explanation, including the solver's status where there is one.
    status : str, optional
        Solver status string.
    solver : str, optional
        Name of the solver that ran.
    """

    def __init__(self, message: str, status: str | None = None, solver: str | None = None):
        super().__init__(message)
        self.status = status
        self.solver = solver


class InfeasibleJump(EvrError):
    """The actuator, time budget or stroke cannot deliver the requested launch.

    Parameters
    ----------
    message : str
        Explanation.
    achievable : float, optional
        The largest launch speed (embodied units) that the constraints allow, if known.
    requested : float, optional
        The requested launch speed.
    """

    def __init__(
        self, message: str, achievable: float | None = None, requested: float | None = None
    ):
        super().__init__(message)
        self.achievable = achievable
        self.requested = requested


class PlantError(EvrError):
    """A plant adapter lost its device, its frames or its target, or refused a command."""


class ArgumentError(EvrError, ValueError):
    """An argument has an invalid value.

    Parameters
    ----------
    argument : str
        Name of the offending argument.
    index : int or tuple of int, optional
        Offending index inside the argument, if the problem is local to one element.
    message : str, optional
        Explanation; a default naming the argument and index is built when omitted.
    """

    def __init__(
        self,
        argument: str,
        index: int | tuple[int, ...] | None = None,
        message: str | None = None,
    ):
        if message is None:
            where = f" at index {index}" if index is not None else ""
            message = f"invalid value for argument {argument!r}{where}"
        super().__init__(message)
        self.argument = argument
        self.index = index


class ShapeError(ArgumentError):
    """An argument has the wrong shape or its length does not match another argument."""


class NonFiniteError(ArgumentError):
    """An argument contains NaN or infinite values where finite ones are required."""


class NonIncreasingTimeError(ArgumentError):
    """A time vector is not strictly increasing."""


class ArgumentTypeError(EvrError, TypeError):
    """An argument has the wrong type.

    Parameters
    ----------
    argument : str
        Name of the offending argument.
    message : str
        Explanation.
    """

    def __init__(self, argument: str, message: str):
        super().__init__(message)
        self.argument = argument
