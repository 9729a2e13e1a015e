"""Solver workspaces off Human: threads on one loaded human return the serial results."""

from __future__ import annotations

import threading

import numpy as np

from posture import PositionGoal, Task, load_human, solve
from posture.costs import DiscomfortCost
from posture.solvers.state import SharedCache, thread_buffers
from tests.utils import outcomes_in_threads


def test_four_threads_times_ten_targets_give_the_serial_results() -> None:
    human = load_human("full_body")
    base = Task(
        human=human,
        goals=(PositionGoal(frame="right_grip", target=[0.4, -0.2, 0.2], hard=True),),
        costs=(DiscomfortCost(),),
    )
    rng = np.random.default_rng(2)
    centre = np.array([0.42, -0.22, 0.18])
    tasks = [base.with_goal_target(0, centre + rng.uniform(-0.08, 0.08, 3)) for _ in range(10)]

    def outcome(task: Task) -> tuple:
        result = solve(task, method="projection")
        return result.q, result.status, result.iterations

    serial = [outcome(t) for t in tasks]
    found = outcomes_in_threads(len(tasks), lambda k: outcome(tasks[k]))
    for (_, _, k), (q, status, iterations) in found.items():
        np.testing.assert_array_equal(q, serial[k][0])
        assert (status, iterations) == serial[k][1:]


def test_thread_buffers_are_per_thread() -> None:
    here = thread_buffers(("test", 1), lambda: np.zeros(3))
    assert thread_buffers(("test", 1), lambda: np.ones(3)) is here
    there: list = []
    worker = threading.Thread(
        target=lambda: there.append(thread_buffers(("test", 1), lambda: np.zeros(3)))
    )
    worker.start()
    worker.join()
    assert there[0] is not here


def test_shared_cache_keeps_the_newest_entries() -> None:
    class Owner:
        pass

    owner, cache = Owner(), SharedCache(limit=4)
    for k in range(10):
        cache.put(owner, ("kind", k), k)
    assert cache.get(owner, ("kind", 9)) == 9
    assert cache.get(owner, ("kind", 0)) is None
    assert cache.get(Owner(), ("kind", 9)) is None
