"""Human links by the radius rule, and robot chains."""

from __future__ import annotations

import math

import numpy as np
import pytest

from posture.exceptions import FrameNotFound, HumanModelError, InvalidInput
from posture.humans import example_robot_data_file, load_human
from posture.humans.anthropometry import segment_mass
from posture.obstacles import (
    LinkSet,
    chain_links,
    human_link_names,
    human_links,
)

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
