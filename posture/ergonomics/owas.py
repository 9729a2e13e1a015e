"""OWAS, the Ovako Working posture Analysing System (Karhu, Kansi & Kuorinka 1977).

OWAS codes a posture with four digits (back 1-4, arms 1-3, legs 1-7, load 1-3) and maps
the 252 codes to four action categories. The codes are categorical; the angle cut-offs
("bent", "twisted", "knee bent") are :class:`~posture.ergonomics.thresholds.Thresholds`.

The action-category table is the method's standard table; it was cross-checked against two
independent implementations, as described in ``docs/ergonomics.md``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy.typing as npt

from posture.ergonomics.angles import BodyAngles, body_angles
from posture.ergonomics.frames import BodyFrames
from posture.ergonomics.rula import check_load, check_score
from posture.ergonomics.support import leg_support
from posture.ergonomics.thresholds import DEFAULT_THRESHOLDS, Thresholds
from posture.humans import Human

# Action category [back 1-4][arms 1-3] -> 21 values: legs 1-7, each with loads 1-3.
ACTION_CATEGORIES: tuple[tuple[tuple[int, ...], ...], ...] = (
    (
        (1, 1, 1, 1, 1, 1, 1, 1, 1, 2, 2, 2, 2, 2, 2, 1, 1, 1, 1, 1, 1),
        (1, 1, 1, 1, 1, 1, 1, 1, 1, 2, 2, 2, 2, 2, 2, 1, 1, 1, 1, 1, 1),
        (1, 1, 1, 1, 1, 1, 1, 1, 1, 2, 2, 3, 2, 2, 3, 1, 1, 1, 1, 1, 2),
    ),
    (
        (2, 2, 3, 2, 2, 3, 2, 2, 3, 3, 3, 3, 3, 3, 3, 2, 2, 2, 2, 3, 3),
        (2, 2, 3, 2, 2, 3, 2, 3, 3, 3, 4, 4, 3, 4, 4, 3, 3, 4, 2, 3, 4),
        (3, 3, 4, 2, 2, 3, 3, 3, 3, 3, 4, 4, 4, 4, 4, 4, 4, 4, 2, 3, 4),
    ),
    (
        (1, 1, 1, 1, 1, 1, 1, 1, 2, 3, 3, 3, 4, 4, 4, 1, 1, 1, 1, 1, 1),
        (2, 2, 3, 1, 1, 1, 1, 1, 2, 4, 4, 4, 4, 4, 4, 3, 3, 3, 1, 1, 1),
        (2, 2, 3, 1, 1, 1, 2, 3, 3, 4, 4, 4, 4, 4, 4, 4, 4, 4, 1, 1, 1),
    ),
    (
        (2, 3, 3, 2, 2, 3, 2, 2, 3, 4, 4, 4, 4, 4, 4, 4, 4, 4, 2, 3, 4),
        (3, 3, 4, 2, 3, 4, 3, 3, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 2, 3, 4),
        (4, 4, 4, 2, 3, 4, 3, 3, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 2, 3, 4),
    ),
)

#: Action category -> what it asks for.
ACTIONS: Mapping[int, str] = {
    1: "normal posture: no corrective measures needed",
    2: "slightly harmful: corrective measures in the near future",
    3: "distinctly harmful: corrective measures as soon as possible",
    4: "extremely harmful: corrective measures immediately",
}

BACK = {1: "straight", 2: "bent", 3: "twisted or side-bent", 4: "bent and twisted"}
ARMS = {1: "both below shoulder level", 2: "one at or above", 3: "both at or above"}
LEGS = {
    1: "sitting",
    2: "standing on both legs, straight",
    3: "standing on one straight leg",
    4: "standing or squatting on both legs, knees bent",
    5: "standing or squatting on one leg, knee bent",
    6: "kneeling on one or both knees",
    7: "walking or moving",
}
LOADS = {1: "10 kg or less", 2: "over 10 kg, up to 20 kg", 3: "over 20 kg"}

# Tolerance of "at shoulder level": an arm raised exactly to the horizontal counts.
_LEVEL = 1e-6  # [m]


def action_category(back: int, arms: int, legs: int, load: int) -> int:
    """OWAS action category (1-4) of a posture code.

    Args:
        back: Back code, 1-4.
        arms: Arms code, 1-3.
        legs: Legs code, 1-7.
        load: Load code, 1-3.

    Returns:
        The action category.

    Raises:
        InvalidInput: A code is out of range.
    """
    row = ACTION_CATEGORIES[check_score(back, "back", 4) - 1][check_score(arms, "arms", 3) - 1]
    return row[3 * (check_score(legs, "legs", 7) - 1) + check_score(load, "load", 3) - 1]


def load_code(load_kg: float) -> int:
    """OWAS load code: 1 up to 10 kg, 2 over 10 kg up to 20 kg, 3 over 20 kg."""
    load = check_load(load_kg)
    return 1 if load <= 10.0 else 2 if load <= 20.0 else 3


@dataclass(frozen=True)
class OwasScore:
    """An OWAS posture code and its action category.

    Attributes:
        back: Back code, 1-4.
        arms: Arms code, 1-3.
        legs: Legs code, 1-7.
        load: Load code, 1-3.
        action_category: 1-4.
        details: What the geometry said: trunk bent/twisted, arms raised, legs bearing.
        angles: The body angles coded.
    """

    back: int
    arms: int
    legs: int
    load: int
    action_category: int
    details: Mapping[str, Any] = field(repr=False)
    angles: BodyAngles = field(repr=False)

    @property
    def code(self) -> str:
        """The four-digit posture code, back-arms-legs-load (e.g. ``"2141"``)."""
        return f"{self.back}{self.arms}{self.legs}{self.load}"

    @property
    def action(self) -> str:
        """What the action category asks for."""
        return ACTIONS[self.action_category]

    @property
    def normal(self) -> bool:
        """Whether no corrective measures are needed (action category 1)."""
        return self.action_category == 1

    def used_angles(self) -> dict[str, Any]:
        """The body angles the code read ([rad], [m]), by part."""
        a = self.angles
        return {
            "trunk": a.trunk.to_dict(),
            "arms": {
                s: None if a.arm(s) is None else {"elbow_height": a.arm(s).elbow_height}  # type: ignore[union-attr]
                for s in ("right", "left")
            },
            "legs": {
                s: None if a.leg(s) is None else a.leg(s).to_dict() for s in ("right", "left")
            },  # type: ignore[union-attr]
        }

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: code, its digits and meaning, action category, angles used."""
        return {
            "method": "OWAS (Karhu, Kansi & Kuorinka 1977)",
            "code": self.code,
            "action_category": self.action_category,
            "action": self.action,
            "back": self.back,
            "arms": self.arms,
            "legs": self.legs,
            "load": self.load,
            "meaning": {
                "back": BACK[self.back],
                "arms": ARMS[self.arms],
                "legs": LEGS[self.legs],
                "load": LOADS[self.load],
            },
            "details": dict(self.details),
            "angles": self.used_angles(),
            "assumed_neutral": list(self.angles.assumed_neutral),
        }


