r"""Obstacle primitives and their shortest distances (Khatib 1986, section 5, Appendices I-III).

Every primitive is a convex solid described in its own frame, placed in the world by a
:class:`Pose` that may change with time (a moving obstacle, section 6). It answers two
queries:

- :meth:`Primitive.point_distance`: the signed shortest distance rho from a point (a Point
  Subjected to the Potential, eq. 18), negative inside the solid, and its gradient
  d rho / d x (eq. 19): the outward unit normal at the closest point.
- :meth:`Primitive.segment_distance`: the shortest distance from a link, the segment
  m1 m2 of eq. 26 between two joint centres, optionally with a radius (a capsule), the
  parameter lambda of the link's closest point m (eq. A1-1) and the gradients with
  respect to both end points.

The distance to a convex solid is a convex function of the point, so along a link
phi(lambda) = rho(m1 + lambda (m2 - m1)) is convex on [0, 1]: its minimiser is the PSP of the
link. By Danskin's theorem the gradients of the link distance are
d rho / d m1 = (1 - lambda) n and d rho / d m2 = lambda n, with n the gradient at m, i.e.
d rho / dq = n^T J_m with J_m the Jacobian of the link point m: the PSP Jacobian of eq. 20.

How each primitive finds m, and which of the paper's cases applies (reported as
``feature``):

========================  ===================================================================
primitive                 method and cases
========================  ===================================================================
:class:`Point`            closest point of the segment to the point (A1-1, A1-2, A1-3).
:class:`Sphere`           the same, minus the radius.
:class:`HalfSpace`        the lower end point (signed height); ``Plane``: two-sided.
:class:`Box`              exact: the squared distance is a quadratic in lambda between the
                          crossings of the face planes, so the candidates are the crossings,
                          each piece's quadratic minimiser and the kinks inside; the number of
                          coordinates outside the box at m is the case: 1 face, 2 edge,
                          3 vertex (Appendix I).
:class:`Cylinder`         closed form when m lies opposite the circular surface (the vertex
                          problem in the xoy plane allowing for r, Appendix II); otherwise the
                          root of phi' (planar faces, circular edges: the torus of eq. A2-1,
                          gradient A2-2, A2-3).
:class:`Cone`             root of phi'; cases cone surface (A3-1), circular edge, vertex
                          (apex), base.
:class:`NEllipsoid`,      eqs. 21 and 22; the orthogonal distance (which the paper calls
:class:`NCylinder`        costly) by a nested 1-D root search on the Lagrange multiplier;
                          segments by the root of phi'.
========================  ===================================================================

"Root of phi'" is a bracketed Brent search for the zero of phi'(lambda) = n(m) . (m2 - m1),
which is non-decreasing because phi is convex: exact to ~1e-14 in lambda.

Frames follow the paper: the box's axes are its axes of symmetry (origin at its centre); the
cylinder's z axis is its axis, origin at its centre; the cone's z axis is its axis, origin at
the centre of its circular base, apex at z = h. Lengths in metres, times in seconds.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt
import pinocchio as pin
from scipy.optimize import brentq

from posture.exceptions import InvalidInput
from posture.goals.goal import as_vector
from posture.goals.orientation import as_rotation
from posture.jit import jit as _jit
from posture.jit import numba
from posture.validation import finite_number as _number

_TINY = 1e-15
_X_AXIS = np.array([1.0, 0.0, 0.0])
_Z_AXIS = np.array([0.0, 0.0, 1.0])

# Poses ------------------------------------------------------------------------------------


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


def rotation_with_z(axis: npt.ArrayLike) -> np.ndarray:
    """A rotation whose z column is ``axis`` (normalised), (3, 3).

    Raises:
        InvalidInput: If ``axis`` is zero.
    """
    z = np.asarray(axis, dtype=float)
    norm = float(np.linalg.norm(z))
    if not math.isfinite(norm) or norm < 1e-12:
        raise InvalidInput(f"axis: {z.tolist()} is not a direction")
    z = z / norm
    helper = _X_AXIS if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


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


# Results ----------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class PointDistance:
    """Shortest distance from a point to a primitive.

    Attributes:
        distance: Signed distance rho [m]; < 0 inside the solid.
        gradient: d rho / d x (eq. 19), the outward unit normal at ``closest``, world, (3,).
        closest: Closest point of the primitive's surface, world, (3,) [m] (for the
            n-ellipsoid and n-cylinder envelopes, inside points get an estimate).
        feature: Which case of Appendices I-III holds (``"face"``, ``"edge"``,
            ``"vertex"``, ``"surface"``, ``"circular_surface"``, ``"circular_edge"``,
            ``"planar_face"``, ``"base"``, ``"apex"``, ``"point"``, ``"inside"``).
    """

    distance: float
    gradient: np.ndarray
    closest: np.ndarray
    feature: str


@dataclass(frozen=True, eq=False)
class SegmentDistance:
    """Shortest distance from a link (a segment, or a capsule with a radius) to a primitive.

    Attributes:
        distance: Signed distance [m] between the capsule's surface and the primitive: the
            segment's distance minus the radius; < 0 when they overlap.
        lam: Parameter lambda of the link's closest point m = m1 + lambda (m2 - m1) (eqs. 26,
            A1-1), in [0, 1].
        point: The link's closest point m, on the segment, world, (3,) [m] (the PSP).
        normal: d distance / d m: the primitive's outward unit normal at its closest point,
            world, (3,).
        grad_start: d distance / d m1 = (1 - lambda) normal, (3,).
        grad_end: d distance / d m2 = lambda normal, (3,).
        closest: Closest point of the primitive, world, (3,) [m].
        feature: Case of Appendices I-III at the closest point (see :class:`PointDistance`).
    """

    distance: float
    lam: float
    point: np.ndarray
    normal: np.ndarray
    grad_start: np.ndarray
    grad_end: np.ndarray
    closest: np.ndarray
    feature: str


# Primitives -------------------------------------------------------------------------------

_LocalPoint = tuple[float, np.ndarray, np.ndarray, str]


@dataclass(frozen=True, kw_only=True, eq=False)
class Primitive(abc.ABC):
    """A convex obstacle primitive (section 5) placed by a possibly moving pose.

    Subclasses implement the signed distance of a point in the primitive's frame
    (:meth:`_point_local`) and, when there is a closed form, the closest point of a segment
    (:meth:`_segment_lambda`).

    Attributes:
        pose: Placement of the primitive frame in the parent (world or obstacle) frame:
            anything :func:`as_pose` accepts.
        name: Optional label.
    """

    kind: ClassVar[str] = ""
    pose: Any = None
    name: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "pose", as_pose(self.pose))

    @property
    def moving(self) -> bool:
        """Whether the primitive's pose changes with time."""
        return self.pose.moving

    @property
    def bounding_radius(self) -> float:
        """Radius [m] of a sphere about the frame origin that contains the solid (inf if none)."""
        return math.inf

    @property
    def size(self) -> dict[str, Any]:
        """The primitive's dimensions as task-file fields (``size`` and, for envelopes, ``n``)."""
        return {}

    # Queries -----------------------------------------------------------------------------

    def point_distance(self, point: npt.ArrayLike, t: float = 0.0) -> PointDistance:
        """Signed shortest distance from a point and its gradient (eqs. 17-19).

        Args:
            point: The point in the parent frame, (3,) [m].
            t: Time [s] at which to place the primitive.

        Returns:
            The :class:`PointDistance`.
        """
        placement = self.pose.at(t)
        rot, origin = placement.rotation, placement.translation
        local = rot.T @ (np.asarray(point, dtype=float) - origin)
        rho, grad, closest, feature = self._point_local(local)
        return PointDistance(float(rho), rot @ grad, rot @ closest + origin, feature)

    def segment_distance(
        self,
        start: npt.ArrayLike,
        end: npt.ArrayLike,
        radius: float = 0.0,
        t: float = 0.0,
    ) -> SegmentDistance:
        """Shortest distance from a link m1 m2 (eq. 26), optionally a capsule, and gradients.

        Args:
            start: m1 in the parent frame, (3,) [m].
            end: m2, (3,) [m].
            radius: Capsule radius [m] (0: the bare segment).
            t: Time [s] at which to place the primitive.

        Returns:
            The :class:`SegmentDistance`.
        """
        placement = self.pose.at(t)
        rot, origin = placement.rotation, placement.translation
        m1 = np.asarray(start, dtype=float)
        m2 = np.asarray(end, dtype=float)
        a = rot.T @ (m1 - origin)
        b = rot.T @ (m2 - origin)
        lam = self._segment_lambda(a, b)
        m_local = a + lam * (b - a)
        rho, grad, closest, feature = self._point_local(m_local)
        normal = rot @ grad
        return SegmentDistance(
            distance=float(rho) - float(radius),
            lam=float(lam),
            point=m1 + lam * (m2 - m1),
            normal=normal,
            grad_start=(1.0 - lam) * normal,
            grad_end=lam * normal,
            closest=rot @ closest + origin,
            feature=feature,
        )

    # Implementation ----------------------------------------------------------------------

    @abc.abstractmethod
    def _point_local(self, p: np.ndarray) -> _LocalPoint:
        """(rho, d rho / d p, closest point, feature) of a point in the primitive frame."""

    def _segment_lambda(self, a: np.ndarray, b: np.ndarray) -> float:
        """Lambda of the segment's closest point, a and b in the primitive frame.

        The default finds the root of phi'(lambda) = grad rho(m) . (b - a), which is
        non-decreasing since phi is convex.
        """
        return _convex_segment_lambda(self._point_local, a, b)


