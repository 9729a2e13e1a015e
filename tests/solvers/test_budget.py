"""The time budget of a solve (posture.solvers.budget)."""

from __future__ import annotations

import math
import threading
import time

import pytest

from posture.solvers import budget


def _spin(seconds: float) -> None:
    """Use CPU time (the budget's clock; a sleep would not)."""
    end = budget.clock() + seconds
    while budget.clock() < end:
        pass


def test_the_clock_is_the_threads_cpu_time() -> None:
    start = budget.clock()
    time.sleep(0.05)
    assert budget.clock() - start < 0.04  # sleeping costs no CPU time
    _spin(0.01)
    assert budget.clock() - start >= 0.01


def test_deadline_nesting_and_unlimited() -> None:
    assert not budget.expired() and budget.remaining() == math.inf
    with budget.time_limit(10.0) as outer:
        assert 9.0 < budget.remaining() <= 10.0
        with budget.time_limit(100.0) as inner:
            assert inner == outer  # an inner budget never extends the outer one
        with budget.time_limit(1e-9):
            _spin(1e-4)
            assert budget.expired() and budget.remaining() < 0.0
            with budget.unlimited():
                assert not budget.expired()
            assert budget.expired()
        assert not budget.expired()
    assert budget.remaining() == math.inf


def test_threads_keep_their_own_deadline() -> None:
    seen = []

    def other() -> None:
        seen.append(budget.expired())

    with budget.time_limit(1e-9):
        _spin(1e-4)
        thread = threading.Thread(target=other)
        thread.start()
        thread.join()
        assert budget.expired()
    assert seen == [False]


def test_numba_compiles_are_left_out() -> None:
    numba = pytest.importorskip("numba")

    @numba.njit
    def add_one(x: float) -> float:
        return x + 1.0

    cpu, start = time.thread_time(), budget.clock()
    assert add_one(1.0) == 2.0  # the first call compiles (tens of milliseconds of CPU)
    cpu, spent = time.thread_time() - cpu, budget.clock() - start
    assert cpu > 0.01 and spent < 0.2 * cpu
