"""All (obstacle, protected link, primitive) pairs of some obstacles, evaluated at once.

:class:`LinkPairs` is the one place that decides, row by row, which distance implementation
answers: the compiled kernels (:mod:`posture.obstacles.kernels`, through
:func:`~posture.obstacles.batch.segment_distance_rows`) for exact points, spheres,
half-spaces, planes and boxes, the NumPy primitives (:meth:`Obstacle.segment_distances`)
for the others; the results are the same to rounding. Its rows feed the FIRAS potential
and the clearance constraints of :mod:`posture.obstacles.potentials`, the projection
solvers, and the CasADi callbacks of :mod:`posture.obstacles.symbolic`. Gradients over q
follow eq. 20: d distance / dq = g_1^T J_m1 + g_2^T J_m2 = n^T J_m.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from posture.exceptions import InvalidInput
from posture.humans import Kinematics
from posture.obstacles.batch import (
    SegmentRows,
    kernel_code,
    kernel_parameters,
    segment_distance_rows,
)
from posture.obstacles.compound import Obstacle
from posture.obstacles.kernels import link_points, pair_curvature, pair_gradients
from posture.obstacles.links import LinkSet

#: Step of the forward differences of the normal in :meth:`LinkPairs.normal_jacobians` [m].
NORMAL_STEP = 1e-6


@dataclass(frozen=True, eq=False)
class PairDistances:
    """The (obstacle, protected link, primitive) pairs of a :class:`LinkPairs` at a posture.

    Attributes:
        distance: Signed capsule clearance of each pair [m], (P,).
        gradient: d distance / dq of each pair, (P, n) (n: the columns asked for).
        lam: Lambda of each pair's closest link point (eq. 26), (P,).
        normal: Outward unit normal at each pair's closest point, world, (P, 3).
        grad_start: d distance / d m1 of each pair, world, (P, 3) ((1 - lambda) normal).
        grad_end: d distance / d m2 of each pair, world, (P, 3) (lambda normal).
        link_row: Row of each pair's link in the end-point arrays, (P,).
        start_jacobian: [linear; angular] Jacobians of the used links' m1, (L, 6, n).
        end_jacobian: The same for m2, (L, 6, n).
    """

    distance: np.ndarray
    gradient: np.ndarray
    lam: np.ndarray
    normal: np.ndarray
    grad_start: np.ndarray
    grad_end: np.ndarray
    link_row: np.ndarray
    start_jacobian: np.ndarray
    end_jacobian: np.ndarray

    def curvature(self, weights: np.ndarray) -> np.ndarray:
        r"""sum_p w_p d2 distance_p / dq dq with each pair's end-point gradients held, (n, n).

        With lambda and n fixed, distance_p = n^T m(q) - const., m = (1 - lambda) m1 +
        lambda m2, so its Hessian is the kinematic curvature of the end points weighted by
        their gradients (:func:`~posture.obstacles.kernels.add_point_curvature`). Leaves
        out the primitive's own curvature (zero on a face) and the motion of lambda
        (Danskin: first order only).

        Args:
            weights: Weight of each pair, (k,) for the first k pairs; 0 skips a pair.
        """
        n = self.gradient.shape[1]
        out = np.zeros((n, n))
        weights = np.ascontiguousarray(weights, dtype=float)
        if np.any(weights):
            pair_curvature(
                weights,
                self.link_row,
                self.grad_start,
                self.grad_end,
                self.start_jacobian,
                self.end_jacobian,
                out,
            )
        return out


class LinkPairs:
    """Every (obstacle, protected link, primitive) pair of some obstacles, evaluated at once.

    Pairs are ordered by obstacle, then protected link, then primitive (the rows of
    :class:`posture.obstacles.ClearanceConstraint`). Pairs with a compiled kernel
    (:func:`posture.obstacles.batch.kernel_code`) are answered in one call of
    :func:`~posture.obstacles.batch.segment_distance_rows`, the others through
    :meth:`Obstacle.segment_distances`; the results are the same to rounding.

    Args:
        link_set: The links.
        obstacles: The obstacles.
        protected: For each obstacle, the indices of the links it protects.
    """

    def __init__(
        self,
        link_set: LinkSet,
        obstacles: Sequence[Obstacle],
        protected: Sequence[Sequence[int]],
    ):
        self.link_set = link_set
        self.obstacles = tuple(obstacles)
        used = sorted({i for links in protected for i in links})
        self.links = tuple(used)
        where = {i: row for row, i in enumerate(used)}
        rows = [
            (o, i, p)
            for o, (obstacle, links) in enumerate(zip(self.obstacles, protected, strict=True))
            for i in links
            for p in range(len(obstacle.primitives))
        ]
        self.rows = tuple(rows)
        prims = [self.obstacles[o].primitives[p] for o, _, p in rows]
        self.codes = np.array([kernel_code(prim) for prim in prims], dtype=np.int64).reshape(-1)
        self.parameters = np.array([kernel_parameters(prim) for prim in prims]).reshape(-1, 3)
        self.link_row = np.array([where[i] for _, i, _ in rows], dtype=np.int64)
        self.radii = np.array([link_set.links[i].radius for _, i, _ in rows])
        self.fast = np.flatnonzero(self.codes >= 0)
        fast, count = self.fast, len(rows)
        # The compiled rows, and the same three times over for the end points.
        self._fast_rows = (
            np.ascontiguousarray(self.codes[fast]),
            np.ascontiguousarray(self.parameters[fast]),
            self.radii[fast],
        )
        self._fast_rows3 = tuple(np.concatenate([a] * 3) for a in self._fast_rows)
        self._where3 = np.concatenate([fast, fast + count, fast + 2 * count])
        # Position of each compiled pair among the compiled rows (-1: a Python pair).
        self._fast_index = np.full(count, -1, dtype=np.int64)
        self._fast_index[fast] = np.arange(fast.size)
        self._link_row3 = np.concatenate([self.link_row] * 3)
        # Python pairs, grouped by (obstacle, link): one segment_distances call each.
        slow: dict[tuple[int, int], list[tuple[int, int]]] = {}
        for r, (o, i, p) in enumerate(rows):
            if self.codes[r] < 0:
                slow.setdefault((o, i), []).append((r, p))
        self._slow = tuple((o, i, tuple(entries)) for (o, i), entries in slow.items())
        # Every pair so grouped: the NumPy reference path (compiled=False).
        every: dict[tuple[int, int], list[tuple[int, int]]] = {}
        for r, (o, i, p) in enumerate(rows):
            every.setdefault((o, i), []).append((r, p))
        self._every = tuple((o, i, tuple(entries)) for (o, i), entries in every.items())
        self._no_rows = np.zeros(0, dtype=np.int64)
        self._moving = any(self.obstacles[o].moving for o, _, _ in rows)
        self._placed: tuple[float, tuple[np.ndarray, ...]] | None = None
        # The frames the used links' end points hang on, once each.
        frames: dict[int, int] = {}
        for i in used:
            for fid in link_set._frames[i]:
                frames.setdefault(fid, len(frames))
        self._frame_ids = tuple(frames)
        self._start_frame = np.array([frames[link_set._frames[i][0]] for i in used], dtype=np.int64)
        self._end_frame = np.array([frames[link_set._frames[i][1]] for i in used], dtype=np.int64)
        self._start_offset = np.array([link_set.links[i].start_offset for i in used]).reshape(-1, 3)
        self._end_offset = np.array([link_set.links[i].end_offset for i in used]).reshape(-1, 3)

    def __len__(self) -> int:
        return len(self.rows)

    def placements(self, t: float = 0.0, ends: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """World axes (P, 3, 3) and origins (P, 3) of the compiled pairs' primitives.

        ``ends``: the same three times over (the rows of ``evaluate(..., ends=True)``).
        """
        placed = self._placed
        if placed is None or (self._moving and placed[0] != t):
            count = self.fast.size
            rot, origin = np.empty((count, 3, 3)), np.empty((count, 3))
            for k, r in enumerate(self.fast):
                o, _, p = self.rows[r]
                obstacle = self.obstacles[o]
                outer = obstacle.pose.at(t)
                inner = obstacle.primitives[p].pose.at(t)
                rot[k] = outer.rotation @ inner.rotation
                origin[k] = outer.translation + outer.rotation @ inner.translation
            tiled = (np.concatenate([rot] * 3), np.concatenate([origin] * 3))
            placed = self._placed = (t, (rot, origin, *tiled))
        arrays = placed[1]
        return (arrays[2], arrays[3]) if ends else (arrays[0], arrays[1])

    def _endpoints(
        self, kin: Kinematics, columns: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """m1, m2 (L, 3) of the used links and their Jacobians (L, 6, n) on ``columns``."""
        count = len(self._frame_ids)
        n = kin.human.model.nv if columns is None else columns.size
        fpos, frot, fjac = np.empty((count, 3)), np.empty((count, 3, 3)), np.empty((count, 6, n))
        for f, fid in enumerate(self._frame_ids):
            fpos[f] = kin.position(fid)
            frot[f] = kin.rotation(fid)
            jac = kin.jacobian(fid)
            fjac[f] = jac if columns is None else jac[:, columns]
        links = len(self.links)
        starts, ends = np.empty((links, 3)), np.empty((links, 3))
        start_jac, end_jac = np.empty((links, 6, n)), np.empty((links, 6, n))
        link_points(fpos, frot, fjac, self._start_frame, self._start_offset, starts, start_jac)
        link_points(fpos, frot, fjac, self._end_frame, self._end_offset, ends, end_jac)
        return starts, ends, start_jac, end_jac

    def segment_rows(
        self,
        starts: np.ndarray,
        ends: np.ndarray,
        t: float = 0.0,
        end_points: bool = False,
        compiled: bool = True,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Distances of every pair for given end points of the used links (no Jacobians).

        The one dispatcher between the two distance implementations: the pairs with a
        kernel (:attr:`fast`) in one :func:`~posture.obstacles.batch.segment_distance_rows`
        call, the others through :meth:`Obstacle.segment_distances` (the NumPy
        primitives). :meth:`evaluate` is this plus the Jacobians; the CasADi callbacks
        (:mod:`posture.obstacles.symbolic`) call it with their own end points.

        Args:
            starts: m1 of each used link, world, (L, 3) [m], in the order of :attr:`links`.
            ends: m2 of each used link, world, (L, 3) [m].
            t: Time [s] (moving obstacles).
            end_points: Also the rows of the end points (``ends`` of :meth:`evaluate`).
            compiled: ``False`` answers every pair with the NumPy primitives (the
                reference the kernels are tested against).

        Returns:
            ``(distance, lam, normal, grad_start, grad_end, link_row)``: (P,), (P,),
            (P, 3), (P, 3), (P, 3) and (P,) as in :class:`PairDistances` (3P rows with
            ``end_points``).
        """
        count = len(self.rows)
        total = 3 * count if end_points else count
        distance, lam, normal = np.empty(total), np.empty(total), np.empty((total, 3))
        grad_a, grad_b = np.empty((total, 3)), np.empty((total, 3))
        fast = self.fast if compiled else self._no_rows
        if fast.size:
            rot, origin = self.placements(t, end_points)
            rows = self.link_row[fast]
            a, b = starts[rows], ends[rows]
            codes, parameters, radii = self._fast_rows3 if end_points else self._fast_rows
            if end_points:
                a, b = np.concatenate([a, a, b]), np.concatenate([b, a, b])
            found = segment_distance_rows(codes, parameters, rot, origin, a, b, radii)
            where = self._where3 if end_points else fast
            distance[where], normal[where] = found.distance, found.normal
            grad_a[where], grad_b[where] = found.grad_start, found.grad_end
            lam[fast] = found.lam[: fast.size]
        for o, i, entries in self._slow if compiled else self._every:
            row = self.links.index(i)
            radius = self.link_set.links[i].radius
            obstacle = self.obstacles[o]
            out = obstacle.segment_distances(starts[row], ends[row], radius, t)
            points = (
                (obstacle.point_distances(starts[row], t), obstacle.point_distances(ends[row], t))
                if end_points
                else ()
            )
            for r, p in entries:
                d = out[p]
                assert d is not None  # internal invariant: no cutoff
                distance[r], lam[r], normal[r] = d.distance, d.lam, d.normal
                grad_a[r], grad_b[r] = d.grad_start, d.grad_end
                for k, found_points in enumerate(points, start=1):
                    point = found_points[p]
                    distance[r + k * count] = point.distance - radius
                    normal[r + k * count] = point.gradient
                    grad_a[r + k * count] = point.gradient
                    grad_b[r + k * count] = 0.0
        rows = self.link_row
        if end_points:
            # The end-point rows are zero-length segments at m1 (lambda 0: the whole gradient
            # on m1, whatever a kernel's tie rule split) and at m2 (lambda 1: all on m2).
            lam[count : 2 * count] = 0.0
            lam[2 * count :] = 1.0
            grad_a[count : 2 * count] += grad_b[count : 2 * count]
            grad_b[count : 2 * count] = 0.0
            grad_b[2 * count :] += grad_a[2 * count :]
            grad_a[2 * count :] = 0.0
            rows = self._link_row3
        return distance, lam, normal, grad_a, grad_b, rows

    def point_rows(self, pairs: np.ndarray, points: np.ndarray, t: float = 0.0) -> SegmentRows:
        """Distances of points to the primitives of compiled pairs, in one kernel call.

        Each point is a zero-length segment, so the results are the primitives'
        :meth:`~posture.obstacles.primitive.Primitive.point_distance` (distance, world
        normal) to rounding.

        Args:
            pairs: The pair of each point, (k,) int, each with a compiled kernel (in
                :attr:`fast`).
            points: The points, world, (k, 3) [m].
            t: Time [s] (moving obstacles).

        Returns:
            The :class:`~posture.obstacles.batch.SegmentRows` (no capsule radius).

        Raises:
            InvalidInput: If a pair has no compiled kernel.
        """
        index = self._fast_index[np.asarray(pairs, dtype=np.int64).reshape(-1)]
        if np.any(index < 0):
            raise InvalidInput("pairs: point_rows answers only pairs with a compiled kernel")
        points = np.ascontiguousarray(points, dtype=float).reshape(-1, 3)
        rot, origin = self.placements(t)
        codes, parameters, _ = self._fast_rows
        return segment_distance_rows(
            codes[index],
            parameters[index],
            rot[index],
            origin[index],
            points,
            points,
            np.zeros(index.size),
        )

    def normal_jacobians(
        self,
        rows: np.ndarray,
        points: np.ndarray,
        normals: np.ndarray,
        axes: np.ndarray,
        t: float = 0.0,
        compiled: bool = True,
    ) -> np.ndarray:
        """Forward differences dn/dm of pairs' normals in their obstacle frames, (k, 3, 3).

        Column j of pair r: (R^T n(m + h R e_j) - R^T n(m)) / h, with m the pair's closest
        link point, n its normal and R its obstacle's axes, h = :data:`NORMAL_STEP`: the
        point-query half of the dispatch, for the distance curvature of the CasADi rows.
        The pairs with a kernel take all their 3 k points in one kernel call (each a
        zero-length segment, :meth:`point_rows`), the others
        :meth:`~posture.obstacles.primitive.Primitive.point_distance` in the obstacle frame.

        Args:
            rows: The pairs, (k,) int.
            points: Closest link point m of every pair, world, (P, 3) [m].
            normals: Normal n at m of every pair, world, (P, 3).
            axes: World axes of every pair's obstacle frame at ``t``, (P, 3, 3).
            t: Time [s] (moving obstacles).
            compiled: ``False`` answers every pair with the NumPy primitives.
        """
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        out = np.empty((rows.size, 3, 3))
        kernel = self.codes[rows] >= 0 if compiled else np.zeros(rows.size, dtype=bool)
        if np.any(kernel):
            out[kernel] = self._kernel_normal_jacobians(rows[kernel], points, normals, axes, t)
        for s in np.flatnonzero(~kernel).tolist():
            r = int(rows[s])
            out[s] = self._numpy_normal_jacobian(r, points[r], normals[r], axes[r], t)
        return out

    def _kernel_normal_jacobians(
        self,
        rows: np.ndarray,
        points: np.ndarray,
        normals: np.ndarray,
        axes: np.ndarray,
        t: float,
    ) -> np.ndarray:
        """:meth:`normal_jacobians` of pairs with a kernel, in one kernel call, (k, 3, 3)."""
        h = NORMAL_STEP
        rot = axes[rows]
        # points[r, j] = m_r + h R_r e_j (the obstacle axes are the columns of R).
        shifted = (points[rows][:, None, :] + h * rot.transpose(0, 2, 1)).reshape(-1, 3)
        found = self.point_rows(np.repeat(rows, 3), shifted, t)
        normal = found.normal.reshape(-1, 3, 3)  # [r, j]: n at m + h R e_j, world
        local = np.einsum("rai,rja->rij", rot, normal)  # [r, :, j] = R^T n_j
        n0 = np.einsum("rai,ra->ri", rot, normals[rows])
        return (local - n0[:, :, None]) / h

    def _numpy_normal_jacobian(
        self, r: int, point: np.ndarray, normal: np.ndarray, rot: np.ndarray, t: float
    ) -> np.ndarray:
        """:meth:`normal_jacobians` of pair ``r`` by its NumPy primitive, (3, 3)."""
        o, _, k = self.rows[r]
        obstacle = self.obstacles[o]
        origin = obstacle.pose.at(t).translation
        prim = obstacle.primitives[k]
        h = NORMAL_STEP
        m = rot.T @ (point - origin)
        n0 = rot.T @ normal
        g = np.empty((3, 3))
        eye = np.eye(3)
        for j in range(3):
            g[:, j] = (prim.point_distance(m + h * eye[j], t).gradient - n0) / h
        return g

    def evaluate(
        self,
        kin: Kinematics,
        t: float = 0.0,
        ends: bool = False,
        columns: np.ndarray | None = None,
    ) -> PairDistances:
        """Distances, gradients and closest points of every pair at the posture of ``kin``.

        Args:
            kin: Kinematics of the posture.
            t: Time [s] (moving obstacles).
            ends: Also the distances of each pair's two end points m1 and m2 (as
                zero-length capsules of the link's radius), after the P pairs: rows P..2P-1
                for m1 (lambda = 0), 2P..3P-1 for m2 (lambda = 1). Every end-point
                distance is at least its pair's distance, so ``distance >= margin`` on the
                pairs implies it on the end points; solvers use these smooth rows to see
                both ends of a link that lies along a face, where the pair's distance is
                the minimum of the two and has a kink.
            columns: Keep only these columns of q in the gradients and Jacobians (the
                variables of a solver, in increasing order); default all nv.

        Returns:
            The :class:`PairDistances` (P or 3P rows).
        """
        starts, ends_, start_jac, end_jac = self._endpoints(kin, columns)
        distance, lam, normal, grad_a, grad_b, rows = self.segment_rows(starts, ends_, t, ends)
        # d distance / dq = g_1^T J_m1 + g_2^T J_m2 (eq. 20: n^T J_m, m the closest point).
        gradient = np.empty((distance.size, start_jac.shape[2]))
        pair_gradients(rows, grad_a, grad_b, start_jac, end_jac, gradient)
        return PairDistances(
            distance, gradient, lam, normal, grad_a, grad_b, rows, start_jac, end_jac
        )


__all__ = ["NORMAL_STEP", "LinkPairs", "PairDistances"]