def _convex_segment_lambda(
    point_local: Callable[[np.ndarray], _LocalPoint], a: np.ndarray, b: np.ndarray
) -> float:
    d = b - a
    if float(d @ d) < 1e-24:
        return 0.0

    def slope(lam: float) -> float:
        return float(point_local(a + lam * d)[1] @ d)

    if slope(0.0) >= 0.0:
        return 0.0
    if slope(1.0) <= 0.0:
        return 1.0
    return float(brentq(slope, 0.0, 1.0, xtol=1e-14, rtol=1e-14, maxiter=200))


def _point_segment_lambda(c: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Eq. A1-1: lambda = (v m1) . (m1 m2) / l^2 of the point of a b closest to c, clamped."""
    d = b - a
    l2 = float(d @ d)
    if l2 < 1e-24:
        return 0.0
    return min(1.0, max(0.0, float((c - a) @ d) / l2))


def _unit(v: np.ndarray, fallback: np.ndarray) -> tuple[np.ndarray, float]:
    norm = float(math.sqrt(v @ v))
    if norm < _TINY:
        return fallback.copy(), norm
    return v / norm, norm


@dataclass(frozen=True, kw_only=True, eq=False)
class Point(Primitive):
    """A point obstacle at the frame origin (the vertex case of Appendix I)."""

    kind: ClassVar[str] = "point"

    @property
    def bounding_radius(self) -> float:
        """0: the point itself."""
        return 0.0

    def _point_local(self, p: np.ndarray) -> _LocalPoint:
        # Eq. A1-3: the gradient is the unit vector from the vertex to the point.
        n, rho = _unit(p, _X_AXIS)
        return rho, n, np.zeros(3), "point"

    def _segment_lambda(self, a: np.ndarray, b: np.ndarray) -> float:
        return _point_segment_lambda(np.zeros(3), a, b)


@dataclass(frozen=True, kw_only=True, eq=False)
class Sphere(Primitive):
    """A ball of radius ``radius`` [m] centred on the frame origin."""

    kind: ClassVar[str] = "sphere"
    radius: float

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "radius", _positive(self.radius, "size"))

    @property
    def bounding_radius(self) -> float:
        """The radius."""
        return self.radius

    @property
    def size(self) -> dict[str, Any]:
        """``size = radius``."""
        return {"size": self.radius}

    def _point_local(self, p: np.ndarray) -> _LocalPoint:
        n, r = _unit(p, _X_AXIS)
        return r - self.radius, n, self.radius * n, "surface"

    def _segment_lambda(self, a: np.ndarray, b: np.ndarray) -> float:
        return _point_segment_lambda(np.zeros(3), a, b)


@dataclass(frozen=True, kw_only=True, eq=False)
class HalfSpace(Primitive):
    """The solid half-space z <= 0 of its frame (a floor, a wall, a table's plane).

    The outward normal is the frame's z axis; the signed distance of a point is its z.
    """

    kind: ClassVar[str] = "half_space"

    def _point_local(self, p: np.ndarray) -> _LocalPoint:
        return float(p[2]), _Z_AXIS.copy(), np.array([p[0], p[1], 0.0]), "face"

    def _segment_lambda(self, a: np.ndarray, b: np.ndarray) -> float:
        # Appendix I, face case: compare the coordinates along the normal of the two ends.
        if abs(a[2] - b[2]) < 1e-15:
            return 0.5
        return 0.0 if a[2] < b[2] else 1.0


@dataclass(frozen=True, kw_only=True, eq=False)
class Plane(Primitive):
    """The thin (two-sided) plane z = 0 of its frame; distances are never negative.

    A link that crosses the plane has distance 0 and the gradient points to the side of the
    link's start point.
    """

    kind: ClassVar[str] = "plane"

    def _point_local(self, p: np.ndarray) -> _LocalPoint:
        side = 1.0 if p[2] >= 0.0 else -1.0
        return abs(float(p[2])), side * _Z_AXIS, np.array([p[0], p[1], 0.0]), "face"

    def _segment_lambda(self, a: np.ndarray, b: np.ndarray) -> float:
        if a[2] * b[2] <= 0.0 and abs(a[2] - b[2]) > 1e-15:
            return float(a[2] / (a[2] - b[2]))
        if abs(abs(a[2]) - abs(b[2])) < 1e-15:
            return 0.5
        return 0.0 if abs(a[2]) < abs(b[2]) else 1.0

    def segment_distance(
        self,
        start: npt.ArrayLike,
        end: npt.ArrayLike,
        radius: float = 0.0,
        t: float = 0.0,
    ) -> SegmentDistance:
        """As :meth:`Primitive.segment_distance`; a crossing link is pushed to its start's side."""
        result = super().segment_distance(start, end, radius, t)
        if result.distance + radius > 1e-15:
            return result
        placement = self.pose.at(t)
        start_z = float(
            placement.rotation[:, 2] @ (np.asarray(start, dtype=float) - placement.translation)
        )
        normal = placement.rotation[:, 2] * (1.0 if start_z >= 0.0 else -1.0)
        lam = result.lam
        return SegmentDistance(
            result.distance,
            lam,
            result.point,
            normal,
            (1.0 - lam) * normal,
            lam * normal,
            result.closest,
            result.feature,
        )


@dataclass(frozen=True, kw_only=True, eq=False)
class Box(Primitive):
    """A parallelepiped of dimensions (2a, 2b, 2c) centred on its frame (Appendix I).

    Attributes:
        half_extents: (a, b, c) [m], each > 0.
    """

    kind: ClassVar[str] = "box"
    half_extents: np.ndarray

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "half_extents", _positive_vector(self.half_extents, "size"))

    @property
    def bounding_radius(self) -> float:
        """Half the diagonal."""
        return float(np.linalg.norm(self.half_extents))

    @property
    def size(self) -> dict[str, Any]:
        """``size = [2a, 2b, 2c]``."""
        return {"size": (2.0 * self.half_extents).tolist()}

    def _point_local(self, p: np.ndarray) -> _LocalPoint:
        h = self.half_extents
        q = np.abs(p) - h
        outside = q > 0.0
        count = int(np.count_nonzero(outside))
        if count:
            closest = np.clip(p, -h, h)
            n, rho = _unit(p - closest, _X_AXIS)
            return rho, n, closest, ("face", "edge", "vertex")[count - 1]
        # Inside: the nearest face is the one with the largest q (the deepest is -rho).
        k = int(np.argmax(q))
        side = 1.0 if p[k] >= 0.0 else -1.0
        n = np.zeros(3)
        n[k] = side
        closest = p.copy()
        closest[k] = side * h[k]
        return float(q[k]), n, closest, "inside"

    def _segment_lambda(self, a: np.ndarray, b: np.ndarray) -> float:
        return _box_segment_lambda(a, b, self.half_extents)


def _box_segment_lambda(a: np.ndarray, b: np.ndarray, h: np.ndarray) -> float:
    """Exact lambda of a segment's closest point to a box (Appendix I).

    A segment clear of the box takes the fast path (:func:`_box_segment_outside`); one
    that enters it the general one (:func:`_box_segment_general`).
    """
    a3, d3, h3 = a.tolist(), (b - a).tolist(), h.tolist()
    if _segment_misses_box(a3, d3, h3):
        return _box_segment_outside(a3, d3, h3)
    return _box_segment_general(a, b, h)


def _segment_misses_box(a: list[float], d: list[float], h: list[float]) -> bool:
    """Slab test: whether the segment a + lambda d, lambda in [0, 1], misses the box."""
    enter, leave = 0.0, 1.0
    for ai, di, hi in zip(a, d, h, strict=True):
        if abs(di) < 1e-15:
            if abs(ai) > hi:
                return True
            continue
        t1, t2 = (-hi - ai) / di, (hi - ai) / di
        if t1 > t2:
            t1, t2 = t2, t1
        enter, leave = max(enter, t1), min(leave, t2)
        if enter > leave:
            return True
    return False


def _box_segment_outside(a: list[float], d: list[float], h: list[float]) -> float:
    """Lambda of the closest point of a segment that misses the box (pure-Python path).

    Between the crossings of the face planes the squared distance is the quadratic
    sum over the outside coordinates of (s_i x_i - h_i)^2 (face, edge or vertex case);
    its minimiser, clamped to the piece, is the piece's minimum, and the best piece wins.
    """
    cuts = [0.0, 1.0]
    for ai, di, hi in zip(a, d, h, strict=True):
        if abs(di) > 1e-15:
            for c in (-hi, hi):
                t = (c - ai) / di
                if 0.0 < t < 1.0:
                    cuts.append(t)
    cuts.sort()
    best_t, best_q = 0.0, math.inf
    for lo, hi_t in zip(cuts[:-1], cuts[1:], strict=True):
        mid = 0.5 * (lo + hi_t)
        num = den = 0.0
        for ai, di, hi in zip(a, d, h, strict=True):
            p = ai + mid * di
            if p > hi:
                num += (ai - hi) * di
            elif p < -hi:
                num += (ai + hi) * di
            else:
                continue
            den += di * di
        t = min(hi_t, max(lo, -num / den)) if den > 0.0 else lo
        q = 0.0
        for ai, di, hi in zip(a, d, h, strict=True):
            excess = abs(ai + t * di) - hi
            if excess > 0.0:
                q += excess * excess
        if q < best_q:
            best_t, best_q = t, q
    return best_t


def _box_segment_general(a: np.ndarray, b: np.ndarray, h: np.ndarray) -> float:
    """Exact lambda of a segment's closest point to a box, the segment possibly inside.

    Between consecutive crossings of the planes x_i = +-h_i, the set of coordinates outside
    the box is fixed, so the squared distance is a quadratic in lambda: one coordinate is
    the face case, two the edge case (the vertex problem in the plane normal to the edge),
    three the vertex case (A1-1). Inside, the signed distance max_i (|x_i| - h_i) is
    piecewise linear with kinks where two faces tie or a coordinate changes sign. The
    minimum of the convex phi is at one of these candidates.
    """
    d = b - a
    if float(d @ d) < 1e-24:
        return 0.0
    cands = [0.0, 1.0]
    moving = np.abs(d) > 1e-15
    for i in np.flatnonzero(moving):
        for c in (-h[i], 0.0, h[i]):
            cands.append((c - a[i]) / d[i])
    for i in range(3):
        for j in range(i + 1, 3):
            for si in (-1.0, 1.0):
                for sj in (-1.0, 1.0):
                    den = si * d[i] - sj * d[j]
                    if abs(den) > 1e-15:
                        cands.append((h[i] - h[j] - si * a[i] + sj * a[j]) / den)
    lam = np.unique(np.clip(np.array(cands), 0.0, 1.0))
    # Quadratic minimiser of each piece between consecutive candidates.
    lo, hi = lam[:-1], lam[1:]
    mid = 0.5 * (lo + hi)
    pts = a + mid[:, None] * d
    sign = np.where(pts >= 0.0, 1.0, -1.0)
    active = np.abs(pts) > h
    num = np.sum(active * (sign * a - h) * sign * d, axis=1)
    den = np.sum(active * d * d, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        star = np.where(den > 0.0, -num / den, lo)
    lam = np.concatenate([lam, np.clip(star, lo, hi)])
    pts = a + lam[:, None] * d
    q = np.abs(pts) - h
    sd = np.sqrt(np.sum(np.maximum(q, 0.0) ** 2, axis=1)) + np.minimum(np.max(q, axis=1), 0.0)
    return float(lam[int(np.argmin(sd))])


@dataclass(frozen=True, kw_only=True, eq=False)
class Cylinder(Primitive):
    """A finite cylinder of radius r and height h, axis z, centred on its frame (Appendix II).

    Attributes:
        radius: r [m] > 0.
        length: h [m] > 0 (the faces are at z = +-h/2).
    """

    kind: ClassVar[str] = "cylinder"
    radius: float
    length: float

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "radius", _positive(self.radius, "size.0 (radius)"))
        object.__setattr__(self, "length", _positive(self.length, "size.1 (length)"))

    @property
    def bounding_radius(self) -> float:
        """Distance from the centre to a circular edge."""
        return math.hypot(self.radius, 0.5 * self.length)

    @property
    def size(self) -> dict[str, Any]:
        """``size = [radius, length]``."""
        return {"size": [self.radius, self.length]}

    def _point_local(self, p: np.ndarray) -> _LocalPoint:
        r, half = self.radius, 0.5 * self.length
        s = math.hypot(p[0], p[1])
        radial = np.array([p[0] / s, p[1] / s, 0.0]) if s > _TINY else _X_AXIS.copy()
        side = 1.0 if p[2] >= 0.0 else -1.0
        dr, dz = s - r, abs(p[2]) - half
        if dr > 0.0 and dz > 0.0:
            # Circular edge: the torus of eq. A2-1; eq. A2-2 with zeta = (s - r) / s (A2-3).
            rho = math.hypot(dr, dz)
            n = (dr * radial + dz * side * _Z_AXIS) / rho
            return rho, n, r * radial + side * half * _Z_AXIS, "circular_edge"
        if dr > 0.0:
            closest = r * radial + p[2] * _Z_AXIS
            return dr, radial, closest, "circular_surface"
        if dz > 0.0:
            closest = np.array([p[0], p[1], side * half])
            return dz, side * _Z_AXIS, closest, "planar_face"
        if dr >= dz:
            return dr, radial, r * radial + p[2] * _Z_AXIS, "inside"
        return dz, side * _Z_AXIS, np.array([p[0], p[1], side * half]), "inside"

    def _segment_lambda(self, a: np.ndarray, b: np.ndarray) -> float:
        # Circular surface (Appendix II): the vertex problem in the xoy plane (A1-1 applied
        # to the projections), allowing for r. If the link point nearest the axis faces the
        # curved surface, it is the answer: every point of the link is then radially
        # outside, where rho >= s - r, and s - r is smallest there.
        d = b - a
        dxy = d[:2]
        l2 = float(dxy @ dxy)
        lam = 0.0 if l2 < 1e-24 else min(1.0, max(0.0, -float(a[:2] @ dxy) / l2))
        m = a + lam * d
        if math.hypot(m[0], m[1]) > self.radius and abs(m[2]) <= 0.5 * self.length:
            return lam
        return _convex_segment_lambda(self._point_local, a, b)


@dataclass(frozen=True, kw_only=True, eq=False)
class Cone(Primitive):
    """A finite solid cone (Appendix III): axis z, base of radius r at z = 0, apex at z = h.

    The half angle beta has tan(beta) = r / h.

    Attributes:
        radius: Base radius r [m] > 0.
        height: Height h [m] > 0.
    """

    kind: ClassVar[str] = "cone"
    radius: float
    height: float

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "radius", _positive(self.radius, "size.0 (radius)"))
        object.__setattr__(self, "height", _positive(self.height, "size.1 (height)"))

    @property
    def half_angle(self) -> float:
        """Half angle beta of the cone [rad]."""
        return math.atan2(self.radius, self.height)

    @property
    def bounding_radius(self) -> float:
        """max(r, h): the base edge or the apex."""
        return max(self.radius, self.height)

    @property
    def size(self) -> dict[str, Any]:
        """``size = [radius, height]``."""
        return {"size": [self.radius, self.height]}

    def _point_local(self, p: np.ndarray) -> _LocalPoint:
        r, h = self.radius, self.height
        s = math.hypot(p[0], p[1])
        radial = np.array([p[0] / s, p[1] / s, 0.0]) if s > _TINY else _X_AXIS.copy()
        z = float(p[2])
        slant = math.hypot(r, h)
        # Outward normal of the cone surface in the (s, z) half-plane: (cos beta, sin beta).
        cb, sb = h / slant, r / slant
        surface = (s - r) * cb + z * sb  # eq. A3-1 (signed distance to the slanted line)
        if z >= 0.0 and surface <= 0.0:
            # Inside: the nearer of the base plane and the cone surface.
            if -z >= surface:
                return -z, -_Z_AXIS, np.array([p[0], p[1], 0.0]), "inside"
            n = cb * radial + sb * _Z_AXIS
            return surface, n, p - surface * n, "inside"
        # Outside: the closest point is on the base disc or on the slanted generator.
        ts = ((s - r) * (-r) + z * h) / (slant * slant)
        ts = min(1.0, max(0.0, ts))
        gs, gz = r - ts * r, ts * h
        d_slant = math.hypot(s - gs, z - gz)
        bs = min(s, r)
        d_base = math.hypot(s - bs, z)
        if d_base < d_slant and z < 0.0:
            if s <= r:
                return -z, -_Z_AXIS, np.array([p[0], p[1], 0.0]), "base"
            n2 = np.array([s - r, z]) / d_base
            return d_base, n2[0] * radial + n2[1] * _Z_AXIS, r * radial, "circular_edge"
        if ts >= 1.0:
            n2 = np.array([s, z - h]) / d_slant
            return d_slant, n2[0] * radial + n2[1] * _Z_AXIS, h * _Z_AXIS, "apex"
        if ts <= 0.0:
            n2 = np.array([s - r, z]) / d_slant
            return d_slant, n2[0] * radial + n2[1] * _Z_AXIS, r * radial, "circular_edge"
        # Cone surface (eq. A3-1): the gradient is the unit normal (cos beta radial,
        # sin beta), the gradient of A3-1.
        closest = gs * radial + gz * _Z_AXIS
        return surface, cb * radial + sb * _Z_AXIS, closest, "surface"


