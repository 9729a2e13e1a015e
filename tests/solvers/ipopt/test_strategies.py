"""Mi et al.'s four strategies on IPOPT (posture.solvers.ipopt.strategies)."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from posture import (
    LinearConstraint,
    OrientationGoal,
    PlaneGoal,
    PositionGoal,
    Task,
    solve,
)
from posture.costs import (
    DiscomfortCost,
    EffortCost,
    TorqueCost,
)
from posture.exceptions import InvalidInput, SolverNotAvailable
from posture.humans import Human

ca = pytest.importorskip("casadi", reason="method 'ipopt' is an optional extra (posture[ipopt])")

from posture.solvers.ipopt import (  # noqa: E402
    STRATEGIES,
    WEIGHTED_TOLERANCE,
    solve_ipopt,
)
from posture.solvers.ipopt.compilation import compiler_available  # noqa: E402
from tests.solvers.ipopt.common import (  # noqa: E402
    CATALOGUE,
    GRIP,
    _assert_clear,
    _reach,
)


@pytest.mark.parametrize("strategy", sorted(STRATEGIES))
def test_each_strategy_reaches_reachable_targets(strategy: str, full_body, targets) -> None:
    for target in targets[: 1 if strategy == "nested" else 3]:
        task = _reach(full_body, target)
        result = solve_ipopt(task, task.initial, strategy=strategy)
        assert result.method == "ipopt" and result.info["strategy"] == strategy
        assert result.limits_held(tol=0.0)
        fixed = np.setdiff1d(np.arange(full_body.nq), task.active)
        np.testing.assert_array_equal(result.q[fixed], task.initial[fixed])
        error = result.goal_errors[0]
        if strategy == "weighted":
            assert error <= WEIGHTED_TOLERANCE
        else:
            # nested: y*(z) reaches the target exactly, not the best point of the
            # tolerance ball (see test_nested): feasible, stalled.
            expected = "stalled" if strategy == "nested" else "converged"
            assert result.reached and result.status == expected, result.info
            assert error <= 1e-4 + 1e-9
        # A local optimum: no worse than SLSQP's from the same start, up to the reach slack.
        reference = solve(task, method="slsqp")
        assert result.objective <= reference.objective * (1 + 2e-3) + 1e-9


def test_ipopt_and_projection_agree_on_the_ten_mi_targets() -> None:
    for point in range(1, 11):
        task = Task.from_toml(f"mi2004_point{point:02d}")
        projection = solve(task, method="projection")
        # From the same start (no initial guess) both land on the same optimum: a check
        # that the two formulations minimise the same function.
        plain = solve_ipopt(task, task.initial, initial_guess=False)
        assert plain.reached and projection.reached
        assert plain.objective == pytest.approx(projection.objective, rel=1e-4), point
        # With the initial guess IPOPT may land on another optimum, never a worse one.
        guessed = solve_ipopt(task, task.initial)
        assert guessed.reached
        assert guessed.objective <= projection.objective * (1 + 1e-4), point


@pytest.mark.parametrize("name", sorted(CATALOGUE))
def test_catalogue_tasks(name: str) -> None:
    task = Task.from_toml(CATALOGUE[name])
    result = solve_ipopt(task, task.initial)
    assert result.status == "converged" and result.hard_goals_reached(), result.info
    assert result.limits_held(tol=0.0)
    reference = solve(task, method="projection")
    if task.clearance is None:
        assert result.objective <= reference.objective * (1 + 1e-4) + 1e-9
        return
    _assert_clear(task, result)
    assert set(result.info["clearance_multipliers"]) == set(task.clearance.labels)
    # The same basin as the projection method on these four: the same optimum up to the
    # projection method's own stopping tolerance (it stops 0.01-0.05 % above IPOPT).
    assert reference.reached and reference.info["clear"]
    assert result.objective == pytest.approx(reference.objective, rel=1e-3)


def test_hard_orientation_and_linear_constraints(full_body: Human) -> None:
    rot = full_body.frame_rotation(full_body.neutral, GRIP)
    goals = (
        PositionGoal(frame=GRIP, target=[0.35, -0.25, 0.15], hard=True),
        OrientationGoal(frame=GRIP, target=rot, weight_y=0.0, hard=True, tolerance=0.02),
    )
    coupling = LinearConstraint({"middle_lumbar_Z": 1.0, "middle_thoracic_Z": -1.0}, 0.0)
    limit = LinearConstraint({"right_shoulder_Z": 1.0}, 1.2, equality=False)
    task = Task(
        human=full_body,
        goals=goals,
        costs=(DiscomfortCost(),),
        constraints=(coupling, limit),
    )
    for strategy in ("constrained", "feasibility_first"):
        result = solve_ipopt(task, task.initial, strategy=strategy)
        assert result.reached and result.status == "converged"
        i, j = full_body.joint_index("middle_lumbar_Z"), full_body.joint_index("middle_thoracic_Z")
        assert result.q[i] == pytest.approx(result.q[j], abs=1e-8)
        assert result.q[full_body.joint_index("right_shoulder_Z")] <= 1.2 + 1e-8


def test_unreachable_target_gives_the_best_compromise(full_body: Human) -> None:
    task = _reach(full_body, np.array([2.0, -0.2, 0.3]))
    result = solve_ipopt(task, task.initial, starts=1)
    assert not result.reached and result.status == "infeasible"
    assert result.limits_held()
    assert result.goal_errors[0] < 1.5


@pytest.mark.parametrize("strategy", ["constrained", "weighted"])
def test_warm_start_from_a_neighbouring_solution(strategy: str, full_body, targets) -> None:
    first = _reach(full_body, targets[0])
    near = _reach(full_body, targets[0] + np.array([0.004, -0.003, 0.002]))
    previous = solve_ipopt(first, first.initial, strategy=strategy)
    # From the same joints, without the previous multipliers (and without the predictor's
    # start, which a warm start skips too).
    cold = solve_ipopt(near, previous.q, strategy=strategy, initial_guess=False)
    warm = solve_ipopt(near, previous.q, strategy=strategy, warm_start=previous)
    assert warm.info["warm_started"]
    # weighted: from these joints, IPOPT's own central-path start (_FREE_OPTIONS) already
    # takes as few iterations as the previous multipliers do.
    assert warm.iterations < cold.iterations or (
        strategy == "weighted" and warm.iterations <= cold.iterations <= 4
    )
    assert warm.objective == pytest.approx(cold.objective, rel=1e-7)
    assert warm.goal_errors[0] <= (1e-4 if strategy == "constrained" else WEIGHTED_TOLERANCE)
    # A result of another structure is ignored (cold start), not an error.
    other = Task(human=full_body, goals=near.goals, costs=(EffortCost(),))
    assert solve_ipopt(other, previous.q, warm_start=previous).reached
    with pytest.raises(InvalidInput, match="warm_start"):
        solve_ipopt(near, previous.q, warm_start={"x": [0.0]})


@pytest.mark.skipif(compiler_available() is None, reason="no C compiler (gcc, cc, clang) found")
def test_compiled_nlp_gives_the_same_posture(tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("POSTURE_CACHE_DIR", str(tmp_path))
    task = Task.from_toml("mi2004_point04")
    plain = solve_ipopt(task, task.initial)
    compiled = solve_ipopt(task, task.initial, compile=True)
    assert compiled.info["compiled"] and list(tmp_path.rglob("*.so"))
    np.testing.assert_allclose(compiled.q, plain.q, atol=1e-8)
    assert compiled.objective == pytest.approx(plain.objective, rel=1e-10)


def test_missing_casadi_is_a_clear_error(full_body, monkeypatch: pytest.MonkeyPatch) -> None:
    # A structure no other test builds, so that the NLP is not cached.
    task = Task(
        human=full_body,
        goals=(PlaneGoal(frame="left_grip", point=[0.3, 0.2, 0.1], normal=[0, 0, 1], hard=True),),
        costs=(EffortCost(),),
    )
    monkeypatch.setitem(sys.modules, "casadi", None)
    with pytest.raises(SolverNotAvailable, match=r"posture\[ipopt\]"):
        solve_ipopt(task, task.initial)


def test_predicted_start_for_fused_tasks(full_body, targets) -> None:
    """Position goals with quadratic costs start from the compiled SQP predictor."""
    from posture.solvers.ipopt.strategies import predicted_start

    task = _reach(full_body, targets[0])
    x0 = task.initial[task.active]
    start = predicted_start(task, task.initial, x0)
    assert start is not None and start.shape == x0.shape
    q = task.initial.copy()
    q[task.active] = start
    assert np.linalg.norm(full_body.frame_position(q, "right_grip") - targets[0]) <= 1e-3
    plain = solve_ipopt(task, task.initial, initial_guess=False)
    predicted = solve_ipopt(task, task.initial)
    assert predicted.reached and predicted.iterations < plain.iterations
    assert predicted.objective == pytest.approx(plain.objective, rel=1e-6)
    # A task outside the fused form has no predicted start.
    torque = task.replace(costs=(DiscomfortCost(), TorqueCost(weight=0.0)))
    assert predicted_start(torque, torque.initial, x0) is None
