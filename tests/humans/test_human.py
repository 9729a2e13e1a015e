"""Human models: the world-frame convention, frames, chains, postures, mass."""

from __future__ import annotations

import numpy as np
import pytest

from posture.exceptions import (
    FrameNotFound,
    InvalidInput,
    JointNotFound,
)
from posture.humans import Human


def test_full_body_structure(full_body: Human) -> None:
    assert full_body.nq == 36
    assert len(full_body.joint_names) == 36
    assert full_body.joint_names[0] == "left_hip_Z"
    assert full_body.total_mass == pytest.approx(74.712, abs=1e-9)
    for frame in (
        "right_hand",
        "left_hand",
        "middle_head",
        "right_grip",
        "left_grip",
        "right_fingertip",
        "left_fingertip",
        "gaze",
        "left_eye",
        "right_eye",
        "right_elbow",
        "left_elbow",
        "right_shoulder",
        "left_shoulder",
    ):
        full_body.frame_id(frame)
    assert full_body.within_limits(full_body.neutral)


def test_world_frame_convention_at_neutral(full_body: Human) -> None:
    q = np.zeros(full_body.nq)
    head = full_body.frame_position(q, "head_top")
    foot = full_body.frame_position(q, "right_foot")
    right = full_body.frame_position(q, "right_shoulder")
    left = full_body.frame_position(q, "left_shoulder")
    assert head[2] > 0.6 and foot[2] < -0.9  # z up, origin at the pelvis
    assert right[1] < 0.0 < left[1]  # y left
    eye = full_body.frame_position(q, "gaze")
    assert eye[0] > head[0]  # the eyes are in front: x forward
    np.testing.assert_allclose(full_body.frame_rotation(q, "gaze"), np.eye(3), atol=1e-12)
    np.testing.assert_allclose(full_body.frame_rotation(q, "right_grip"), np.eye(3), atol=1e-12)
    # Arms hang down: the grip is below the shoulder.
    grip = full_body.frame_position(q, "right_grip")
    assert grip[2] < right[2] - 0.5


def test_lateral_bend_and_neutral_forearms(full_body: Human) -> None:
    q = full_body.neutral.copy()
    q[full_body.joint_index("middle_lumbar_X")] = 0.3
    assert full_body.frame_position(q, "head_top")[1] < -0.1  # bends to the right
    # Neutral forearms turn the palms to the thighs: the grip frame's x axis (forward at
    # q = 0, palms forward) points medially, +y for the right hand.
    rot = full_body.frame_rotation(full_body.neutral, "right_grip")
    np.testing.assert_allclose(rot[:, 0], [0.0, 1.0, 0.0], atol=1e-9)


def test_raised_arm_points_up(full_body: Human) -> None:
    q = full_body.neutral.copy()
    q[full_body.joint_index("right_shoulder_Z")] = np.pi  # flex the arm all the way up
    shoulder = full_body.frame_position(q, "right_shoulder")
    tip = full_body.frame_position(q, "right_fingertip")
    direction = (tip - shoulder) / np.linalg.norm(tip - shoulder)
    assert direction[2] > 0.99
    q[full_body.joint_index("right_shoulder_Z")] = np.pi / 2  # forward: +x
    tip = full_body.frame_position(q, "right_fingertip")
    assert (tip - shoulder)[0] > 0.6


def test_trunk_flexion_is_positive(full_body: Human) -> None:
    q = full_body.neutral.copy()
    q[full_body.joint_index("middle_lumbar_Z")] = 0.5
    head = full_body.frame_position(q, "head_top")
    assert head[0] > 0.3  # leaning forward moves the head forward


def test_chain_and_root(full_body: Human) -> None:
    chain = full_body.chain("right_grip")
    names = [full_body.joint_names[i] for i in chain]
    assert names[0] == "middle_lumbar_Z" and names[-1] == "right_wrist_X"
    from_shoulder = full_body.chain("right_grip", root="right_shoulder_Z")
    assert [full_body.joint_names[i] for i in from_shoulder][0] == "right_shoulder_Z"
    assert len(from_shoulder) == 7
    with pytest.raises(InvalidInput, match="does not move frame"):
        full_body.chain("right_grip", root="left_shoulder_Z")


def test_bad_names_and_postures(full_body: Human) -> None:
    with pytest.raises(FrameNotFound, match="unknown frame 'right_hnd'.*right_hand"):
        full_body.frame_id("right_hnd")
    with pytest.raises(JointNotFound, match="unknown joint 'elbow'"):
        full_body.joint_index("elbow")
    with pytest.raises(InvalidInput, match="expected 36 values"):
        full_body.posture([0.0] * 35)
    with pytest.raises(InvalidInput, match="not a finite number"):
        full_body.posture([0.0] * 35 + [float("nan")])
    with pytest.raises(JointNotFound):
        full_body.posture({"nope": 0.1})
    q = full_body.posture({"right_elbow_Z": 0.5})
    assert q[full_body.joint_index("right_elbow_Z")] == 0.5


def test_center_of_mass_includes_pelvis(full_body: Human) -> None:
    import pinocchio as pin

    q = full_body.neutral
    data = full_body.model.createData()
    pin.forwardKinematics(full_body.model, data, q)
    total = np.zeros(3)
    for j in range(full_body.model.njoints):
        inertia = full_body.model.inertias[j]
        pos = data.oMi[j].act(inertia.lever) if j else inertia.lever
        total += inertia.mass * pos
    np.testing.assert_allclose(
        full_body.center_of_mass(q), total / full_body.total_mass, atol=1e-12
    )
