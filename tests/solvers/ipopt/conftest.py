"""Fixtures of the IPOPT tests."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from posture.humans import Human


@pytest.fixture(scope="module")
def kin(full_body: Human) -> Any:
    from posture.humans.symbolic import SymbolicKinematics

    return SymbolicKinematics.from_human(full_body)


@pytest.fixture(scope="module")
def targets(full_body: Human) -> list[np.ndarray]:
    from tests.solvers.ipopt.common import _reachable

    return _reachable(full_body, 3, seed=21)
