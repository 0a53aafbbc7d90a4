"""Safe contact speed, body hull from touches, and clearance decisions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from evrctl.exceptions import ArgumentError, ShapeError
from evrctl.synthesis.contact import BodyHull, ClearanceDecision, fits_through, safe_contact_speed


def test_safe_contact_speed_target_size_recipe() -> None:
    # the Supplementary's example: 0.5 m target, 0.2 m/s -> 0.4 d per second
    assert safe_contact_speed(target_size_m=0.5, safe_speed_mps=0.2) == pytest.approx(0.4)
    # a robot with b = 2 estimates the 0.5 m target as d/b = 0.25 embodied units
    v = safe_contact_speed(target_size_m=0.5, safe_speed_mps=0.2, target_size_embodied=0.25)
    assert v == pytest.approx(0.1)
    assert v * 2.0 == pytest.approx(0.2)  # back in m/s with the true b: the designer's speed


def test_safe_contact_speed_force_recipe_and_errors() -> None:
    assert safe_contact_speed(u_max=3.0, alpha=0.2, T=0.05) == pytest.approx(0.03)
    with pytest.raises(ArgumentError, match="not both"):
        safe_contact_speed(u_max=1.0, alpha=1.0, T=1.0, target_size_m=1.0)
    with pytest.raises(ArgumentError, match="missing"):
        safe_contact_speed(u_max=1.0, alpha=1.0)
    with pytest.raises(ArgumentError, match="safe_speed_mps"):
        safe_contact_speed(target_size_m=0.5)
    with pytest.raises(ArgumentError, match="positive"):
        safe_contact_speed(u_max=-1.0, alpha=1.0, T=1.0)
    with pytest.raises(ArgumentError):
        safe_contact_speed()


def test_hull_of_rectangle_touches() -> None:
    # camera 0.1 behind the front of a 0.4 x 0.3 body, centred laterally
    front, back, half = 0.1, 0.3, 0.15
    angles = [0.0, math.pi / 2, math.pi, -math.pi / 2]
    hull = BodyHull.from_touches(angles, [front, half, back, half])
    assert hull.dimension == 2
    assert hull.width(0.0) == pytest.approx(2 * half)  # sweeping forward
    assert hull.width(math.pi / 2) == pytest.approx(front + back)  # sweeping sideways
    assert hull.width([0.0, 1.0]) == pytest.approx(front + back)  # vector direction
    assert hull.extent(0.0) == pytest.approx(front)
    assert hull.area == pytest.approx(0.5 * (front + back) * 2 * half)  # the inscribed rhombus
    d = hull.to_dict()
    assert len(d["vertices"]) == 4 and "BodyHull" in hull.summary()


def test_degenerate_hulls() -> None:
    two = BodyHull.from_touches([math.pi / 2, -math.pi / 2], [0.12, 0.14])
    assert two.dimension == 1 and two.vertices.shape == (2, 2) and two.area == 0.0
    assert two.width(0.0) == pytest.approx(0.26)
    three = BodyHull.from_touches(
        [math.pi / 2, -math.pi / 2, 0.0], [0.12, 0.14, 0.2], include_camera=False
    )
    assert three.dimension == 2
    assert three.width(0.0) == pytest.approx(0.26)
    one = BodyHull.from_touches([0.0], [0.2], include_camera=False)
    assert one.dimension == 0 and one.width(0.0) == 0.0
    with pytest.raises(ShapeError):
        BodyHull.from_touches([0.0, 1.0], [0.2])
    with pytest.raises(ArgumentError, match="distances"):
        BodyHull.from_touches([0.0, 1.0], [0.2, -0.1])


@pytest.mark.parametrize("b", [0.5, 1.0, 2.0])
@pytest.mark.parametrize("body_m", [0.24, 0.32])
def test_clearance_decisions_at_five_percent(b: float, body_m: float) -> None:
    # everything in embodied units of the robot's own gain b: metres / b
    left = 0.45 * body_m / b
    right = 0.55 * body_m / b
    hull = BodyHull.from_touches([math.pi / 2, -math.pi / 2], [left, right])
    width = body_m / b
    wider = fits_through(hull, 1.05 * width)
    narrower = fits_through(hull, 0.95 * width)
    assert isinstance(wider, ClearanceDecision)
    assert bool(wider) and wider.clearance == pytest.approx(0.05 * width)
    assert not bool(narrower) and narrower.clearance < 0
    # a margin of 10 % of the width turns the 5 % wider opening down
    assert not fits_through(hull, 1.05 * width, margin=0.1 * width)
    # the float form agrees
    assert bool(fits_through(width, 1.05 * width)) and not fits_through(width, 0.95 * width)


def test_clearance_in_oblique_direction() -> None:
    hull = BodyHull.from_touches([0.0, math.pi / 2, math.pi, -math.pi / 2], [0.2, 0.1, 0.2, 0.1])
    direction = np.array([1.0, 1.0])
    w = hull.width(direction)
    assert w == pytest.approx(0.4 / math.sqrt(2.0))  # vertices (+-0.2, 0), (0, +-0.1)
    assert bool(fits_through(hull, 1.05 * w, direction=direction))
    assert not bool(fits_through(hull, 0.95 * w, direction=direction))
