"""Primitive distances against coal, dense sampling and finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from posture.obstacles import (
    Box,
    Cone,
    Cylinder,
    Primitive,
)
from tests.obstacles.reference import (
    BOX,
    CONE,
    CYLINDER,
    ORIGIN,
    SPHERE,
    coal_capsule,
    coal_point,
    fd_point_gradient,
    world,
)

# (primitive, local point, expected case of Appendices I-III)
POINT_CASES = [
    (BOX, [0.5, 0.05, 0.02], "face"),
    (BOX, [0.5, 0.4, 0.0], "edge"),
    (BOX, [0.5, 0.4, 0.3], "vertex"),
    (CYLINDER, [0.35, 0.1, 0.1], "circular_surface"),
    (CYLINDER, [0.35, 0.0, 0.4], "circular_edge"),
    (CYLINDER, [0.05, 0.05, 0.4], "planar_face"),
    (CONE, [0.2, 0.0, 0.2], "surface"),
    (CONE, [0.3, 0.0, -0.05], "circular_edge"),
    (CONE, [0.0, 0.05, 0.7], "apex"),
    (CONE, [0.05, 0.0, -0.1], "base"),
    (SPHERE, [0.3, 0.1, -0.1], "surface"),
]

# (primitive, local m1, local m2, radius, expected case)
SEGMENT_CASES = [
    (BOX, [-0.1, 0.0, 0.3], [0.1, 0.05, 0.25], 0.02, "face"),
    (BOX, [0.6, 0.25, -0.05], [0.35, 0.5, 0.05], 0.02, "edge"),
    (BOX, [0.5, 0.5, 0.5], [0.6, 0.3, 0.4], 0.0, "vertex"),
    (BOX, [0.45, -0.3, 0.05], [0.40, 0.1, -0.02], 0.05, "face"),
    (CYLINDER, [0.4, -0.3, 0.0], [0.4, 0.3, 0.1], 0.03, "circular_surface"),
    (CYLINDER, [0.4, -0.3, 0.45], [0.4, 0.3, 0.35], 0.03, "circular_edge"),
    (CYLINDER, [-0.1, 0.0, 0.4], [0.1, 0.05, 0.3], 0.0, "planar_face"),
    (CONE, [0.25, -0.2, 0.2], [0.25, 0.2, 0.25], 0.02, "surface"),
    (CONE, [-0.1, 0.0, 0.8], [0.1, 0.0, 0.8], 0.02, "apex"),
    (CONE, [0.3, -0.3, -0.05], [0.3, 0.3, -0.1], 0.0, "circular_edge"),
    (CONE, [-0.05, 0.0, -0.1], [0.05, 0.02, -0.2], 0.01, "base"),
    (SPHERE, [0.4, -0.3, 0.0], [0.3, 0.3, 0.1], 0.05, "surface"),
]


@pytest.mark.parametrize(("prim", "local", "case"), POINT_CASES)
def test_point_distance_matches_coal_in_every_case(prim, local, case):
    p = world(local)
    found = prim.point_distance(p)
    assert found.feature == case
    assert found.distance == pytest.approx(coal_point(prim, p), abs=1e-8)
    # The closest point is on the surface at that distance, along the gradient.
    assert np.linalg.norm(p - found.closest) == pytest.approx(found.distance, abs=1e-12)
    assert found.closest + found.distance * found.gradient == pytest.approx(p, abs=1e-12)


@pytest.mark.parametrize(("prim", "a", "b", "radius", "case"), SEGMENT_CASES)
def test_segment_distance_matches_coal_in_every_case(prim, a, b, radius, case):
    m1, m2 = world(a), world(b)
    found = prim.segment_distance(m1, m2, radius)
    assert found.feature == case
    assert found.distance == pytest.approx(coal_capsule(prim, m1, m2, radius), abs=1e-8)
    assert found.point == pytest.approx(m1 + found.lam * (m2 - m1))
    assert 0.0 <= found.lam <= 1.0


def test_link_parallel_to_a_face_or_the_axis():
    """A link parallel to a face (box) or to the axis (cylinder): a whole range of minimisers."""
    for prim, a, b, expected in (
        (BOX, [0.45, -0.1, 0.05], [0.45, 0.1, -0.02], 0.15),
        (CYLINDER, [0.35, 0.0, -0.1], [0.35, 0.0, 0.2], 0.15),
    ):
        m1, m2 = world(a), world(b)
        found = prim.segment_distance(m1, m2, 0.01)
        assert found.distance == pytest.approx(expected - 0.01, abs=1e-12)
        assert found.distance == pytest.approx(coal_capsule(prim, m1, m2, 0.01), abs=1e-8)


@pytest.mark.parametrize("prim", [BOX, CYLINDER, CONE, SPHERE], ids=lambda p: p.kind)
def test_random_capsules_match_coal(prim):
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(150):
        a, b = ORIGIN + 0.5 * rng.normal(size=3), ORIGIN + 0.5 * rng.normal(size=3)
        radius = float(rng.uniform(0.0, 0.05))
        found = prim.segment_distance(a, b, radius)
        if found.distance < 1e-3:
            continue  # overlapping: coal reports a penetration depth, another quantity
        assert found.distance == pytest.approx(coal_capsule(prim, a, b, radius), abs=1e-8)
        checked += 1
    assert checked > 60


# Dense sampling of the surfaces, for points inside (where coal's EPA is not exact) ---------


def surface_samples(prim: Primitive, n: int = 161) -> np.ndarray:
    """Points on the primitive's surface, in its frame."""
    pts = []
    if isinstance(prim, Box):
        h = prim.half_extents
        for axis in range(3):
            u, v = [i for i in range(3) if i != axis]
            gu, gv = np.meshgrid(np.linspace(-h[u], h[u], n), np.linspace(-h[v], h[v], n))
            for side in (-1.0, 1.0):
                face = np.zeros((gu.size, 3))
                face[:, u], face[:, v], face[:, axis] = gu.ravel(), gv.ravel(), side * h[axis]
                pts.append(face)
    elif isinstance(prim, Cylinder):
        ang, z = np.meshgrid(np.linspace(0, 2 * np.pi, 4 * n), np.linspace(-0.25, 0.25, n))
        r = prim.radius
        pts.append(np.column_stack([r * np.cos(ang.ravel()), r * np.sin(ang.ravel()), z.ravel()]))
        ang, rad = np.meshgrid(np.linspace(0, 2 * np.pi, 4 * n), np.linspace(0, r, n))
        for side in (-1.0, 1.0):
            disc = [rad.ravel() * np.cos(ang.ravel()), rad.ravel() * np.sin(ang.ravel())]
            pts.append(np.column_stack([*disc, np.full(ang.size, side * 0.5 * prim.length)]))
    elif isinstance(prim, Cone):
        ang, t = np.meshgrid(np.linspace(0, 2 * np.pi, 4 * n), np.linspace(0, 1, n))
        rad = prim.radius * (1.0 - t.ravel())
        lateral = [rad * np.cos(ang.ravel()), rad * np.sin(ang.ravel()), prim.height * t.ravel()]
        pts.append(np.column_stack(lateral))
        ang, rad = np.meshgrid(np.linspace(0, 2 * np.pi, 4 * n), np.linspace(0, prim.radius, n))
        disc = [rad.ravel() * np.cos(ang.ravel()), rad.ravel() * np.sin(ang.ravel())]
        pts.append(np.column_stack([*disc, np.zeros(ang.size)]))
    return np.vstack(pts)


