"""A goal in the viewer's scene: its shape by kind, an error line and a transform control.

The control is placed and read through the goal's own handle
(:meth:`posture.goals.Goal.handle`); colours turn green when the goal is reached.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from posture.goals import Goal
from posture.viewer.rotations import wxyz_from_rotation

#: Colours (RGB 0-255).
REACHED = (40, 170, 80)
NOT_REACHED = (220, 60, 40)
GOAL_LINE = (120, 120, 120)


class GoalVisual:
    """One goal in the scene: its shape (by kind), an error line and a transform control.

    Shapes: a target sphere (position, direction: the point looked at, region sphere), goal
    axes (orientation, pose), a line through the goal point (line), a square patch (plane), a
    box (region box), and for direction goals the frame's aiming ray. Colours turn green
    when the goal is reached.

    Args:
        scene: The viser scene API.
        index: The goal's index in the task.
        goal: The goal.
        frame_position: Current position of the goal's frame, (3,) [m].
        frame_rotation: Current orientation of the frame, (3, 3).
        scale: Size of the shapes [m] (about a hand's width).
    """

    def __init__(
        self,
        scene: Any,
        index: int,
        goal: Goal,
        frame_position: np.ndarray,
        frame_rotation: np.ndarray,
        scale: float = 0.1,
    ):
        self.scene = scene
        self.index = index
        self.goal = goal
        self.root = f"/goals/{index}"
        self.scale = scale
        self._handles: list[Any] = []
        self._reached: bool | None = None
        gizmo = goal.handle(frame_position)
        self.control = scene.add_transform_controls(
            f"{self.root}/control",
            scale=2.0 * scale,
            disable_axes=not gizmo.translate,
            disable_sliders=not gizmo.translate,
            disable_rotations=not gizmo.rotate,
            depth_test=False,
            position=gizmo.position,
            wxyz=wxyz_from_rotation(gizmo.rotation),
            visible=gizmo.translate or gizmo.rotate,
        )
        self._handles.append(self.control)
        self._shapes(goal)
        self.error_line = scene.add_line_segments(
            f"{self.root}/error",
            np.zeros((1, 2, 3)),
            GOAL_LINE,
            thickness=0.004,
        )
        self._handles.append(self.error_line)
        self.ray = None
        if goal.kind == "direction":
            self.ray = scene.add_line_segments(
                f"{self.root}/ray", np.zeros((1, 2, 3)), NOT_REACHED, thickness=0.006
            )
            self._handles.append(self.ray)
        self.update(goal, frame_position, frame_rotation, reached=False)

    def _shapes(self, goal: Goal) -> None:
        scene, root, s = self.scene, f"{self.root}/shape", self.scale
        kind = goal.kind
        self.shapes: list[Any] = []
        if kind in ("position", "direction", "pose"):
            self.shapes.append(scene.add_icosphere(f"{root}/target", radius=0.2 * s))
        if kind in ("orientation", "pose"):
            self.shapes.append(
                scene.add_frame(f"{root}/axes", axes_length=1.5 * s, axes_radius=0.08 * s)
            )
        if kind == "line":
            self.shapes.append(
                scene.add_line_segments(
                    f"{root}/line", np.zeros((1, 2, 3)), NOT_REACHED, thickness=0.006
                )
            )
        if kind == "plane":
            self.shapes.append(
                scene.add_box(
                    f"{root}/patch",
                    dimensions=(6.0 * s, 6.0 * s, 0.002),
                    opacity=0.35,
                    side="double",
                )
            )
        if kind == "region":
            if goal.shape == "box":
                self.shapes.append(
                    scene.add_box(
                        f"{root}/region",
                        dimensions=tuple(2.0 * np.asarray(goal.half_extents, float) + 1e-4),
                        opacity=0.3,
                    )
                )
            else:
                self.shapes.append(
                    scene.add_icosphere(
                        f"{root}/region", radius=max(float(goal.radius), 1e-4), opacity=0.3
                    )
                )
        self._handles.extend(self.shapes)

    def update(
        self, goal: Goal, frame_position: np.ndarray, frame_rotation: np.ndarray, reached: bool
    ) -> None:
        """Redraw the goal's shapes, error line and colours for the current posture."""
        self.goal = goal
        gizmo = goal.handle(frame_position)
        pos, rot = gizmo.position, gizmo.rotation
        wxyz = wxyz_from_rotation(rot)
        color = REACHED if reached else NOT_REACHED
        kind = goal.kind
        for shape in self.shapes:
            shape.position = pos
            if kind in ("orientation", "pose", "plane"):
                shape.wxyz = wxyz
            if kind == "line":
                d = np.asarray(goal.direction, float)
                shape.points = np.array([[goal.point - 2.0 * d, goal.point + 2.0 * d]])
                shape.position = np.zeros(3)
            if hasattr(shape, "color") and self._reached != reached:
                shape.color = color
        if kind == "line" and self._reached != reached:
            self.shapes[0].colors = np.array([[color, color]], dtype=np.uint8)
        closest = goal.closest_point(frame_position, frame_rotation)
        self.error_line.points = np.array([[frame_position, closest]])
        if self.ray is not None:
            axis = frame_rotation @ np.asarray(goal.axis, float)
            reach = max(float(np.linalg.norm(goal.target - frame_position)), 0.1)
            self.ray.points = np.array([[frame_position, frame_position + reach * axis]])
            if self._reached != reached:
                self.ray.colors = np.array([[color, color]], dtype=np.uint8)
        self._reached = reached

    def place_control(self, goal: Goal, frame_position: np.ndarray) -> None:
        """Put the control on ``goal`` (moved from the server, reset) or the end effector."""
        self.goal = goal
        gizmo = goal.handle(frame_position)
        self.control.position = gizmo.position
        self.control.wxyz = wxyz_from_rotation(gizmo.rotation)

    def remove(self) -> None:
        """Remove the goal's nodes."""
        for handle in self._handles:
            handle.remove()
        self._handles = []
