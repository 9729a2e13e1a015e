"""Per-thread state (posture.solvers.ipopt.state): the NLP cache, threads on one human."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from posture import Task
from posture.humans import Human, load_human

ca = pytest.importorskip("casadi", reason="method 'ipopt' is an optional extra (posture[ipopt])")

from posture.solvers.ipopt import (  # noqa: E402
    solve_ipopt,
    task_nlp,
)
from posture.solvers.ipopt.compilation import compiler_available  # noqa: E402
from tests.solvers.ipopt.common import (  # noqa: E402
    _reach,
)
from tests.utils import outcomes_in_threads  # noqa: E402


def test_nlp_is_built_once_per_structure_and_warm_starts(full_body, targets) -> None:
    first, second = _reach(full_body, targets[0]), _reach(full_body, targets[1])
    assert task_nlp(first) is task_nlp(second)
    again = _reach(load_human("full_body"), targets[0])  # same model content, new object
    assert task_nlp(again) is task_nlp(first)
    # Without the reaching start, which makes cold starts nearly as short as warm ones.
    cold = solve_ipopt(first, first.initial, initial_guess=False)
    warm = solve_ipopt(first, cold.q, initial_guess=False)
    assert warm.iterations < cold.iterations
    assert warm.objective == pytest.approx(cold.objective, rel=1e-6)


def _in_thread(function):  # noqa: ANN001, ANN202 - a test helper
    out: list = []
    worker = threading.Thread(target=lambda: out.append(function()))
    worker.start()
    worker.join()
    return out[0]


def test_each_thread_has_its_own_nlp_and_pinocchio_data(full_body: Human, targets) -> None:
    task = _reach(full_body, targets[0])
    assert task_nlp(task) is task_nlp(task)
    assert _in_thread(lambda: task_nlp(task)) is not task_nlp(task)
    assert full_body.data is full_body.data
    assert _in_thread(lambda: full_body.data) is not full_body.data
    np.testing.assert_array_equal(_in_thread(lambda: task.evaluate(task.initial).q), task.initial)


def _outcome(task: Task, strategy: str) -> tuple[np.ndarray, str, int]:
    result = solve_ipopt(task, task.initial, strategy=strategy)
    return result.q, result.status, result.iterations


def test_threads_on_one_human_give_exactly_the_serial_results(full_body: Human) -> None:
    # Reach targets with two strategies, and a task with hard obstacles (NumPy callbacks
    # in the NLP): 4 threads at once on one loaded human, each in another order.
    base = _reach(full_body, np.array([0.35, -0.25, 0.15]))
    jobs = [
        (base.with_goal_target(0, [0.35 + 0.03 * k, -0.25 + 0.02 * k, 0.15]), strategy)
        for k in range(3)
        for strategy in ("constrained", "weighted")
    ]
    shelf = Task.from_toml("reach_past_shelf_edge")
    jobs.append(
        (shelf.with_goal_target(0, shelf.goals[0].target + [0.0, 0.01, 0.0]), "constrained")
    )
    serial = [_outcome(task, strategy) for task, strategy in jobs]
    found = outcomes_in_threads(len(jobs), lambda k: _outcome(*jobs[k]))
    for (_, _, k), (q, status, iterations) in found.items():
        np.testing.assert_array_equal(q, serial[k][0])
        assert (status, iterations) == serial[k][1:]


@pytest.mark.skipif(compiler_available() is None, reason="no C compiler (gcc, cc, clang) found")
def test_threads_compile_their_nlps_alike(tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:
    # Code generation changes the working directory: threads take turns for that step.
    # (All in threads of their own: the compiled NLPs stay out of this thread's cache.)
    monkeypatch.setenv("POSTURE_CACHE_DIR", str(tmp_path))
    task = Task.from_toml("mi2004_point04")
    serial = _in_thread(lambda: solve_ipopt(task, task.initial, compile=True))
    found: list = []
    threads = [
        threading.Thread(target=lambda: found.append(solve_ipopt(task, task.initial, compile=True)))
        for _ in range(2)
    ]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert len(found) == 2
    for result in found:
        assert result.info["compiled"]
        np.testing.assert_array_equal(result.q, serial.q)
        assert result.iterations == serial.iterations
