"""The box (Khatib 1986, Appendix I): signed distance and the exact closest point of a link.

The squared distance of a link point to the box is a quadratic in lambda between the
crossings of the face planes, so the link's closest point is among the crossings, each
piece's quadratic minimiser and the kinks inside the box. The number of coordinates outside
the box at that point is the case of Appendix I: 1 face, 2 edge, 3 vertex. The box's axes
are its axes of symmetry, origin at its centre; lengths in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from posture.obstacles.primitive import (
    X_AXIS,
    LocalPoint,
    Primitive,
    positive_vector,
    unit_vector,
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
        object.__setattr__(self, "half_extents", positive_vector(self.half_extents, "size"))

    @property
    def bounding_radius(self) -> float:
        """Half the diagonal."""
        return float(np.linalg.norm(self.half_extents))

    @property
    def size(self) -> dict[str, Any]:
        """``size = [2a, 2b, 2c]``."""
        return {"size": (2.0 * self.half_extents).tolist()}

    def _point_local(self, p: np.ndarray) -> LocalPoint:
        h = self.half_extents
        q = np.abs(p) - h
        outside = q > 0.0
        count = int(np.count_nonzero(outside))
        if count:
            closest = np.clip(p, -h, h)
            n, rho = unit_vector(p - closest, X_AXIS)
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


__all__ = ["Box"]
