r"""Hard clearances as smooth rows: a separating plane per (link, primitive) pair.

A capsule (the segment m1 m2 of a link, radius r) keeps a margin from a convex primitive
B exactly when a plane separates them with that gap: with delta = margin + r,

.. math::

    d(m_1 m_2, B) \ge \delta \iff \exists\, n, \beta:\ \|n\| \le 1,\quad
    n^T (m_i - c) - \beta \ge \delta \ (i = 1, 2),\quad \beta \ge \sigma_B(n),

c the primitive's centre and sigma_B(n) = max_{x in B} n^T (x - c) its support function
(a segment is the convex hull of its ends; with ||n|| <= 1 the rows give d >= delta / ||n||
>= delta, and the unit normal of the closest points satisfies them). The rows are
bilinear in n and the symbolic end points, so IPOPT gets exact first and second
derivatives of smooth functions, with no case analysis and no callback. Per pair kind:

- ``box`` (half-extents h, axes R): variables n (3) and beta; sigma_B(n) <= beta as the
  eight vertex rows beta - n^T R (s * h) >= 0, s in {-1, 1}^3;
- ``cylinder`` (radius rho, half-length l, axis R z): variables n, beta and w >= 0, with
  nu = R^T n: beta - (+-l) nu_z - rho w >= 0 (its two end discs) and w^2 - nu_x^2 - nu_y^2
  >= 0 (w >= |nu_xy|), so beta >= l |nu_z| + rho |nu_xy| = sigma_B(n);
- ``sphere`` (radius rho) and ``point`` (rho = 0): variables n; beta = rho (exact with
  ||n|| <= 1: n^T (m - c) >= rho + delta gives |m - c| >= rho + delta);
- ``half_space`` (z <= 0 of its frame): no variables, the rows z^T (m_i - c) >= delta.

The feasible set is that of the clearance rows d - margin >= 0 of
:class:`~posture.obstacles.ClearanceConstraint` (and of the projection method), so the
optima are the same; each pair's d(objective)/d(margin) is the sum of the multipliers of
its two link rows. Geometry, poses (at the constraint's time), margins and link radii
are parameters. Other primitives (cones, envelopes, thin planes) keep the
distance callbacks of :mod:`posture.obstacles.symbolic`. Design notes:
``docs/design/ipopt.md``.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np

from posture.humans.symbolic import require_casadi
from posture.obstacles.layout import clearance_layout

__all__ = ["SEPARABLE", "SeparatingPlanes", "pair_kinds", "separable"]

#: Primitive kinds with separating-plane rows.
SEPARABLE = ("box", "cylinder", "sphere", "point", "half_space")

#: Variables of the separating plane of each kind: n (3), then beta (boxes, cylinders) and
#: w (cylinders).
_VARIABLES = {"box": 4, "cylinder": 5, "sphere": 3, "point": 3, "half_space": 0}

#: Rows of each kind: two link rows, then the support rows and the norm row.
_ROWS = {"box": 11, "cylinder": 6, "sphere": 3, "point": 3, "half_space": 2}

#: The link rows hold n^T (m - c) - beta - delta >= this [m] (IPOPT's final violation,
#: <= 1e-9, stays on the safe side of the margin).
GUARD = 1e-8

#: Scale of a start normal for a pair inside its margin: a plane not yet committed to a
#: side (the full normal there makes IPOPT's first steps hold a side the optimum may not).
_UNDECIDED = 1e-3

_SIGNS = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))


def pair_kinds(constraint: Any, rows: Sequence[tuple[int, int, int]]) -> tuple[str, ...]:
    """The primitive kind of each (obstacle, link, primitive) row of a bound constraint."""
    obstacles = constraint.obstacles
    return tuple(obstacles[o].primitives[k].kind for o, _, k in rows)


def separable(kinds: Sequence[str]) -> bool:
    """Whether every row has a separating-plane form."""
    return bool(kinds) and all(kind in SEPARABLE for kind in kinds)


class SeparatingPlanes:
    """The separating-plane rows of a clearance constraint's pairs (see the module).

    Args:
        links: The protected links of :func:`~posture.obstacles.layout.clearance_layout`.
        rows: Its ``(obstacle, link position, primitive)`` rows.
        kinds: The primitive kind of each row (all in :data:`SEPARABLE`).

    Attributes:
        count: Pairs.
        width: Plane variables.
        height: Constraint rows.
        link_rows: Index of each pair's two link rows among the rows, (count, 2).
    """

    def __init__(
        self,
        links: Sequence[Any],
        rows: Sequence[tuple[int, int, int]],
        kinds: Sequence[str],
    ):
        self.links, self.rows, self.kinds = tuple(links), tuple(rows), tuple(kinds)
        self.count = len(self.rows)
        self.width = sum(_VARIABLES[kind] for kind in self.kinds)
        self.height = sum(_ROWS[kind] for kind in self.kinds)
        starts = np.cumsum([0, *(_ROWS[kind] for kind in self.kinds)])[:-1]
        self.link_rows = np.stack([starts, starts + 1], axis=1).astype(np.int64)

    # Parameters ------------------------------------------------------------------------

    def parameter_block(self) -> dict[str, np.ndarray]:
        """Zero parameter values of this layout: the block's shapes."""
        c = self.count
        return {
            "centre": np.zeros((c, 3)),
            "axes": np.zeros((c, 9)),
            "size": np.zeros((c, 3)),
            "delta": np.zeros(c),
        }

    def parameter_values(self, constraint: Any) -> dict[str, np.ndarray]:
        """Each pair's centre, axes (R, row-major), size and delta [m] at the constraint's time.

        ``size`` is the box's half-extents, (rho, l, 0) for a cylinder (radius, half its
        length), (rho, 0, 0) for a sphere; delta is the obstacle's margin plus the link's
        radius.
        """
        t = float(constraint.time)
        values = self.parameter_block()
        links = clearance_layout(constraint)[0]
        frames: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        for r, (o, link, k) in enumerate(self.rows):
            obstacle = constraint.obstacles[o]
            if o not in frames:
                placement = obstacle.pose.at(t)
                frames[o] = (placement.rotation, placement.translation)
            rot_o, origin_o = frames[o]
            primitive = obstacle.primitives[k]
            placement = primitive.pose.at(t)
            rot = rot_o @ placement.rotation
            values["centre"][r] = rot_o @ placement.translation + origin_o
            values["axes"][r] = rot.reshape(-1)
            if self.kinds[r] == "box":
                values["size"][r] = primitive.half_extents
            elif self.kinds[r] == "cylinder":
                values["size"][r, :2] = (primitive.radius, 0.5 * primitive.length)
            elif self.kinds[r] == "sphere":
                values["size"][r, 0] = primitive.radius
            values["delta"][r] = obstacle.margin + links[link].radius
        return values

    # Expressions -----------------------------------------------------------------------

    def expressions(self, ends: Any, params: dict[str, Any]) -> tuple[Any, Any]:
        """The plane variables w (width, 1) SX and the rows (height, 1) SX.

        Args:
            ends: Stacked capsule end points [m1; m2] per link, (6 L, 1) SX.
            params: The SX of :meth:`parameter_block` (from ``ParameterSet.add``).
        """
        ca = require_casadi()
        variables, out = [], []
        for r, ((_, link, _), kind) in enumerate(zip(self.rows, self.kinds, strict=True)):
            m1, m2 = ends[6 * link : 6 * link + 3], ends[6 * link + 3 : 6 * link + 6]
            centre = params["centre"][r, :].T
            rot = ca.reshape(params["axes"][r, :], 3, 3).T  # row-major R
            size = params["size"][r, :].T
            delta = params["delta"][r]
            if kind == "half_space":
                z = rot[:, 2]
                out += [ca.dot(z, m1 - centre) - delta, ca.dot(z, m2 - centre) - delta]
                continue
            n = ca.SX.sym(f"plane{r}.n", 3)
            variables.append(n)
            if kind in ("box", "cylinder"):
                beta = ca.SX.sym(f"plane{r}.beta")
                variables.append(beta)
            else:
                beta = size[0]
            out += [ca.dot(n, m1 - centre) - beta - delta, ca.dot(n, m2 - centre) - beta - delta]
            local = rot.T @ n
            if kind == "box":
                out += [beta - ca.dot(local, ca.DM(s) * size) for s in _SIGNS]
            elif kind == "cylinder":
                w = ca.SX.sym(f"plane{r}.w")
                variables.append(w)
                radius, half = size[0], size[1]
                out += [
                    beta - half * local[2] - radius * w,
                    beta + half * local[2] - radius * w,
                    w * w - local[0] ** 2 - local[1] ** 2,
                ]
            out.append(ca.dot(n, n))
        w = ca.vertcat(*variables) if variables else ca.SX(0, 1)
        return w, ca.vertcat(*out) if out else ca.SX(0, 1)

    def variable_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the plane variables, (width,) each: free, but a cylinder's w >= 0."""
        lower = []
        for kind in self.kinds:
            lower += [-np.inf] * _VARIABLES[kind]
            if kind == "cylinder":
                lower[-1] = 0.0
        return np.array(lower), np.full(len(lower), np.inf)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the rows: link rows >= :data:`GUARD`, support rows >= 0, norm <= 1."""
        lower, upper = [], []
        for kind in self.kinds:
            lower += [GUARD, GUARD]
            upper += [np.inf, np.inf]
            support = {"box": 8, "cylinder": 3}.get(kind, 0)
            lower += [0.0] * support
            upper += [np.inf] * support
            if kind != "half_space":
                lower.append(-np.inf)
                upper.append(1.0)
        return np.array(lower), np.array(upper)

    # Numbers ---------------------------------------------------------------------------

    def start(
        self, normals: np.ndarray, gaps: np.ndarray, values: dict[str, np.ndarray]
    ) -> np.ndarray:
        """Plane variables at a posture from its closest points, (width,).

        Args:
            normals: Outward unit normal of each pair's closest points, (count, 3).
            gaps: Each pair's clearance minus its margin, (count,) [m].
            values: :meth:`parameter_values` of the constraint.

        A pair clear of its margin starts on the plane through the closest points' normal
        (feasible at once); one inside its margin with a nearly zero normal
        (:data:`_UNDECIDED`), so that IPOPT picks its side from the rows' gradients.
        """
        out = []
        for r, kind in enumerate(self.kinds):
            if kind == "half_space":
                continue
            n = np.asarray(normals[r], dtype=float)
            if gaps[r] < 0.0:
                n = _UNDECIDED * n
            out += n.tolist()
            local = values["axes"][r].reshape(3, 3).T @ n
            size = values["size"][r]
            if kind == "box":
                out.append(float(np.abs(local) @ size))
            elif kind == "cylinder":
                w = float(np.hypot(local[0], local[1]))
                out += [size[1] * abs(float(local[2])) + size[0] * w, w]
        return np.array(out, dtype=float)

    def multipliers(self, lam_rows: np.ndarray) -> np.ndarray:
        """d(objective)/d(margin) of each pair from IPOPT's multipliers of the rows, (count,).

        IPOPT's multiplier of an active lower bound is <= 0; margin enters both link rows.
        """
        lam = np.asarray(lam_rows, dtype=float)
        return -(lam[self.link_rows[:, 0]] + lam[self.link_rows[:, 1]])
