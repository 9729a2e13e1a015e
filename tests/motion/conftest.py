"""Fixtures of the reach-motion tests: the arm's start posture and its free reach."""

from __future__ import annotations

import pytest

from posture.motion import simulate_reach
from tests.motion import ARM, GOAL


@pytest.fixture(scope="package")
def start(full_body):
    """Arm hanging, slightly forward, forearm half turned in (mid-range of every joint)."""
    return full_body.posture(dict(zip(ARM, (0.3, 0.2, 0.0, 0.6, 0.6, 0.0, 0.0), strict=True)))


@pytest.fixture(scope="package")
def free(full_body, start):
    """The arm's reach without obstacles."""
    return simulate_reach(full_body, "right_grip", GOAL, q0=start, joints=ARM)