@dataclass(frozen=True, kw_only=True, eq=False)
class _Envelope(Primitive):
    r"""An analytic envelope sum_i |x_i / a_i|^(e_i) <= 1 (eqs. 21-22), convex for e_i >= 2.

    Outside, the distance is the Euclidean distance to the surface: the closest point y
    satisfies y_i + mu e_i |y_i|^(e_i - 1) / a_i^(e_i) = |p_i| (same signs as p) for the
    Lagrange multiplier mu >= 0 with F(y) = 1; each coordinate is a monotone scalar equation
    in y_i (Newton from the right) and F(y(mu)) decreases with mu (Brent). Inside, the
    depth is estimated by (F(p) - 1) / L with L = ||(e_i / a_i)||, a bound of ||grad F||
    inside: zero on the surface, 1-Lipschitz, so it never exceeds the true depth, and the
    resulting signed distance stays convex.
    """

    def _axes(self) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def _value(self, p: np.ndarray) -> tuple[float, np.ndarray]:
        axes, exps = self._axes()
        u = np.abs(p) / axes
        value = float(np.sum(u**exps))
        grad = np.sign(p) * exps * u ** (exps - 1.0) / axes
        return value, grad

    def _point_local(self, p: np.ndarray) -> _LocalPoint:
        axes, exps = self._axes()
        value, grad = self._value(p)
        if value <= 1.0:
            lip = float(np.linalg.norm(exps / axes))
            gnorm = float(np.linalg.norm(grad))
            n = grad / gnorm if gnorm > _TINY else _Z_AXIS.copy()
            depth = (value - 1.0) / lip
            # Closest point: radially along the gradient by the estimated depth.
            return depth, grad / lip, p - depth * n, "inside"
        y = _envelope_projection(np.abs(p), axes, exps) * np.where(p >= 0.0, 1.0, -1.0)
        n, rho = _unit(p - y, _Z_AXIS)
        return rho, n, y, "surface"


