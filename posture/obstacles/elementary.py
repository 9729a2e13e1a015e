"""The elementary primitives: point, sphere, half-space and plane (Khatib 1986, Appendix I).

A point obstacle is the vertex case of Appendix I: the closest point of a link is the
projection of eq. A1-1, clamped to the segment (A1-2, A1-3); a sphere is the same minus its
radius. A half-space (z <= 0 of its frame: a floor, a wall) and a two-sided plane (z = 0)
are the face case: the closest point of a link is its lower end point, or a crossing.
Lengths in metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from posture.obstacles.primitive import (
    X_AXIS,
    Z_AXIS,
    LocalPoint,
    Primitive,
    SegmentDistance,
    point_segment_lambda,
    positive,
    unit_vector,
)


@dataclass(frozen=True, kw_only=True, eq=False)
class Point(Primitive):
    """A point obstacle at the frame origin (the vertex case of Appendix I)."""

    kind: ClassVar[str] = "point"

    @property
    def bounding_radius(self) -> float:
        """0: the point itself."""
        return 0.0

    def _point_local(self, p: np.ndarray) -> LocalPoint:
        # Eq. A1-3: the gradient is the unit vector from the vertex to the point.
        n, rho = unit_vector(p, X_AXIS)
        return rho, n, np.zeros(3), "point"

    def _segment_lambda(self, a: np.ndarray, b: np.ndarray) -> float:
        return point_segment_lambda(np.zeros(3), a, b)


@dataclass(frozen=True, kw_only=True, eq=False)
class Sphere(Primitive):
    """A ball of radius ``radius`` [m] centred on the frame origin."""

    kind: ClassVar[str] = "sphere"
    radius: float

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "radius", positive(self.radius, "size"))

    @property
    def bounding_radius(self) -> float:
        """The radius."""
        return self.radius

    @property
    def size(self) -> dict[str, Any]:
        """``size = radius``."""
        return {"size": self.radius}

    def _point_local(self, p: np.ndarray) -> LocalPoint:
        n, r = unit_vector(p, X_AXIS)
        return r - self.radius, n, self.radius * n, "surface"

    def _segment_lambda(self, a: np.ndarray, b: np.ndarray) -> float:
        return point_segment_lambda(np.zeros(3), a, b)


@dataclass(frozen=True, kw_only=True, eq=False)
class HalfSpace(Primitive):
    """The solid half-space z <= 0 of its frame (a floor, a wall, a table's plane).

    The outward normal is the frame's z axis; the signed distance of a point is its z.
    """

    kind: ClassVar[str] = "half_space"

    def _point_local(self, p: np.ndarray) -> LocalPoint:
        return float(p[2]), Z_AXIS.copy(), np.array([p[0], p[1], 0.0]), "face"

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

    def _point_local(self, p: np.ndarray) -> LocalPoint:
        side = 1.0 if p[2] >= 0.0 else -1.0
        return abs(float(p[2])), side * Z_AXIS, np.array([p[0], p[1], 0.0]), "face"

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


__all__ = ["HalfSpace", "Plane", "Point", "Sphere"]
