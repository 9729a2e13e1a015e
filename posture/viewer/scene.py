"""What the viewer draws: the human, the goals by kind, the obstacles and their clearances.

Everything is placed in posture's world frame (x forward, y left, z up, metres, origin at the
pelvis; ``docs/conventions.md``); viser is told that +z is up. The human is drawn either with
the example-robot-data STL meshes (``full_body`` and its scaled versions: the URDF's visual
geometry with posture's fixed root rotation applied to the objects on the root link, and the
de Leva length factors of :func:`posture.anthropometry.scale_geometry_model` for a scaled
body) or, for models without meshes (``iowa15`` and other DH tables, plain URDFs), as
capsules between joint centres.

The one conversion between posture's rotation matrices / [x, y, z, w] quaternions and
viser's [w, x, y, z] quaternions is :func:`wxyz_from_rotation` /
:func:`rotation_from_wxyz`.

Every visual computes its placements with its own ``pin.Data`` (never the human's, which the
goals and solvers use).
"""

from __future__ import annotations

import abc
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from posture.exceptions import HumanModelError, PostureError
from posture.goals import Goal
from posture.humans import Human

#: Colours (RGB 0-255).
SKIN = (214, 190, 170)
BONE = (150, 160, 185)
JOINT = (90, 100, 130)
REACHED = (40, 170, 80)
NOT_REACHED = (220, 60, 40)
GOAL_LINE = (120, 120, 120)
OBSTACLE = (120, 140, 200)
CLEARANCE = (230, 120, 0)

_URDF = "human_description/robots/human.urdf"


# Rotations --------------------------------------------------------------------------------


def wxyz_from_rotation(rotation: npt.ArrayLike) -> np.ndarray:
    """Viser's quaternion [w, x, y, z] of a rotation matrix (columns = frame axes), (4,)."""
    x, y, z, w = pin.Quaternion(np.asarray(rotation, dtype=float)).normalized().coeffs()
    return np.array([w, x, y, z])


def rotation_from_wxyz(wxyz: npt.ArrayLike) -> np.ndarray:
    """Rotation matrix (3, 3) of a viser quaternion [w, x, y, z]."""
    w, x, y, z = (float(v) for v in np.asarray(wxyz, dtype=float).reshape(4))
    return pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()


def rotation_with_z(axis: npt.ArrayLike) -> np.ndarray:
    """A rotation whose z column is ``axis`` (normalised), (3, 3); the x column is arbitrary."""
    z = np.asarray(axis, dtype=float)
    z = z / np.linalg.norm(z)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _segment_pose(start: np.ndarray, end: np.ndarray) -> tuple[np.ndarray, float]:
    """Rotation taking +z along end - start, and the length [m]."""
    d = end - start
    length = float(np.linalg.norm(d))
    if length < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0]), 0.0
    return wxyz_from_rotation(rotation_with_z(d)), length


# Meshes -----------------------------------------------------------------------------------