def _envelope_projection(target: np.ndarray, axes: np.ndarray, exps: np.ndarray) -> np.ndarray:
    """Closest point (non-negative coordinates) of sum (y_i / a_i)^e_i = 1 to ``target`` >= 0."""
    coef = exps / axes**exps

    def coords(mu: float) -> list[float]:
        out = []
        for p_i, k_i, e_i in zip(target.tolist(), coef.tolist(), exps.tolist(), strict=True):
            c = mu * k_i
            if p_i <= 0.0:
                out.append(0.0)
            elif e_i == 2.0:
                out.append(p_i / (1.0 + c))
            else:
                # u + c u^(e-1) = p: convex increasing in u, Newton from a point right of
                # the root converges monotonically.
                u = p_i if c <= 0.0 else min(p_i, (p_i / c) ** (1.0 / (e_i - 1.0)))
                for _ in range(100):
                    f = u + c * u ** (e_i - 1.0) - p_i
                    step = f / (1.0 + c * (e_i - 1.0) * u ** (e_i - 2.0))
                    u -= step
                    if abs(step) <= 1e-16 * p_i:
                        break
                out.append(max(u, 0.0))
        return out

    def excess(mu: float) -> float:
        y = coords(mu)
        return sum((yi / ai) ** ei for yi, ai, ei in zip(y, axes, exps, strict=True)) - 1.0

    hi = float(np.linalg.norm(target)) * float(axes.min()) / float(exps.max()) + 1e-12
    while excess(hi) > 0.0:
        hi *= 4.0
    mu = brentq(excess, 0.0, hi, xtol=1e-17, rtol=1e-15, maxiter=300)
    return np.array(coords(float(mu)))


