"""How the legs carry the body: standing, sitting, walking or kneeling, and which legs bear.

Geometry tells feet on the ground and knees at ankle height (:func:`leg_support`); sitting
and walking it cannot tell, so the scores take them as a ``support`` argument
(:data:`SUPPORTS`).
"""

from __future__ import annotations

from dataclasses import dataclass

from posture.ergonomics.angles import BodyAngles
from posture.ergonomics.thresholds import DEFAULT_THRESHOLDS, Thresholds
from posture.exceptions import InvalidInput

__all__ = ["SUPPORTS", "LegSupport", "check_support", "leg_support"]

#: Ways the body is supported that geometry cannot tell (``None``: from the geometry).
SUPPORTS = ("standing", "sitting", "walking", "kneeling")


def check_support(support: str | None) -> str | None:
    """Validate a ``support`` argument.

    Args:
        support: ``None`` (read the legs from the posture), or one of :data:`SUPPORTS`.

    Returns:
        The value.

    Raises:
        InvalidInput: Not one of the choices.
    """
    if support is not None and support not in SUPPORTS:
        raise InvalidInput(
            f"support: '{support}' is not one of: {', '.join(SUPPORTS)} (or None for the "
            "posture's geometry)"
        )
    return support


@dataclass(frozen=True)
class LegSupport:
    """How the legs carry the body, read from the posture (or given).

    Attributes:
        kind: ``"standing"``, ``"sitting"``, ``"walking"`` or ``"kneeling"``.
        bearing: Legs that bear weight (``"right"``, ``"left"``): feet on the ground and,
            kneeling, knees on the ground.
        knee_flexion: Largest knee flexion of the bearing legs [rad] (0 without legs).
        assumed: Whether the legs are absent from the model and assumed standing straight.
    """

    kind: str
    bearing: tuple[str, ...]
    knee_flexion: float
    assumed: bool

    @property
    def unilateral(self) -> bool:
        """Whether the body stands on one leg only."""
        return self.kind in ("standing", "kneeling") and len(self.bearing) == 1


def leg_support(
    angles: BodyAngles, support: str | None = None, thresholds: Thresholds = DEFAULT_THRESHOLDS
) -> LegSupport:
    """Which legs bear the body's weight, and how bent they are.

    A fixed-pelvis model has no ground; the lower ankle stands for it. A foot lifted more
    than ``thresholds.foot_lift`` above it bears no weight; a knee within
    ``thresholds.kneeling`` of it is on the ground (kneeling).

    Args:
        angles: Body angles.
        support: ``None`` to read the legs from the posture, or one of :data:`SUPPORTS`.
        thresholds: Cut-offs.

    Returns:
        The :class:`LegSupport`.
    """
    check_support(support)
    legs = {s: angles.leg(s) for s in ("right", "left")}
    present = {s: leg for s, leg in legs.items() if leg is not None}
    if not present:
        return LegSupport(support or "standing", ("right", "left"), 0.0, assumed=True)
    kneeling = [s for s, leg in present.items() if leg.knee_height <= thresholds.kneeling]
    feet = [s for s, leg in present.items() if leg.foot_lift <= thresholds.foot_lift]
    bearing = tuple(s for s in present if s in kneeling or s in feet)
    kind = support or ("kneeling" if kneeling else "standing")
    if kind in ("sitting", "walking"):
        bearing = tuple(present)
    knee = max(present[s].knee_flexion for s in bearing)
    return LegSupport(kind, bearing, knee, assumed=False)
