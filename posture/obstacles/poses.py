"""Placements of primitives and obstacles, fixed or moving in time (Khatib 1986, section 6).

A :class:`Pose` places a frame in its parent frame at time t: fixed (:class:`StaticPose`),
translating at a constant velocity, interpolated between keyframes, or given by a function
(a tracked obstacle: the time-varying potential field of section 6). Lengths in metres,
times in seconds, rotations as (3, 3) matrices whose columns are the frame's axes.
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import pinocchio as pin

from posture.exceptions import InvalidInput
from posture.geometry import rotation_with_z
from posture.goals.goal import as_vector
from posture.goals.orientation import as_rotation
from posture.validation import finite_number as _number


class Pose(abc.ABC):
    """Placement of a primitive's (or an obstacle's) frame in its parent frame over time."""

    #: Whether the placement can change with time.
    moving: ClassVar[bool] = False

    @abc.abstractmethod
    def at(self, t: float = 0.0) -> pin.SE3:
        """Placement T_parent_frame at time ``t`` [s]."""

    def to_dict(self) -> dict[str, Any]:
        """The task-file form of the pose (see :func:`pose_from_spec`)."""
        raise InvalidInput(f"a {type(self).__name__} cannot be written to a task file")


@dataclass(frozen=True, eq=False)
class StaticPose(Pose):
    """A fixed placement.

    Attributes:
        position: Origin in the parent frame, (3,) [m].
        rotation: Axes in the parent frame (columns), (3, 3); or an [x, y, z, w]
            quaternion on input.
    """

    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", as_vector(self.position, 3, "position"))
        object.__setattr__(self, "rotation", as_rotation(self.rotation, "rotation"))
        object.__setattr__(self, "_se3", pin.SE3(self.rotation, self.position))

    def at(self, t: float = 0.0) -> pin.SE3:
        """The placement (the same at every time)."""
        return self._se3  # type: ignore[attr-defined]

    def to_dict(self) -> dict[str, Any]:
        """``{position, rotation}`` with the rotation as an [x, y, z, w] quaternion."""
        return {"position": self.position.tolist(), "rotation": _quaternion(self.rotation)}


@dataclass(frozen=True, eq=False)
class LinearMotionPose(Pose):
    """A placement translating at a constant velocity: p(t) = position + velocity t.

    Attributes:
        position: Origin at t = 0, (3,) [m].
        velocity: Linear velocity in the parent frame, (3,) [m/s].
        rotation: Fixed axes, (3, 3) or an [x, y, z, w] quaternion.
    """

    moving: ClassVar[bool] = True
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", as_vector(self.position, 3, "position"))
        object.__setattr__(self, "velocity", as_vector(self.velocity, 3, "velocity"))
        object.__setattr__(self, "rotation", as_rotation(self.rotation, "rotation"))

    def at(self, t: float = 0.0) -> pin.SE3:
        """The placement at ``t`` [s]."""
        return pin.SE3(self.rotation, self.position + float(t) * self.velocity)

    def to_dict(self) -> dict[str, Any]:
        """``{position, velocity, rotation}``."""
        return {
            "position": self.position.tolist(),
            "velocity": self.velocity.tolist(),
            "rotation": _quaternion(self.rotation),
        }


@dataclass(frozen=True, eq=False)
class KeyframePose(Pose):
    """A placement interpolated between keyframes (a recorded or planned obstacle motion).

    Positions are interpolated linearly and rotations along the geodesic (SLERP); before
    the first and after the last keyframe the placement is held.

    Attributes:
        times: Keyframe times, strictly increasing, (k,) [s].
        positions: Origins, (k, 3) [m].
        rotations: Axes, (k, 3, 3); ``None`` keeps the identity.
    """

    moving: ClassVar[bool] = True
    times: np.ndarray
    positions: np.ndarray
    rotations: np.ndarray | None = None

    def __post_init__(self) -> None:
        times = np.array(self.times, dtype=float).reshape(-1)
        if times.size < 1 or not np.all(np.isfinite(times)):
            raise InvalidInput("keyframes: need at least one keyframe with a finite time")
        if np.any(np.diff(times) <= 0.0):
            raise InvalidInput(f"keyframes: times must increase strictly, got {times.tolist()}")
        positions = np.array(self.positions, dtype=float)
        if positions.shape != (times.size, 3) or not np.all(np.isfinite(positions)):
            raise InvalidInput(f"keyframes: expected {times.size} positions of 3 numbers")
        if self.rotations is None:
            rotations = np.repeat(np.eye(3)[None], times.size, axis=0)
        else:
            rotations = np.array(
                [as_rotation(r, f"keyframes.{i}.rotation") for i, r in enumerate(self.rotations)]
            )
            if rotations.shape != (times.size, 3, 3):
                raise InvalidInput(f"keyframes: expected {times.size} rotations")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "rotations", rotations)

    def at(self, t: float = 0.0) -> pin.SE3:
        """The interpolated placement at ``t`` [s]."""
        times, rots = self.times, self.rotations
        assert rots is not None  # set by __post_init__
        if t <= times[0]:
            return pin.SE3(rots[0], self.positions[0])
        if t >= times[-1]:
            return pin.SE3(rots[-1], self.positions[-1])
        i = int(np.searchsorted(times, t, side="right")) - 1
        s = (t - times[i]) / (times[i + 1] - times[i])
        position = (1.0 - s) * self.positions[i] + s * self.positions[i + 1]
        relative = pin.log3(rots[i].T @ rots[i + 1])
        return pin.SE3(rots[i] @ pin.exp3(s * relative), position)

    def to_dict(self) -> dict[str, Any]:
        """``{keyframes = [{t, position, rotation}, ...]}``."""
        assert self.rotations is not None
        return {
            "keyframes": [
                {"t": float(t), "position": p.tolist(), "rotation": _quaternion(r)}
                for t, p, r in zip(self.times, self.positions, self.rotations, strict=True)
            ]
        }


@dataclass(frozen=True, eq=False)
class FunctionPose(Pose):
    """A placement given by a function of time (e.g. an obstacle tracked by a sensor).

    Attributes:
        function: ``t -> pin.SE3`` (or a (4, 4) homogeneous matrix).
    """

    moving: ClassVar[bool] = True
    function: Callable[[float], Any]

    def at(self, t: float = 0.0) -> pin.SE3:
        """The placement the function returns at ``t`` [s]."""
        value = self.function(float(t))
        if isinstance(value, pin.SE3):
            return value
        arr = np.asarray(value, dtype=float)
        if arr.shape != (4, 4):
            raise InvalidInput(
                f"pose function returned {type(value).__name__}; expected a pin.SE3 or a "
                "4x4 homogeneous matrix"
            )
        return pin.SE3(as_rotation(arr[:3, :3], "pose function rotation"), arr[:3, 3])


def as_pose(value: Any, field_name: str = "pose") -> Pose:
    """A :class:`Pose` from a pose, a ``pin.SE3``, a (4, 4) matrix, a position or a callable.

    Args:
        value: ``None`` (identity), a :class:`Pose`, a ``pin.SE3``, a 4x4 homogeneous matrix,
            a position (3,), a callable ``t -> SE3``, or a task-file mapping
            (:func:`pose_from_spec`).
        field_name: Name used in error messages.

    Raises:
        InvalidInput: If the value is none of these.
    """
    if value is None:
        return StaticPose()
    if isinstance(value, Pose):
        return value
    if isinstance(value, pin.SE3):
        return StaticPose(position=value.translation.copy(), rotation=value.rotation.copy())
    if isinstance(value, Mapping):
        return pose_from_spec(value, field_name)
    if callable(value):
        return FunctionPose(function=value)
    arr = np.asarray(value, dtype=float) if _is_numeric(value) else None
    if arr is not None and arr.shape == (4, 4):
        return _static(arr[:3, 3], arr[:3, :3], field_name)
    if arr is not None and arr.shape == (3,):
        return _static(arr, np.eye(3), field_name)
    raise InvalidInput(
        f"{field_name}: expected a position [x, y, z], a 4x4 matrix, a pin.SE3, a callable of "
        f"time or a table, got {value!r}"
    )


def pose_from_spec(spec: Mapping[str, Any], field_name: str = "pose") -> Pose:
    """A pose from its task-file table.

    Keys: ``position`` [m] (3), ``rotation`` (an [x, y, z, w] quaternion or a 3x3 matrix) or
    ``rpy`` [rad] (roll, pitch, yaw) or ``axis`` (3: the direction of the frame's z axis),
    ``velocity`` [m/s] (3: a constant-velocity motion), or ``keyframes`` (a list of
    ``{t, position, rotation}`` tables: an interpolated motion).

    Raises:
        InvalidInput: Naming ``field_name.<key>`` on the first problem.
    """
    valid = ("position", "rotation", "rpy", "axis", "velocity", "keyframes")
    for key in spec:
        if key not in valid:
            raise InvalidInput(
                f"{field_name}.{key}: unknown field; valid fields: {', '.join(valid)}"
            )
    if "keyframes" in spec:
        others = [k for k in spec if k != "keyframes"]
        if others:
            raise InvalidInput(
                f"{field_name}.{others[0]}: give either keyframes or a single placement"
            )
        frames = spec["keyframes"]
        if not isinstance(frames, Sequence) or isinstance(frames, str) or not frames:
            raise InvalidInput(f"{field_name}.keyframes: expected a non-empty list of tables")
        times, positions, rotations = [], [], []
        for i, frame in enumerate(frames):
            where = f"{field_name}.keyframes.{i}"
            if not isinstance(frame, Mapping):
                raise InvalidInput(f"{where}: expected a table {{t, position, rotation}}")
            if "t" not in frame:
                raise InvalidInput(f"{where}.t: missing keyframe time [s]")
            times.append(_number(frame["t"], f"{where}.t"))
            sub = {k: v for k, v in frame.items() if k != "t"}
            static = pose_from_spec(sub, where)
            if static.moving:
                raise InvalidInput(f"{where}: a keyframe cannot move by itself")
            assert isinstance(static, StaticPose)
            positions.append(static.position)
            rotations.append(static.rotation)
        try:
            return KeyframePose(times=times, positions=positions, rotations=rotations)
        except InvalidInput as exc:
            raise InvalidInput(f"{field_name}.{exc}") from None
    position = _field(as_vector, spec.get("position", [0.0, 0.0, 0.0]), 3, field_name, "position")
    given = [k for k in ("rotation", "rpy", "axis") if k in spec]
    if len(given) > 1:
        raise InvalidInput(f"{field_name}.{given[1]}: give only one of rotation, rpy, axis")
    rotation = np.eye(3)
    if "rotation" in spec:
        try:
            rotation = as_rotation(spec["rotation"], f"{field_name}.rotation")
        except (InvalidInput, TypeError, ValueError) as exc:
            raise InvalidInput(str(exc)) from None
    elif "rpy" in spec:
        rpy = _field(as_vector, spec["rpy"], 3, field_name, "rpy")
        rotation = pin.rpy.rpyToMatrix(*rpy)
    elif "axis" in spec:
        rotation = rotation_with_z(_field(as_vector, spec["axis"], 3, field_name, "axis"))
    if "velocity" in spec:
        velocity = _field(as_vector, spec["velocity"], 3, field_name, "velocity")
        return LinearMotionPose(position=position, velocity=velocity, rotation=rotation)
    return StaticPose(position=position, rotation=rotation)


def _static(position: np.ndarray, rotation: np.ndarray, field_name: str) -> StaticPose:
    try:
        return StaticPose(position=position, rotation=rotation)
    except InvalidInput as exc:
        raise InvalidInput(f"{field_name}.{exc}") from None


def _field(fn: Callable[..., np.ndarray], value: Any, size: int, parent: str, key: str) -> Any:
    return fn(value, size, f"{parent}.{key}")


def _is_numeric(value: Any) -> bool:
    try:
        np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return False
    return True


def _quaternion(rotation: np.ndarray) -> list[float]:
    """[x, y, z, w] of a rotation matrix."""
    return pin.Quaternion(rotation).coeffs().tolist()


__all__ = [
    "FunctionPose",
    "KeyframePose",
    "LinearMotionPose",
    "Pose",
    "StaticPose",
    "as_pose",
    "pose_from_spec",
]