@dataclass(frozen=True, kw_only=True, eq=False)
class NEllipsoid(_Envelope):
    """The n-ellipsoid (x/a)^2n + (y/b)^2n + (z/c)^2n = 1 (eq. 21), a box envelope.

    It tends to the parallelepiped (2a, 2b, 2c) as n grows; n = 4 is the paper's choice.

    Attributes:
        half_extents: (a, b, c) [m].
        n: Integer exponent n >= 1 (n = 1 is an ellipsoid).
    """

    kind: ClassVar[str] = "n_ellipsoid"
    half_extents: np.ndarray
    n: int = 4

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "half_extents", _positive_vector(self.half_extents, "size"))
        object.__setattr__(self, "n", _exponent(self.n))

    def _axes(self) -> tuple[np.ndarray, np.ndarray]:
        return self.half_extents, np.full(3, 2.0 * self.n)

    @property
    def bounding_radius(self) -> float:
        """Half the diagonal of the enclosing box."""
        return float(np.linalg.norm(self.half_extents))

    @property
    def size(self) -> dict[str, Any]:
        """``size = [2a, 2b, 2c]`` and ``n``."""
        return {"size": (2.0 * self.half_extents).tolist(), "n": self.n}


@dataclass(frozen=True, kw_only=True, eq=False)
class NCylinder(_Envelope):
    """The n-cylinder (x/a)^2 + (y/b)^2 + (z/c)^2n = 1 (eq. 22), a cylinder envelope.

    Approximates a cylinder of elliptical cross-section (2a, 2b) and length 2c.

    Attributes:
        radii: (a, b) [m].
        half_length: c [m].
        n: Integer exponent n >= 1.
    """

    kind: ClassVar[str] = "n_cylinder"
    radii: np.ndarray
    half_length: float
    n: int = 4

    def __post_init__(self) -> None:
        super().__post_init__()
        radii = _positive_vector(self.radii, "size", 2)
        object.__setattr__(self, "radii", radii)
        object.__setattr__(self, "half_length", _positive(self.half_length, "size.2"))
        object.__setattr__(self, "n", _exponent(self.n))

    def _axes(self) -> tuple[np.ndarray, np.ndarray]:
        axes = np.array([self.radii[0], self.radii[1], self.half_length])
        return axes, np.array([2.0, 2.0, 2.0 * self.n])

    @property
    def bounding_radius(self) -> float:
        """Distance to the corner of the enclosing box."""
        return math.hypot(float(np.max(self.radii)), self.half_length)

    @property
    def size(self) -> dict[str, Any]:
        """``size = [2a, 2b, 2c]`` and ``n``."""
        return {
            "size": [2.0 * self.radii[0], 2.0 * self.radii[1], 2.0 * self.half_length],
            "n": self.n,
        }


