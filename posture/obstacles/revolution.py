"""Solids of revolution: the cylinder and the cone (Khatib 1986, Appendices II and III).

Cylinder (axis z, centred on its frame): a closed form when the link's point nearest the
axis faces the circular surface (the vertex problem in the xoy plane allowing for r,
Appendix II); otherwise the root of phi' (planar faces; circular edges: the torus of eq.
A2-1, gradient A2-2, A2-3). Cone (axis z, base of radius r at z = 0, apex at z = h): the
root of phi', cases cone surface (A3-1), circular edge, apex and base. Lengths in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from posture.obstacles.primitive import (
    TINY,
    X_AXIS,
    Z_AXIS,
    LocalPoint,
    Primitive,
    convex_segment_lambda,
    positive,
)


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
        object.__setattr__(self, "radius", positive(self.radius, "size.0 (radius)"))
        object.__setattr__(self, "length", positive(self.length, "size.1 (length)"))

    @property
    def bounding_radius(self) -> float:
        """Distance from the centre to a circular edge."""
        return math.hypot(self.radius, 0.5 * self.length)

    @property
    def size(self) -> dict[str, Any]:
        """``size = [radius, length]``."""
        return {"size": [self.radius, self.length]}

    def _point_local(self, p: np.ndarray) -> LocalPoint:
        r, half = self.radius, 0.5 * self.length
        s = math.hypot(p[0], p[1])
        radial = np.array([p[0] / s, p[1] / s, 0.0]) if s > TINY else X_AXIS.copy()
        side = 1.0 if p[2] >= 0.0 else -1.0
        dr, dz = s - r, abs(p[2]) - half
        if dr > 0.0 and dz > 0.0:
            # Circular edge: the torus of eq. A2-1; eq. A2-2 with zeta = (s - r) / s (A2-3).
            rho = math.hypot(dr, dz)
            n = (dr * radial + dz * side * Z_AXIS) / rho
            return rho, n, r * radial + side * half * Z_AXIS, "circular_edge"
        if dr > 0.0:
            closest = r * radial + p[2] * Z_AXIS
            return dr, radial, closest, "circular_surface"
        if dz > 0.0:
            closest = np.array([p[0], p[1], side * half])
            return dz, side * Z_AXIS, closest, "planar_face"
        if dr >= dz:
            return dr, radial, r * radial + p[2] * Z_AXIS, "inside"
        return dz, side * Z_AXIS, np.array([p[0], p[1], side * half]), "inside"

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
        return convex_segment_lambda(self._point_local, a, b)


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
        object.__setattr__(self, "radius", positive(self.radius, "size.0 (radius)"))
        object.__setattr__(self, "height", positive(self.height, "size.1 (height)"))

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

    def _point_local(self, p: np.ndarray) -> LocalPoint:
        r, h = self.radius, self.height
        s = math.hypot(p[0], p[1])
        radial = np.array([p[0] / s, p[1] / s, 0.0]) if s > TINY else X_AXIS.copy()
        z = float(p[2])
        slant = math.hypot(r, h)
        # Outward normal of the cone surface in the (s, z) half-plane: (cos beta, sin beta).
        cb, sb = h / slant, r / slant
        surface = (s - r) * cb + z * sb  # eq. A3-1 (signed distance to the slanted line)
        if z >= 0.0 and surface <= 0.0:
            # Inside: the nearer of the base plane and the cone surface.
            if -z >= surface:
                return -z, -Z_AXIS, np.array([p[0], p[1], 0.0]), "inside"
            n = cb * radial + sb * Z_AXIS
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
                return -z, -Z_AXIS, np.array([p[0], p[1], 0.0]), "base"
            n2 = np.array([s - r, z]) / d_base
            return d_base, n2[0] * radial + n2[1] * Z_AXIS, r * radial, "circular_edge"
        if ts >= 1.0:
            n2 = np.array([s, z - h]) / d_slant
            return d_slant, n2[0] * radial + n2[1] * Z_AXIS, h * Z_AXIS, "apex"
        if ts <= 0.0:
            n2 = np.array([s - r, z]) / d_slant
            return d_slant, n2[0] * radial + n2[1] * Z_AXIS, r * radial, "circular_edge"
        # Cone surface (eq. A3-1): the gradient is the unit normal (cos beta radial,
        # sin beta), the gradient of A3-1.
        closest = gs * radial + gz * Z_AXIS
        return surface, cb * radial + sb * Z_AXIS, closest, "surface"


__all__ = ["Cone", "Cylinder"]
