"""Links as capsules: they follow the model; link-distance Jacobians against differences."""

from __future__ import annotations

import numpy as np
import pytest

from posture.exceptions import InvalidInput
from posture.obstacles import (
    Box,
    Cone,
    Cylinder,
    Link,
    LinkSet,
    Obstacle,
    capsule_radius,
    human_links,
    link_distance,
)
from tests.conftest import random_postures
from tests.utils import finite_difference

ENDS = {  # link -> (start frame, end frame) of full_body, joint centres
    "right_upper_arm": ("right_shoulder", "right_elbow"),
    "right_forearm": ("right_elbow", "right_wrist"),
    "right_hand": ("right_wrist", "right_fingertip"),
    "left_thigh": ("left_hip_Z", "left_knee_Z"),
    "head": ("middle_cervical_Z", "head_top"),
}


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


def test_link_validation(full_body):
    with pytest.raises(InvalidInput, match="unknown human link 'tail'"):
        human_links(full_body, ["tail"])
    with pytest.raises(InvalidInput, match="radius"):
        Link("x", "right_elbow", "right_wrist", radius=-0.01)
    with pytest.raises(InvalidInput, match="defined twice"):
        LinkSet(full_body, [Link("x", "right_elbow", "right_wrist")] * 2)
    with pytest.raises(InvalidInput, match="must be > 0"):
        capsule_radius(1.0, 0.0)