#: Primitive classes by the ``primitive`` name used in task files.
PRIMITIVE_KINDS: dict[str, type[Primitive]] = {
    cls.kind: cls
    for cls in (Point, Sphere, HalfSpace, Plane, Box, Cylinder, Cone, NEllipsoid, NCylinder)
}


def _positive(value: Any, field_name: str) -> float:
    number = _number(value, field_name)
    if number <= 0.0:
        raise InvalidInput(f"{field_name}: must be > 0 [m], got {number:g}")
    return number


def _positive_vector(value: Any, field_name: str, size: int = 3) -> np.ndarray:
    arr = as_vector(value, size, field_name)
    if np.any(arr <= 0.0):
        raise InvalidInput(f"{field_name}: every dimension must be > 0 [m], got {arr.tolist()}")
    return arr


def _exponent(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer, float)):
        raise InvalidInput(f"n: expected an integer >= 1, got {value!r}")
    if float(value) != int(value) or int(value) < 1:
        raise InvalidInput(f"n: expected an integer >= 1, got {value!r}")
    return int(value)


# Batched segment queries ------------------------------------------------------------------
#
# A posture solve asks for the distances of every protected link to every primitive at each
# evaluation, tens of (link, primitive) pairs a few hundred times. One Python
# segment_distance costs ~40 us (the box's exact search alone ~15 us); the same arithmetic
# compiled by numba costs well under a microsecond, so the solvers query all pairs at once
# (:func:`segment_distance_rows`). The kernels below are line-for-line ports of the Python
# methods above (the same cases, candidates and tie-breaking), checked against them in
# the tests; primitives without a kernel (cylinder, cone, envelopes) are answered by their
# Python methods row by row.


