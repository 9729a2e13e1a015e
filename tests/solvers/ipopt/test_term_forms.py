"""The CasADi forms of the goal and cost terms agree with their NumPy classes."""

from __future__ import annotations

import numpy as np
import pytest

from posture import (
    DirectionGoal,
    LineGoal,
    OrientationGoal,
    PlaneGoal,
    PoseGoal,
    PositionGoal,
    RegionGoal,
)
from posture.costs import (
    DexterityCost,
    DiscomfortCost,
    EffortCost,
    JointLimitBarrier,
    PotentialEnergyCost,
    TorqueCost,
)
from posture.exceptions import SolverError
from posture.humans import Human

ca = pytest.importorskip("casadi", reason="method 'ipopt' is an optional extra (posture[ipopt])")

from posture.humans.symbolic import SymbolicKinematics  # noqa: E402
from posture.terms import symbolic as terms  # noqa: E402
from tests.conftest import random_postures  # noqa: E402
from tests.solvers.ipopt.common import (  # noqa: E402
    GRIP,
    _near_limits,
    _rotation,
)

GOALS = [
    PositionGoal(frame=GRIP, target=[0.3, -0.2, 0.2]),
    OrientationGoal(frame=GRIP, target=_rotation(1)),
    OrientationGoal(frame=GRIP, target=_rotation(2), weight_y=0.0, tolerance=0.01),
    PoseGoal(frame="left_grip", target=[0.3, 0.2, 0.1], rotation=_rotation(3), position_weight=0.3),
    DirectionGoal(frame="gaze", target=[1.0, 0.2, 0.3], axis=[1.0, 0.1, 0.0]),
    LineGoal(frame="left_grip", point=[0.0, 0.17, 0.1], direction=[1.0, 0.2, 0.0]),
    PlaneGoal(frame="left_grip", point=[0.0, 0.17, 0.1], normal=[0.0, 0.3, 1.0]),
    RegionGoal(frame=GRIP, shape="box", center=[0.1, -0.2, 0.0], half_extents=[0.05, 0.1, 0.02]),
    RegionGoal(frame=GRIP, shape="sphere", center=[0.1, -0.2, 0.0], radius=0.05),
]


COSTS = [
    DiscomfortCost(),
    DiscomfortCost(exponent=1.5, weights={"right_elbow_Z": [2.0, 5.0]}),
    EffortCost(weights={"right_shoulder_Z": 3.0}),
    PotentialEnergyCost(),
    TorqueCost(loads=[{"frame": GRIP, "mass": 3.0, "moment": [0.1, 0.2, 0.3]}]),
    TorqueCost(loads=[{"frame": "left_grip", "force": [1.0, 2.0, -30.0]}], exponent=1.0),
    DexterityCost(frame=GRIP),
    DexterityCost(frame=GRIP, form="inverse"),
    JointLimitBarrier(rho_0=0.5),
    JointLimitBarrier(rho_0=0.5, rho_min=0.0),
]


@pytest.mark.parametrize("goal", GOALS, ids=lambda g: f"{g.kind}")
def test_goal_residual_jacobian_and_constraints_match_numpy(
    goal, kin: SymbolicKinematics, full_body: Human
) -> None:
    r = terms.goal_residual(goal, kin)
    g = terms.goal_constraints(goal, kin)
    fun = kin.function("goal", [r, ca.jacobian(r, kin.q), g, ca.jacobian(g, kin.q)])
    for q in random_postures(full_body, 3, seed=11):
        k = full_body.kinematics(q)
        res, jac, cons, cons_jac = (np.array(v, dtype=float) for v in fun(q))
        np.testing.assert_allclose(res.ravel(), goal.residual(k), atol=1e-12)
        np.testing.assert_allclose(jac, goal.jacobian(k), atol=1e-11)
        expected, expected_jac = goal.constraints(k)
        scale = max(1.0, float(np.abs(expected).max()))
        np.testing.assert_allclose(cons.ravel(), expected, atol=1e-12 * scale, rtol=1e-12)
        np.testing.assert_allclose(cons_jac, expected_jac, atol=1e-10 * scale, rtol=1e-10)


@pytest.mark.parametrize("term", COSTS, ids=lambda t: t.kind)
def test_cost_value_and_gradient_match_numpy(term, kin: SymbolicKinematics, full_body) -> None:
    bound = term.bind(full_body, full_body.neutral)
    v = terms.cost_value(bound, kin)
    fun = kin.function("cost", [v, ca.gradient(v, kin.q)])
    values = []
    for q in random_postures(full_body, 3, seed=12) + _near_limits(full_body, 3):
        k = full_body.kinematics(q)
        value, grad = (np.array(out, dtype=float) for out in fun(q))
        expected = bound.value(k)
        values.append(expected)
        assert value.item() == pytest.approx(expected, rel=1e-11, abs=1e-11)
        g = bound.gradient(k)
        np.testing.assert_allclose(grad.ravel(), g, rtol=1e-9, atol=1e-9 * max(1.0, abs(g).max()))
    assert np.ptp(values) > 0.0  # the postures exercise the term


def test_iowa15_goal_and_costs_match_numpy(iowa15: Human) -> None:
    kin = SymbolicKinematics.from_human(iowa15)
    goal = PositionGoal(frame="right_fingertip", target=[0.4, -0.5, 0.3], hard=True)
    costs = [
        DiscomfortCost().bind(iowa15, iowa15.neutral),  # the paper's one-sided weights
        TorqueCost(loads=[{"frame": "right_grip", "mass": 2.0}]).bind(iowa15, iowa15.neutral),
        PotentialEnergyCost().bind(iowa15, iowa15.neutral),
    ]
    r = terms.goal_residual(goal, kin)
    values = [terms.cost_value(c, kin) for c in costs]
    outputs = [r, ca.jacobian(r, kin.q)] + values + [ca.gradient(v, kin.q) for v in values]
    fun = kin.function("iowa", outputs)
    for q in random_postures(iowa15, 4, seed=13):
        k = iowa15.kinematics(q)
        out = [np.array(v, dtype=float) for v in fun(q)]
        np.testing.assert_allclose(out[0].ravel(), goal.residual(k), atol=1e-12)
        np.testing.assert_allclose(out[1], goal.jacobian(k), atol=1e-11)
        for i, c in enumerate(costs):
            assert out[2 + i].item() == pytest.approx(c.value(k), rel=1e-11, abs=1e-11)
            g = c.gradient(k)
            np.testing.assert_allclose(out[5 + i].ravel(), g, rtol=1e-9, atol=1e-9)


def test_unbound_cost_is_refused(kin: SymbolicKinematics) -> None:
    with pytest.raises(SolverError, match="bind"):
        terms.cost_value(DiscomfortCost(), kin)
