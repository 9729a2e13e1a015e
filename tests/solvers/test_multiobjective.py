"""Multi-objective tools on IPOPT (posture.solvers.multiobjective)."""

from __future__ import annotations

import numpy as np
import pytest

from posture import (
    PositionGoal,
    Task,
)
from posture.costs import (
    DiscomfortCost,
    EffortCost,
    TorqueCost,
)
from posture.exceptions import InvalidInput
from posture.humans import Human

ca = pytest.importorskip("casadi", reason="method 'ipopt' is an optional extra (posture[ipopt])")

from posture.solvers import multiobjective as mo  # noqa: E402

GRIP = "right_grip"


@pytest.fixture(scope="module")
def load_task(full_body: Human) -> Task:
    torque = TorqueCost(loads=[{"frame": GRIP, "mass": 5.0}], normalize=True)
    return Task(
        human=full_body,
        goals=(PositionGoal(frame=GRIP, target=[0.4, -0.25, 0.15], hard=True),),
        costs=(DiscomfortCost(), torque),
    )


def test_payoff_table_gives_utopia_and_nadir(load_task: Task) -> None:
    table = mo.payoff_table(load_task, ["discomfort", "torque"])
    np.testing.assert_allclose(table.utopia, np.diag(table.table))
    assert np.all(table.nadir >= table.utopia)
    # Each minimiser is at least as good on its objective as the other's.
    assert table.table[0, 0] <= table.table[1, 0] and table.table[1, 1] <= table.table[0, 1]
    np.testing.assert_allclose(table.normalise(table.utopia), 0.0, atol=1e-12)


@pytest.fixture(scope="module")
def effort_task(full_body: Human) -> Task:
    # Effort from a bent-arm initial posture pulls away from neutral: a smooth trade-off.
    initial = full_body.posture({"right_shoulder_Z": 0.8, "right_elbow_Z": 1.0})
    return Task(
        human=full_body,
        goals=(PositionGoal(frame=GRIP, target=[0.4, -0.25, 0.15], hard=True),),
        costs=(DiscomfortCost(), EffortCost()),
        initial=initial,
    )


@pytest.mark.parametrize("method", ["weighted_sum", "epsilon"])
def test_pareto_front_is_monotone(effort_task: Task, method: str) -> None:
    front = mo.pareto_front(effort_task, ["discomfort", "effort"], points=7, method=method)
    assert front.values.shape == (7, 2) and front.reached.all()
    order = np.argsort(front.values[:, 0])
    f1, f2 = front.values[order, 0], front.values[order, 1]
    # Along a Pareto front, more of one objective buys less of the other.
    assert np.all(np.diff(f1) >= -1e-6) and np.all(np.diff(f2) <= 1e-6 * max(1.0, f2.max()))
    assert f2[0] > f2[-1] and f1[-1] > f1[0]
    assert front.nondominated().all()
    assert set(front.to_dict()) >= {"names", "values", "postures", "nondominated"}


def test_three_objective_front_and_plots(load_task: Task) -> None:
    import matplotlib

    matplotlib.use("Agg")
    task = load_task.replace(costs=(*load_task.costs, EffortCost()))
    front = mo.pareto_front(task, ["discomfort", "torque", "effort"], points=3)
    assert front.values.shape == (6, 3)  # the triangular lattice with 3 points per edge
    ax = front.plot()
    assert ax.get_zlabel() == "effort"
    ax2 = mo.pareto_front(load_task, ["discomfort", "torque"], points=3).plot(normalised=True)
    assert ax2.get_xlabel() == "discomfort"


def test_weighted_sum_and_lexicographic(load_task: Task) -> None:
    table = mo.payoff_table(load_task, ["discomfort", "torque"])
    only = mo.weighted_sum(load_task, {"discomfort": 1.0, "torque": 0.0}, normalisation=table)
    assert only.info["objectives"]["discomfort"] == pytest.approx(table.utopia[0], rel=1e-4)
    lex = mo.lexicographic(load_task, ["discomfort", "torque"], slack=0.05)
    assert lex.reached
    assert lex.info["objectives"]["discomfort"] <= lex.info["stages"]["discomfort"] * 1.05 + 1e-6
    assert lex.info["objectives"]["torque"] <= only.info["objectives"]["torque"] + 1e-9
    with pytest.raises(InvalidInput, match="not an objective"):
        mo.weighted_sum(load_task, {"comfort": 1.0})


def test_distance_as_an_objective_trades_reach_for_cost(load_task: Task) -> None:
    near = mo.weighted_sum(load_task, {"discomfort": 1e-3, "distance": 1.0}, normalisation=None)
    far = mo.weighted_sum(load_task, {"discomfort": 1.0, "distance": 1e-3}, normalisation=None)
    assert near.info["objectives"]["distance"] < far.info["objectives"]["distance"]
    assert near.info["objectives"]["discomfort"] > far.info["objectives"]["discomfort"]
