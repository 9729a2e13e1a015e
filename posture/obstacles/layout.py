"""The row layout of a bound clearance constraint or obstacle potential.

Which protected links, obstacles and primitives make each distance row, and the hashable
structure of that layout (what an NLP of the rows depends on).
"""

from __future__ import annotations

from typing import Any

from posture.exceptions import SolverError

__all__ = ["clearance_layout", "clearance_structure"]


def clearance_layout(constraint: Any) -> tuple[tuple[Any, ...], tuple[tuple[int, int, int], ...]]:
    """The links and rows of a bound clearance constraint or obstacle potential.

    Args:
        constraint: A bound :class:`~posture.obstacles.ClearanceConstraint` or
            :class:`~posture.obstacles.ObstaclePotential` (both pair each obstacle with
            the links it protects).

    Returns:
        ``(links, rows)``: the protected :class:`~posture.obstacles.Link` objects in order
        of first use, and one ``(obstacle index, link position in links, primitive index)``
        per row, in the row order of ``ClearanceConstraint.constraints`` and of the
        potential's pairs (obstacle, then protected link, then primitive).

    Raises:
        SolverError: If it is not bound to a human.
    """
    link_set = getattr(constraint, "_links", None)
    protected = getattr(constraint, "_protected", ())
    if link_set is None:
        potential = getattr(type(constraint), "kind", "") == "obstacle"
        what = "obstacle potential" if potential else "clearance constraint"
        raise SolverError(f"the {what} is not bound to a human: call .bind(human, ...)")
    order: dict[int, int] = {}
    rows = []
    for o, (obstacle, indices) in enumerate(zip(constraint.obstacles, protected, strict=True)):
        for i in indices:
            position = order.setdefault(int(i), len(order))
            rows += [(o, position, k) for k in range(len(obstacle.primitives))]
    links = tuple(link_set.links[i] for i in order)
    return links, tuple(rows)


def clearance_structure(constraint: Any) -> tuple:
    """Hashable structure of a bound clearance constraint: what its NLP rows depend on.

    The end points of each protected link (frames and offsets) and the row layout; the
    obstacles' geometry, poses, margins, tolerances, the link radii and the time are read
    when the constraint is evaluated, so tasks that differ only in those share one NLP.
    """
    links, rows = clearance_layout(constraint)
    ends = tuple(
        (link.start, tuple(link.start_offset.tolist()), link.end, tuple(link.end_offset.tolist()))
        for link in links
    )
    return ends, rows
