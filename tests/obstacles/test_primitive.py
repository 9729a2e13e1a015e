"""Primitive distances against coal, dense sampling and finite differences."""

from __future__ import annotations

import math

import coal
import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import minimize

from posture.obstacles import (
    Box,
    Cone,
    Cylinder,
    HalfSpace,
    NCylinder,
    NEllipsoid,
    Plane,
    Point,
    Primitive,
    Sphere,
)
from posture.obstacles.poses import rotation_with_z

ROTATION = pin.rpy.rpyToMatrix(0.3, -0.2, 0.7)
ORIGIN = np.array([0.1, -0.2, 0.3])
POSE = pin.SE3(ROTATION, ORIGIN)
HALF = np.array([0.3, 0.2, 0.1])


def _request() -> coal.DistanceRequest:
    request = coal.DistanceRequest()
    request.gjk_tolerance = 1e-12
    return request


def coal_shape(prim: Primitive) -> tuple[coal.ShapeBase, coal.Transform3s]:
    """The coal shape and world placement of a primitive (coal's cone is centred)."""
    if isinstance(prim, Box):
        return coal.Box(*(2.0 * prim.half_extents)), coal.Transform3s(ROTATION, ORIGIN)
    if isinstance(prim, Cylinder):
        return coal.Cylinder(prim.radius, prim.length), coal.Transform3s(ROTATION, ORIGIN)
    if isinstance(prim, Cone):
        centre = ORIGIN + ROTATION @ np.array([0.0, 0.0, 0.5 * prim.height])
        return coal.Cone(prim.radius, prim.height), coal.Transform3s(ROTATION, centre)
    if isinstance(prim, Sphere):
        return coal.Sphere(prim.radius), coal.Transform3s(ROTATION, ORIGIN)
    raise AssertionError(prim)


def coal_point(prim: Primitive, p: np.ndarray) -> float:
    shape, placement = coal_shape(prim)
    result = coal.DistanceResult()
    point = coal.Transform3s(np.eye(3), np.asarray(p, dtype=float))
    return coal.distance(shape, placement, coal.Sphere(0.0), point, _request(), result)


def coal_capsule(prim: Primitive, a: np.ndarray, b: np.ndarray, radius: float) -> float:
    shape, placement = coal_shape(prim)
    length = float(np.linalg.norm(b - a))
    capsule = coal.Capsule(radius, length)
    where = coal.Transform3s(rotation_with_z(b - a), 0.5 * (a + b))
    result = coal.DistanceResult()
    return coal.distance(shape, placement, capsule, where, _request(), result)


def world(p: np.ndarray) -> np.ndarray:
    return ROTATION @ np.asarray(p, dtype=float) + ORIGIN


BOX = Box(half_extents=HALF, pose=POSE)
CYLINDER = Cylinder(radius=0.2, length=0.5, pose=POSE)
CONE = Cone(radius=0.2, height=0.5, pose=POSE)
SPHERE = Sphere(radius=0.2, pose=POSE)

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


def fd_point_gradient(prim: Primitive, p: np.ndarray, h: float = 1e-6) -> np.ndarray:
    grad = np.zeros(3)
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        grad[i] = (prim.point_distance(p + e).distance - prim.point_distance(p - e).distance) / (
            2 * h
        )
    return grad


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


# Simple primitives -----------------------------------------------------------------------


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


# Envelopes (eqs. 21-22) ------------------------------------------------------------------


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
            _request(),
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