#: Kernel code of the primitive kinds the compiled rows cover.
_KERNEL_KINDS = {"point": 0, "sphere": 1, "half_space": 2, "plane": 3, "box": 4}
#: Feature names by the kernels' feature code.
_FEATURES = ("point", "surface", "face", "edge", "vertex", "inside")


@_jit
def _box_lambda_kernel(a, d, h):  # noqa: ANN001, ANN202
    """:func:`_box_segment_lambda` compiled: a, d = b - a, h (3,) in the box frame."""
    # _segment_misses_box
    enter, leave = 0.0, 1.0
    misses = False
    for i in range(3):
        if abs(d[i]) < 1e-15:
            if abs(a[i]) > h[i]:
                misses = True
                break
            continue
        t1, t2 = (-h[i] - a[i]) / d[i], (h[i] - a[i]) / d[i]
        if t1 > t2:
            t1, t2 = t2, t1
        enter, leave = max(enter, t1), min(leave, t2)
        if enter > leave:
            misses = True
            break
    if misses:
        # _box_segment_outside
        cuts = np.empty(8)
        cuts[0], cuts[1] = 0.0, 1.0
        nc = 2
        for i in range(3):
            if abs(d[i]) > 1e-15:
                for c in (-h[i], h[i]):
                    t = (c - a[i]) / d[i]
                    if 0.0 < t < 1.0:
                        cuts[nc] = t
                        nc += 1
        cuts = np.sort(cuts[:nc])
        best_t, best_q = 0.0, math.inf
        for j in range(nc - 1):
            lo, hi_t = cuts[j], cuts[j + 1]
            mid = 0.5 * (lo + hi_t)
            num = 0.0
            den = 0.0
            for i in range(3):
                p = a[i] + mid * d[i]
                if p > h[i]:
                    num += (a[i] - h[i]) * d[i]
                elif p < -h[i]:
                    num += (a[i] + h[i]) * d[i]
                else:
                    continue
                den += d[i] * d[i]
            t = min(hi_t, max(lo, -num / den)) if den > 0.0 else lo
            q = 0.0
            for i in range(3):
                excess = abs(a[i] + t * d[i]) - h[i]
                if excess > 0.0:
                    q += excess * excess
            if q < best_q:
                best_t, best_q = t, q
        return best_t
    # _box_segment_general
    if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < 1e-24:
        return 0.0
    cands = np.empty(23)
    cands[0], cands[1] = 0.0, 1.0
    nc = 2
    for i in range(3):
        if abs(d[i]) > 1e-15:
            for c in (-h[i], 0.0, h[i]):
                cands[nc] = (c - a[i]) / d[i]
                nc += 1
    for i in range(3):
        for j in range(i + 1, 3):
            for si in (-1.0, 1.0):
                for sj in (-1.0, 1.0):
                    den = si * d[i] - sj * d[j]
                    if abs(den) > 1e-15:
                        cands[nc] = (h[i] - h[j] - si * a[i] + sj * a[j]) / den
                        nc += 1
    srt = np.sort(np.minimum(np.maximum(cands[:nc], 0.0), 1.0))
    lam = np.empty(2 * nc)
    m = 0
    for j in range(nc):
        if m == 0 or srt[j] != lam[m - 1]:
            lam[m] = srt[j]
            m += 1
    total = m
    for j in range(m - 1):
        lo, hi = lam[j], lam[j + 1]
        mid = 0.5 * (lo + hi)
        num = 0.0
        den = 0.0
        for i in range(3):
            p = a[i] + mid * d[i]
            if abs(p) > h[i]:
                sign = 1.0 if p >= 0.0 else -1.0
                num += (sign * a[i] - h[i]) * sign * d[i]
                den += d[i] * d[i]
        star = -num / den if den > 0.0 else lo
        lam[total] = min(max(star, lo), hi)
        total += 1
    best, best_sd = 0, math.inf
    for j in range(total):
        outside = 0.0
        top = -math.inf
        for i in range(3):
            q = abs(a[i] + lam[j] * d[i]) - h[i]
            if q > 0.0:
                outside += q * q
            top = max(top, q)
        sd = math.sqrt(outside) + min(top, 0.0)
        if sd < best_sd:
            best, best_sd = j, sd
    return lam[best]


