"""Analytic envelopes: the n-ellipsoid and the n-cylinder (Khatib 1986, eqs. 21-22).

sum_i |x_i / a_i|^(e_i) <= 1 approximates a box (the n-ellipsoid, eq. 21) or a cylinder
(the n-cylinder, eq. 22) by one smooth convex function. The orthogonal distance, which the
paper calls costly, is found by a nested 1-D root search on the Lagrange multiplier; the
closest point of a link by the root of phi'. Lengths in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from posture.obstacles.primitive import (
    TINY,
    Z_AXIS,
    LocalPoint,
    Primitive,
    exponent,
    positive,
    positive_vector,
    unit_vector,
)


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

    def _point_local(self, p: np.ndarray) -> LocalPoint:
        axes, exps = self._axes()
        value, grad = self._value(p)
        if value <= 1.0:
            lip = float(np.linalg.norm(exps / axes))
            gnorm = float(np.linalg.norm(grad))
            n = grad / gnorm if gnorm > TINY else Z_AXIS.copy()
            depth = (value - 1.0) / lip
            # Closest point: radially along the gradient by the estimated depth.
            return depth, grad / lip, p - depth * n, "inside"
        y = _envelope_projection(np.abs(p), axes, exps) * np.where(p >= 0.0, 1.0, -1.0)
        n, rho = unit_vector(p - y, Z_AXIS)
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
    from scipy.optimize import brentq  # on demand: scipy.optimize is slow to import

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
        object.__setattr__(self, "half_extents", positive_vector(self.half_extents, "size"))
        object.__setattr__(self, "n", exponent(self.n))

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
        radii = positive_vector(self.radii, "size", 2)
        object.__setattr__(self, "radii", radii)
        object.__setattr__(self, "half_length", positive(self.half_length, "size.2"))
        object.__setattr__(self, "n", exponent(self.n))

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


__all__ = ["NCylinder", "NEllipsoid"]
