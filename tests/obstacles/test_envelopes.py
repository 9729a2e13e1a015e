"""The n-ellipsoid and n-cylinder envelopes (eqs. 21-22) against optimisation and coal."""

from __future__ import annotations

import math

import coal
import numpy as np
import pytest
from scipy.optimize import minimize

from posture.obstacles import (
    NCylinder,
    NEllipsoid,
)
from tests.obstacles.reference import (
    BOX,
    HALF,
    ORIGIN,
    POSE,
    ROTATION,
    coal_request,
    fd_point_gradient,
    world,
)


def _envelope_reference(prim, p: np.ndarray, rng: np.random.Generator) -> float:
    """Distance by SLSQP on the implicit surface, from several sampled starts."""
    axes, exps = prim._axes()

    def implicit(y):
        return np.sum(np.abs(y / axes) ** exps) - 1.0

    best = math.inf
    for _ in range(6):
        u = rng.normal(size=3)
        y0 = u / (implicit(u) + 1.0) ** (1.0 / exps.max())
        res = minimize(
            lambda y: np.sum((y - p) ** 2),
            y0,
            jac=lambda y: 2 * (y - p),
            constraints=[{"type": "eq", "fun": implicit}],
            method="SLSQP",
            options={"ftol": 1e-15, "maxiter": 500},
        )
        if res.success and abs(implicit(res.x)) < 1e-9:
            best = min(best, math.sqrt(res.fun))
    return best


@pytest.mark.parametrize(
    "prim",
    [NEllipsoid(half_extents=[0.3, 0.2, 0.1], n=4), NCylinder(radii=[0.2, 0.1], half_length=0.3)],
    ids=["n_ellipsoid", "n_cylinder"],
)
def test_envelope_distance_matches_constrained_optimisation(prim):
    rng = np.random.default_rng(5)
    checked = 0
    while checked < 6:
        p = 0.4 * rng.normal(size=3)
        found = prim.point_distance(p)
        if found.feature == "inside":
            continue
        assert found.distance == pytest.approx(_envelope_reference(prim, p, rng), abs=1e-7)
        assert found.gradient == pytest.approx(fd_point_gradient(prim, p), abs=1e-6)
        checked += 1


def test_n_ellipsoid_with_n_1_is_coal_ellipsoid():
    prim = NEllipsoid(half_extents=[0.3, 0.2, 0.1], n=1, pose=POSE)
    shape = coal.Ellipsoid(0.3, 0.2, 0.1)
    rng = np.random.default_rng(2)
    for _ in range(10):
        p = ORIGIN + 0.5 * rng.normal(size=3)
        found = prim.point_distance(p)
        if found.distance <= 1e-3:
            continue
        result = coal.DistanceResult()
        expected = coal.distance(
            shape,
            coal.Transform3s(ROTATION, ORIGIN),
            coal.Sphere(0.0),
            coal.Transform3s(np.eye(3), p),
            coal_request(),
            result,
        )
        assert found.distance == pytest.approx(expected, abs=1e-7)


def test_n_ellipsoid_tends_to_the_box():
    """Eq. 21 lies between the box scaled by 3^(-1/2n) and the box, so it tends to it."""
    p = world([0.5, 0.35, 0.2])
    box = BOX.point_distance(p).distance
    ns = (2, 4, 16, 64)
    errors = [
        NEllipsoid(half_extents=HALF, n=n, pose=POSE).point_distance(p).distance - box for n in ns
    ]
    assert errors == sorted(errors, reverse=True)
    for n, err in zip(ns, errors, strict=True):
        assert 0.0 <= err <= (1.0 - 3.0 ** (-1.0 / (2 * n))) * np.linalg.norm(HALF) + 1e-12
    assert errors[-1] < 0.003


def test_envelope_segments_and_inside_estimate():
    prim = NCylinder(radii=[0.2, 0.1], half_length=0.3, n=4)
    a, b = np.array([0.5, 0.3, 0.2]), np.array([-0.4, 0.35, -0.1])
    found = prim.segment_distance(a, b)
    lams = np.linspace(0, 1, 2001)
    dense = min(prim.point_distance(a + s * (b - a)).distance for s in lams)
    assert found.distance <= dense + 1e-12
    assert found.distance == pytest.approx(dense, abs=1e-6)
    # Inside, the depth estimate never exceeds the true depth (1-Lipschitz, zero on the
    # surface): checked against the shortest exit along 200 directions (>= the depth).
    for local in ([0.05, 0.02, 0.1], [0.0, 0.0, 0.0], [0.15, 0.0, 0.25]):
        inside = prim.point_distance(local)
        assert inside.feature == "inside" and inside.distance < 0.0
        assert -inside.distance <= -_ray_exit(prim, np.array(local)) + 1e-9


def _ray_exit(prim, p: np.ndarray) -> float:
    """Minus the smallest distance to the surface along 200 directions (an upper bound)."""
    rng = np.random.default_rng(0)
    axes, exps = prim._axes()
    best = math.inf
    for u in rng.normal(size=(200, 3)):
        u /= np.linalg.norm(u)
        lo, hi = 0.0, 1.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            inside = np.sum(np.abs((p + mid * u) / axes) ** exps) <= 1.0
            lo, hi = (mid, hi) if inside else (lo, mid)
        best = min(best, lo)
    return -best
