"""Goal handles (the viewer's controls): a control at a goal's pose gives the goal back."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from posture.geometry import rotation_with_z
from posture.goals import (
    DirectionGoal,
    LineGoal,
    OrientationGoal,
    PlaneGoal,
    PoseGoal,
    PositionGoal,
    RegionGoal,
)


@pytest.mark.parametrize(
    "goal",
    [
        PositionGoal(frame="right_grip", target=[0.4, -0.2, 0.3]),
        DirectionGoal(frame="gaze", target=[0.6, 0.0, 0.3]),
        RegionGoal(
            frame="right_grip", shape="box", center=[0.4, -0.2, 0.2], half_extents=[0.05] * 3
        ),
        OrientationGoal(frame="right_grip", target=rotation_with_z([1.0, 0.0, 0.2])),
        PoseGoal(frame="right_grip", target=[0.4, -0.2, 0.3], rotation=np.eye(3)),
        LineGoal(frame="right_grip", point=[0.4, -0.2, 0.3], direction=[0.0, 0.0, 1.0]),
        PlaneGoal(frame="right_grip", point=[0.4, 0.0, 0.0], normal=[1.0, 0.0, 0.0]),
    ],
    ids=lambda g: g.kind,
)
def test_goal_controls_round_trip(goal):
    """A control at the goal's own pose gives the goal back; moving it moves the goal."""
    here = np.array([0.1, -0.2, 0.3])
    gizmo = goal.handle(here)
    same = goal.moved(gizmo.position, gizmo.rotation)
    assert same.handle(here).position == pytest.approx(gizmo.position)
    np.testing.assert_allclose(same.handle(here).rotation, gizmo.rotation, atol=1e-12)
    shift = np.array([0.05, -0.02, 0.01])
    turn = pin.rpy.rpyToMatrix(0.1, -0.2, 0.3)
    moved = goal.moved(gizmo.position + shift, turn @ gizmo.rotation)
    after = moved.handle(here)
    if gizmo.translate:
        np.testing.assert_allclose(after.position, gizmo.position + shift, atol=1e-12)
    if gizmo.rotate:
        if goal.kind in ("line", "plane"):  # only the z axis (direction, normal) matters
            np.testing.assert_allclose(after.rotation[:, 2], (turn @ gizmo.rotation)[:, 2])
        else:
            np.testing.assert_allclose(after.rotation, turn @ gizmo.rotation, atol=1e-9)
    assert gizmo.translate or gizmo.rotate
