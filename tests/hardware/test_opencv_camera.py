"""OpenCVCamera on a small video file written in the test."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from evrctl.exceptions import ArgumentError, ArgumentTypeError, PlantError
from evrctl.hardware.opencv_camera import OpenCVCamera, _normalise_source

cv2 = pytest.importorskip("cv2")

W, H, N = 64, 48, 6


def _frame(i: int) -> np.ndarray:
    """Frame i: a uniform grey level 30 i with a white square whose column is 4 i."""
    img = np.full((H, W, 3), 30 * i, np.uint8)
    img[16:32, 4 * i + 8 : 4 * i + 24] = 255
    return img


@pytest.fixture
def clip(tmp_path: Path) -> Path:
    path = tmp_path / "clip.avi"
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (W, H))
    assert out.isOpened()
    for i in range(N):
        out.write(_frame(i))
    out.release()
    return path


def test_reads_every_frame_then_reports_end_of_file(clip: Path) -> None:
    ticks = iter(np.arange(100) * 0.5)
    with OpenCVCamera(clip, clock=lambda: float(next(ticks))) as cam:
        assert cam.kind == "file" and cam.fps == pytest.approx(30.0)
        got = [cam.read() for _ in range(N)]
        assert cam.lost is None
        assert cam.read() is None and cam.lost == "end of file"
        assert cam.read() is None  # no stale frame afterwards
        assert cam.frames_read == N and cam.frame_size == (W, H)
    assert cam.closed
    for i, item in enumerate(got):
        assert item is not None
        t, img = item
        assert t == 0.5 * i
        assert img.shape == (H, W, 3) and img.dtype == np.uint8
        # content survives MJPG: background level and square position
        assert abs(float(np.median(img[40:, :])) - 30 * i) <= 4
        cols = np.flatnonzero(img[24, :, 0] > (255 + 30 * i) / 2)
        assert abs(cols[0] - (4 * i + 8)) <= 1 and abs(cols[-1] - (4 * i + 23)) <= 1


def test_closed_camera_raises(clip: Path) -> None:
    cam = OpenCVCamera(str(clip), width=320, height=240)  # a file ignores the request
    _t, img = cam.read() or (None, None)
    assert img is not None and img.shape == (H, W, 3)
    cam.close()
    cam.close()
    with pytest.raises(PlantError, match="closed"):
        cam.read()


def test_missing_or_unreadable_source_raises(tmp_path: Path) -> None:
    with pytest.raises(PlantError, match="does not exist"):
        OpenCVCamera(tmp_path / "missing.avi")
    junk = tmp_path / "junk.avi"
    junk.write_bytes(b"this is not a video")
    with pytest.raises(PlantError, match="cannot open"):
        OpenCVCamera(junk)


def test_source_normalisation_and_bad_arguments(clip: Path) -> None:
    assert _normalise_source(0) == (0, "device")
    assert _normalise_source("2") == (2, "device")
    assert _normalise_source("/dev/video3") == ("/dev/video3", "device")
    assert _normalise_source("rtsp://127.0.0.1:8554/cam") == ("rtsp://127.0.0.1:8554/cam", "stream")
    assert _normalise_source(clip) == (str(clip), "file")
    with pytest.raises(ArgumentError):
        _normalise_source(-1)
    with pytest.raises(ArgumentTypeError):
        _normalise_source(True)
    with pytest.raises(ArgumentTypeError):
        _normalise_source(1.5)  # type: ignore[arg-type]
    with pytest.raises(ArgumentError, match="width"):
        OpenCVCamera(clip, width=0)
    with pytest.raises(ArgumentError, match="fps"):
        OpenCVCamera(clip, fps=-1.0)