def unit_cylinder(radius: float, sections: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """A closed cylinder of ``radius`` from z = 0 to z = 1, (V, 3) vertices, (F, 3) faces."""
    import trimesh

    mesh = trimesh.creation.cylinder(radius=radius, height=1.0, sections=sections)
    return np.asarray(mesh.vertices) + [0.0, 0.0, 0.5], np.asarray(mesh.faces)


def sphere_mesh(radius: float, subdivisions: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """An icosphere, (V, 3) vertices, (F, 3) faces."""
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def envelope_mesh(
    axes: npt.ArrayLike, exponents: npt.ArrayLike, subdivisions: int = 3
) -> tuple[np.ndarray, np.ndarray]:
    """The surface sum_i |x_i / a_i|^(e_i) = 1 (Khatib eqs. 21-22) as a mesh.

    Each vertex of a unit icosphere is moved along its direction u to the radius t with
    sum_i (t |u_i| / a_i)^(e_i) = 1 (monotone in t: bisection).
    """
    a = np.asarray(axes, dtype=float)
    e = np.asarray(exponents, dtype=float)
    u, faces = sphere_mesh(1.0, subdivisions)
    lo = np.zeros(len(u))
    hi = np.full(len(u), float(np.linalg.norm(a)) * 2.0)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        inside = np.sum((mid[:, None] * np.abs(u) / a) ** e, axis=1) <= 1.0
        lo = np.where(inside, mid, lo)
        hi = np.where(inside, hi, mid)
    return u * lo[:, None], faces


@functools.lru_cache(maxsize=64)
def _stl(path: str) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    mesh = trimesh.load(path, force="mesh")
    return np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=np.uint32)


# Full-body geometry -----------------------------------------------------------------------


@dataclass(frozen=True)
class _FullBodyBase:
    """The URDF's visual geometry, rotated like posture's full_body model."""

    joint_names: tuple[str, ...]
    geometry: Any  # pin.GeometryModel


@functools.lru_cache(maxsize=1)
def _full_body_base() -> _FullBodyBase:
    from posture.humans import example_robot_data_file, load_human

    urdf = example_robot_data_file(_URDF)
    # package://example-robot-data/robots/... resolves below <prefix>/share.
    share = urdf.parents[4]
    raw = pin.buildModelFromUrdf(str(urdf))
    try:
        geometry = pin.buildGeomFromUrdf(raw, str(urdf), pin.VISUAL, package_dirs=[str(share)])
    except (RuntimeError, ValueError) as exc:
        raise HumanModelError(f"cannot load the meshes of {urdf}: {exc}") from exc
    # posture premultiplies everything attached to the universe by a fixed root rotation
    # (humans.py _rotate_root); the objects on the root link need the same.
    human = load_human("full_body")
    for index in range(geometry.ngeoms):
        obj = geometry.geometryObjects[index]
        if obj.parentJoint != 0:
            continue
        root = (
            human.model.frames[obj.parentFrame].placement
            * raw.frames[obj.parentFrame].placement.inverse()
        )
        obj = obj.copy()
        obj.placement = root * obj.placement
        geometry.geometryObjects[index] = obj
    return _FullBodyBase(tuple(raw.names[1:]), geometry)


def has_meshes(human: Human) -> bool:
    """Whether the human is the example-robot-data body (scaled or not), drawn with meshes."""
    if human.nq != 36 or "middle_pelvis" not in human.frame_names:
        return False
    try:
        return _full_body_base().joint_names == human.joint_names
    except HumanModelError:
        return False


def full_body_geometry(human: Human) -> Any:
    """The visual ``pin.GeometryModel`` of a full_body human, scaled to its body.

    Raises:
        HumanModelError: The human is not a full_body model, or the meshes are missing.
    """
    if not has_meshes(human):
        raise HumanModelError(f"human '{human.name}' is not the example-robot-data body")
    base = _full_body_base().geometry
    segment_map = human.segment_map
    reference = getattr(segment_map, "reference", None)
    if segment_map is None or human.body is None or human.body == reference:
        return base
    from posture.humans.scaling import scale_geometry_model

    return scale_geometry_model(
        base,
        human.model,
        segment_map.segments,
        reference,
        human.body,
        stature_chain=segment_map.stature_chain or None,
    )


# The human --------------------------------------------------------------------------------


class HumanVisual(abc.ABC):
    """The human in the scene, posed by :meth:`update`.

    Args:
        scene: The viser scene API.
        human: The human.
        root: Scene-tree name under which its nodes live.
    """

    def __init__(self, scene: Any, human: Human, root: str = "/human"):
        self.scene = scene
        self.human = human
        self.root = root
        self._data = human.model.createData()
        self._handles: list[Any] = []

    @abc.abstractmethod
    def update(self, q: np.ndarray) -> None:
        """Pose the human at ``q``, (nq,)."""

    @abc.abstractmethod
    def lowest_point(self) -> float:
        """Height of the lowest point of the body at the neutral posture [m] (the floor)."""

    @property
    def node_count(self) -> int:
        """Number of scene nodes drawn."""
        return len(self._handles)

    def remove(self) -> None:
        """Remove every node of the human from the scene."""
        for handle in self._handles:
            handle.remove()
        self._handles = []


class MeshHumanVisual(HumanVisual):
    """The example-robot-data body with its STL meshes."""

    def __init__(self, scene: Any, human: Human, root: str = "/human"):
        super().__init__(scene, human, root)
        self.geometry = full_body_geometry(human)
        self._geom_data = pin.GeometryData(self.geometry)
        self._meshes: list[tuple[np.ndarray, np.ndarray]] = []
        for index in range(self.geometry.ngeoms):
            obj = self.geometry.geometryObjects[index]
            vertices, faces = _stl(obj.meshPath)
            vertices = vertices * np.asarray(obj.meshScale)
            self._meshes.append((vertices, faces))
            self._handles.append(
                scene.add_mesh_simple(
                    f"{root}/{obj.name}", vertices, faces, color=SKIN, flat_shading=False
                )
            )

        # Which joints move each mesh: a drag moves one chain, the other meshes stay put.
        model = human.model
        self._depends = np.zeros((self.geometry.ngeoms, human.nq), dtype=bool)
        for index in range(self.geometry.ngeoms):
            for j in list(model.supports[self.geometry.geometryObjects[index].parentJoint])[1:]:
                self._depends[index, model.idx_qs[j]] = True
        self._last: np.ndarray | None = None

    def _placements(self, q: np.ndarray) -> list[pin.SE3]:
        pin.updateGeometryPlacements(
            self.human.model, self._data, self.geometry, self._geom_data, np.asarray(q, float)
        )
        return list(self._geom_data.oMg)

    def update(self, q: np.ndarray) -> None:
        """Place the meshes at posture ``q`` (only those whose joints changed)."""
        q = np.array(q, dtype=float)
        if self._last is None:
            moved = np.ones(self.geometry.ngeoms, dtype=bool)
        else:
            moved = self._depends[:, q != self._last].any(axis=1)
        self._last = q
        if not moved.any():
            return
        placements = self._placements(q)
        for index in np.flatnonzero(moved):
            handle, placement = self._handles[index], placements[index]
            handle.position = placement.translation
            handle.wxyz = wxyz_from_rotation(placement.rotation)

    def lowest_point(self) -> float:
        """Lowest mesh vertex at the neutral posture [m]."""
        low = math.inf
        for (vertices, _), placement in zip(
            self._meshes, self._placements(self.human.neutral), strict=True
        ):
            world = vertices @ placement.rotation.T + placement.translation
            low = min(low, float(world[:, 2].min()))
        return low


@dataclass(frozen=True)
class _Point:
    """A point of the model: a joint centre (``joint >= 0``) or a frame origin."""

    joint: int = -1
    frame: int = -1

    def position(self, data: Any) -> np.ndarray:
        if self.joint >= 0:
            return data.oMi[self.joint].translation
        return data.oMf[self.frame].translation


class CapsuleHumanVisual(HumanVisual):
    """A model without meshes drawn as capsules between joint centres.

    Every joint is linked to its parent joint (the model root for the first ones), and each
    leaf joint to the farthest operational frame it carries (a fingertip). Coincident centres
    (the three axes of a spherical joint in a DH table) are drawn once. The radius follows the
    body's stature when it is known (0.03 m for 1.75 m).
    """

    def __init__(self, scene: Any, human: Human, root: str = "/human"):
        super().__init__(scene, human, root)
        model = human.model
        data = self._data
        pin.framesForwardKinematics(model, data, human.neutral)
        stature = getattr(human.body, "stature", None) or 1.75
        self.radius = 0.03 * stature / 1.75
        self.segments: list[tuple[_Point, _Point]] = []
        for j in range(1, model.njoints):
            parent = model.parents[j]
            self.segments.append((_Point(joint=parent), _Point(joint=j)))
        children = {model.parents[j] for j in range(1, model.njoints)}
        for j in range(1, model.njoints):
            if j in children:
                continue
            best, reach = -1, 1e-3
            for fid, frame in enumerate(model.frames):
                if frame.parentJoint != j or frame.type != pin.OP_FRAME:
                    continue
                dist = float(np.linalg.norm(data.oMf[fid].translation - data.oMi[j].translation))
                if dist > reach:
                    best, reach = fid, dist
            if best >= 0:
                self.segments.append((_Point(joint=j), _Point(frame=best)))
        cyl_v, cyl_f = unit_cylinder(self.radius)
        ball_v, ball_f = sphere_mesh(1.2 * self.radius, 1)
        self._cylinders = [
            scene.add_mesh_simple(f"{root}/link_{i}", cyl_v, cyl_f, color=BONE)
            for i in range(len(self.segments))
        ]
        self._balls = [
            scene.add_mesh_simple(f"{root}/joint_{j}", ball_v, ball_f, color=JOINT)
            for j in range(1, model.njoints)
        ]
        self._handles = [*self._cylinders, *self._balls]

    def update(self, q: np.ndarray) -> None:
        """Place the capsules at posture ``q``."""
        data = self._data
        pin.framesForwardKinematics(self.human.model, data, np.asarray(q, float))
        for handle, (a, b) in zip(self._cylinders, self.segments, strict=True):
            start, end = a.position(data), b.position(data)
            wxyz, length = _segment_pose(start, end)
            handle.visible = length > 1e-4
            handle.position = start
            handle.wxyz = wxyz
            handle.scale = (1.0, 1.0, max(length, 1e-6))
        for j, handle in enumerate(self._balls, start=1):
            handle.position = data.oMi[j].translation

    def lowest_point(self) -> float:
        """Lowest joint centre or frame at the neutral posture, less the radius [m]."""
        data = self.human.model.createData()
        pin.framesForwardKinematics(self.human.model, data, self.human.neutral)
        low = min(float(m.translation[2]) for m in data.oMf)
        return low - 1.2 * self.radius


def human_visual(scene: Any, human: Human, root: str = "/human") -> HumanVisual:
    """Meshes for the example-robot-data body, capsules for every other model."""
    if has_meshes(human):
        return MeshHumanVisual(scene, human, root)
    return CapsuleHumanVisual(scene, human, root)


# Goals ------------------------------------------------------------------------------------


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
        gizmo = goal_gizmo(goal, frame_position)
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
        gizmo = goal_gizmo(goal, frame_position)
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
        closest = goal_closest_point(goal, frame_position, frame_rotation)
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
        gizmo = goal_gizmo(goal, frame_position)
        self.control.position = gizmo.position
        self.control.wxyz = wxyz_from_rotation(gizmo.rotation)

    def remove(self) -> None:
        """Remove the goal's nodes."""
        for handle in self._handles:
            handle.remove()
        self._handles = []


# Obstacles --------------------------------------------------------------------------------


def primitive_mesh(primitive: Any, extent: float = 1.5) -> tuple[np.ndarray, np.ndarray] | None:
    """A mesh of an obstacle primitive in its own frame, or ``None`` (a point).

    Unbounded primitives (half-space, plane) are drawn as square patches of half-size
    ``extent`` [m] (a half-space as a slab below its z = 0 face).
    """
    import trimesh

    kind = primitive.kind
    if kind == "sphere":
        return sphere_mesh(primitive.radius, 3)
    if kind == "point":
        return sphere_mesh(0.01, 1)
    if kind == "box":
        mesh = trimesh.creation.box(extents=2.0 * np.asarray(primitive.half_extents, float))
    elif kind == "cylinder":
        mesh = trimesh.creation.cylinder(radius=primitive.radius, height=primitive.length)
    elif kind == "cone":
        mesh = trimesh.creation.cone(radius=primitive.radius, height=primitive.height)
    elif kind == "half_space":
        mesh = trimesh.creation.box(extents=(2.0 * extent, 2.0 * extent, 0.02))
        mesh.apply_translation((0.0, 0.0, -0.01))
    elif kind == "plane":
        mesh = trimesh.creation.box(extents=(2.0 * extent, 2.0 * extent, 0.002))
    elif kind == "n_ellipsoid":
        n = float(primitive.n)
        return envelope_mesh(primitive.half_extents, np.full(3, 2.0 * n))
    elif kind == "n_cylinder":
        n = float(primitive.n)
        axes = [primitive.radii[0], primitive.radii[1], primitive.half_length]
        return envelope_mesh(axes, [2.0, 2.0, 2.0 * n])
    else:
        return None
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def obstacles_of(task: Any) -> tuple[Any, ...]:
    """The obstacles of a task (``Task.obstacles``), empty when it has none."""
    return tuple(getattr(task, "obstacles", ()) or ())


class ObstacleVisual:
    """Obstacles as their primitives, placed at a time (moving obstacles follow it).

    Args:
        scene: The viser scene API.
        obstacles: :class:`posture.obstacles.Obstacle` objects.
        root: Scene-tree name.
    """

    def __init__(self, scene: Any, obstacles: Sequence[Any], root: str = "/obstacles"):
        self.scene = scene
        self.obstacles = tuple(obstacles)
        self.root = root
        self._parts: list[tuple[Any, Any, Any]] = []
        for i, obstacle in enumerate(self.obstacles):
            for k, primitive in enumerate(obstacle.primitives):
                mesh = primitive_mesh(primitive)
                if mesh is None:
                    continue
                handle = scene.add_mesh_simple(
                    f"{root}/{i}_{_safe(obstacle.name)}/{k}",
                    mesh[0],
                    mesh[1],
                    color=OBSTACLE,
                    opacity=0.6,
                    side="double",
                )
                self._parts.append((obstacle, primitive, handle))
        self.clearance = scene.add_line_segments(
            f"{root}/clearance", np.zeros((1, 2, 3)), CLEARANCE, thickness=0.005, visible=False
        )
        self.update(0.0)

    def update(self, t: float = 0.0) -> None:
        """Place the primitives at time ``t`` [s]."""
        for obstacle, primitive, handle in self._parts:
            placement = obstacle.pose.at(t) * primitive.pose.at(t)
            handle.position = placement.translation
            handle.wxyz = wxyz_from_rotation(placement.rotation)

    def show_clearance(self, segments: np.ndarray) -> None:
        """Draw clearance segments (link point -> obstacle point), (k, 2, 3) [m]; k = 0 hides."""
        if len(segments) == 0:
            self.clearance.visible = False
            return
        self.clearance.points = np.asarray(segments, dtype=float)
        self.clearance.colors = np.tile(np.array(CLEARANCE, dtype=np.uint8), (len(segments), 2, 1))
        self.clearance.visible = True

    def remove(self) -> None:
        """Remove the obstacles' nodes."""
        for _, _, handle in self._parts:
            handle.remove()
        self.clearance.remove()
        self._parts = []


def task_links(task: Any) -> Any:
    """The protected-link set of a task: its ``links``, else the human's default links.

    Returns:
        A :class:`posture.obstacles.LinkSet`, or ``None`` when the human has no default
        links (a model without the full_body frames and no links given).
    """
    from posture.obstacles import LinkSet, default_links

    links = getattr(task, "links", None)
    try:
        return LinkSet(task.human, links if links is not None else default_links(task.human))
    except PostureError:
        return None


def clearances(task: Any, q: np.ndarray, link_set: Any, t: float = 0.0) -> list[dict[str, Any]]:
    """Protected links close to an obstacle: within its margin + rho_0 (eq. 17's influence).

    Args:
        task: The task (its ``obstacles``).
        q: The posture, (nq,).
        link_set: The task's links (:func:`task_links`).
        t: Time [s] for moving obstacles.

    Returns:
        One mapping per close (link, obstacle) pair: ``link``, ``obstacle``, ``distance``
        [m], ``margin`` [m], ``segment`` ((2, 3): the link's closest point and the
        obstacle's).
    """
    obstacles = obstacles_of(task)
    if not obstacles or link_set is None:
        return []
    data = task.human.model.createData()
    out = []
    kin = _OwnKinematics(task.human, data, q)
    for obstacle in obstacles:
        reach = obstacle.margin + obstacle.rho_0
        try:
            found = link_set.distances(kin, obstacle, t, reach)
        except PostureError:
            continue
        best: dict[str, Any] = {}
        for d in found:
            if d.distance <= reach and (d.link not in best or d.distance < best[d.link].distance):
                best[d.link] = d
        for link, d in best.items():
            out.append(
                {
                    "link": link,
                    "obstacle": obstacle.name,
                    "distance": float(d.distance),
                    "margin": float(obstacle.margin),
                    "segment": np.array([d.found.point, d.found.closest], dtype=float),
                }
            )
    return out


class _OwnKinematics:
    """The slice of :class:`posture.humans.Kinematics` link distances read, on its own data.

    The viewer draws from its own ``pin.Data`` so that it never disturbs the human's, which
    the solvers use.
    """

    def __init__(self, human: Human, data: Any, q: np.ndarray):
        self.human = human
        self.q = np.asarray(q, dtype=float)
        self._data = data
        pin.computeJointJacobians(human.model, data, self.q)
        pin.updateFramePlacements(human.model, data)

    def position(self, frame: str | int) -> np.ndarray:
        fid = frame if isinstance(frame, int) else self.human.frame_id(frame)
        return self._data.oMf[fid].translation

    def rotation(self, frame: str | int) -> np.ndarray:
        fid = frame if isinstance(frame, int) else self.human.frame_id(frame)
        return self._data.oMf[fid].rotation

    def jacobian(self, frame: str | int) -> np.ndarray:
        fid = frame if isinstance(frame, int) else self.human.frame_id(frame)
        return pin.getFrameJacobian(self.human.model, self._data, fid, pin.LOCAL_WORLD_ALIGNED)


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "_-" else "_" for c in name) or "obstacle"
