"""Links as capsules: they follow the model; link-distance Jacobians against differences."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from posture.exceptions import FrameNotFound, HumanModelError, InvalidInput
from posture.humans import example_robot_data_file, load_human
from posture.humans.anthropometry import segment_mass
from posture.obstacles import (
    Box,
    Cone,
    Cylinder,
    Link,
    LinkSet,
    Obstacle,
    capsule_radius,
    chain_links,
    human_link_names,
    human_links,
    link_distance,
)
from posture.obstacles.links import LinkPairs, add_point_curvature
from tests.conftest import random_postures
from tests.utils import finite_difference

ENDS = {  # link -> (start frame, end frame) of full_body, joint centres
    "right_upper_arm": ("right_shoulder", "right_elbow"),
    "right_forearm": ("right_elbow", "right_wrist"),
    "right_hand": ("right_wrist", "right_fingertip"),
    "left_thigh": ("left_hip_Z", "left_knee_Z"),
    "head": ("middle_cervical_Z", "head_top"),
}


def test_human_links_have_the_radius_rule(full_body):
    links = {link.name: link for link in human_links(full_body)}
    assert tuple(links) == human_link_names()
    body = full_body.body
    for name, (start, end) in ENDS.items():
        link = links[name]
        length = np.linalg.norm(
            full_body.frame_position(full_body.neutral, end)
            - full_body.frame_position(full_body.neutral, start)
        )
        mass = segment_mass(link.segment, body)
        # A solid cylinder of that mass and length at 1050 kg/m^3.
        assert link.radius == pytest.approx(math.sqrt(mass / (1050.0 * math.pi * length)))
        assert math.pi * link.radius**2 * length * 1050.0 == pytest.approx(mass)
    # Plausible limb radii for a 74.7 kg man [m].
    assert 0.04 < links["right_upper_arm"].radius < 0.055
    assert 0.03 < links["right_forearm"].radius < 0.042
    assert 0.07 < links["right_thigh"].radius < 0.1


def test_radii_follow_the_body():
    small, large = load_human("female_p5"), load_human("male_p95")
    r_small = {link.name: link.radius for link in human_links(small)}
    r_large = {link.name: link.radius for link in human_links(large)}
    assert all(r_small[n] < r_large[n] for n in r_small)


def test_capsules_follow_the_model(full_body):
    link_set = LinkSet(full_body, human_links(full_body))
    for q in random_postures(full_body, 3, seed=4):
        kin = full_body.kinematics(q)
        for name, (start, end) in ENDS.items():
            capsule = link_set.capsule(kin, link_set.index(name))
            assert capsule.start == pytest.approx(full_body.frame_position(q, start), abs=1e-12)
            assert capsule.end == pytest.approx(full_body.frame_position(q, end), abs=1e-12)
        # The pelvis link runs from the pelvis origin to the midpoint of the hip joints.
        pelvis = link_set.capsule(kin, link_set.index("pelvis"))
        hips = 0.5 * (
            full_body.frame_position(q, "left_hip_Z") + full_body.frame_position(q, "right_hip_Z")
        )
        assert pelvis.start == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)
        assert pelvis.end == pytest.approx(hips, abs=1e-12)


def test_end_point_jacobians_match_finite_differences(full_body):
    link_set = LinkSet(full_body, human_links(full_body))
    q = random_postures(full_body, 1, seed=8)[0]
    kin = full_body.kinematics(q)
    for name in ("pelvis", "right_forearm", "right_hand", "head"):
        i = link_set.index(name)
        capsule = link_set.capsule(kin, i)
        for attr, jac in (("start", capsule.start_jacobian), ("end", capsule.end_jacobian)):

            def point(x, attr=attr, i=i):
                return getattr(link_set.capsule(full_body.kinematics(x), i), attr)

            assert jac == pytest.approx(finite_difference(point, q), abs=1e-7)


@pytest.mark.parametrize(
    "primitive",
    [
        Box(half_extents=[0.15, 0.2, 0.02], pose=[0.35, -0.3, 0.05]),
        Cylinder(radius=0.05, length=0.6, pose={"position": [0.3, -0.35, 0.1], "axis": [1, 1, 0]}),
        Cone(radius=0.1, height=0.3, pose={"position": [0.35, -0.15, -0.3], "rpy": [0.4, 0, 0]}),
    ],
    ids=lambda p: p.kind,
)
def test_link_distance_jacobian_matches_finite_differences(full_body, primitive):
    obstacle = Obstacle(primitives=(primitive,), name="thing")
    links = human_links(full_body, ["right_upper_arm", "right_forearm", "right_hand"])
    checked = 0
    for q in random_postures(full_body, 6, seed=12):
        kin = full_body.kinematics(q)
        for link in links:
            distance, gradient = link_distance(kin, link, obstacle)
            if distance < 1e-3:
                # Overlapping: the deepest link point sits on a kink of the signed
                # distance, where only a subgradient exists.
                continue
            fd = finite_difference(
                lambda x, link=link: link_distance(full_body.kinematics(x), link, obstacle)[0], q
            )
            assert gradient == pytest.approx(fd, abs=1e-6)
            # Only the joints above the link move it.
            moving = set(full_body.chain(link.end))
            idle = [i for i in range(full_body.nq) if i not in moving]
            assert np.all(gradient[idle] == 0.0)
            checked += bool(np.any(gradient))
    assert checked >= 6


def test_link_set_distances_and_clearance(full_body):
    q = full_body.posture({"right_shoulder_Z": 1.2, "right_elbow_Z": 0.3})
    kin = full_body.kinematics(q)
    hand = full_body.frame_position(q, "right_fingertip")
    board = Obstacle(
        primitives=(Box(half_extents=[0.01, 0.2, 0.2], pose=hand + [0.06, 0.0, 0.0]),),
        name="board",
        links=("right_hand", "right_forearm"),
    )
    link_set = LinkSet(full_body, human_links(full_body))
    found = link_set.distances(kin, board)
    assert {d.link for d in found} == {"right_hand", "right_forearm"}
    hand_radius = next(link.radius for link in link_set.links if link.name == "right_hand")
    # The fingertip is 6 cm from the board's centre plane, 5 cm from its face.
    assert link_set.clearance(kin, board) == pytest.approx(0.05 - hand_radius, abs=1e-9)
    with pytest.raises(InvalidInput, match="unknown link 'right_paw'; valid links: pelvis"):
        link_set.protected(Obstacle(primitives=board.primitives, links=("right_paw",)))


def test_chain_links_for_a_robot():
    robot = load_human(example_robot_data_file("ur_description/urdf/ur5_joint_limited_robot.urdf"))
    frames = ["shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "tool0"]
    links = chain_links(robot, frames, [0.06, 0.05, 0.04], names=["upper", "fore", "wrist"])
    assert [link.radius for link in links] == [0.06, 0.05, 0.04]
    q = robot.neutral + 0.3
    capsule = LinkSet(robot, links).capsule(robot.kinematics(q), 1)
    assert capsule.start == pytest.approx(robot.frame_position(q, "elbow_joint"))
    assert capsule.end == pytest.approx(robot.frame_position(q, "wrist_1_joint"))
    with pytest.raises(HumanModelError, match="no anthropometric body"):
        human_links(robot)
    with pytest.raises(InvalidInput, match="expected 1 or 3 radii"):
        chain_links(robot, frames, [0.1, 0.1])
    with pytest.raises(FrameNotFound):
        chain_links(robot, ["shoulder_lift_joint", "elbo_joint"], 0.05)


def test_link_validation(full_body):
    with pytest.raises(InvalidInput, match="unknown human link 'tail'"):
        human_links(full_body, ["tail"])
    with pytest.raises(InvalidInput, match="radius"):
        Link("x", "right_elbow", "right_wrist", radius=-0.01)
    with pytest.raises(InvalidInput, match="defined twice"):
        LinkSet(full_body, [Link("x", "right_elbow", "right_wrist")] * 2)
    with pytest.raises(InvalidInput, match="must be > 0"):
        capsule_radius(1.0, 0.0)


# All pairs at once ------------------------------------------------------------------------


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
