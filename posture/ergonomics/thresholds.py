"""Angle and distance cut-offs that RULA, REBA and OWAS leave to the observer.

The published methods give the bands of the main angles (RULA's upper arm 20/45/90 degrees,
...) but not when a trunk "is twisted" or a shoulder "is raised"; :class:`Thresholds` holds
this implementation's choices (``docs/ergonomics.md``), angles [rad] and distances [m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from posture.exceptions import InvalidInput

__all__ = ["DEFAULT_THRESHOLDS", "Thresholds"]


@dataclass(frozen=True)
class Thresholds:
    """Angle and distance cut-offs that RULA, REBA and OWAS leave to the observer.

    The published methods give the bands of the main angles (RULA's upper arm 20/45/90
    degrees, ...) but not when a trunk "is twisted" or a shoulder "is raised"; these are
    this implementation's choices, documented in ``docs/ergonomics.md``. All angles [rad],
    distances [m].

    Attributes:
        neutral_band: Half-width of "upright" (trunk), "neutral" (wrist) and of the
            extension a neck may show and still count as not extended (5 deg, as
            swish1995/Skeleton_analyzer).
        twist: A trunk or neck counts as twisted above this axial rotation (10 deg).
        side_bend: A trunk or neck counts as side-bent above this (10 deg).
        abduction: An upper arm counts as abducted above this (20 deg).
        shoulder_raise: A shoulder counts as raised above this elevation (10 deg).
        humeral_rotation: An upper arm counts as rotated (REBA) above this (45 deg).
        wrist_deviation: A wrist counts as deviated above this (10 deg).
        wrist_twist: A forearm is "at or near the end of its range" (RULA) or "twisted"
            (REBA) beyond this from mid-range (45 deg).
        out_to_side: A hand works out to the side (RULA lower-arm +1) when the
            shoulder-to-grip line leaves the sagittal plane by more than this (30 deg).
        foot_lift: A foot higher than this above the other bears no weight (0.05 m).
        kneeling: A knee lower than this above the lower ankle is on the ground (0.05 m).
        owas_bent: OWAS back "bent" beyond this trunk inclination (20 deg).
        owas_twisted: OWAS back "twisted" beyond this trunk twist or side bend (20 deg).
        owas_knee_bent: OWAS knee "bent" beyond this knee flexion (30 deg).
    """

    neutral_band: float = math.radians(5.0)
    twist: float = math.radians(10.0)
    side_bend: float = math.radians(10.0)
    abduction: float = math.radians(20.0)
    shoulder_raise: float = math.radians(10.0)
    humeral_rotation: float = math.radians(45.0)
    wrist_deviation: float = math.radians(10.0)
    wrist_twist: float = math.radians(45.0)
    out_to_side: float = math.radians(30.0)
    foot_lift: float = 0.05
    kneeling: float = 0.05
    owas_bent: float = math.radians(20.0)
    owas_twisted: float = math.radians(20.0)
    owas_knee_bent: float = math.radians(30.0)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise InvalidInput(f"thresholds.{f.name}: {value!r} is not a number >= 0")


DEFAULT_THRESHOLDS = Thresholds()
