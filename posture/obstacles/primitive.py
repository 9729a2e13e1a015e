r"""The primitive protocol: signed distances of points and links (Khatib 1986, section 5).

Every primitive is a convex solid described in its own frame and placed by a
:class:`~posture.obstacles.poses.Pose`. It answers two queries:

- :meth:`Primitive.point_distance`: the signed distance rho of a point (a Point Subjected
  to the Potential, eq. 18), negative inside, and its gradient d rho / d x (eq. 19): the
  outward unit normal at the closest point.
- :meth:`Primitive.segment_distance`: the distance of a link, the segment m1 m2 of eq. 26,
  optionally a capsule, the parameter lambda of its closest point m (eq. A1-1) and the
  gradients with respect to both end points.

The distance to a convex solid is convex, so along a link phi(lambda) = rho(m1 + lambda
(m2 - m1)) is convex on [0, 1] and its minimiser is the PSP. By Danskin's theorem
d rho / d m1 = (1 - lambda) n and d rho / d m2 = lambda n, so d rho / dq = n^T J_m with J_m
the Jacobian of m: the PSP Jacobian of eq. 20. A subclass gives the point distance in its
frame (``_point_local``) and, where a closed form exists, the segment's lambda
(``_segment_lambda``); the default is the root of phi'(lambda) = n(m) . (m2 - m1), which is
non-decreasing (bracketed Brent search, exact to ~1e-14 in lambda).
"""

from __future__ import annotations

import abc
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from posture.exceptions import InvalidInput
from posture.goals.goal import as_vector
from posture.obstacles.poses import as_pose
from posture.validation import finite_number as _number

#: Norms below this are zero (a point on a vertex, an axis) [m].
TINY = 1e-15
#: The frame's x axis: the fallback normal where the direction is undefined.
X_AXIS = np.array([1.0, 0.0, 0.0])
#: The frame's z axis: the normal of planes and half-spaces.
Z_AXIS = np.array([0.0, 0.0, 1.0])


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


LocalPoint = tuple[float, np.ndarray, np.ndarray, str]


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
    def _point_local(self, p: np.ndarray) -> LocalPoint:
        """(rho, d rho / d p, closest point, feature) of a point in the primitive frame."""

    def _segment_lambda(self, a: np.ndarray, b: np.ndarray) -> float:
        """Lambda of the segment's closest point, a and b in the primitive frame.

        The default finds the root of phi'(lambda) = grad rho(m) . (b - a), which is
        non-decreasing since phi is convex.
        """
        return convex_segment_lambda(self._point_local, a, b)


def convex_segment_lambda(
    point_local: Callable[[np.ndarray], LocalPoint], a: np.ndarray, b: np.ndarray
) -> float:
    """Lambda of the segment a b's closest point: the root of phi' (Brent), a and b (3,) [m].

    ``point_local`` is a primitive's ``_point_local``; phi'(lambda) = n(m) . (b - a) is
    non-decreasing because the distance is convex.
    """
    d = b - a
    if float(d @ d) < 1e-24:
        return 0.0

    def slope(lam: float) -> float:
        return float(point_local(a + lam * d)[1] @ d)

    if slope(0.0) >= 0.0:
        return 0.0
    if slope(1.0) <= 0.0:
        return 1.0
    from scipy.optimize import brentq  # on demand: scipy.optimize is slow to import

    return float(brentq(slope, 0.0, 1.0, xtol=1e-14, rtol=1e-14, maxiter=200))


def point_segment_lambda(c: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Eq. A1-1: lambda = (v m1) . (m1 m2) / l^2 of the point of a b closest to c, clamped."""
    d = b - a
    l2 = float(d @ d)
    if l2 < 1e-24:
        return 0.0
    return min(1.0, max(0.0, float((c - a) @ d) / l2))


def unit_vector(v: np.ndarray, fallback: np.ndarray) -> tuple[np.ndarray, float]:
    """(v / |v|, |v|), or (a copy of ``fallback``, |v|) when |v| < :data:`TINY`."""
    norm = float(math.sqrt(v @ v))
    if norm < TINY:
        return fallback.copy(), norm
    return v / norm, norm


def positive(value: Any, field_name: str) -> float:
    """A size > 0 [m] from the task file, or an InvalidInput naming ``field_name``."""
    number = _number(value, field_name)
    if number <= 0.0:
        raise InvalidInput(f"{field_name}: must be > 0 [m], got {number:g}")
    return number


def positive_vector(value: Any, field_name: str, size: int = 3) -> np.ndarray:
    """Sizes > 0 [m], (size,), or an InvalidInput naming ``field_name``."""
    arr = as_vector(value, size, field_name)
    if np.any(arr <= 0.0):
        raise InvalidInput(f"{field_name}: every dimension must be > 0 [m], got {arr.tolist()}")
    return arr


def exponent(value: Any) -> int:
    """An envelope exponent n: an integer >= 1, or an InvalidInput."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer, float)):
        raise InvalidInput(f"n: expected an integer >= 1, got {value!r}")
    if float(value) != int(value) or int(value) < 1:
        raise InvalidInput(f"n: expected an integer >= 1, got {value!r}")
    return int(value)


__all__ = [
    "TINY",
    "X_AXIS",
    "Z_AXIS",
    "LocalPoint",
    "PointDistance",
    "Primitive",
    "SegmentDistance",
    "convex_segment_lambda",
    "exponent",
    "point_segment_lambda",
    "positive",
    "positive_vector",
    "unit_vector",
]
