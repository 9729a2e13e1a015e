"""All pairs at once: the dispatcher against the pair-by-pair queries; curvature."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from posture.obstacles import (
    Box,
    Cylinder,
    Link,
    LinkSet,
    Obstacle,
    human_links,
)
from posture.obstacles.kernels import add_point_curvature
from posture.obstacles.pairs import LinkPairs
from tests.utils import finite_difference


def _pair_scene(full_body):
    """A posture, links with an offset end point, and obstacles of every evaluation path."""
    q = full_body.posture({"right_shoulder_Z": 0.9, "right_elbow_Z": 0.7, "middle_cervical_Z": 0.2})
    elbow = full_body.frame_position(q, "right_elbow")
    hand = full_body.frame_position(q, "right_grip")
    sight = Link("sight", "gaze", "gaze", end_offset=[0.6, 0.0, 0.05], radius=0.0)
    links = (*human_links(full_body, ["right_upper_arm", "right_forearm", "right_hand"]), sight)
    crate = Obstacle(  # compiled boxes in a rotated compound frame
        primitives=(
            Box(half_extents=[0.1, 0.1, 0.01], pose=[0.0, 0.0, -0.05]),
            Box(half_extents=[0.01, 0.1, 0.1], pose=[0.14, 0.0, 0.0]),
        ),
        pose=pin.SE3(pin.rpy.rpyToMatrix(0.2, -0.1, 0.4), hand),
        name="crate",
    )
    post = Obstacle(  # a cylinder: the Python path
        primitives=(Cylinder(radius=0.03, length=0.4, pose=elbow + [0.0, -0.12, 0.0]),),
        name="post",
        links=("right_upper_arm", "right_forearm"),
    )
    return q, LinkSet(full_body, links), (crate, post)


def test_link_pairs_match_the_pair_by_pair_queries(full_body):
    q, link_set, obstacles = _pair_scene(full_body)
    protected = [link_set.protected(o) for o in obstacles]
    pairs = LinkPairs(link_set, obstacles, protected)
    assert pairs.fast.size == 2 * 4 and len(pairs) == 2 * 4 + 2
    kin = full_body.kinematics(q)
    found = pairs.evaluate(kin)
    expected = [
        d
        for o, p in zip(obstacles, protected, strict=True)
        for d in link_set.distances(kin, o, links=p)
    ]
    assert [(obstacles[o].name, link_set.links[i].name, p) for o, i, p in pairs.rows] == [
        (d.obstacle, d.link, d.primitive) for d in expected
    ]
    for k, ref in enumerate(expected):
        assert found.distance[k] == pytest.approx(ref.distance, abs=1e-12)
        assert found.lam[k] == pytest.approx(ref.found.lam, abs=1e-12)
        np.testing.assert_allclose(found.gradient[k], ref.gradient, atol=1e-12)
    # A subset of the columns is the same gradient restricted.
    columns = np.array(sorted(full_body.chain("right_grip")))
    part = pairs.evaluate(kin, columns=columns)
    np.testing.assert_allclose(part.gradient, found.gradient[:, columns], atol=1e-14)
    # The end-point rows are the distances of m1 and m2 as points, with their gradients.
    both = pairs.evaluate(kin, ends=True)
    count = len(pairs)
    np.testing.assert_allclose(both.distance[:count], found.distance, atol=1e-14)
    for k, (o, i, p) in enumerate(pairs.rows):
        capsule = link_set.capsule(kin, i)
        for offset, point in ((count, capsule.start), (2 * count, capsule.end)):
            ref = obstacles[o].point_distances(point)[p]
            assert both.distance[k + offset] == pytest.approx(ref.distance - capsule.radius)
            assert both.distance[k + offset] >= found.distance[k] - 1e-12

    def rows(x: np.ndarray) -> np.ndarray:
        return pairs.evaluate(full_body.kinematics(x), ends=True).distance

    np.testing.assert_allclose(both.gradient, finite_difference(rows, q, h=1e-7), atol=1e-6)


def test_pair_curvature_is_the_hessian_with_the_points_held(full_body):
    q, link_set, obstacles = _pair_scene(full_body)
    pairs = LinkPairs(link_set, obstacles, [link_set.protected(o) for o in obstacles])
    columns = np.array(sorted(full_body.chain("right_grip")))
    at = pairs.evaluate(full_body.kinematics(q), columns=columns)
    weights = np.linspace(-1.0, 2.0, len(pairs))
    starts = [link_set.links[i] for i in pairs.links]

    def held(x: np.ndarray) -> np.ndarray:
        # Gradient over the columns of sum w (g_1 . m1(q) + g_2 . m2(q)), g held.
        full = q.copy()
        full[columns] = x
        now = pairs.evaluate(full_body.kinematics(full), columns=columns)
        rows = at.link_row
        return (
            weights[:, None, None]
            * (
                at.grad_start[:, :, None] * now.start_jacobian[rows, :3]
                + at.grad_end[:, :, None] * now.end_jacobian[rows, :3]
            )
        ).sum(axis=(0, 1))

    assert len(starts) == 4
    fd = finite_difference(held, q[columns], h=1e-7)
    np.testing.assert_allclose(at.curvature(weights), fd, atol=1e-6)
    # The frame-origin case is Kinematics.point_hessian_dot.
    kin = full_body.kinematics(q)
    jac = np.ascontiguousarray(kin.jacobian("right_wrist")[:, columns])
    out = np.zeros((columns.size, columns.size))
    v = np.array([0.3, -0.2, 0.9])
    add_point_curvature(jac, *v, out)
    np.testing.assert_allclose(
        out, kin.point_hessian_dot("right_wrist", v)[np.ix_(columns, columns)], atol=1e-14
    )
