"""Point, sphere, half-space and plane: Euclidean distances, the face case."""

from __future__ import annotations

import numpy as np
import pytest

from posture.obstacles import (
    HalfSpace,
    Plane,
    Point,
    Sphere,
)


def test_point_and_sphere_are_euclidean():
    rng = np.random.default_rng(0)
    centre = np.array([0.3, 0.1, -0.2])
    point, ball = Point(pose=centre), Sphere(radius=0.1, pose=centre)
    for _ in range(20):
        a, b = rng.normal(size=3), rng.normal(size=3)
        lams = np.linspace(0, 1, 20001)
        dense = np.min(np.linalg.norm(a + lams[:, None] * (b - a) - centre, axis=1))
        assert point.segment_distance(a, b).distance == pytest.approx(dense, abs=1e-7)
        assert ball.segment_distance(a, b, 0.05).distance == pytest.approx(dense - 0.15, abs=1e-7)
        p = rng.normal(size=3)
        assert ball.point_distance(p).distance == pytest.approx(
            np.linalg.norm(p - centre) - 0.1, abs=1e-15
        )


def test_half_space_and_plane():
    floor = HalfSpace(pose={"position": [0.0, 0.0, -0.9], "axis": [0.0, 0.0, 1.0]})
    assert floor.point_distance([0.2, 0.3, -0.5]).distance == pytest.approx(0.4)
    assert floor.point_distance([0.2, 0.3, -1.0]).distance == pytest.approx(-0.1)
    found = floor.segment_distance([0.0, 0.0, -0.2], [0.1, 0.0, -0.7], 0.05)
    assert found.distance == pytest.approx(0.15) and found.lam == 1.0
    assert found.grad_end == pytest.approx([0.0, 0.0, 1.0])
    wall = Plane(pose={"position": [0.5, 0.0, 0.0], "axis": [1.0, 0.0, 0.0]})
    assert wall.point_distance([0.3, 0.0, 0.0]).distance == pytest.approx(0.2)
    assert wall.point_distance([0.8, 0.0, 0.0]).distance == pytest.approx(0.3)
    crossing = wall.segment_distance([0.3, 0.0, 0.0], [0.9, 0.0, 0.0])
    assert crossing.distance == pytest.approx(0.0) and crossing.lam == pytest.approx(1.0 / 3.0)
    assert crossing.normal == pytest.approx([-1.0, 0.0, 0.0])  # back to the start's side