def score_owas(
    angles: BodyAngles,
    load_kg: float = 0.0,
    *,
    support: str | None = None,
    thresholds: Thresholds = DEFAULT_THRESHOLDS,
) -> OwasScore:
    """OWAS of measured body angles (see :func:`owas`)."""
    th = thresholds
    t = angles.trunk
    bent = abs(t.flexion) > th.owas_bent
    twisted = abs(t.twist) > th.owas_twisted or abs(t.side_bend) > th.owas_twisted
    back = 4 if bent and twisted else 2 if bent else 3 if twisted else 1
    raised = [
        s
        for s in ("right", "left")
        if (arm := angles.arm(s)) is not None and arm.elbow_height >= -_LEVEL
    ]
    arms = 1 + len(raised)
    legs_support = leg_support(angles, support, th)
    knees_bent = [
        s
        for s in legs_support.bearing
        if (leg := angles.leg(s)) is not None and leg.knee_flexion > th.owas_knee_bent
    ]
    kind = legs_support.kind
    if kind == "sitting":
        legs = 1
    elif kind == "walking":
        legs = 7
    elif kind == "kneeling":
        legs = 6
    elif len(legs_support.bearing) == 1:
        legs = 5 if knees_bent else 3
    else:
        legs = 4 if knees_bent else 2
    load = load_code(load_kg)
    details = {
        "back_bent": bent,
        "back_twisted": twisted,
        "arms_raised": raised,
        "legs_bearing": list(legs_support.bearing),
        "knees_bent": knees_bent,
        "support": kind,
        "trunk_flexion_deg": math.degrees(t.flexion),
    }
    return OwasScore(
        back=back,
        arms=arms,
        legs=legs,
        load=load,
        action_category=action_category(back, arms, legs, load),
        details=details,
        angles=angles,
    )


def owas(
    human: Human,
    q: npt.ArrayLike | str | Mapping[str, float],
    load_kg: float = 0.0,
    *,
    support: str | None = None,
    thresholds: Thresholds = DEFAULT_THRESHOLDS,
    frames: BodyFrames | None = None,
) -> OwasScore:
    """OWAS code and action category of a posture (Karhu et al. 1977).

    Back: bent beyond ``thresholds.owas_bent`` of trunk inclination (forward or back),
    twisted beyond ``thresholds.owas_twisted`` of trunk twist or side bend. Arms: an arm is
    at or above shoulder level when its elbow is at or above its shoulder. Legs: from the
    weight-bearing legs and their knee flexion (see
    :func:`~posture.ergonomics.support.leg_support`), or ``support`` (sitting 1, walking 7,
    kneeling 6).

    Args:
        human: The human.
        q: The posture, (nq,), a table by joint name, or ``"neutral"``.
        load_kg: Load or force handled [kg].
        support: ``None`` reads the legs from the posture; ``"standing"``, ``"sitting"``,
            ``"walking"`` or ``"kneeling"`` say it.
        thresholds: Cut-offs the method leaves to the observer.
        frames: Body mapping; ``None`` takes the catalogue's.

    Returns:
        The :class:`OwasScore`.

    Raises:
        HumanModelError: The model has no body mapping.
        InvalidInput: Bad posture, load or support.
    """
    angles = body_angles(human, q, frames)
    return score_owas(angles, load_kg, support=support, thresholds=thresholds)
