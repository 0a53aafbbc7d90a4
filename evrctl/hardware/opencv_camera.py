"""Frames from any OpenCV source: a camera device, a video file or a stream URL.

:class:`OpenCVCamera` wraps ``cv2.VideoCapture`` with the small interface the plant
adapters need (``read() -> (t, frame) | None``, ``close()``, context manager). A source
that cannot be opened raises :class:`~evrctl.exceptions.PlantError` at construction;
a stream that stops delivering frames makes :meth:`OpenCVCamera.read` return ``None``
and :attr:`OpenCVCamera.lost` say why - never a stale frame. ``cv2`` is imported when a
camera is created, not when :mod:`evrctl` is imported.

Examples
--------
>>> import tempfile, pathlib
>>> import numpy as np, cv2
>>> path = str(pathlib.Path(tempfile.mkdtemp()) / "clip.avi")
>>> out = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (64, 48))
>>> for i in range(3):
...     _ = out.write(np.full((48, 64, 3), 40 * i, np.uint8))
>>> out.release()
>>> with OpenCVCamera(path) as cam:
...     frames = [cam.read() for _ in range(4)]
>>> [f[1].shape for f in frames[:3]], frames[3], cam.lost
([(48, 64, 3), (48, 64, 3), (48, 64, 3)], None, 'end of file')
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from evrctl.exceptions import ArgumentError, ArgumentTypeError, PlantError
from evrctl.hardware.base import ClosingContext

__all__ = ["OpenCVCamera"]


def _normalise_source(source: int | str | os.PathLike[str]) -> tuple[int | str, str]:
    """Return ``(what VideoCapture gets, kind)`` with kind 'device', 'file' or 'stream'."""
    if isinstance(source, bool):
        raise ArgumentTypeError("source", "source must be a device index, a path or a URL")
    if isinstance(source, int):
        if source < 0:
            raise ArgumentError("source", None, f"device index must be >= 0, got {source}")
        return source, "device"
    if isinstance(source, os.PathLike):
        source = os.fspath(source)
    if not isinstance(source, str) or not source:
        raise ArgumentTypeError(
            "source", f"source must be a device index, a path or a URL, got {source!r}"
        )
    if source.isdigit():
        return int(source), "device"
    if "://" in source:
        return source, "stream"
    if source.startswith("/dev/video"):
        return source, "device"
    if "%" not in source and not Path(source).exists():  # '%04d.png' is an image sequence
        raise PlantError(f"video source {source!r} does not exist")
    return source, "file"


class OpenCVCamera(ClosingContext):
    """A ``cv2.VideoCapture`` source with a clear failure mode.

    Parameters
    ----------
    source : int, str or path-like
        Device index (``0``, or ``"0"``), device path (``/dev/video0``), video file or
        image-sequence pattern, or stream URL (``rtsp://...``, ``http://...``).
    width, height : int, optional
        Requested frame size (set on the capture; devices may ignore it, files always
        do - :attr:`frame_size` reports what is delivered).
    fps : float, optional
        Requested frame rate (devices only).
    api_preference : int, optional
        OpenCV backend (``cv2.CAP_V4L2``, ``cv2.CAP_FFMPEG``...); default: automatic.
    clock : callable, optional
        Time stamp source for :meth:`read`; default ``time.monotonic`` (the clock the
        plant adapters use).

    Raises
    ------
    PlantError
        If the source does not exist or cannot be opened.

    Examples
    --------
    >>> OpenCVCamera("no/such/video.avi")
    Traceback (most recent call last):
    ...
    evrctl.exceptions.PlantError: video source 'no/such/video.avi' does not exist
    >>> cam = OpenCVCamera(0)                   # doctest: +SKIP
    >>> t, frame = cam.read()                   # doctest: +SKIP
    """

    def __init__(
        self,
        source: int | str | os.PathLike[str],
        *,
        width: int | None = None,
        height: int | None = None,
        fps: float | None = None,
        api_preference: int | None = None,
        clock: Callable[[], float] | None = None,
    ) -> None:
        import cv2

        target, kind = _normalise_source(source)
        for name, value in (("width", width), ("height", height)):
            if value is not None and (not isinstance(value, int) or value <= 0):
                raise ArgumentError(name, None, f"{name} must be a positive int, got {value!r}")
        if fps is not None and not (isinstance(fps, int | float) and fps > 0):
            raise ArgumentError("fps", None, f"fps must be positive, got {fps!r}")
        self.source = source
        self.kind = kind
        self._clock = time.monotonic if clock is None else clock
        if api_preference is None:
            cap: Any = cv2.VideoCapture(target)
        else:
            cap = cv2.VideoCapture(target, api_preference)
        if not cap.isOpened():
            cap.release()
            raise PlantError(f"cannot open video source {source!r} ({kind})")
        if width is not None:
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
        if height is not None:
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
        if fps is not None:
            cap.set(cv2.CAP_PROP_FPS, float(fps))
        self._cap: Any = cap
        self._lost: str | None = None
        self._frames = 0
        self._size: tuple[int, int] | None = None

    @property
    def lost(self) -> str | None:
        """Why :meth:`read` returned ``None`` (``"end of file"``, ...), else ``None``."""
        return self._lost

    @property
    def frames_read(self) -> int:
        """Number of frames delivered so far."""
        return self._frames

    @property
    def frame_size(self) -> tuple[int, int] | None:
        """``(width, height)`` of the delivered frames (``None`` before the first)."""
        return self._size

    @property
    def fps(self) -> float:
        """Frame rate reported by the backend (0 when unknown)."""
        if self._cap is None:
            return 0.0
        import cv2

        return float(self._cap.get(cv2.CAP_PROP_FPS))

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` was called."""
        return self._cap is None

    def read(self) -> tuple[float, NDArray[np.uint8]] | None:
        """Next frame as ``(t, frame)`` (BGR ``uint8``), or ``None`` when the stream is lost.

        ``t`` is the ``clock`` time when the frame was returned by the backend. Once a
        read failed, every later read returns ``None`` (no stale frames).

        Raises
        ------
        PlantError
            If the camera was closed.
        """
        if self._cap is None:
            raise PlantError(f"camera {self.source!r} is closed")
        if self._lost is not None:
            return None
        try:
            ok, frame = self._cap.read()
        except Exception as exc:  # cv2.error from a broken backend
            self._lost = f"capture failed: {exc}"
            return None
        t = float(self._clock())
        if not ok or frame is None or frame.size == 0:
            if self.kind == "file":
                self._lost = "end of file"
            elif self.kind == "stream":
                self._lost = "no frame (stream dropped or ended)"
            else:
                self._lost = "no frame (device disconnected or busy)"
            return None
        img = np.asarray(frame, dtype=np.uint8)
        if img.ndim == 2:
            img = np.repeat(img[:, :, None], 3, axis=2)
        self._frames += 1
        self._size = (int(img.shape[1]), int(img.shape[0]))
        return t, img

    def close(self) -> None:
        """Release the capture (idempotent)."""
        if self._cap is not None:
            self._cap.release()
            self._cap = None

