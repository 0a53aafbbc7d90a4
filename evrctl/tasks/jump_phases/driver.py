"""The plant driver every jump phase talks through: commands, frames, timeline, safe stop.

:class:`Recorder` steps a :class:`~evrctl.hardware.base.JumpingPlant` (``reset`` /
``step`` and the optional batched ``step_many`` / ``steps_to_next_frame``,
``set_tilt``, ``set_legs_enabled``, the optional ``leg_extension``) and records every
command as the plant applied it (one per plant step) and every frame (NaN where lost).
It reads ``obs.phi``, ``obs.frame_time``, ``obs.lost``, ``obs.t``, ``obs.u_applied``
and ``obs.contact``; never ``obs.truth``.

Units: ``phi`` in multiples of the distance ``d`` to the line; commands in the plant's
command unit.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from evrctl.exceptions import EvrError, PlantError
from evrctl.hardware.base import JumpingPlant, Observation

if TYPE_CHECKING:
    from evrctl.tasks.jump_phases.identify import Finding

__all__ = ["Abort", "Progress", "Recorder"]

FloatArray = NDArray[np.float64]
Progress = Callable[[float, str], None]

#: Absolute cap on the plant steps of one ``to_frame`` call (10 s at 1 kHz).
MAX_STEPS_PER_FRAME = 10_000


class Abort(EvrError):
    """Ends the task safely with a documented status and a message.

    ``findings`` carries what the phase had found before it stopped (they reach the
    result's ``findings``).

    Examples
    --------
    >>> a = Abort("lost", "no frame")
    >>> a.status, str(a), a.findings
    ('lost', 'no frame', [])
    """

    def __init__(self, status: str, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message
        self.findings: list[Finding] = []


@dataclass
class Recorder:
    """Drives the plant and records every command (1 per plant step) and frame.

    Parameters
    ----------
    plant : JumpingPlant
    max_dropout : float
        Longest gap without a usable frame while :attr:`watch_dropout` is set (s).
    progress : callable, optional
        ``progress(t, phase)`` at phase changes and about every 0.25 s of plant time.

    Examples
    --------
    >>> from evrctl.hardware import MujocoJumper
    >>> rec = Recorder(MujocoJumper(), max_dropout=0.15)
    >>> _ = rec.reset(0)
    >>> rec.begin("wait"); rec.hold(0.0, 0.1); rec.end()
    >>> rec.phases[0][0], round(rec.t, 3), rec.frames()[0].size
    ('wait', 0.1, 7)
    """

    plant: JumpingPlant
    max_dropout: float
    progress: Progress | None = None
    phase: str = ""
    t: float = 0.0
    u_t0: list[float] = field(default_factory=list)
    u_n: list[int] = field(default_factory=list)
    u_v: list[float] = field(default_factory=list)
    f_t: list[float] = field(default_factory=list)
    f_phi: list[float] = field(default_factory=list)
    phases: list[tuple[str, float, float]] = field(default_factory=list)
    last_good: float = 0.0
    watch_dropout: bool = False
    last_obs: Observation | None = None
    n_lost: int = 0
    lost_reason: str | None = None
    stop_log: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.dt = float(self.plant.dt)
        self._many = getattr(self.plant, "step_many", None)
        self._has_next = hasattr(self.plant, "steps_to_next_frame")
        self._t_prog = -math.inf

    # --------------------------------------------------------------- bookkeeping
    def begin(self, name: str) -> None:
        """Start a named phase of the timeline (closing the open one)."""
        if self.phases and math.isnan(self.phases[-1][2]):
            self.end()
        self.phase = name
        self.phases.append((name, self.t, math.nan))
        if self.progress is not None:
            self.progress(self.t, name)

    def end(self) -> None:
        """Close the current phase."""
        if self.phases:
            name, t0, _ = self.phases[-1]
            self.phases[-1] = (name, t0, self.t)

    def reset(self, seed: int | None) -> Observation:
        """Reset the plant and record its first observation."""
        try:
            obs = self.plant.reset(seed=seed)
        except PlantError as exc:
            raise Abort("plant error", f"plant error at reset: {exc}") from exc
        self.t = float(obs.t)
        self._frame(obs)
        self.last_good = self.t
        return obs

    def leg_extension(self) -> float | None:
        """The plant's optional leg position sensing (fraction of the stroke), or None."""
        try:
            v = getattr(self.plant, "leg_extension", None)
        except Exception:  # a sensor that fails is a sensor that is absent
            return None
        if v is None:
            return None
        try:
            x = float(v)
        except (TypeError, ValueError):
            return None
        return x if math.isfinite(x) else None

    @property
    def last_phi(self) -> float:
        """The last frame's reading (NaN when lost or none yet)."""
        return self.f_phi[-1] if self.f_phi else math.nan

    def _frame(self, obs: Observation) -> None:
        self.last_obs = obs
        if self.progress is not None and self.t - self._t_prog >= 0.25:
            self._t_prog = self.t
            self.progress(self.t, self.phase)
        if obs.frame_time is None:
            return
        self.f_t.append(float(obs.frame_time))
        value = math.nan
        if obs.phi is not None:
            arr = np.asarray(obs.phi, dtype=np.float64).reshape(-1)
            value = float(arr[0]) if arr.size else math.nan
        if not math.isfinite(value):
            self.f_phi.append(math.nan)
            self.n_lost += 1
            self.lost_reason = obs.lost or "no measurement"
            if self.watch_dropout and self.t - self.last_good > self.max_dropout:
                raise Abort(
                    "lost",
                    f"target lost during {self.phase!r} at t = {self.t:.3f} s for more than "
                    f"{self.max_dropout:g} s ({self.lost_reason})",
                )
            return
        self.f_phi.append(value)
        self.last_good = float(obs.frame_time)

    def _log(self, t0: float, n: int, obs: Observation) -> None:
        ua = obs.u_applied
        v = math.nan
        if ua is not None:
            arr = np.asarray(ua, dtype=np.float64).reshape(-1)
            v = float(arr[0]) if arr.size else math.nan
        self.u_t0.append(t0)
        self.u_n.append(n)
        self.u_v.append(v if math.isfinite(v) else 0.0)

    def _check(self, u: float) -> float:
        if not math.isfinite(u):
            raise Abort("error", f"non-finite command during {self.phase!r}")
        return u

    def _advance(self, obs: Observation, t0: float) -> None:
        t = float(obs.t)
        if not t > t0:
            raise Abort("plant error", f"the plant clock did not advance during {self.phase!r} "
                        f"({t0:.6g} -> {t:.6g} s)")
        self.t = t

    # --------------------------------------------------------------- stepping
    def step(self, u: float) -> Observation:
        """One plant step with command ``u``."""
        u = self._check(u)
        t0 = self.t
        try:
            obs = self.plant.step(u)
        except PlantError as exc:
            raise Abort("plant error", f"plant error during {self.phase!r}: {exc}") from exc
        self._advance(obs, t0)
        self._log(t0, 1, obs)
        self._frame(obs)
        return obs

    def to_frame(self, u: float, max_steps: int | None = None) -> Observation:
        """Hold ``u`` until the next frame (or ``max_steps``); return the last observation."""
        u = self._check(u)
        limit = MAX_STEPS_PER_FRAME if max_steps is None else min(max(int(max_steps), 1),
                                                                  MAX_STEPS_PER_FRAME)
        if self._many is not None and self._has_next:
            t0 = self.t
            try:
                obs: Observation = self._many(u, limit)
            except PlantError as exc:
                raise Abort("plant error", f"plant error during {self.phase!r}: {exc}") from exc
            self._advance(obs, t0)
            n = max(round((self.t - t0) / self.dt), 1)
            self._log(t0, n, obs)
            self._frame(obs)
            return obs
        obs = self.step(u)
        k = 1
        while obs.frame_time is None and k < limit:
            obs = self.step(u)
            k += 1
        return obs

    def hold(self, u: float, duration: float) -> None:
        """Hold ``u`` for ``duration`` seconds."""
        t_end = self.t + duration - 0.5 * self.dt
        while self.t < t_end:
            n = max(round((t_end - self.t) / self.dt + 0.5), 1)
            self.to_frame(u, n)

    def set_legs(self, enabled: bool) -> None:
        """``plant.set_legs_enabled`` (a plant error is a safe abort)."""
        try:
            self.plant.set_legs_enabled(enabled)
        except PlantError as exc:
            raise Abort("plant error", f"plant error switching the legs during "
                        f"{self.phase!r}: {exc}") from exc

    def set_tilt(self, angle: float) -> None:
        """``plant.set_tilt`` (a plant error is a safe abort)."""
        try:
            self.plant.set_tilt(angle)
        except PlantError as exc:
            raise Abort("plant error", f"plant error tilting during {self.phase!r}: "
                        f"{exc}") from exc

    # --------------------------------------------------------------- data
    def commands(self) -> tuple[FloatArray, FloatArray]:
        """``(t_u, u)``: one sample per plant step (held over ``[t_u, t_u + dt)``)."""
        if not self.u_n:
            return np.zeros(0), np.zeros(0)
        n = np.asarray(self.u_n)
        t0 = np.repeat(np.asarray(self.u_t0), n)
        starts = np.repeat(np.cumsum(n) - n, n)
        k = np.arange(int(n.sum())) - starts
        return t0 + k * self.dt, np.repeat(np.asarray(self.u_v), n)

    def frames(self) -> tuple[FloatArray, FloatArray]:
        """``(t, phi)`` of every frame (NaN where lost)."""
        return np.asarray(self.f_t, dtype=np.float64), np.asarray(self.f_phi, dtype=np.float64)

    def frames_between(self, t0: float, t1: float) -> tuple[FloatArray, FloatArray]:
        """Usable frames with ``t0 <= t <= t1``."""
        t, phi = self.frames()
        m = (t >= t0) & (t <= t1) & np.isfinite(phi)
        return t[m], phi[m]

    def frame_period(self) -> float:
        """Median frame period so far (1/60 s before two frames)."""
        t = np.asarray(self.f_t)
        return float(np.median(np.diff(t))) if t.size > 2 else 1.0 / 60.0

    # --------------------------------------------------------------- safe stop
    def safe_stop(self, attempts: int = 3) -> None:
        """Zero command, then legs off; retried, never raises; :attr:`stop_log` says how.

        Every jump ends here (success or not): the last command the plant receives is
        zero and its legs are switched off, even when a step or the switch fails (each
        is retried ``attempts`` times and every failure is recorded).
        """
        self.watch_dropout = False
        self.progress = None
        actions: tuple[tuple[str, Callable[[], None]], ...] = (
            ("zero command", self._raw_zero),
            ("legs off", lambda: self.plant.set_legs_enabled(False)),
        )
        for name, action in actions:
            for k in range(attempts):
                try:
                    action()
                    break
                except BaseException as exc:
                    self.stop_log.append(f"{name} failed (attempt {k + 1}): "
                                         f"{type(exc).__name__}: {exc}")

    def _raw_zero(self) -> None:
        t0 = self.t
        obs = self.plant.step(0.0)
        self.t = max(float(obs.t), t0)
        self._log(t0, 1, obs)
        self.last_obs = obs