@_jit
def _segment_rows_kernel(kind, param, rot, origin, m1, m2, lam, rho, normal, feature):  # noqa: ANN001, ANN202, E501
    """Closest points of world segments m1 m2 to primitives placed by (rot, origin).

    Per row: ``lam`` of the segment's closest point m, the signed distance ``rho`` of m
    (no capsule radius), the outward unit normal (the gradient of rho at m, world) and
    the feature code (:data:`_FEATURES`). The Python methods' cases, one for one, in
    the primitive's frame: a = R^T (m1 - o), b = R^T (m2 - o).
    """
    count = kind.shape[0]
    a = np.empty((count, 3))
    b = np.empty((count, 3))
    for r in range(count):
        for i in range(3):
            sa = 0.0
            sb = 0.0
            for j in range(3):
                sa += rot[r, j, i] * (m1[r, j] - origin[r, j])
                sb += rot[r, j, i] * (m2[r, j] - origin[r, j])
            a[r, i] = sa
            b[r, i] = sb
    d = np.empty(3)
    p = np.empty(3)
    n = np.empty(3)
    for r in range(count):
        for i in range(3):
            d[i] = b[r, i] - a[r, i]
        k = kind[r]
        if k <= 1:  # point, sphere: eq. A1-1 from the origin
            l2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
            t = 0.0
            if l2 >= 1e-24:
                t = -(a[r, 0] * d[0] + a[r, 1] * d[1] + a[r, 2] * d[2]) / l2
                t = min(1.0, max(0.0, t))
        elif k == 2:  # half-space z <= 0
            if abs(a[r, 2] - b[r, 2]) < 1e-15:
                t = 0.5
            else:
                t = 0.0 if a[r, 2] < b[r, 2] else 1.0
        elif k == 3:  # two-sided plane z = 0
            if a[r, 2] * b[r, 2] <= 0.0 and abs(a[r, 2] - b[r, 2]) > 1e-15:
                t = a[r, 2] / (a[r, 2] - b[r, 2])
            elif abs(abs(a[r, 2]) - abs(b[r, 2])) < 1e-15:
                t = 0.5
            else:
                t = 0.0 if abs(a[r, 2]) < abs(b[r, 2]) else 1.0
        else:  # box
            t = _box_lambda_kernel(a[r], d, param[r])
        lam[r] = t
        for i in range(3):
            p[i] = a[r, i] + t * d[i]
            n[i] = 0.0
        if k <= 1:
            norm = math.sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2])
            if norm < 1e-15:
                n[0] = 1.0
            else:
                for i in range(3):
                    n[i] = p[i] / norm
            rho[r] = norm if k == 0 else norm - param[r, 0]
            feature[r] = 0 if k == 0 else 1
        elif k == 2:
            rho[r] = p[2]
            n[2] = 1.0
            feature[r] = 2
        elif k == 3:
            rho[r] = abs(p[2])
            n[2] = 1.0 if p[2] >= 0.0 else -1.0
            feature[r] = 2
        else:
            h = param[r]
            outside = 0
            top, kk = -math.inf, 0
            for i in range(3):
                q = abs(p[i]) - h[i]
                if q > 0.0:
                    outside += 1
                if q > top:
                    top, kk = q, i
            if outside:
                v0 = p[0] - min(max(p[0], -h[0]), h[0])
                v1 = p[1] - min(max(p[1], -h[1]), h[1])
                v2 = p[2] - min(max(p[2], -h[2]), h[2])
                norm = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
                if norm < 1e-15:
                    n[0] = 1.0
                else:
                    n[0], n[1], n[2] = v0 / norm, v1 / norm, v2 / norm
                rho[r] = norm
                feature[r] = 1 + outside
            else:
                n[kk] = 1.0 if p[kk] >= 0.0 else -1.0
                rho[r] = top
                feature[r] = 5
        if k == 3 and rho[r] <= 1e-15:
            # A two-sided plane crossed by the link pushes it to its start's side
            # (Plane.segment_distance).
            n[0], n[1], n[2] = 0.0, 0.0, (1.0 if a[r, 2] >= 0.0 else -1.0)
        for i in range(3):
            normal[r, i] = rot[r, i, 0] * n[0] + rot[r, i, 1] * n[1] + rot[r, i, 2] * n[2]


def kernel_code(primitive: Primitive) -> int:
    """Code of the compiled kernel that answers ``primitive``'s segment queries, or -1.

    Exact types only: a subclass may change the geometry.
    """
    if numba is None:  # pragma: no cover
        return -1
    kind = type(primitive).kind
    if type(primitive) is not PRIMITIVE_KINDS.get(kind):
        return -1
    return _KERNEL_KINDS.get(kind, -1)


def kernel_parameters(primitive: Primitive) -> np.ndarray:
    """The kernel's size parameters of a primitive, (3,): half extents or (radius, 0, 0)."""
    if isinstance(primitive, Box):
        return np.array(primitive.half_extents, dtype=float)
    if isinstance(primitive, Sphere):
        return np.array([primitive.radius, 0.0, 0.0])
    return np.zeros(3)


@dataclass(frozen=True, eq=False)
class SegmentRows:
    """Distances of many segments (capsules) to many placed primitives at once.

    Attributes:
        distance: Signed capsule clearance of each row [m], (P,).
        lam: Lambda of each row's closest link point, (P,).
        normal: Outward unit normal at each row's closest point, world, (P, 3).
        feature_code: Index in :data:`_FEATURES` of each row's case, (P,).
        grad_start: d distance / d m1, (P, 3): (1 - lambda) normal.
        grad_end: d distance / d m2, (P, 3): lambda normal.
    """

    distance: np.ndarray
    lam: np.ndarray
    normal: np.ndarray
    feature_code: np.ndarray
    grad_start: np.ndarray
    grad_end: np.ndarray

    @property
    def feature(self) -> tuple[str, ...]:
        """Case of Appendices I-III of each row (see :class:`PointDistance`)."""
        return tuple(_FEATURES[c] for c in self.feature_code)


def segment_distance_rows(
    codes: np.ndarray,
    parameters: np.ndarray,
    rotations: np.ndarray,
    origins: np.ndarray,
    starts: np.ndarray,
    ends: np.ndarray,
    radii: np.ndarray,
) -> SegmentRows:
    """Capsule distances of P (segment, primitive) rows in one compiled call.

    Row r asks for the distance of the capsule starts[r] ends[r] of radius radii[r] to a
    primitive of kernel code codes[r] (:func:`kernel_code`, >= 0) and size
    parameters[r] (:func:`kernel_parameters`) placed in the world by (rotations[r],
    origins[r]): the product of its obstacle's and its own pose. The results equal
    :meth:`Primitive.segment_distance`'s to rounding.

    Args:
        codes: Kernel code of each row, (P,) int64, every one >= 0.
        parameters: Size parameters of each row, (P, 3).
        rotations: World axes of each row's primitive frame, (P, 3, 3).
        origins: World origin of each row's primitive frame, (P, 3) [m].
        starts: m1 of each row, world, (P, 3) [m].
        ends: m2 of each row, world, (P, 3) [m].
        radii: Capsule radius of each row, (P,) [m].

    Returns:
        The :class:`SegmentRows`.
    """
    count = codes.shape[0]
    lam = np.empty(count)
    rho = np.empty(count)
    normal = np.empty((count, 3))
    code = np.empty(count, dtype=np.int64)
    _segment_rows_kernel(
        codes, parameters, rotations, origins, starts, ends, lam, rho, normal, code
    )
    return SegmentRows(
        rho - radii, lam, normal, code, (1.0 - lam)[:, None] * normal, lam[:, None] * normal
    )
