"""Goals in the scene: every kind drawn, steered by position and rotation."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import posture
from posture.costs import DiscomfortCost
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
from posture.task import Task
from posture.viewer.app import ViewerApp


def test_every_goal_kind_is_drawn_and_solved():
    human = posture.load_human("full_body")
    goals = (
        PositionGoal(frame="right_grip", target=[0.4, -0.25, 0.25], hard=True),
        DirectionGoal(frame="gaze", target=[0.8, 0.0, 0.4], hard=True, tolerance=0.02),
        RegionGoal(
            frame="left_grip", shape="sphere", center=[0.2, 0.25, 0.0], radius=0.05, hard=True
        ),
        PlaneGoal(frame="left_fingertip", point=[0.0, 0.0, -0.1], normal=[0, 0, 1.0], hard=True),
    )
    task = Task(human=human, goals=goals, costs=(DiscomfortCost(),), name="all kinds")
    with ViewerApp(task, port=0) as app:
        assert len(app.goal_visuals) == 4
        assert app.evaluation.reached
        text = app.panel_text()["goals"]
        for goal in goals:
            assert goal.label in text
        # The direction goal's ray starts at the eyes and points along the line of sight.
        # (viser keeps points as float32: about 1e-7 relative.)
        ray = app.goal_visuals[1].ray.points[0].astype(float)
        np.testing.assert_allclose(ray[0], human.frame_position(app.q, "gaze"), atol=1e-6)
        sight = human.frame_rotation(app.q, "gaze")[:, 0]
        direction = (ray[1] - ray[0]) / np.linalg.norm(ray[1] - ray[0])
        np.testing.assert_allclose(direction, sight, atol=1e-6)


def test_orientation_pose_and_line_goals_are_steered_by_rotation():
    human = posture.load_human("full_body")
    turn = pin.rpy.rpyToMatrix(0.0, 0.3, 0.0)
    goals = (
        PoseGoal(frame="right_grip", target=[0.4, -0.25, 0.25], rotation=np.eye(3)),
        OrientationGoal(frame="left_grip", target=np.eye(3)),
        LineGoal(frame="gaze", point=[0.5, 0.0, 0.5], direction=[1.0, 0.0, 0.0]),
    )
    task = Task(human=human, goals=goals, costs=(DiscomfortCost(weight=1e-3),), name="turns")
    with ViewerApp(task, port=0) as app:
        assert [v.goal.kind for v in app.goal_visuals] == ["pose", "orientation", "line"]
        errors = app.evaluation.goal_errors
        # The orientation control sits on the left hand and turns the goal's axes.
        hand = app.human.frame_position(app.q, "left_grip")
        np.testing.assert_allclose(app.goal_visuals[1].control.position, hand, atol=1e-9)
        app.move_goal(1, position=[9.0, 9.0, 9.0], rotation=turn)
        np.testing.assert_allclose(app.task.goals[1].target, turn, atol=1e-12)
        hand = app.human.frame_position(app.q, "left_grip")
        np.testing.assert_allclose(app.goal_visuals[1].control.position, hand, atol=1e-9)
        # A line is turned about its point: its direction is the control's z axis.
        app.move_goal(2, position=[0.6, 0.0, 0.5], rotation=rotation_with_z([1.0, 0.0, -0.2]))
        line = app.task.goals[2]
        np.testing.assert_allclose(line.point, [0.6, 0.0, 0.5])
        np.testing.assert_allclose(line.direction, np.array([1.0, 0.0, -0.2]) / np.hypot(1, 0.2))
        drawn = app.goal_visuals[2].shapes[0].points[0]
        np.testing.assert_allclose(
            np.cross(drawn[1] - drawn[0], line.direction), 0.0, atol=1e-6
        )  # float32
        assert len(errors) == 3 and app.evaluation.goal_errors[1] < 0.05
