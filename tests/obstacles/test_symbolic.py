"""The obstacle callbacks of posture.obstacles.symbolic: compiled rows against the Python path."""

from __future__ import annotations

import numpy as np
import pytest

from posture.humans import Human
from posture.obstacles import (
    Box,
    ClearanceConstraint,
    Cylinder,
    HalfSpace,
    LinearMotionPose,
    Obstacle,
    ObstaclePotential,
    Plane,
    Point,
    Sphere,
    symbolic,
)
from posture.obstacles.pairs import LinkPairs

CENTRE = np.array([0.35, -0.25, 0.1])  # [m] in front of the right shoulder
POSE = {"position": CENTRE.tolist(), "rpy": [0.3, -0.2, 0.4]}
ARM = ("right_upper_arm", "right_forearm", "right_hand")
#: Values and Jacobians: the kernels are ports of the Python methods, equal to rounding.
EXACT = 1e-12
#: Curvature: G is a forward difference (h = 1e-6 m) of the normal, which multiplies the
#: rounding of the normal (1e-16) by 1 / h; relative to max(1, |curvature|).
CURVATURE = 1e-8

KINDS = {
    "box": (Box(half_extents=[0.1, 0.06, 0.15], pose={"rpy": [0.1, 0.0, 0.2]}),),
    "sphere": (Sphere(radius=0.08),),
    "point": (Point(),),
    "plane": (Plane(),),
    "half_space": (HalfSpace(pose={"position": [0.0, 0.0, -0.05]}),),
    # Two compiled primitives around a cylinder, which has no kernel (Python rows).
    "mix": (
        Box(half_extents=[0.05, 0.1, 0.02], pose={"position": [0.0, 0.0, 0.12]}),
        Cylinder(radius=0.05, length=0.2, pose={"rpy": [1.2, 0.0, 0.0]}),
        Sphere(radius=0.04, pose={"position": [0.1, 0.05, -0.1]}),
    ),
}


def _constraint(full_body: Human, obstacles: tuple[Obstacle, ...]) -> ClearanceConstraint:
    return ClearanceConstraint(obstacles=obstacles).bind(full_body)


def _obstacles(kind: str) -> tuple[Obstacle, ...]:
    """The primitives as a hard obstacle; the mix adds a second obstacle whose links
    come in another order (the rows' link order is then not the link set's)."""
    main = Obstacle(KINDS[kind], name=kind, pose=POSE, margin=0.01, hard=True, links=ARM[1:])
    if kind != "mix":
        return (main,)
    main = Obstacle(KINDS[kind], name=kind, pose=POSE, margin=0.01, hard=True, links=ARM[::-1])
    ball = Obstacle(
        (Sphere(radius=0.05),),
        name="ball",
        pose={"position": (CENTRE + [0.0, -0.1, 0.1]).tolist()},
        margin=0.02,
        hard=True,
        links=("right_forearm", "right_upper_arm"),
    )
    return (main, ball)


def _rows(constraint, compiled: bool) -> symbolic.ClearanceRows:
    rows = symbolic.ClearanceRows(symbolic.clearance_layout(constraint), compiled=compiled)
    rows.bind(constraint)
    return rows


