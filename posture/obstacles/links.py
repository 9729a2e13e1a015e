r"""Links of a human (or robot) as capsules, and their distances to obstacles.

Khatib (1986, section 6) treats each link as the segment m1 m2 between its two neighbouring
joints (eq. 26) and controls its point closest to the obstacle. Here a :class:`Link` is a
capsule: the segment between two frame points of the model (a joint centre, an operational
frame, optionally offset in that frame) with a radius. The distance of a link to an
obstacle and its gradient over q follow from the two end points' frame Jacobians:

.. math::

    \frac{\partial \rho}{\partial q} = (1 - \lambda)\, n^T J_{m_1} + \lambda\, n^T J_{m_2}
    = n^T J_m,

with lambda and n from :meth:`Primitive.segment_distance` and J_m the Jacobian of the
link's closest point m, the PSP Jacobian of eq. 20.

Human links (:func:`human_links`) follow the de Leva (1996) segments of the model
(``posture.humans.anthropometry``). The radius of each capsule is that of a solid cylinder of the
segment's length and mass at a uniform body density of 1.05 g/cm^3 (1050 kg/m^3):
r = sqrt(m / (density pi L)). This is a simple rule, not a measured girth: it gives 4.7 cm
for the upper arm, 3.6 cm for the forearm, 8.6 cm for the thigh and 12-13 cm for the trunk
of the reference male, and a round trunk (the real one is wider than deep). Robots give
their radii (:func:`chain_links`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from posture.exceptions import HumanModelError, InvalidInput
from posture.goals.goal import as_vector, skew
from posture.humans import Human, Kinematics
from posture.jit import jit as _jit
from posture.obstacles.compound import Obstacle
from posture.obstacles.primitives import (
    SegmentDistance,
    SegmentRows,
    kernel_code,
    kernel_parameters,
    segment_distance_rows,
)

#: Uniform body density of the radius rule [kg/m^3] (1.05 g/cm^3).
BODY_DENSITY = 1050.0

# name, start frame, start offset, end frame, end offset, de Leva segment. Offsets are in
# the frame's own (URDF) coordinates. Joint-centre frames of full_body: the operational
# shoulder, elbow and wrist frames and the joint frames of the hips, knees, spine and neck.
_FULL_BODY_LINKS: tuple[tuple[str, str, tuple[float, ...], str, tuple[float, ...], str], ...] = (
    # The pelvis link origin to the midpoint of the hip joints (URDF y is up).
    (
        "pelvis",
        "middle_pelvis",
        (0.0, 0.0, 0.0),
        "middle_pelvis",
        (0.023, -0.1, 0.0),
        "lower_trunk",
    ),
    ("abdomen", "middle_lumbar_Z", (), "middle_thoracic_Z", (), "mid_trunk"),
    ("thorax", "middle_thoracic_Z", (), "middle_cervical_Z", (), "upper_trunk"),
    ("head", "middle_cervical_Z", (), "head_top", (), "head"),
    *(
        row
        for side in ("right", "left")
        for row in (
            (f"{side}_upper_arm", f"{side}_shoulder", (), f"{side}_elbow", (), "upper_arm"),
            (f"{side}_forearm", f"{side}_elbow", (), f"{side}_wrist", (), "forearm"),
            (f"{side}_hand", f"{side}_wrist", (), f"{side}_fingertip", (), "hand"),
            (f"{side}_thigh", f"{side}_hip_Z", (), f"{side}_knee_Z", (), "thigh"),
            (f"{side}_shank", f"{side}_knee_Z", (), f"{side}_ankle_Z", (), "shank"),
        )
    ),
)


@dataclass(frozen=True, eq=False)
class Link:
    """A protected link: a capsule between two points of the model.

    Attributes:
        name: Link name (``"right_forearm"``).
        start: Frame of the first end point m1 (a joint centre).
        end: Frame of the second end point m2.
        radius: Capsule radius [m], >= 0.
        start_offset: m1 in the ``start`` frame's coordinates, (3,) [m].
        end_offset: m2 in the ``end`` frame's coordinates, (3,) [m].
        segment: The de Leva segment the radius came from, if any.
    """

    name: str
    start: str
    end: str
    radius: float = 0.0
    start_offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    end_offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    segment: str | None = None

    def __post_init__(self) -> None:
        for key in ("name", "start", "end"):
            value = getattr(self, key)
            if not isinstance(value, str) or not value:
                raise InvalidInput(f"{key}: expected a name, got {value!r}")
        radius = float(self.radius)
        if not math.isfinite(radius) or radius < 0.0:
            raise InvalidInput(f"radius: link '{self.name}' needs a radius >= 0, got {radius}")
        object.__setattr__(self, "radius", radius)
        object.__setattr__(self, "start_offset", as_vector(self.start_offset, 3, "start_offset"))
        object.__setattr__(self, "end_offset", as_vector(self.end_offset, 3, "end_offset"))


@dataclass(frozen=True, eq=False)
class Capsule:
    """A link at one posture: its end points, radius and end-point Jacobians.

    Attributes:
        link: The link.
        start: m1, world, (3,) [m].
        end: m2, world, (3,) [m].
        start_jacobian: d m1 / dq, (3, nv).
        end_jacobian: d m2 / dq, (3, nv).
    """

    link: Link
    start: np.ndarray
    end: np.ndarray
    start_jacobian: np.ndarray
    end_jacobian: np.ndarray

    @property
    def radius(self) -> float:
        """Capsule radius [m]."""
        return self.link.radius

    def point_jacobian(self, lam: float) -> np.ndarray:
        """Jacobian of the link point m = m1 + lambda (m2 - m1), (3, nv) (the PSP's, eq. 20)."""
        return (1.0 - lam) * self.start_jacobian + lam * self.end_jacobian

    def distance_gradient(self, found: SegmentDistance) -> np.ndarray:
        """Gradient d distance / dq of a segment distance of this capsule, (nv,)."""
        return found.grad_start @ self.start_jacobian + found.grad_end @ self.end_jacobian


@dataclass(frozen=True, eq=False)
class LinkDistance:
    """Distance of a protected link to one primitive of an obstacle.

    Attributes:
        obstacle: Obstacle name.
        primitive: Index of the primitive in the obstacle.
        link: Link name.
        distance: Signed clearance between the capsule and the primitive [m].
        gradient: d distance / dq, (nv,).
        found: The underlying :class:`SegmentDistance` (PSP, normal, case).
    """

    obstacle: str
    primitive: int
    link: str
    distance: float
    gradient: np.ndarray
    found: SegmentDistance


class LinkSet:
    """Links resolved against a human: frame ids checked once, capsules per posture.

    Args:
        human: The human (or robot).
        links: The links.

    Raises:
        FrameNotFound: A link names a frame the model does not have.
        InvalidInput: Two links share a name.
    """

    def __init__(self, human: Human, links: Iterable[Link]):
        self.human = human
        self.links: tuple[Link, ...] = tuple(links)
        names = [link.name for link in self.links]
        for name in names:
            if names.count(name) > 1:
                raise InvalidInput(f"links: link '{name}' is defined twice")
        self._index = {name: i for i, name in enumerate(names)}
        self._frames = tuple(
            (human.frame_id(link.start), human.frame_id(link.end)) for link in self.links
        )

    @property
    def names(self) -> tuple[str, ...]:
        """Link names, in order."""
        return tuple(self._index)

    def __len__(self) -> int:
        return len(self.links)

    def index(self, name: str, field_name: str = "links") -> int:
        """Position of a link by name.

        Raises:
            InvalidInput: Naming ``field_name`` and the valid link names.
        """
        try:
            return self._index[name]
        except KeyError:
            raise InvalidInput(
                f"{field_name}: unknown link '{name}'; valid links: {', '.join(self._index)}"
            ) from None

    def protected(self, obstacle: Obstacle, field_name: str | None = None) -> tuple[int, ...]:
        """Indices of the links ``obstacle`` repels (its ``links``, default all).

        Raises:
            InvalidInput: If the obstacle names a link that is not in the set.
        """
        if obstacle.links is None:
            return tuple(range(len(self.links)))
        where = field_name or f"obstacle '{obstacle.name}' links"
        return tuple(self.index(name, where) for name in obstacle.links)

    def capsule(self, kin: Kinematics, index: int) -> Capsule:
        """The capsule of link ``index`` at the posture of ``kin``."""
        link = self.links[index]
        start_id, end_id = self._frames[index]
        m1, j1 = _point(kin, start_id, link.start_offset)
        m2, j2 = _point(kin, end_id, link.end_offset)
        return Capsule(link, m1, m2, j1, j2)

    def capsules(self, kin: Kinematics) -> tuple[Capsule, ...]:
        """All capsules at the posture of ``kin``."""
        return tuple(self.capsule(kin, i) for i in range(len(self.links)))

    def distances(
        self,
        kin: Kinematics,
        obstacle: Obstacle,
        t: float = 0.0,
        cutoff: float | None = None,
        links: Sequence[int] | None = None,
    ) -> tuple[LinkDistance, ...]:
        """Distances of the protected links to every primitive of ``obstacle``.

        Args:
            kin: Kinematics of the posture.
            obstacle: The obstacle.
            t: Time [s] (moving obstacles).
            cutoff: Skip (link, primitive) pairs certainly farther than this [m].
            links: Link indices (default: those the obstacle protects).

        Returns:
            One :class:`LinkDistance` per (link, primitive) pair not skipped.
        """
        out = []
        for i in self.protected(obstacle) if links is None else links:
            capsule = self.capsule(kin, i)
            found = obstacle.segment_distances(
                capsule.start, capsule.end, capsule.radius, t, cutoff=cutoff
            )
            for p, d in enumerate(found):
                if d is None:
                    continue
                out.append(
                    LinkDistance(
                        obstacle.name,
                        p,
                        capsule.link.name,
                        d.distance,
                        capsule.distance_gradient(d),
                        d,
                    )
                )
        return tuple(out)

    def clearance(self, kin: Kinematics, obstacle: Obstacle, t: float = 0.0) -> float:
        """Smallest distance of a protected link to the obstacle [m]."""
        found = self.distances(kin, obstacle, t)
        return min(d.distance for d in found) if found else math.inf


def _point(kin: Kinematics, frame_id: int, offset: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World position and Jacobian (3, nv) of a point fixed in a frame."""
    position = kin.position(frame_id)
    jac = kin.jacobian(frame_id)
    if not np.any(offset):
        return position.copy(), jac[:3].copy()
    r = kin.rotation(frame_id) @ offset
    # v_point = v_origin + omega x r = v_origin - skew(r) omega.
    return position + r, jac[:3] - skew(r) @ jac[3:]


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
        their gradients (:func:`add_point_curvature`). Leaves out the primitive's own
        curvature (zero on a face) and the motion of lambda (Danskin: first order only).

        Args:
            weights: Weight of each pair, (k,) for the first k pairs; 0 skips a pair.
        """
        n = self.gradient.shape[1]
        out = np.zeros((n, n))
        weights = np.ascontiguousarray(weights, dtype=float)
        if np.any(weights):
            _pair_curvature(
                weights,
                self.link_row,
                self.grad_start,
                self.grad_end,
                self.start_jacobian,
                self.end_jacobian,
                out,
            )
        return out


@_jit
def _link_points(fpos, frot, fjac, frame, offset, points, jac):  # noqa: ANN001, ANN202
    """Points fixed in frames and their [linear; angular] Jacobians, compiled.

    Point l is ``offset[l]`` in frame ``frame[l]`` (placed by fpos, frot; Jacobian fjac,
    (F, 6, n)): p = o + R c, J_lin = J_o - skew(R c) J_w.
    """
    n = fjac.shape[2]
    for li in range(frame.shape[0]):
        f = frame[li]
        r0, r1, r2 = 0.0, 0.0, 0.0
        for a in range(3):
            r = frot[f, a, 0] * offset[li, 0] + frot[f, a, 1] * offset[li, 1]
            r += frot[f, a, 2] * offset[li, 2]
            points[li, a] = fpos[f, a] + r
            if a == 0:
                r0 = r
            elif a == 1:
                r1 = r
            else:
                r2 = r
        for v in range(n):
            wx, wy, wz = fjac[f, 3, v], fjac[f, 4, v], fjac[f, 5, v]
            # J_lin - r x w... = J_lin + w x r
            jac[li, 0, v] = fjac[f, 0, v] + wy * r2 - wz * r1
            jac[li, 1, v] = fjac[f, 1, v] + wz * r0 - wx * r2
            jac[li, 2, v] = fjac[f, 2, v] + wx * r1 - wy * r0
            jac[li, 3, v] = wx
            jac[li, 4, v] = wy
            jac[li, 5, v] = wz


@_jit
def _pair_gradients(link_row, ga, gb, start_jac, end_jac, gradient):  # noqa: ANN001, ANN202
    """gradient[r] = ga[r] . J_m1 + gb[r] . J_m2 of each row's link (eq. 20)."""
    n = gradient.shape[1]
    for r in range(link_row.shape[0]):
        li = link_row[r]
        for v in range(n):
            s = 0.0
            for a in range(3):
                s += ga[r, a] * start_jac[li, a, v] + gb[r, a] * end_jac[li, a, v]
            gradient[r, v] = s


@_jit
def add_point_curvature(jac, vx, vy, vz, out):  # noqa: ANN001, ANN202
    """Add d2 (v . p) / dq dq of a point p fixed in a frame to ``out`` (n, n), compiled.

    ``jac`` is [linear Jacobian of p; angular Jacobian of its frame] (6, n). As
    :meth:`posture.humans.Kinematics.point_hessian_dot` (the frame-origin case): column b
    of p's Jacobian turns with every joint a at or above it, so entry (a, b), a <= b in
    the model's joint order (parents first), is w_a . (J_b x v), and the matrix is
    symmetric; exact for fixed-base trees of 1-DOF joints, whatever point of the last body
    p is. Columns may be a subset of q's, in increasing order.
    """
    n = out.shape[0]
    for b in range(n):
        cx = jac[1, b] * vz - jac[2, b] * vy
        cy = jac[2, b] * vx - jac[0, b] * vz
        cz = jac[0, b] * vy - jac[1, b] * vx
        for a in range(b + 1):
            e = jac[3, a] * cx + jac[4, a] * cy + jac[5, a] * cz
            out[a, b] += e
            if a != b:
                out[b, a] += e


@_jit
def _pair_curvature(weights, link_row, ga, gb, start_jac, end_jac, out):  # noqa: ANN001, ANN202
    """Add sum_r w_r (kinematic curvature of row r's end-point gradients) to ``out``."""
    links = start_jac.shape[0]
    vs = np.zeros((links, 3))
    ve = np.zeros((links, 3))
    used = np.zeros(links, dtype=np.bool_)
    for r in range(weights.shape[0]):
        w = weights[r]
        if w == 0.0:
            continue
        li = link_row[r]
        used[li] = True
        for a in range(3):
            vs[li, a] += w * ga[r, a]
            ve[li, a] += w * gb[r, a]
    for li in range(links):
        if used[li]:
            add_point_curvature(start_jac[li], vs[li, 0], vs[li, 1], vs[li, 2], out)
            add_point_curvature(end_jac[li], ve[li, 0], ve[li, 1], ve[li, 2], out)


class LinkPairs:
    """Every (obstacle, protected link, primitive) pair of some obstacles, evaluated at once.

    Pairs are ordered by obstacle, then protected link, then primitive (the rows of
    :class:`posture.obstacles.ClearanceConstraint`). Pairs with a compiled kernel
    (:func:`posture.obstacles.primitives.kernel_code`) are answered in one call of
    :func:`~posture.obstacles.primitives.segment_distance_rows`, the others through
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
        _link_points(fpos, frot, fjac, self._start_frame, self._start_offset, starts, start_jac)
        _link_points(fpos, frot, fjac, self._end_frame, self._end_offset, ends, end_jac)
        return starts, ends, start_jac, end_jac

    def segment_rows(
        self, starts: np.ndarray, ends: np.ndarray, t: float = 0.0, end_points: bool = False
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Distances of every pair for given end points of the used links (no Jacobians).

        The geometric half of :meth:`evaluate`, for callers that hold the end points
        themselves (the CasADi callbacks of :mod:`posture.casadi_terms`): the compiled
        pairs in one :func:`~posture.obstacles.primitives.segment_distance_rows` call,
        the others through :meth:`Obstacle.segment_distances`.

        Args:
            starts: m1 of each used link, world, (L, 3) [m], in the order of :attr:`links`.
            ends: m2 of each used link, world, (L, 3) [m].
            t: Time [s] (moving obstacles).
            end_points: Also the rows of the end points (``ends`` of :meth:`evaluate`).

        Returns:
            ``(distance, lam, normal, grad_start, grad_end, link_row)``: (P,), (P,),
            (P, 3), (P, 3), (P, 3) and (P,) as in :class:`PairDistances` (3P rows with
            ``end_points``).
        """
        count = len(self.rows)
        total = 3 * count if end_points else count
        distance, lam, normal = np.empty(total), np.empty(total), np.empty((total, 3))
        grad_a, grad_b = np.empty((total, 3)), np.empty((total, 3))
        fast = self.fast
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
        for o, i, entries in self._slow:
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
            # The end-point rows are zero-length segments at m1 (lambda 0) and at m2 (whose
            # gradient belongs to m2's Jacobian: lambda 1).
            lam[count : 2 * count] = 0.0
            lam[2 * count :] = 1.0
            grad_b[2 * count :] += grad_a[2 * count :]
            grad_a[2 * count :] = 0.0
            rows = self._link_row3
        return distance, lam, normal, grad_a, grad_b, rows

    def point_rows(self, pairs: np.ndarray, points: np.ndarray, t: float = 0.0) -> SegmentRows:
        """Distances of points to the primitives of compiled pairs, in one kernel call.

        Each point is a zero-length segment, so the results are the primitives'
        :meth:`~posture.obstacles.primitives.Primitive.point_distance` (distance, world
        normal) to rounding.

        Args:
            pairs: The pair of each point, (k,) int, each with a compiled kernel (in
                :attr:`fast`).
            points: The points, world, (k, 3) [m].
            t: Time [s] (moving obstacles).

        Returns:
            The :class:`~posture.obstacles.primitives.SegmentRows` (no capsule radius).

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
        _pair_gradients(rows, grad_a, grad_b, start_jac, end_jac, gradient)
        return PairDistances(
            distance, gradient, lam, normal, grad_a, grad_b, rows, start_jac, end_jac
        )


def link_distance(
    kin: Kinematics, link: Link, obstacle: Obstacle, t: float = 0.0
) -> tuple[float, np.ndarray]:
    """Distance of one link to an obstacle and its gradient over q.

    Args:
        kin: Kinematics of the posture.
        link: The link (its frames must exist in ``kin.human``).
        obstacle: The obstacle (the nearest primitive counts).
        t: Time [s].

    Returns:
        (distance [m], d distance / dq (nv,)).
    """
    found = LinkSet(kin.human, [link]).distances(kin, obstacle, t, links=[0])
    best = min(found, key=lambda d: d.distance)
    return best.distance, best.gradient


def capsule_radius(mass: float, length: float, density: float = BODY_DENSITY) -> float:
    """Radius of a solid cylinder of given mass [kg], length [m] and density [kg/m^3] [m]."""
    if mass <= 0.0 or length <= 0.0 or density <= 0.0:
        raise InvalidInput(
            f"capsule_radius: mass ({mass:g}), length ({length:g}) and density "
            f"({density:g}) must be > 0"
        )
    return math.sqrt(mass / (density * math.pi * length))


def human_link_names() -> tuple[str, ...]:
    """Names of the links :func:`human_links` defines for ``full_body``."""
    return tuple(row[0] for row in _FULL_BODY_LINKS)


def human_links(
    human: Human,
    names: Sequence[str] | None = None,
    density: float = BODY_DENSITY,
) -> tuple[Link, ...]:
    """The segments of a ``full_body``-type human as capsules between joint centres.

    Radii: r = sqrt(m / (density pi L)), m the de Leva (1996) segment mass of the human's
    body (:attr:`Human.body`: its stature, mass and sex), L the link's length at the
    neutral posture. The feet and the shoulder girdle (clavicles) have no link.

    Args:
        human: A human with the frames of ``full_body`` (scaled or not).
        names: Links to include (default all, :func:`human_link_names`).
        density: Body density [kg/m^3].

    Returns:
        The links, in the order of ``names``.

    Raises:
        HumanModelError: The human has no anthropometric body or lacks the frames.
        InvalidInput: An unknown link name (with the valid names).
    """
    from posture.humans.anthropometry import segment_mass

    table = {row[0]: row for row in _FULL_BODY_LINKS}
    wanted = tuple(table) if names is None else tuple(names)
    for name in wanted:
        if name not in table:
            raise InvalidInput(
                f"links: unknown human link '{name}'; valid links: {', '.join(table)}"
            )
    if human.body is None:
        raise HumanModelError(
            f"human '{human.name}' has no anthropometric body (stature, mass, sex), so link "
            "radii cannot come from de Leva's masses; give the links with chain_links(...)"
        )
    missing = sorted(
        {frame for name in wanted for frame in (table[name][1], table[name][3])}
        - set(human.frame_names)
    )
    if missing:
        raise HumanModelError(
            f"human '{human.name}' lacks the frames {', '.join(missing)} of the full_body "
            "links; give its links with chain_links(...) or Link(...)"
        )
    kin = _neutral_points(human)
    links = []
    for name in wanted:
        _, start, start_off, end, end_off, segment = table[name]
        a = _offset(start_off)
        b = _offset(end_off)
        length = float(np.linalg.norm(kin(end, b) - kin(start, a)))
        radius = capsule_radius(segment_mass(segment, human.body), length, density)
        links.append(Link(name, start, end, radius, a, b, segment))
    return tuple(links)


def _offset(values: tuple[float, ...]) -> np.ndarray:
    return np.array(values, dtype=float) if values else np.zeros(3)


def _neutral_points(human: Human) -> Callable[[str, np.ndarray], np.ndarray]:
    """Position of a point fixed in a frame at the neutral posture, as a function."""
    import pinocchio as pin

    data = human.model.createData()
    pin.framesForwardKinematics(human.model, data, human.neutral)

    def point(frame: str, offset: np.ndarray) -> np.ndarray:
        placement = data.oMf[human.frame_id(frame)]
        return placement.translation + placement.rotation @ offset

    return point


def chain_links(
    human: Human,
    frames: Sequence[str],
    radius: float | Sequence[float],
    names: Sequence[str] | None = None,
) -> tuple[Link, ...]:
    """Capsules between consecutive frames of a chain (a robot arm, a custom model).

    Args:
        human: The model (for frame checks).
        frames: Frames of the joint centres, base first, at least two.
        radius: One radius for every link, or one per link [m].
        names: Link names (default ``"<start>-<end>"``).

    Returns:
        ``len(frames) - 1`` links.

    Raises:
        InvalidInput: Too few frames or a count mismatch.
        FrameNotFound: An unknown frame.
    """
    frames = tuple(frames)
    if len(frames) < 2:
        raise InvalidInput("frames: a chain needs at least two frames")
    for frame in frames:
        human.frame_id(frame)
    count = len(frames) - 1
    radii = [float(radius)] * count if np.isscalar(radius) else [float(r) for r in radius]  # type: ignore[arg-type]
    if len(radii) != count:
        raise InvalidInput(f"radius: expected 1 or {count} radii, got {len(radii)}")
    labels = (
        [f"{a}-{b}" for a, b in zip(frames[:-1], frames[1:], strict=True)]
        if names is None
        else list(names)
    )
    if len(labels) != count:
        raise InvalidInput(f"names: expected {count} link names, got {len(labels)}")
    return tuple(Link(labels[i], frames[i], frames[i + 1], radii[i]) for i in range(count))


def default_links(human: Human) -> tuple[Link, ...]:
    """The links used when none are given: :func:`human_links` of a full_body-type human.

    Raises:
        HumanModelError: For models without the full_body frames or a body.
    """
    return human_links(human)
