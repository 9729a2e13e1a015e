"""FIRAS potential (eqs. 17-18), the obstacle cost term and the clearance constraint."""

from __future__ import annotations

import math

import numpy as np
import pytest

import posture
from posture.exceptions import InvalidInput, PostureError
from posture.obstacles import (
    Box,
    ClearanceConstraint,
    HalfSpace,
    LinearMotionPose,
    LinkSet,
    Obstacle,
    ObstaclePotential,
    Sphere,
    firas,
    human_links,
    obstacle_terms,
)
from posture.obstacles.potentials import firas_curvature
from tests.utils import finite_difference

ARM = (
    "right_shoulder_Z",
    "right_shoulder_X",
    "right_shoulder_Y",
    "right_elbow_Z",
    "right_elbow_Y",
    "right_wrist_Z",
    "right_wrist_X",
)


def test_firas_is_eq_17_and_its_slope_eq_18():
    eta, rho_0 = 2e-3, 0.1
    assert firas(0.1, rho_0, eta) == (0.0, 0.0)
    assert firas(0.5, rho_0, eta) == (0.0, 0.0)
    for rho in (0.01, 0.05, 0.09):
        value, slope = firas(rho, rho_0, eta)
        assert value == pytest.approx(0.5 * eta * (1 / rho - 1 / rho_0) ** 2)
        # Eq. 18: the force magnitude eta (1/rho - 1/rho_0) / rho^2 is -dU/drho.
        assert -slope == pytest.approx(eta * (1 / rho - 1 / rho_0) / rho**2)
        h = 1e-7
        fd = (firas(rho + h, rho_0, eta)[0] - firas(rho - h, rho_0, eta)[0]) / (2 * h)
        assert slope == pytest.approx(fd, rel=1e-6)
    values = [firas(rho, rho_0, eta)[0] for rho in np.linspace(0.099, 0.001, 50)]
    assert all(b > a for a, b in zip(values, values[1:], strict=False))
    assert firas(0.0, rho_0, eta)[0] == math.inf
    # The continuation below rho_min is finite, C1 at rho_min and keeps repelling.
    rho_min = 0.01
    at = firas(rho_min, rho_0, eta)
    below = firas(rho_min - 1e-9, rho_0, eta, rho_min)
    assert below[0] == pytest.approx(at[0], rel=1e-6)
    assert below[1] == pytest.approx(at[1], rel=1e-6)
    inside = firas(-0.02, rho_0, eta, rho_min)
    assert math.isfinite(inside[0]) and inside[0] > at[0] and inside[1] < at[1] < 0.0


@pytest.fixture(scope="module")
def reach(full_body):
    """An arm posture with the hand forward and the places of its elbow and hand."""
    q = full_body.posture({"right_shoulder_Z": 1.0, "right_elbow_Z": 0.8})
    return q, full_body.frame_position(q, "right_elbow"), full_body.frame_position(q, "right_grip")


def _ball(centre, **fields):
    return Obstacle(primitives=(Sphere(radius=0.05, pose=centre),), name="ball", **fields)


def test_potential_is_zero_beyond_rho_0_and_grows_toward_the_surface(full_body, reach):
    q, elbow, _ = reach
    kin = full_body.kinematics(q)
    link_set = LinkSet(full_body, human_links(full_body))
    direction = np.array([0.0, -1.0, 0.0])
    values = []
    for gap in (0.30, 0.15, 0.10, 0.06, 0.03, 0.01):
        ball = _ball(elbow + direction * (0.05 + 0.047 + gap), rho_0=0.1)
        term = ObstaclePotential(obstacles=[ball]).bind(full_body, q)
        clearance = link_set.clearance(kin, ball)
        value = term.value(kin)
        if clearance >= 0.1:
            assert value == 0.0
            assert not np.any(term.gradient(kin))
        else:
            assert value > 0.0
        values.append(value)
    assert values[0] == values[1] == 0.0
    assert all(b > a for a, b in zip(values[2:], values[3:], strict=False))


def test_potential_gradient_matches_finite_differences(full_body, reach):
    q, elbow, grip = reach
    ball = _ball(elbow + [0.02, -0.12, 0.0], rho_0=0.12, margin=0.01, eta=2e-3)
    board = Obstacle(
        primitives=(Box(half_extents=[0.1, 0.1, 0.01], pose=grip + [0.0, 0.0, -0.09]),),
        name="board",
        rho_0=0.1,
    )
    term = ObstaclePotential(obstacles=[ball, board]).bind(full_body, q)
    kin = full_body.kinematics(q)
    assert term.value(kin) > 0.0
    assert len({d.obstacle for d in term.distances(kin) if d.distance < 0.12}) == 2
    fd = finite_difference(lambda x: term.value(full_body.kinematics(x)), q, h=1e-7)
    assert term.gradient(kin) == pytest.approx(fd, rel=1e-5, abs=1e-8)
    value, gradient = term.value_and_gradient(kin)  # the one-pass form solvers call
    assert value == term.value(kin) and np.array_equal(gradient, term.gradient(kin))


