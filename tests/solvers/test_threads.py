"""Solves of one human from several threads give the serial results."""

from __future__ import annotations

import numpy as np
import pytest

from posture import PositionGoal, Task, load_human, solve
from posture.costs import DiscomfortCost
from tests.utils import outcomes_in_threads

TARGETS = [np.array([0.35 + 0.02 * k, -0.25 + 0.015 * k, 0.15 + 0.01 * (k % 5)]) for k in range(12)]


def _tasks() -> list[Task]:
    human = load_human("full_body")
    base = Task(
        human=human,
        goals=(PositionGoal(frame="right_grip", target=TARGETS[0], hard=True),),
        costs=(DiscomfortCost(),),
    )
    return [base.with_goal_target(0, t) for t in TARGETS]


@pytest.mark.parametrize("method", ["projection", "ipopt", "slsqp"])
def test_threads_on_one_human_give_the_serial_results(method: str) -> None:
    tasks = _tasks()
    serial = [solve(t, method=method).q for t in tasks]
    found = outcomes_in_threads(len(tasks), lambda k: solve(tasks[k], method=method).q, 3, 3)
    for (_, _, k), q in found.items():
        np.testing.assert_allclose(q, serial[k], atol=1e-9)
