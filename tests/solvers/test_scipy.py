"""The SciPy baseline solvers behind posture.solve."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from posture import PositionGoal, Task, solve
from posture.costs import DiscomfortCost
from posture.exceptions import InvalidInput
from posture.humans import Human
from posture.solvers.optimality import TOLERANCE
from posture.task import LinearConstraint, catalogue_tasks


@pytest.mark.parametrize("name", sorted(catalogue_tasks()))
def test_catalogue_task_reaches_hard_goals(name: str) -> None:
    task = Task.from_toml(catalogue_tasks()[name])
    result = solve(task, method="slsqp")
    assert result.limits_held(tol=0.0)
    assert result.hard_goals_reached(), result.goal_details
    for detail in result.goal_details:
        if detail["hard"] and "position" in detail["errors"]:
            assert detail["errors"]["position"] <= 1e-4 + 1e-9
    # SLSQP's own success does not decide: the status is the check at q. mi2004_point05's
    # SLSQP point sits 1.6 cm from a joint limit whose barrier gradient (6e4) it leaves
    # unbalanced (objective 2087 against IPOPT's 1.515): a stalled line search.
    expected = "stalled" if name == "mi2004_point05" else "converged"
    assert result.status == expected, result.info["first_order"]
    assert (result.optimality <= TOLERANCE) == (expected == "converged")
    # Only the chains moved.
    fixed = np.setdiff1d(np.arange(task.human.nq), task.active)
    np.testing.assert_array_equal(result.q[fixed], task.initial[fixed])


def test_minimum_discomfort_is_a_local_minimum(full_body: Human) -> None:
    goal = PositionGoal(frame="right_grip", target=[0.45, -0.2, 0.3], hard=True)
    task = Task(human=full_body, goals=(goal,), costs=(DiscomfortCost(),))
    result = solve(task, method="slsqp")
    # Perturbing along the constraint manifold cannot reduce the cost: check random
    # feasible perturbations re-projected with a tiny SLSQP run from there.
    rng = np.random.default_rng(0)
    for _ in range(3):
        q = result.q.copy()
        q[task.active] += rng.normal(scale=0.05, size=task.active.size)
        q = np.clip(q, full_body.lower, full_body.upper)
        other = solve(task, q0=q, starts=1, method="slsqp")
        if other.reached:
            assert other.cost >= result.cost - 1e-4


def test_unreachable_hard_goal_gives_best_compromise(full_body: Human) -> None:
    goal = PositionGoal(frame="right_grip", target=[2.0, -0.2, 0.3], hard=True)
    task = Task(human=full_body, goals=(goal,), costs=(DiscomfortCost(),))
    result = solve(task, starts=1, method="slsqp")
    assert not result.reached and result.status == "infeasible"
    assert result.limits_held()
    shoulder = full_body.frame_position(result.q, "right_shoulder")
    grip = full_body.frame_position(result.q, "right_grip")
    # The arm points at the target: the compromise is the closest reach.
    assert result.goal_errors[0] < 2.0 - 0.5
    assert np.dot(grip - shoulder, [1.0, 0.0, 0.0]) > 0.4


def test_soft_unreachable_goals_with_lbfgsb(full_body: Human) -> None:
    goals = (
        PositionGoal(frame="right_grip", target=[1.5, -0.3, 0.3], weight=1.0),
        PositionGoal(frame="left_grip", target=[1.5, 0.3, 0.3], weight=1.0),
    )
    task = Task(human=full_body, goals=goals, method="lbfgsb")
    result = solve(task)  # the task's own method
    assert result.method == "lbfgsb"
    assert not result.reached and result.limits_held()
    assert all(e > 0.3 for e in result.goal_errors)
    with pytest.raises(InvalidInput, match="lbfgsb"):
        solve(Task(human=full_body, goals=(goals[0].replace(hard=True),)), method="lbfgsb")


def test_warm_start_keeps_the_solution(full_body: Human) -> None:
    task = Task.from_toml(catalogue_tasks()["reach_right_hand"])
    first = solve(task, method="slsqp")
    again = solve(task, q0=first.q, method="slsqp")
    assert again.reached
    assert again.iterations <= first.iterations
    assert again.cost == pytest.approx(first.cost, abs=1e-6)


def test_linear_equality_holds_at_the_solution(full_body: Human) -> None:
    con = LinearConstraint({"middle_lumbar_Z": 1.0, "middle_thoracic_Z": -1.0}, 0.0)
    goal = PositionGoal(frame="right_grip", target=[0.55, -0.2, -0.1], hard=True)
    task = Task(human=full_body, goals=(goal,), costs=(DiscomfortCost(),), constraints=(con,))
    result = solve(task, method="slsqp")
    i, j = (
        full_body.joint_index("middle_lumbar_Z"),
        full_body.joint_index("middle_thoracic_Z"),
    )
    assert result.q[i] == pytest.approx(result.q[j], abs=1e-8)
    assert result.reached


def test_bad_solve_arguments(full_body: Human) -> None:
    task = Task.from_toml(catalogue_tasks()["reach_right_hand"])
    with pytest.raises(InvalidInput, match="method"):
        solve(task, method="newton")
    with pytest.raises(InvalidInput, match="q0"):
        solve(task, q0=[0.0] * 3, method="slsqp")
    with pytest.raises(InvalidInput, match="options"):
        solve(task, max_iter=3, method="slsqp")


@settings(max_examples=12, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=13, max_size=13))
def test_property_reachable_targets_are_reached_within_limits(fractions: list[float]) -> None:
    from posture import load_human

    human = load_human("full_body")
    chain = np.array(human.chain("right_grip"))
    q = human.neutral.copy()
    q[chain] = human.lower[chain] + np.array(fractions) * (human.upper[chain] - human.lower[chain])
    target = human.frame_position(q, "right_grip")
    goal = PositionGoal(frame="right_grip", target=target, hard=True)
    result = solve(Task(human=human, goals=(goal,), costs=(DiscomfortCost(),)), method="slsqp")
    assert result.limits_held(tol=0.0)
    assert result.reached, (target, result.goal_errors, result.status)


def test_zhao_badler_bar_out_of_reach_is_a_symmetric_compromise() -> None:
    task = Task.from_toml("zb1989_fig5")
    result = solve(task, method="slsqp")
    assert not result.reached and result.status == "converged"
    right, left = result.goal_errors
    assert right == pytest.approx(left, rel=1e-3)
    # Moving from the compromise towards the bar along either hand's gradient cannot help:
    # the potential sum is stationary (projected gradient ~ 0 on the free joints).
    _, grad = task.objective(result.q)
    free = [
        i
        for i in task.active
        if task.human.lower[i] + 1e-6 < result.q[i] < task.human.upper[i] - 1e-6
    ]
    assert np.abs(grad[free]).max() < 1e-4
