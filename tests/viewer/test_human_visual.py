"""The human in the scene: full_body meshes, capsules for other models."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from posture.viewer.human_visual import CapsuleHumanVisual, MeshHumanVisual
from posture.viewer.rotations import rotation_from_wxyz


def test_full_body_is_drawn_with_its_meshes_in_the_world_frame(full_app):
    app = full_app
    assert isinstance(app.visual, MeshHumanVisual)
    geometry = app.visual.geometry
    assert app.visual.node_count == geometry.ngeoms == 23
    human, q = app.human, app.q
    handles = dict(
        zip([o.name for o in geometry.geometryObjects], app.visual._handles, strict=True)
    )
    # The hand mesh sits on the hand joint: its node is where posture's FK puts the link.
    hand = human.frame_position(q, "right_hand")
    np.testing.assert_allclose(handles["right_hand_0"].position, hand, atol=1e-9)
    np.testing.assert_allclose(
        rotation_from_wxyz(handles["right_hand_0"].wxyz),
        human.frame_rotation(q, "right_hand"),
        atol=1e-9,
    )
    # The pelvis mesh hangs on the universe: posture's root rotation turns URDF y (up) to z.
    pelvis = rotation_from_wxyz(handles["middle_pelvis_0"].wxyz)
    np.testing.assert_allclose(pelvis @ [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], atol=1e-9)
    # Standing on the floor about a leg's length below the pelvis.
    assert -1.15 < app.visual.lowest_point() < -0.8


def test_iowa15_is_drawn_as_capsules_between_joint_centres(iowa_app):
    app = iowa_app
    visual = app.visual
    assert isinstance(visual, CapsuleHumanVisual)
    human, q = app.human, app.q
    data = human.model.createData()
    pin.framesForwardKinematics(human.model, data, q)
    lengths = []
    for handle, (a, b) in zip(visual._cylinders, visual.segments, strict=True):
        start, end = a.position(data), b.position(data)
        length = float(np.linalg.norm(end - start))
        lengths.append(length)
        np.testing.assert_allclose(handle.position, start, atol=1e-12)
        if length > 1e-4:
            assert handle.scale[2] == pytest.approx(length)
            axis = rotation_from_wxyz(handle.wxyz)[:, 2]
            np.testing.assert_allclose(start + length * axis, end, atol=1e-9)
        else:
            assert not handle.visible
    # The arm ends at the fingertip the task's goal is on.
    tip = human.frame_position(q, "right_fingertip")
    ends = [b.position(data) for _, b in visual.segments]
    assert min(np.linalg.norm(e - tip) for e in ends) < 1e-12
    assert sum(lengths) > 0.8  # spine, shoulder, upper arm, forearm, hand