def _end_points(rows: symbolic.ClearanceRows, count: int, seed: int) -> list[np.ndarray]:
    """Random stacked end points about the obstacle; in every other draw each link's end
    point lies near the centre, so that the links cross into the solids."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(count):
        u = CENTRE + rng.normal(size=(len(rows.links), 2, 3)) * 0.2
        if k % 2:
            u[:, 1] = CENTRE + rng.normal(size=(len(rows.links), 3)) * 0.03
        out.append(u.reshape(-1))
    return out


def _radii(rows: symbolic.ClearanceRows) -> np.ndarray:
    return np.array([rows.links[link].radius for _, link, _ in rows.rows])


def _assert_same(fast: symbolic.ClearanceRows, slow: symbolic.ClearanceRows, u: np.ndarray) -> None:
    """Values, Jacobians and curvature of the compiled rows are the Python rows'.

    Where a link's axis is inside a box, its deepest point is where two faces tie (the
    minimum of the largest face distance along the segment), so which face's normal is
    the gradient is decided by rounding: there only the gradients' magnitudes (1 - lambda,
    lambda) must agree.
    """
    values, jac = fast.evaluate(u)
    ref_values, ref_jac = slow.evaluate(u)
    np.testing.assert_allclose(values, ref_values, rtol=0.0, atol=EXACT)
    outside = ref_values + fast._margins + _radii(fast) > 0.0
    np.testing.assert_allclose(jac[outside], ref_jac[outside], rtol=0.0, atol=EXACT)
    norms = [np.linalg.norm(j.reshape(-1, 3), axis=1) for j in (jac, ref_jac)]
    np.testing.assert_allclose(norms[0], norms[1], rtol=0.0, atol=EXACT)
    curvature, ref_curvature = fast.curvature(u), slow.curvature(u)
    scale = max(1.0, float(np.abs(ref_curvature).max()))
    np.testing.assert_allclose(curvature, ref_curvature, rtol=0.0, atol=CURVATURE * scale)


@pytest.mark.parametrize("kind", list(KINDS))
def test_compiled_rows_are_the_python_rows(kind: str, full_body: Human) -> None:
    constraint = _constraint(full_body, _obstacles(kind))
    fast, slow = _rows(constraint, True), _rows(constraint, False)
    pairs = constraint._pairs
    assert isinstance(pairs, LinkPairs) and pairs.fast.size > 0
    assert (pairs.fast.size < len(pairs)) == (kind == "mix")  # the cylinder: Python rows
    crossing, curved = 0, 0
    for u in _end_points(fast, 16, seed=11):
        _assert_same(fast, slow, u)
        values = slow.evaluate(u)[0]
        crossing += int(np.sum(values + fast._margins < 0.0))  # the capsule overlaps it
        curved += int(np.sum(np.abs(slow.curvature(u)) > 1e-3))
    assert crossing > 0
    if kind in ("box", "sphere", "point", "mix"):
        assert curved > 0  # edges, vertices, curved surfaces: the curvature was compared


def test_curvature_of_some_rows_is_theirs(full_body: Human) -> None:
    constraint = _constraint(full_body, _obstacles("mix"))
    fast, slow = _rows(constraint, True), _rows(constraint, False)
    u = _end_points(fast, 1, seed=12)[0]
    picked = [0, 3, fast.count - 1]
    part = fast.curvature(u, picked)
    whole = slow.curvature(u)
    others = np.setdiff1d(np.arange(fast.count), picked)
    assert not np.any(part[others])
    scale = max(1.0, float(np.abs(whole).max()))
    np.testing.assert_allclose(part[picked], whole[picked], rtol=0.0, atol=CURVATURE * scale)


def test_rows_are_the_projection_solvers_distances(full_body: Human) -> None:
    """The callback at the capsule end points of a posture: LinkPairs.evaluate's rows."""
    constraint = _constraint(full_body, _obstacles("mix"))
    rows = _rows(constraint, True)
    rng = np.random.default_rng(13)
    for _ in range(5):
        q = full_body.neutral + 0.3 * rng.normal(size=full_body.nq)
        kin = full_body.kinematics(np.clip(q, full_body.lower, full_body.upper))
        ends = []
        for link in rows.links:
            for frame, offset in ((link.start, link.start_offset), (link.end, link.end_offset)):
                ends.append(kin.position(frame) + kin.rotation(frame) @ offset)
        values, _ = rows.evaluate(np.concatenate(ends))
        expected = constraint.distances(kin) - rows._margins
        np.testing.assert_allclose(values, expected, rtol=0.0, atol=EXACT)


def test_moving_obstacle_at_two_times(full_body: Human) -> None:
    box = Box(half_extents=[0.08, 0.05, 0.1], pose={"rpy": [0.0, 0.3, 0.0]})
    obstacle = Obstacle(
        (box, Sphere(radius=0.05, pose={"position": [0.0, 0.12, 0.0]})),
        name="cart",
        pose=LinearMotionPose(position=CENTRE - [0.0, 0.2, 0.0], velocity=[0.0, 0.2, 0.0]),
        margin=0.01,
        hard=True,
        links=ARM,
    )
    constraint = _constraint(full_body, (obstacle,))
    fast, slow = _rows(constraint, True), _rows(constraint, False)
    u = _end_points(fast, 3, seed=14)
    seen = []
    for t in (0.0, 1.5, 0.0):
        moved = constraint.at_time(t)
        fast.bind(moved)
        slow.bind(moved)
        for v in u:
            _assert_same(fast, slow, v)
        seen.append(fast.evaluate(u[0])[0].copy())
    assert np.abs(seen[1] - seen[0]).max() > 0.05  # it moved 0.3 m
    np.testing.assert_array_equal(seen[2], seen[0])  # and back: no stale placements


def test_jacobian_matches_finite_differences(full_body: Human) -> None:
    constraint = _constraint(full_body, _obstacles("mix"))
    rows = _rows(constraint, True)
    h, checked = 1e-7, 0
    for u in _end_points(rows, 12, seed=15):
        values, jac = rows.evaluate(u)
        numeric = np.empty_like(jac)
        for j in range(u.size):
            step = np.zeros(u.size)
            step[j] = h
            numeric[:, j] = (rows.evaluate(u + step)[0] - rows.evaluate(u - step)[0]) / (2 * h)
        # Where the distance is smooth: outside the solids, away from a tie of two faces
        # (the segment's closest point may jump there).
        outside = values + rows._margins + _radii(rows) > 1e-3
        smooth = outside & (np.abs(numeric - jac).max(axis=1) < 1e-3)
        assert smooth.sum() >= 0.8 * outside.sum()
        np.testing.assert_allclose(numeric[smooth], jac[smooth], rtol=0.0, atol=1e-6)
        checked += int(smooth.sum())
    assert checked > 20


