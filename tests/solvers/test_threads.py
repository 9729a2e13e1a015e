"""Solves of one human from several threads give the serial results."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from posture import PositionGoal, Task, load_human, solve
from posture.costs import DiscomfortCost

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
    found: dict[tuple[int, int], np.ndarray] = {}
    errors: list[BaseException] = []

    def work(worker: int) -> None:
        try:
            for rep in range(3):
                order = tasks if (worker + rep) % 2 == 0 else tasks[::-1]
                for task in order:
                    k = tasks.index(task)
                    found[(worker, 3 * k + rep)] = solve(task, method=method).q
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(w,)) for w in range(3)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert not errors, errors
    assert len(found) == 3 * 3 * len(tasks)
    for (_, key), q in found.items():
        np.testing.assert_allclose(q, serial[key // 3], atol=1e-9)