def test_only_protected_links_feel_the_potential(full_body, reach):
    q, elbow, _ = reach
    centre = elbow + [0.0, -0.14, 0.0]
    both = ObstaclePotential(obstacles=[_ball(centre, rho_0=0.12)]).bind(full_body, q)
    hand_only = ObstaclePotential(
        obstacles=[_ball(centre, rho_0=0.12, links=("right_hand",))]
    ).bind(full_body, q)
    kin = full_body.kinematics(q)
    assert both.value(kin) > 0.0
    assert hand_only.value(kin) == 0.0  # the hand is far from the ball at the elbow
    assert {d.link for d in hand_only.distances(kin)} == {"right_hand"}


def test_compound_obstacles_superpose(full_body, reach):
    """Eq. 23: an obstacle of two primitives gives the sum of their potentials."""
    q, elbow, _ = reach
    parts = (
        Sphere(radius=0.03, pose=elbow + [0.0, -0.11, 0.0]),
        Box(half_extents=[0.03, 0.03, 0.03], pose=elbow + [0.0, 0.0, -0.13]),
    )
    kin = full_body.kinematics(q)
    compound = ObstaclePotential(obstacles=[Obstacle(primitives=parts)]).bind(full_body, q)
    single = [
        ObstaclePotential(obstacles=[Obstacle(primitives=(p,))]).bind(full_body, q) for p in parts
    ]
    assert all(s.value(kin) > 0.0 for s in single)
    assert compound.value(kin) == pytest.approx(sum(s.value(kin) for s in single))
    assert compound.gradient(kin) == pytest.approx(sum(s.gradient(kin) for s in single))


def test_moving_obstacle_changes_with_time(full_body, reach):
    q, elbow, _ = reach
    ball = Obstacle(
        primitives=(Sphere(radius=0.05),),
        pose=LinearMotionPose(position=elbow + [0.0, -0.5, 0.0], velocity=[0.0, 0.2, 0.0]),
        rho_0=0.1,
    )
    term = ObstaclePotential(obstacles=[ball]).bind(full_body, q)
    kin = full_body.kinematics(q)
    assert term.value(kin) == 0.0
    later = term.at_time(1.8)  # 0.14 m from the elbow: inside rho_0
    assert later.time == 1.8 and later.value(kin) > 0.0


def test_clearance_constraint_form(full_body, reach):
    q, elbow, _ = reach
    ball = _ball(elbow + [0.0, -0.12, 0.0], margin=0.03, hard=True, tolerance=1e-3)
    constraint = ClearanceConstraint([ball]).bind(full_body)
    kin = full_body.kinematics(q)
    g, jac = constraint.constraints(kin)
    names = human_links(full_body)
    assert g.shape == (len(names),) and jac.shape == (len(names), full_body.nq)
    assert constraint.labels[0] == "ball[0]:pelvis"
    d = constraint.distances(kin)
    assert g == pytest.approx((0.03 - d) / 1e-3)
    upper = constraint.labels.index("ball[0]:right_upper_arm")
    assert d[upper] < 0.03 and g[upper] > 0.0  # 2.3 cm from the ball: inside the margin
    assert not constraint.satisfied(kin)
    fd = finite_difference(lambda x: constraint.constraints(full_body.kinematics(x))[0], q)
    # In metres per radian (the rows are scaled by 1 / tolerance).
    assert 1e-3 * jac == pytest.approx(1e-3 * fd, abs=1e-6)
    far = ClearanceConstraint([_ball(elbow + [0.0, -0.5, 0.0], margin=0.03)]).bind(full_body)
    assert far.satisfied(kin) and np.all(far.constraints(kin)[0] < 0.0)


def test_obstacle_terms_split_soft_and_hard(full_body):
    soft, hard = _ball([1.0, 0.0, 0.0]), _ball([1.0, 0.0, 0.0], hard=True)
    potential, constraint = obstacle_terms([soft, hard])
    assert potential is not None and potential.obstacles == (soft,)
    assert constraint is not None and constraint.obstacles == (hard,)
    assert obstacle_terms([soft])[1] is None and obstacle_terms([hard])[0] is None
    assert potential.kind == "obstacle"


