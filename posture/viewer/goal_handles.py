"""Goal handles: how each goal kind is steered with a viser transform control.

:func:`goal_gizmo` places a goal's control, :func:`goal_from_gizmo` moves the goal to a
dragged control (its inverse), and :func:`goal_closest_point` gives the goal point the error
line joins to the frame. Positions are (3,) [m], rotations (3, 3) in posture's world frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from posture.goals import Goal
from posture.viewer.rotations import rotation_with_z


@dataclass(frozen=True)
class Gizmo:
    """How a goal is steered with a transform control.

    Attributes:
        position: Where the control sits, (3,) [m].
        rotation: Its orientation, (3, 3).
        translate: Whether dragging moves the goal.
        rotate: Whether turning the control turns the goal.
    """

    position: np.ndarray
    rotation: np.ndarray
    translate: bool
    rotate: bool


def goal_gizmo(goal: Goal, frame_position: np.ndarray) -> Gizmo:
    """The transform control of a goal.

    Position, direction and region goals are moved (target, target, centre); an orientation
    goal is turned (its control sits on the end effector); pose, line and plane goals are
    moved and turned (a line's direction and a plane's normal are the control's z axis).
    Other (user-defined) kinds get a fixed, hidden control.

    Args:
        goal: The goal.
        frame_position: Current position of the goal's frame, (3,) [m].
    """
    eye = np.eye(3)
    kind = goal.kind
    if kind in ("position", "direction"):
        return Gizmo(np.array(goal.target, float), eye, True, False)
    if kind == "region":
        return Gizmo(np.array(goal.center, float), eye, True, False)
    if kind == "orientation":
        return Gizmo(np.array(frame_position, float), np.array(goal.target, float), False, True)
    if kind == "pose":
        return Gizmo(np.array(goal.target, float), np.array(goal.rotation, float), True, True)
    if kind == "line":
        return Gizmo(np.array(goal.point, float), rotation_with_z(goal.direction), True, True)
    if kind == "plane":
        return Gizmo(np.array(goal.point, float), rotation_with_z(goal.normal), True, True)
    # A goal kind of the user's own: shown, not steerable.
    return Gizmo(np.array(frame_position, float), eye, False, False)


def goal_from_gizmo(
    goal: Goal, position: npt.ArrayLike | None = None, rotation: npt.ArrayLike | None = None
) -> Goal:
    """The goal moved to a control's pose (the inverse of :func:`goal_gizmo`).

    Args:
        goal: The goal.
        position: New control position, (3,) [m], or ``None`` to keep it.
        rotation: New control orientation, (3, 3), or ``None`` to keep it.

    Returns:
        A new goal (validated again).
    """
    p = None if position is None else np.asarray(position, dtype=float)
    r = None if rotation is None else np.asarray(rotation, dtype=float)
    kind = goal.kind
    changes: dict[str, Any] = {}
    if kind in ("position", "direction") and p is not None:
        changes["target"] = p
    elif kind == "region" and p is not None:
        changes["center"] = p
    elif kind == "orientation" and r is not None:
        changes["target"] = r
    elif kind == "pose":
        if p is not None:
            changes["target"] = p
        if r is not None:
            changes["rotation"] = r
    elif kind in ("line", "plane"):
        if p is not None:
            changes["point"] = p
        if r is not None:
            changes["direction" if kind == "line" else "normal"] = r[:, 2]
    return goal.replace(**changes) if changes else goal


def goal_closest_point(goal: Goal, position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """The point of the goal nearest to the frame (what the error line joins), (3,) [m].

    Args:
        goal: The goal.
        position: The frame's position, (3,) [m].
        rotation: The frame's orientation, (3, 3).
    """
    kind = goal.kind
    if kind in ("position", "pose", "direction"):
        return np.array(goal.target, float)
    if kind == "line":
        d = np.asarray(goal.direction, float)
        return goal.point + float((position - goal.point) @ d) * d
    if kind == "plane":
        n = np.asarray(goal.normal, float)
        return position - float((position - goal.point) @ n) * n
    if kind == "region":
        d = position - goal.center
        if goal.shape == "box":
            return goal.center + np.clip(d, -goal.half_extents, goal.half_extents)
        dist = float(np.linalg.norm(d))
        return position if dist <= goal.radius else goal.center + d * (goal.radius / dist)
    return np.array(position, float)
