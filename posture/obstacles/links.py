r"""Links of a human (or robot) as capsules, and their distances to obstacles.

Khatib (1986, section 6) treats each link as the segment m1 m2 between its two neighbouring
joints (eq. 26) and controls its point closest to the obstacle. Here a :class:`Link` is a
capsule: the segment between two frame points of the model (a joint centre, an operational
frame, optionally offset in that frame) with a radius. The distance of a link to an
obstacle and its gradient over q follow from the two end points' frame Jacobians:

.. math::

    \frac{\partial \rho}{\partial q} = (1 - \lambda)\, n^T J_{m_1} + \lambda\, n^T J_{m_2}
    = n^T J_m,

with lambda and n from :meth:`~posture.obstacles.primitive.Primitive.segment_distance` and
J_m the Jacobian of the link's closest point m, the PSP Jacobian of eq. 20.
:meth:`LinkSet.distances` answers pair by pair with the NumPy primitives and returns their
full results (closest points, cases); solvers evaluate all pairs at once with
:class:`posture.obstacles.pairs.LinkPairs`. The links of a human are in
:mod:`posture.obstacles.body_links`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from posture.exceptions import InvalidInput
from posture.goals.goal import as_vector, skew
from posture.humans import Human, Kinematics
from posture.obstacles.compound import Obstacle
from posture.obstacles.primitive import SegmentDistance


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


__all__ = ["Capsule", "Link", "LinkDistance", "LinkSet", "link_distance"]