@pytest.mark.parametrize("method", ["slsqp", "projection", "lbfgsb"])
def test_obstacle_cost_in_a_posture_solve(full_body, method):
    """The cost term works in every solver: the elbow moves out of the ball."""
    hard = method != "lbfgsb"  # L-BFGS-B takes soft goals only
    goal = posture.PositionGoal(
        frame="right_grip", target=[0.45, -0.25, 0.35], hard=hard, weight=1.0 if hard else 100.0
    )
    task = posture.Task(
        human=full_body,
        goals=[goal],
        costs=[posture.costs.DiscomfortCost()],
        active_joints=ARM,
        method=method,
    )
    free = posture.solve(task)
    elbow = full_body.frame_position(free.q, "right_elbow")
    ball = _ball(elbow, rho_0=0.1, links=("right_upper_arm", "right_forearm"))
    link_set = LinkSet(full_body, human_links(full_body, ["right_upper_arm", "right_forearm"]))
    assert link_set.clearance(full_body.kinematics(free.q), ball) < 0.0
    avoiding = posture.solve(
        task.replace(costs=(posture.costs.DiscomfortCost(), ObstaclePotential(obstacles=[ball])))
    )
    assert avoiding.reached or not hard
    assert avoiding.goal_errors[0] < (1e-3 if hard else 0.05)
    assert link_set.clearance(full_body.kinematics(avoiding.q), ball) > 0.0
    assert "obstacle" in avoiding.terms


def test_errors(full_body):
    with pytest.raises(InvalidInput, match="obstacles.0: expected an Obstacle"):
        ObstaclePotential(obstacles=["ball"])
    with pytest.raises(InvalidInput, match="rho_min: must be < rho_0"):
        ObstaclePotential(obstacles=[_ball([0, 0, 0], rho_0=0.01)], rho_min=0.02)
    unbound = ObstaclePotential(obstacles=[_ball([0, 0, 0])])
    with pytest.raises(PostureError, match="not bound"):
        unbound.value(full_body.kinematics(full_body.neutral))
    with pytest.raises(InvalidInput, match=r"obstacles.0 \('ball'\).links: unknown link 'wing'"):
        ObstaclePotential(obstacles=[_ball([0, 0, 0], links=("wing",))]).bind(full_body)
    with pytest.raises(InvalidInput, match="margin: must be >= 0"):
        _ball([0, 0, 0], margin=-0.1)


def test_firas_curvature_is_the_slope_of_the_slope():
    eta, rho_0, rho_min = 2e-3, 0.1, 0.01
    for rho in (0.005, 0.02, 0.05, 0.09):
        h = 1e-7
        fd = (firas(rho + h, rho_0, eta, rho_min)[1] - firas(rho - h, rho_0, eta, rho_min)[1]) / (
            2 * h
        )
        assert firas_curvature(rho, rho_0, eta, rho_min) == pytest.approx(fd, rel=1e-5)
    assert firas_curvature(0.2, rho_0, eta) == 0.0
    assert firas_curvature(-0.01, rho_0, eta) == math.inf


def test_potential_hessian_matches_finite_differences_at_a_floor(full_body, reach):
    """Below a half-space the link's closest point is an end point and the held-point
    Hessian is exact: U'' grad d grad d^T + U' d2 d."""
    q, _, grip = reach
    floor = Obstacle(
        primitives=(HalfSpace(pose=grip + [0.0, 0.0, -0.09]),),
        name="floor",
        rho_0=0.1,
        eta=2e-3,
        links=("right_hand", "right_forearm"),
    )
    term = ObstaclePotential(obstacles=[floor]).bind(full_body, q)
    kin = full_body.kinematics(q)
    assert term.value(kin) > 0.0
    fd = finite_difference(lambda x: term.gradient(full_body.kinematics(x)), q, h=1e-6)
    np.testing.assert_allclose(term.hessian(kin), fd, atol=1e-5 * np.abs(fd).max())


def test_clearance_rows_for_solvers(full_body, reach):
    q, elbow, _ = reach
    ball = _ball(elbow + [0.0, -0.12, 0.0], margin=0.03, hard=True, tolerance=1e-3)
    constraint = ClearanceConstraint([ball]).bind(full_body)
    kin = full_body.kinematics(q)
    g, jac = constraint.constraints(kin)
    columns = np.array(sorted(full_body.chain("right_grip")))
    state = constraint.evaluate(kin, ends=True, columns=columns)
    count = constraint.count
    assert state.g.shape == (3 * count,) and state.jacobian.shape == (3 * count, columns.size)
    np.testing.assert_allclose(state.g[:count], g, atol=1e-12)
    np.testing.assert_allclose(state.jacobian[:count], jac[:, columns], atol=1e-12)
    # The end points are never closer than their link: their rows are implied.
    assert np.all(state.g[count:] <= np.tile(g, 2) + 1e-12)
    np.testing.assert_allclose(constraint.tolerances, 1e-3)
    # The rows' curvature: minus the distances' curvature over the tolerance.
    weights = np.linspace(0.5, 1.5, count)
    np.testing.assert_allclose(
        constraint.curvature(state, weights),
        -state.pairs.curvature(weights / 1e-3),
        atol=1e-9,
    )
