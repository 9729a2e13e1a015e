"""The compiled back-end with obstacles: clearance rows on the fused path."""

from __future__ import annotations

import numpy as np
import pytest

from posture import Task, solve
from posture.solvers.projection import kernels
from posture.solvers.projection.compiled import compile_task
from posture.solvers.projection.merit import NewtonMerit
from posture.solvers.projection.multipliers import solve_fused
from posture.solvers.projection.strategies import _run_newton
from posture.task import catalogue_tasks
from posture.task.reduced import ReducedProblem

OBSTACLE_TASKS = ("reach_into_box", "reach_past_shelf_edge", "reach_under_table")


def _problem(name: str) -> tuple[Task, ReducedProblem, np.ndarray]:
    task = Task.from_toml(catalogue_tasks()[name])
    problem = ReducedProblem(task, task.initial)
    return task, problem, problem.start(task.initial)


@pytest.mark.parametrize("name", OBSTACLE_TASKS)
def test_clearance_rows_are_the_numpy_rows(name: str) -> None:
    """Merit value, gradient and Hessian with the rows, and the step, agree with NumPy."""
    task, problem, x0 = _problem(name)
    merit = compile_task(task, problem.full(x0))
    assert merit is not None and merit.clearances is not None
    model, goals, rows, quad, _, work = merit.native_problem()
    reference = NewtonMerit(problem, 0.9, 50.0)
    count = task.clearance.count
    rng = np.random.default_rng(3)
    # Postures along the way to the goal, where rows switch on: from x0 to a solution.
    solved = solve(task, "projection").q[task.active]
    checked = 0
    for alpha in np.linspace(0.0, 1.0, 7):
        x = np.clip((1 - alpha) * x0 + alpha * solved, problem.lower, problem.upper)
        lam_rows = np.abs(rng.normal(size=count)) * (rng.random(count) < 0.5)
        mu_rows = 50.0
        lam_ball = rng.normal(size=3) * 0.1
        reference.lam_ball, reference.mu_ball = [lam_ball.copy()], 1e3
        reference.lam_ang, reference.mu_ang = lam_rows.copy(), mu_rows
        f_ref, g_ref, h_ref = reference(x, hessian=True)
        rows[10][:] = lam_rows
        rows[11][0] = mu_rows
        n = x.size
        g, h = np.zeros(n), np.zeros((n, n))
        lam = lam_ball.reshape(1, 3)
        f = kernels._merit(x, True, 0, model, goals, rows, quad, lam, 1e3, work, g, h)
        assert f == pytest.approx(f_ref, rel=1e-10, abs=1e-12)
        if np.any(rows[19][:count] == 5):
            # A link inside a box: its deepest point lies on a ridge of equal depths, where
            # the normal (and so the gradient) turns with rounding in either back-end.
            continue
        np.testing.assert_allclose(g, g_ref, rtol=1e-8, atol=1e-9)
        np.testing.assert_allclose(h, h_ref, rtol=1e-8, atol=1e-6)
        # The step on the merit's model with the rows (and end points) linearised.
        step = np.zeros(n)
        assert kernels._rows_direction(x, merit.lower, merit.upper, g, h, rows, step)
        np.testing.assert_allclose(
            step, reference.direction(h_ref, g_ref, np.ones(n, bool)), rtol=1e-6, atol=1e-8
        )
        rows_at_x = task.clearance.constraints(task.kinematics(problem.full(x)))[0]
        checked += int(np.any(rows_at_x > -50.0))  # a link within 5 cm of its margin
    assert checked >= 2


@pytest.mark.parametrize("name", OBSTACLE_TASKS)
def test_compiled_obstacle_solve_is_the_numpy_solve(name: str) -> None:
    """The fused solve with clearance rows ends where the NumPy Newton path does."""
    task, problem, x0 = _problem(name)
    merit = compile_task(task, problem.full(x0))
    res, feasible, _, _ = solve_fused(merit, x0, 100, 1e-7)
    numpy_run = _run_newton(problem, x0, 100, 1e-7, warm=False)
    assert feasible and numpy_run.feasible
    fused = task.evaluate(problem.full(res.x))
    generic = task.evaluate(problem.full(numpy_run.x))
    assert fused.reached and fused.clear
    assert min(fused.clearances.values()) >= min(o.margin for o in task.obstacles) - 1e-6
    assert fused.objective == pytest.approx(generic.objective, rel=1e-3)
    result = solve(task, "projection")
    assert result.info["path"] == "compiled" and result.reached and result.info["clear"]


def test_obstacle_kinds_without_a_kernel_stay_off_the_fused_path() -> None:
    """A cylinder has no compiled distance: the task takes the NumPy path."""
    task = Task.from_dict(
        {
            "human": "full_body",
            "goals": [{"kind": "position", "frame": "right_grip", "target": [0.45, -0.2, 0.0],
                       "hard": True}],
            "costs": [{"kind": "discomfort"}],
            "obstacles": [{"name": "post", "primitive": "cylinder", "size": [0.05, 0.6],
                           "pose": {"position": [0.35, -0.35, 0.0]}, "hard": True}],
        }
    )  # fmt: skip
    assert task.clearance.compiled_form() is None
    assert compile_task(task, task.initial) is None