def test_potential_compiled_is_the_python_potential(full_body: Human) -> None:
    soft = tuple(
        Obstacle(o.primitives, name=o.name, pose=o.pose, margin=o.margin, rho_0=0.2, links=o.links)
        for o in _obstacles("mix")
    )
    term = ObstaclePotential(obstacles=soft, rho_min=0.005).bind(full_body)
    layout = symbolic.clearance_layout(term)
    fast, slow = symbolic.FirasPotential(layout), symbolic.FirasPotential(layout, compiled=False)
    fast.bind(term)
    slow.bind(term)
    active = 0
    for u in _end_points(fast.rows, 12, seed=16):
        value, ref = fast.value(u), slow.value(u)
        assert value == pytest.approx(ref, rel=1e-12, abs=1e-14)
        np.testing.assert_allclose(
            fast.gradient(u), slow.gradient(u), rtol=1e-12, atol=1e-12 * max(1.0, abs(ref))
        )
        hess, ref_hess = fast.hessian(u), slow.hessian(u)
        scale = max(1.0, float(np.abs(ref_hess).max()))
        np.testing.assert_allclose(hess, ref_hess, rtol=0.0, atol=CURVATURE * scale)
        # The start's rows (soft obstacles held hard): rho - rho_floor.
        floor, ref_floor = fast.floor_rows.evaluate(u)[0], slow.floor_rows.evaluate(u)[0]
        np.testing.assert_allclose(floor, ref_floor, rtol=0.0, atol=EXACT)
        active += value > 0.0
    assert active >= 3


def test_point_rows_are_the_primitives_point_distances(full_body: Human) -> None:
    constraint = _constraint(full_body, _obstacles("mix"))
    pairs = constraint._pairs
    rng = np.random.default_rng(17)
    picked = np.repeat(pairs.fast, 2)
    points = CENTRE + rng.normal(size=(picked.size, 3)) * 0.15
    found = pairs.point_rows(picked, points)
    for r, p, distance, normal in zip(picked, points, found.distance, found.normal, strict=True):
        o, _, k = pairs.rows[r]
        expected = pairs.obstacles[o].point_distances(p)[k]
        assert distance == pytest.approx(expected.distance, abs=EXACT)
        np.testing.assert_allclose(normal, expected.gradient, rtol=0.0, atol=EXACT)
    slow = np.setdiff1d(np.arange(len(pairs)), pairs.fast)
    with pytest.raises(Exception, match="compiled kernel"):
        pairs.point_rows(slow[:1], points[:1])


def test_casadi_functions_are_the_rows_and_the_potential(full_body: Human) -> None:
    """The callbacks' three levels: values, Jacobian, and the weighted curvature."""
    import casadi as ca

    constraint = _constraint(full_body, _obstacles("mix"))
    rows = _rows(constraint, True)
    u_sym = ca.MX.sym("u", rows.width)
    mu = np.linspace(0.5, 1.5, rows.count)
    c = rows.function()(u_sym)
    fun = ca.Function(
        "c", [u_sym], [c, ca.jacobian(c, u_sym), ca.hessian(ca.dot(ca.DM(mu), c), u_sym)[0]]
    )
    soft = tuple(
        Obstacle(o.primitives, name=o.name, pose=o.pose, margin=o.margin, rho_0=0.2, links=o.links)
        for o in _obstacles("mix")
    )
    term = ObstaclePotential(obstacles=soft, rho_min=0.005).bind(full_body)
    potential = symbolic.FirasPotential(symbolic.clearance_layout(term))
    potential.bind(term)
    p_sym = ca.MX.sym("u", potential.width)
    value = potential.function()(p_sym)
    pot = ca.Function("U", [p_sym], [value, *ca.hessian(value, p_sym)[::-1]])
    curved, active = 0, 0
    for u in _end_points(rows, 6, seed=18):
        values, jac, hess = (np.array(v, dtype=float) for v in fun(u))
        expected, expected_jac = rows.evaluate(u)
        np.testing.assert_array_equal(values.ravel(), expected)
        np.testing.assert_array_equal(jac, expected_jac)
        weighted = np.zeros((rows.width, rows.width))
        for r, (_, link, _) in enumerate(rows.rows):
            block = slice(6 * link, 6 * link + 6)
            weighted[block, block] += mu[r] * rows.curvature(u)[r]
        np.testing.assert_allclose(hess, weighted, rtol=0.0, atol=1e-12 * max(1.0, abs(hess).max()))
        curved += bool(np.any(hess))
        v, grad, h = (np.array(x, dtype=float) for x in pot(u))
        active += v.item() > 0.0
        assert v.item() == potential.value(u)
        np.testing.assert_array_equal(grad.ravel(), potential.gradient(u))
        np.testing.assert_allclose(
            h, potential.hessian(u), rtol=0.0, atol=1e-12 * max(1.0, abs(h).max())
        )
    assert curved >= 2 and active >= 2
