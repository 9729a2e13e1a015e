"""Batched capsule-primitive distances by the compiled kernels.

:func:`segment_distance_rows` answers P (segment, placed primitive) rows in one call of
:func:`posture.obstacles.kernels.segment_rows`; the results equal
:meth:`~posture.obstacles.primitive.Primitive.segment_distance`'s to rounding. Only exact
points, spheres, half-spaces, planes and boxes have a kernel (:func:`kernel_code`); the
link-level dispatcher that falls back on the NumPy primitives for the others is
:meth:`posture.obstacles.pairs.LinkPairs.segment_rows`. Lengths in metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from posture.jit import COMPILED
from posture.obstacles.box import Box
from posture.obstacles.elementary import HalfSpace, Plane, Point, Sphere
from posture.obstacles.kernels import FEATURE_NAMES, segment_rows
from posture.obstacles.primitive import Primitive

#: Kernel code of the primitive classes the compiled rows cover (exact types).
_KERNEL_CODES: dict[type[Primitive], int] = {Point: 0, Sphere: 1, HalfSpace: 2, Plane: 3, Box: 4}


def kernel_code(primitive: Primitive) -> int:
    """Code of the compiled kernel that answers ``primitive``'s segment queries, or -1.

    Exact types only: a subclass may change the geometry.
    """
    if not COMPILED:  # pragma: no cover
        return -1
    return _KERNEL_CODES.get(type(primitive), -1)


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
        feature_code: Index in :data:`FEATURE_NAMES` of each row's case, (P,).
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
        return tuple(FEATURE_NAMES[c] for c in self.feature_code)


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
    segment_rows(codes, parameters, rotations, origins, starts, ends, lam, rho, normal, code)
    return SegmentRows(
        rho - radii, lam, normal, code, (1.0 - lam)[:, None] * normal, lam[:, None] * normal
    )


__all__ = ["SegmentRows", "kernel_code", "kernel_parameters", "segment_distance_rows"]
