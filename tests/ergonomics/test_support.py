"""Leg support read from the posture: feet on the ground, kneeling."""

from __future__ import annotations

import math

import pytest

from posture.ergonomics import (
    body_angles,
    leg_support,
)
from posture.humans import Human
from tests.ergonomics import DEG, pose


def test_knee_and_foot_lift(full_body: Human) -> None:
    a = body_angles(full_body, pose(full_body, right_knee_Z=60))
    assert a.right_leg is not None and a.left_leg is not None
    assert a.right_leg.knee_flexion == pytest.approx(60 * DEG)
    assert a.right_leg.foot_lift == pytest.approx(0.44 * (1 - math.cos(60 * DEG)), abs=1e-3)
    assert a.left_leg.foot_lift == pytest.approx(0.0)
    support = leg_support(a)
    assert support.bearing == ("left",) and support.unilateral
    assert support.knee_flexion == pytest.approx(0.0, abs=1e-9)  # the bearing leg is straight


def test_kneeling_is_a_knee_at_ankle_height(full_body: Human) -> None:
    a = body_angles(full_body, pose(full_body, right_knee_Z=90, left_knee_Z=90))
    assert a.right_leg is not None
    assert a.right_leg.knee_height == pytest.approx(0.0, abs=1e-6)
    support = leg_support(a)
    assert support.kind == "kneeling" and set(support.bearing) == {"right", "left"}
