"""Cylinder and cone: the equations of Appendices II and III."""

from __future__ import annotations

import math

import pytest

from posture.obstacles import (
    Cone,
    Cylinder,
)


def test_cone_surface_is_eq_a3_1():
    """Eq. A3-1: rho = z sin(beta) + (sqrt(x^2 + y^2) - r) cos(beta) on the surface case."""
    cone = Cone(radius=0.2, height=0.5)
    beta = cone.half_angle
    assert math.tan(beta) == pytest.approx(0.2 / 0.5)
    x, y, z = 0.25, 0.1, 0.2
    found = cone.point_distance([x, y, z])
    assert found.feature == "surface"
    expected = z * math.sin(beta) + (math.hypot(x, y) - 0.2) * math.cos(beta)
    assert found.distance == pytest.approx(expected, abs=1e-14)


def test_cylinder_edge_gradient_is_eq_a2_2():
    """Eq. A2-2/A2-3: [zeta x / rho, zeta y / rho, (z - h/2) / rho], zeta = (s - r) / s."""
    cyl = Cylinder(radius=0.2, length=0.5)
    x, y, z = 0.3, 0.1, 0.4
    found = cyl.point_distance([x, y, z])
    rho = found.distance
    s2, dz, r2 = x * x + y * y, z - 0.25, 0.04
    zeta = (s2 + dz * dz - r2 - rho * rho) / (s2 + dz * dz + r2 - rho * rho)
    assert found.gradient == pytest.approx([zeta * x / rho, zeta * y / rho, dz / rho], abs=1e-12)
    # The torus equation A2-1 holds at that distance.
    lhs = (s2 + dz * dz - r2 - rho * rho) ** 2
    assert lhs == pytest.approx(4 * r2 * (rho * rho - dz * dz), abs=1e-14)