@pytest.mark.parametrize("prim", [BOX, CYLINDER, CONE], ids=lambda p: p.kind)
def test_inside_points_match_dense_sampling(prim):
    rng = np.random.default_rng(3)
    samples = surface_samples(prim)
    checked = 0
    for _ in range(60):
        local = rng.uniform(-0.3, 0.3, size=3) * [1.0, 1.0, 0.8] + [0.0, 0.0, 0.05]
        found = prim.point_distance(world(local))
        if found.distance >= -1e-3:
            continue
        assert found.feature == "inside"
        depth = float(np.min(np.linalg.norm(samples - local, axis=1)))
        # The grid over-estimates the depth by at most half a cell diagonal.
        assert -found.distance == pytest.approx(depth, abs=4e-3)
        assert -found.distance <= depth + 1e-12
        checked += 1
    assert checked >= 5


@pytest.mark.parametrize("prim", [BOX, CYLINDER, CONE, SPHERE], ids=lambda p: p.kind)
def test_intersecting_segments_match_dense_sampling(prim):
    rng = np.random.default_rng(11)
    lams = np.linspace(0.0, 1.0, 4001)
    checked = 0
    for _ in range(40):
        a, b = ORIGIN + 0.4 * rng.normal(size=3), ORIGIN + 0.4 * rng.normal(size=3)
        found = prim.segment_distance(a, b)
        if found.distance > -1e-3:
            continue
        dense = min(prim.point_distance(a + s * (b - a)).distance for s in lams)
        # Never above the sampled minimum; below it by at most one sample step's slope.
        assert found.distance <= dense + 1e-12
        assert found.distance >= dense - np.linalg.norm(b - a) / 4000
        checked += 1
    assert checked >= 5


# Gradients -------------------------------------------------------------------------------


@pytest.mark.parametrize(("prim", "local", "case"), POINT_CASES)
def test_point_gradient_matches_finite_differences(prim, local, case):
    p = world(local)
    assert prim.point_distance(p).gradient == pytest.approx(fd_point_gradient(prim, p), abs=1e-7)


@pytest.mark.parametrize(("prim", "a", "b", "radius", "case"), SEGMENT_CASES)
def test_segment_gradients_match_finite_differences(prim, a, b, radius, case):
    m1, m2 = world(a), world(b)
    found = prim.segment_distance(m1, m2, radius)
    h = 1e-6
    for which, grad in ((0, found.grad_start), (1, found.grad_end)):
        fd = np.zeros(3)
        for i in range(3):
            e = np.zeros(3)
            e[i] = h
            ends_p = [m1 + e, m2] if which == 0 else [m1, m2 + e]
            ends_m = [m1 - e, m2] if which == 0 else [m1, m2 - e]
            fd[i] = (
                prim.segment_distance(*ends_p, radius).distance
                - prim.segment_distance(*ends_m, radius).distance
            ) / (2 * h)
        assert grad == pytest.approx(fd, abs=1e-6)
    # Danskin: the two gradients share the normal, split by lambda.
    assert found.grad_start + found.grad_end == pytest.approx(found.normal)
    assert np.linalg.norm(found.normal) == pytest.approx(1.0)


def test_inside_gradients_match_finite_differences():
    for prim, local in ((BOX, [0.2, 0.05, 0.02]), (CYLINDER, [0.1, 0.05, 0.0])):
        p = world(local)
        assert prim.point_distance(p).gradient == pytest.approx(
            fd_point_gradient(prim, p), abs=1e-7
        )
    p = world([0.02, 0.01, 0.3])  # inside the cone, nearest to the cone surface
    assert CONE.point_distance(p).gradient == pytest.approx(fd_point_gradient(CONE, p), abs=1e-7)
