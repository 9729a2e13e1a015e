"""IPOPT on CasADi (method "ipopt"): symbolic goals and costs, the four Mi et al. strategies,
and the multi-objective tools."""

from __future__ import annotations

import dataclasses
import json
import sys

import numpy as np
import pytest

from posture import (
    DirectionGoal,
    LinearConstraint,
    LineGoal,
    OrientationGoal,
    PlaneGoal,
    PoseGoal,
    PositionGoal,
    RegionGoal,
    Task,
    solve,
)
from posture.costs import (
    DexterityCost,
    DiscomfortCost,
    EffortCost,
    JointLimitBarrier,
    PotentialEnergyCost,
    TorqueCost,
)
from posture.exceptions import InvalidInput, SolverError, SolverNotAvailable
from posture.humans import Human, load_human
from posture.obstacles import (
    Box,
    ClearanceConstraint,
    Cone,
    Cylinder,
    HalfSpace,
    LinearMotionPose,
    NEllipsoid,
    Obstacle,
    ObstaclePotential,
    Point,
    Sphere,
)
from posture.task import catalogue_tasks

ca = pytest.importorskip("casadi", reason="method 'ipopt' is an optional extra (posture[ipopt])")

from posture import casadi_terms as terms  # noqa: E402
from posture.casadi_model import SymbolicKinematics, compiler_available  # noqa: E402
from posture.solvers import multiobjective as mo  # noqa: E402
from posture.solvers.ipopt import (  # noqa: E402
    STRATEGIES,
    WEIGHTED_TOLERANCE,
    solve_ipopt,
    task_nlp,
)
from tests.conftest import random_postures  # noqa: E402

GRIP = "right_grip"


def _rotation(seed: int) -> np.ndarray:
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def _reachable(human: Human, count: int, seed: int) -> list[np.ndarray]:
    """Grip positions of random postures of the grip's chain, in front of the body."""
    rng = np.random.default_rng(seed)
    chain = np.array(human.chain(GRIP))
    out = []
    while len(out) < count:
        q = human.neutral.copy()
        lo, hi = human.lower[chain], human.upper[chain]
        q[chain] = lo + (0.15 + 0.7 * rng.random(chain.size)) * (hi - lo)
        p = human.frame_position(q, GRIP)
        if p[0] > 0.2:
            out.append(p)
    return out


def _reach(human: Human, target: np.ndarray, **extra) -> Task:
    goal = PositionGoal(frame=GRIP, target=target, hard=True)
    return Task(human=human, goals=(goal,), costs=(DiscomfortCost(),), **extra)


def test_ipopt_plugin_loads() -> None:
    x = ca.SX.sym("x")
    solver = ca.nlpsol(
        "s",
        "ipopt",
        {"x": x, "f": (x - 2) ** 2},
        {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"},
    )
    assert float(solver(x0=0)["x"]) == pytest.approx(2.0)


# Symbolic goals and costs agree with the NumPy classes ------------------------------------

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


@pytest.fixture(scope="module")
def kin(full_body: Human) -> SymbolicKinematics:
    return SymbolicKinematics.from_human(full_body)


def _near_limits(human: Human, count: int) -> list[np.ndarray]:
    # Some joints within the barrier's influence distance (and inside rho_min) of a limit.
    rng = np.random.default_rng(5)
    out = []
    for q in random_postures(human, count, seed=4):
        q = q.copy()
        pick = rng.random(human.nq) < 0.3
        q[pick] = human.lower[pick] + rng.random(pick.sum()) * 0.2
        out.append(np.minimum(q, human.upper))
    return out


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


# Strategies ----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def targets(full_body: Human) -> list[np.ndarray]:
    return _reachable(full_body, 3, seed=21)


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
            assert result.reached and result.status == "converged", result.info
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


CATALOGUE = catalogue_tasks()
OBSTACLE_TASKS = sorted(n for n, f in CATALOGUE.items() if Task.from_toml(f).clearance is not None)


def _assert_clear(task: Task, result) -> None:
    """Hard goals reached, limits held, every protected link at least at its margin."""
    assert result.hard_goals_reached() and result.limits_held(tol=0.0), result.info
    ev = task.evaluate(result.q)
    assert ev.clear and result.info["clear"]
    for obstacle in task.clearance.obstacles:
        assert ev.clearances[obstacle.name] >= obstacle.margin - 1e-6, obstacle.name
    assert task.clearance.satisfied(task.kinematics(result.q), slack=1e-6)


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


def test_obstacle_tasks_are_in_the_catalogue() -> None:
    assert OBSTACLE_TASKS == [
        "look_past_panel",
        "reach_into_box",
        "reach_past_shelf_edge",
        "reach_under_table",
    ]


# Hard obstacles --------------------------------------------------------------------------------


def _clearance_function(task: Task) -> tuple[ca.Function, terms.ClearanceRows]:
    """q -> (c, dc/dq): the symbolic end points of the links through the clearance rows."""
    layout = terms.clearance_layout(task.clearance)
    kin = SymbolicKinematics.from_human(task.human)
    ends = ca.Function("ends", [kin.q], [terms.capsule_ends(layout[0], kin)])
    rows = terms.ClearanceRows(layout)
    rows.bind(task.clearance)
    q = ca.MX.sym("q", task.human.nq)
    c = rows.function()(ends(q))
    return ca.Function("c", [q], [c, ca.jacobian(c, q)]), rows


@pytest.mark.parametrize("name", OBSTACLE_TASKS)
def test_clearance_rows_are_the_numpy_distances(name: str) -> None:
    task = Task.from_toml(name)
    fun, rows = _clearance_function(task)
    tolerances = np.array([task.clearance.obstacles[o].tolerance for o, _, _ in rows.rows])
    margins = np.array([task.clearance.obstacles[o].margin for o, _, _ in rows.rows])
    radii = np.array([rows.links[link].radius for _, link, _ in rows.rows])
    checked = 0
    for q in random_postures(task.human, 12, seed=31):
        kin = task.kinematics(q)
        values, jac = (np.array(v, dtype=float) for v in fun(q))
        g, g_jac = task.clearance.constraints(kin)  # g = (margin - d) / tolerance
        np.testing.assert_allclose(values.ravel(), -g * tolerances, atol=1e-12)
        # The gradient is that of the NumPy side wherever the distance is smooth: outside
        # the solids, where the link's axis keeps a positive distance (inside, the nearest
        # face can switch with a rounding difference).
        outside = task.clearance.distances(kin) + radii > 0.0
        assert np.all(outside == (values.ravel() + margins + radii > 0.0))
        np.testing.assert_allclose(
            jac[outside], -(g_jac * tolerances[:, None])[outside], atol=1e-10
        )
        checked += int(outside.sum())
    assert checked > 0


PRIMITIVES = [
    Box(half_extents=[0.1, 0.2, 0.15]),
    Sphere(radius=0.1),
    Cylinder(radius=0.1, length=0.3),
    Cone(radius=0.1, height=0.2),
    NEllipsoid(half_extents=[0.1, 0.15, 0.2]),
    HalfSpace(),
    Point(),
]


@pytest.mark.parametrize("primitive", PRIMITIVES, ids=lambda p: p.kind)
def test_clearance_curvature_matches_finite_differences(primitive, full_body: Human) -> None:
    obstacle = Obstacle(
        primitives=(primitive,),
        name="o",
        pose={"position": [0.3, -0.2, 0.1], "rpy": [0.3, 0.2, 0.1]},
        margin=0.01,
        hard=True,
        links=("right_forearm",),
    )
    constraint = ClearanceConstraint(obstacles=(obstacle,)).bind(full_body)
    rows = terms.ClearanceRows(terms.clearance_layout(constraint))
    rows.bind(constraint)
    rng = np.random.default_rng(7)
    features, h = set(), 1e-6
    for _ in range(40):
        a = np.array([0.3, -0.2, 0.1]) + rng.normal(size=3) * 0.3
        u = np.concatenate([a, a + rng.normal(size=3) * 0.25])
        if rows.evaluate(u)[0][0] < 0.01:
            continue  # inside or touching: no curvature there by design
        hess = rows.curvature(u)[0]
        numeric = np.zeros((6, 6))
        for j in range(6):
            step = np.zeros(6)
            step[j] = h
            numeric[:, j] = (rows.evaluate(u + step)[1][0] - rows.evaluate(u - step)[1][0]) / (
                2 * h
            )
        numeric = 0.5 * (numeric + numeric.T)
        np.testing.assert_allclose(hess, numeric, atol=1e-4 * max(1.0, np.abs(numeric).max()))
        features.add(rows._distances(u)[(0, 0)][0].feature)
    assert features  # at least one outside configuration was checked


def test_active_clearance_has_a_positive_multiplier_equal_to_the_sensitivity() -> None:
    task = Task.from_toml("reach_past_shelf_edge")
    result = solve_ipopt(task, task.initial)
    _assert_clear(task, result)
    multipliers = result.info["clearance_multipliers"]
    kin = task.kinematics(result.q)
    distances = dict(zip(task.clearance.labels, task.clearance.distances(kin), strict=True))
    margins = {o.name: o.margin for o in task.clearance.obstacles}
    active = "side_board[0]:right_upper_arm"  # the upper arm rests on the board's edge
    assert distances[active] == pytest.approx(margins["side_board"], abs=1e-6)
    assert multipliers[active] > 1e-3
    for label, distance in distances.items():
        if distance > margins[label.split("[")[0]] + 0.01:
            assert abs(multipliers[label]) < 1e-6, label  # clear rows carry nothing
    # The multiplier is d(objective)/d(margin): a 1 mm wider margin costs about that much.
    wider = [
        dataclasses.replace(o, margin=o.margin + 1e-3) if o.name == "side_board" else o
        for o in task.obstacles
    ]
    moved = solve_ipopt(task.replace(obstacles=tuple(wider)), result.q)
    slope = (moved.objective - result.objective) / 1e-3
    assert slope == pytest.approx(multipliers[active], rel=0.03)


@pytest.mark.parametrize(
    ("strategy", "name"),
    [("weighted", "look_past_panel"), ("feasibility_first", "reach_past_shelf_edge")],
)
def test_other_strategies_hold_the_clearances(strategy: str, name: str) -> None:
    task = Task.from_toml(name)
    result = solve_ipopt(task, task.initial, strategy=strategy)
    ev = task.evaluate(result.q)
    assert ev.clear and result.limits_held(tol=0.0)
    if strategy == "weighted":
        assert result.goal_errors[0] <= WEIGHTED_TOLERANCE
    else:
        _assert_clear(task, result)


def test_warm_start_with_obstacles_continues_from_the_previous_solution() -> None:
    task = Task.from_toml("reach_past_shelf_edge")
    previous = solve_ipopt(task, task.initial)
    near = task.with_goal_target(0, task.goals[0].target + np.array([0.004, -0.003, 0.002]))
    warm = solve_ipopt(near, previous.q, warm_start=previous)
    _assert_clear(near, warm)
    assert warm.info["warm_started"] and warm.iterations < previous.iterations / 5
    cold = solve_ipopt(near, near.initial)
    assert warm.objective == pytest.approx(cold.objective, rel=1e-6)


def _obstacle_reach(full_body: Human, position, pose: object = None) -> Task:
    obstacle = Obstacle(
        primitives=(Sphere(radius=0.05),),
        name="ball",
        pose=pose if pose is not None else {"position": position},
        margin=0.01,
        hard=True,
        links=("right_upper_arm", "right_forearm", "right_hand"),
    )
    return _reach(full_body, np.array([0.45, -0.25, 0.1]), obstacles=(obstacle,))


def test_obstacle_geometry_is_read_at_solve_time(full_body: Human) -> None:
    free = solve_ipopt(_reach(full_body, np.array([0.45, -0.25, 0.1])), full_body.neutral)
    elbow = full_body.frame_position(free.q, "right_elbow")
    wrist = full_body.frame_position(free.q, "right_wrist")
    # Two balls on the obstacle-free forearm: one NLP (same structure), two problems.
    first = _obstacle_reach(full_body, 0.6 * elbow + 0.4 * wrist)
    second = _obstacle_reach(full_body, 0.3 * elbow + 0.7 * wrist)
    assert task_nlp(first) is task_nlp(second)
    for task in (first, second, first):
        assert not task.evaluate(free.q).clear  # the obstacle matters
        result = solve_ipopt(task, task.initial)
        _assert_clear(task, result)
        assert result.objective > free.objective


def test_moving_obstacle_is_held_at_the_constraint_time(full_body: Human) -> None:
    pose = LinearMotionPose(position=[0.32, -0.26, 0.05], velocity=[0.0, 0.0, 0.4])
    task = _obstacle_reach(full_body, None, pose)
    fun, rows = _clearance_function(task)
    for t in (0.0, 0.5):
        later = task.clearance.at_time(t)
        rows.bind(later)
        for q in random_postures(full_body, 3, seed=41):
            g, _ = later.constraints(full_body.kinematics(q))
            values = np.array(rows.function("later")(_ends(task, q)), dtype=float).ravel()
            np.testing.assert_allclose(values, -g * 1e-3, atol=1e-12)
    # The task (and its evaluation) place the obstacle at the constraint's time, 0.
    result = solve_ipopt(task, task.initial)
    _assert_clear(task, result)


def _ends(task: Task, q: np.ndarray) -> np.ndarray:
    layout = terms.clearance_layout(task.clearance)
    kin = SymbolicKinematics.from_human(task.human)
    return np.array(kin.function("ends", [terms.capsule_ends(layout[0], kin)])(q), dtype=float)


@pytest.mark.skipif(compiler_available() is None, reason="no C compiler (gcc, cc, clang) found")
def test_compile_with_obstacles_keeps_the_callback_in_the_vm(
    tmp_path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("POSTURE_CACHE_DIR", str(tmp_path))
    task = Task.from_toml("reach_past_shelf_edge")
    plain = solve_ipopt(task, task.initial)
    compiled = solve_ipopt(task, task.initial, compile=True)
    assert plain.info["compiled"] is False and compiled.info["compiled"] is False
    _assert_clear(task, compiled)
    assert compiled.objective == pytest.approx(plain.objective, rel=1e-8)


def test_cli_solves_an_obstacle_task_with_ipopt(capsys: pytest.CaptureFixture[str]) -> None:
    from posture.cli import main

    assert main(["solve", "reach_past_shelf_edge", "--method", "ipopt", "--json", "-"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["method"] == "ipopt" and payload["reached"] and payload["clear"]
    assert payload["clearances"]["side_board"] >= 0.02 - 1e-6


# Soft obstacles: the FIRAS potential --------------------------------------------------------


def _soft(task: Task) -> Task:
    """The task with every obstacle soft (its FIRAS potential instead of a constraint)."""
    return task.replace(obstacles=tuple(dataclasses.replace(o, hard=False) for o in task.obstacles))


def _potential(task: Task) -> ObstaclePotential:
    (term,) = [t for t in task.bound_costs if isinstance(t, ObstaclePotential)]
    return term


def _potential_function(
    term: ObstaclePotential, kin: SymbolicKinematics
) -> tuple[ca.Function, terms.FirasPotential]:
    """q -> (U, dU/dq, d2U/dq2) through the symbolic end points and the FIRAS callback."""
    layout = terms.clearance_layout(term)
    ends = kin.function("ends", [terms.capsule_ends(layout[0], kin)])
    potential = terms.FirasPotential(layout)
    potential.bind(term)
    q = ca.MX.sym("q", kin.q.numel())
    u = potential.function()(ends(q))
    return ca.Function("u", [q], [u, ca.gradient(u, q), ca.hessian(u, q)[0]]), potential


def _arm_postures(human: Human, count: int, seed: int) -> list[np.ndarray]:
    """Random postures of the right arm's chain (the protected links), the rest neutral."""
    rng = np.random.default_rng(seed)
    chain = np.array(human.chain(GRIP))
    out = []
    for _ in range(count):
        q = human.neutral.copy()
        lo, hi = human.lower[chain], human.upper[chain]
        q[chain] = lo + (0.05 + 0.9 * rng.random(chain.size)) * (hi - lo)
        out.append(q)
    return out


def _outside(term: ObstaclePotential, kin) -> bool:
    """Every link axis outside the solids (where the distance gradient is unambiguous)."""
    return all(d.found.feature != "inside" for d in term.distances(kin))


def _assert_potential_matches(term, fun, postures, human) -> int:
    """Value and gradient within 1e-8 of the NumPy term; returns the postures with U > 0."""
    active = 0
    for q in postures:
        kin = human.kinematics(q)
        value, grad, _ = (np.array(v, dtype=float) for v in fun(q))
        expected, expected_grad = term.value_and_gradient(kin)
        assert value.item() == pytest.approx(expected, rel=1e-8, abs=1e-14)
        if expected > 0.0 and _outside(term, kin):
            active += 1
            scale = np.abs(expected_grad).max()
            np.testing.assert_allclose(grad.ravel(), expected_grad, rtol=1e-8, atol=1e-8 * scale)
    return active


@pytest.mark.parametrize("name", OBSTACLE_TASKS)
def test_potential_value_and_gradient_are_the_numpy_term(name: str, kin) -> None:
    task = _soft(Task.from_toml(name))
    term = _potential(task)
    fun, _ = _potential_function(term, kin)
    postures = _arm_postures(task.human, 30, seed=51) + random_postures(task.human, 10, seed=52)
    assert _assert_potential_matches(term, fun, postures, task.human) >= 3


@pytest.mark.parametrize("primitive", PRIMITIVES, ids=lambda p: p.kind)
def test_potential_of_each_primitive_and_its_hessian(primitive, full_body: Human, kin) -> None:
    obstacle = Obstacle(
        primitives=(primitive,),
        name="o",
        pose={"position": [0.25, -0.3, -0.05], "rpy": [0.3, 0.2, 0.1]},
        margin=0.01,
        rho_0=0.3,
        links=("right_forearm", "right_hand"),
    )
    term = ObstaclePotential(obstacles=(obstacle,)).bind(full_body)
    fun, _ = _potential_function(term, kin)
    postures = _arm_postures(full_body, 12, seed=53)
    assert _assert_potential_matches(term, fun, postures, full_body) >= 3
    # The Hessian U'' grad rho grad rho^T + U' hess rho, against differences of the exact
    # gradient over the arm's joints, where the distance is smooth (outside the solids).
    chain, h, checked = np.array(full_body.chain(GRIP)), 1e-6, 0
    for q in postures:
        kin_q = full_body.kinematics(q)
        if term.value(kin_q) == 0.0 or not _outside(term, kin_q):
            continue
        hess = np.array(fun(q)[2], dtype=float)[np.ix_(chain, chain)]
        numeric = np.zeros_like(hess)
        for j, i in enumerate(chain):
            step = np.zeros(full_body.nq)
            step[i] = h
            up, down = (np.array(fun(q + s)[1], dtype=float).ravel() for s in (step, -step))
            numeric[:, j] = (up - down)[chain] / (2 * h)
        numeric = 0.5 * (numeric + numeric.T)
        np.testing.assert_allclose(hess, numeric, atol=1e-4 * max(1.0, np.abs(numeric).max()))
        checked += 1
    assert checked >= 2


def test_nlp_objective_holds_the_weighted_potential(full_body: Human) -> None:
    task = _soft(Task.from_toml("reach_past_shelf_edge"))
    task = task.replace(obstacles=tuple(dataclasses.replace(o, eta=3e-3) for o in task.obstacles))
    nlp = task_nlp(task)
    nlp.bind(task)
    assert nlp.has_potential and not nlp.has_clearance
    objective = nlp.function("objective", [nlp.x, nlp.p], [nlp.objective])
    xs, ps = ca.MX.sym("x", nlp.x.numel()), ca.MX.sym("p", nlp.p.numel())
    f = objective(xs, ps)
    fun = ca.Function("f", [xs, ps], [f, ca.gradient(f, xs)])
    term, checked = _potential(task), 0
    for q in _arm_postures(full_body, 20, seed=54):
        p = nlp.parameters(task, q)
        value, grad = (np.array(v, dtype=float).ravel() for v in fun(q[nlp.active], p))
        expected, expected_grad = task.objective(q)
        assert value[0] == pytest.approx(expected, rel=1e-9)
        kin = task.kinematics(q)
        if term.value(kin) > 0.0 and _outside(term, kin):
            checked += 1
            np.testing.assert_allclose(
                grad, expected_grad[nlp.active], rtol=1e-8, atol=1e-8 * np.abs(expected_grad).max()
            )
    assert checked >= 2
    # Without the potential (the obstacle-free phase) the objective is the cost alone.
    free = nlp.function("free", [nlp.x, nlp.p], nlp._without_potentials([nlp.objective]))
    q = _arm_postures(full_body, 1, seed=55)[0]
    discomfort = task.bound_costs[0].value(task.kinematics(q))
    value = float(free(q[nlp.active], nlp.parameters(task, q)))
    assert value == pytest.approx(discomfort, rel=1e-12)


def test_potential_cost_has_no_sx_form(full_body: Human, kin) -> None:
    term = _potential(_soft(Task.from_toml("reach_past_shelf_edge")))
    with pytest.raises(SolverError, match="callback"):
        terms.cost_value(term, kin)


def _assert_soft_solution(task: Task, result, reference) -> None:
    """Hard goals reached, limits held, no worse than the projection method (1e-3)."""
    assert result.status == "converged" and result.hard_goals_reached(), result.info
    assert result.limits_held(tol=0.0)
    assert result.objective == pytest.approx(task.evaluate(result.q).objective, rel=1e-12)
    assert result.objective <= reference.objective * (1 + 1e-3), result.info
    assert result.terms["obstacle"] > 0.0  # the obstacles shape the posture


@pytest.mark.parametrize("name", ["reach_past_shelf_edge", "look_past_panel"])
def test_soft_obstacle_task_solves_like_the_projection_method(name: str) -> None:
    task = _soft(Task.from_toml(name))
    assert task.clearance is None
    result = solve(task, method="ipopt")
    reference = solve(task, method="projection")
    assert reference.hard_goals_reached()
    _assert_soft_solution(task, result, reference)
    soft = result.info["potential_clearances"]
    for obstacle in task.obstacles:
        assert soft[obstacle.name] > obstacle.margin  # the barrier kept every link out
    # Both minimise the same function: the projection method from IPOPT's posture stays.
    polished = solve(task, method="projection", q0=result.q, strategy="local")
    assert polished.objective == pytest.approx(result.objective, rel=1e-3)


def test_hard_and_soft_obstacles_together() -> None:
    task = Task.from_toml("reach_past_shelf_edge")
    side, shelf = task.obstacles
    task = task.replace(obstacles=(dataclasses.replace(side, hard=False), shelf))
    nlp = task_nlp(task)
    assert nlp.has_clearance and nlp.has_potential
    result = solve_ipopt(task, task.initial)
    _assert_clear(task, result)
    _assert_soft_solution(task, result, solve(task, method="projection"))
    assert set(result.info["clearance_multipliers"]) == set(task.clearance.labels)
    assert set(result.info["potential_clearances"]) == {"side_board"}
    # The obstacle-free posture runs through the soft side board: the full problem also
    # starts from the soft obstacles held as hard ones (with the hard shelf board).
    phases = [run["phase"] for run in result.info["runs"][result.info["start"]]["phases"]]
    assert phases[:2] == ["constrained_free", "constrained_hardened"]


def _ball(position, hard: bool = False) -> Obstacle:
    return Obstacle(
        primitives=(Sphere(radius=0.05),),
        name="ball",
        pose={"position": position},
        margin=0.01,
        rho_0=0.1,
        hard=hard,
        links=("right_upper_arm", "right_forearm", "right_hand"),
    )


def test_far_soft_obstacle_changes_nothing_and_a_near_one_repels(full_body: Human) -> None:
    target = np.array([0.45, -0.25, 0.1])
    plain = _reach(full_body, target)
    free = solve_ipopt(plain, plain.initial)
    far = _reach(full_body, target, obstacles=(_ball([0.0, 1.5, 0.0]),))
    result = solve_ipopt(far, far.initial)
    # Every link beyond rho_0: the potential is zero, the obstacle-free posture is the answer.
    assert result.terms["obstacle"] == 0.0
    assert [run["phase"] for run in result.info["runs"][0]["phases"]] == ["constrained_free"]
    # (The same optimum: the obstacle task starts IPOPT from TaskNLP.guess, not from the
    # compiled predictor of obstacle-free tasks.)
    np.testing.assert_allclose(result.q, free.q, atol=1e-8)
    assert result.objective == pytest.approx(free.objective, rel=1e-9)
    assert result.info["potential_clearances"]["ball"] > 0.01 + 0.1
    # A ball beside the obstacle-free forearm (its geometry read at solve time: one NLP).
    elbow = full_body.frame_position(free.q, "right_elbow")
    wrist = full_body.frame_position(free.q, "right_wrist")
    near = _reach(full_body, target, obstacles=(_ball(0.5 * (elbow + wrist) + [0, 0, 0.12]),))
    assert task_nlp(near) is task_nlp(far)
    assert _potential(near).value(near.kinematics(free.q)) > 0.0
    pushed = solve_ipopt(near, near.initial)
    assert pushed.reached and pushed.limits_held(tol=0.0)
    assert free.objective < pushed.objective < near.evaluate(free.q).objective
    before = _potential(near).clearances(near.kinematics(free.q))["ball"]
    assert pushed.info["potential_clearances"]["ball"] > before  # the links moved away


# ObstaclePotential.value computes its gradient too: -inf * 0 inside a pure barrier's
# margin (the obstacle-free posture, ranked by Task.evaluate) warns in NumPy.
@pytest.mark.filterwarnings("ignore:invalid value encountered in matmul:RuntimeWarning")
@pytest.mark.parametrize("rho_min", [0.0, 1e-3])
def test_a_weighted_potential_term_and_the_pure_barrier(rho_min: float, full_body) -> None:
    # An ObstaclePotential given as a cost term (weight 5); with rho_min = 0 it is +inf
    # inside the margin, so the full problem must not start on it (the hardened floor).
    ball = _ball([0.35, -0.3, 0.15])
    term = ObstaclePotential(obstacles=(ball,), weight=5.0, rho_min=rho_min)
    goal = PositionGoal(frame=GRIP, target=[0.45, -0.25, 0.1], hard=True)
    task = Task(human=full_body, goals=(goal,), costs=(DiscomfortCost(), term))
    result = solve_ipopt(task, task.initial)
    phases = result.info["runs"][0]["phases"]
    assert "Invalid_Number_Detected" not in {run["status"] for run in phases}
    assert 0.0 < result.terms["obstacle"] < 1.0
    _assert_soft_solution(task, result, solve(task, method="projection"))


@pytest.mark.parametrize("strategy", ["weighted", "feasibility_first", "nested"])
def test_other_strategies_with_soft_obstacles(strategy: str) -> None:
    task = _soft(Task.from_toml("reach_past_shelf_edge"))
    constrained = solve_ipopt(task, task.initial)
    result = solve_ipopt(task, task.initial, strategy=strategy)
    assert result.limits_held(tol=0.0) and result.terms["obstacle"] > 0.0
    if strategy == "weighted":
        assert result.goal_errors[0] <= WEIGHTED_TOLERANCE
    else:
        assert result.hard_goals_reached(), result.info
    # The same optimum, up to the reach slack the strategies treat differently.
    assert result.objective == pytest.approx(constrained.objective, rel=2e-3)


def test_warm_start_with_soft_obstacles() -> None:
    task = _soft(Task.from_toml("reach_past_shelf_edge"))
    previous = solve_ipopt(task, task.initial)
    near = task.with_goal_target(0, task.goals[0].target + np.array([0.004, -0.003, 0.002]))
    warm = solve_ipopt(near, previous.q, warm_start=previous)
    assert warm.info["warm_started"] and warm.hard_goals_reached()
    cold = solve_ipopt(near, near.initial)
    assert warm.iterations < cold.iterations / 5
    assert warm.objective == pytest.approx(cold.objective, rel=1e-6)


SOFT_TASK = """
name = "soft_shelf"
human = "full_body"

[[goals]]
kind = "position"
frame = "right_grip"
target = [0.60, -0.05, 0.20]
hard = true

[[costs]]
kind = "discomfort"

[[obstacles]]
name = "side_board"
primitive = "box"
size = [0.50, 0.02, 0.40]
pose = { position = [0.50, -0.17, 0.25] }
margin = 0.02
rho_0 = 0.10
eta = 2e-3
links = ["right_upper_arm", "right_forearm", "right_hand"]
hard = false
"""


def test_a_run_stalled_on_a_distance_kink_returns_its_best_iterate(tmp_path) -> None:
    # Without the shelf board the forearm settles where the side board's inner face (at the
    # wrist) and its front edge (at the elbow) are equally close: a kink of the potential,
    # on which IPOPT cycles. The monitor stops each such run and keeps its best iterate.
    path = tmp_path / "soft_shelf.toml"
    path.write_text(SOFT_TASK)
    task = Task.from_toml(path)
    result = solve_ipopt(task, task.initial)
    runs = result.info["runs"][result.info["start"]]["phases"]
    stalled = [run for run in runs if run["status"] == "User_Requested_Stop"]
    assert stalled and all(run["iterations"] < 200 for run in stalled)
    assert result.hard_goals_reached() and result.limits_held(tol=0.0)
    assert result.status in ("converged", "no_descent")
    reference = solve(task, method="projection")
    assert result.objective <= reference.objective * (1 + 1e-3)


def test_cli_solves_a_soft_obstacle_task_file_with_ipopt(
    tmp_path, capsys: pytest.CaptureFixture[str]
) -> None:
    from posture.cli import main

    path = tmp_path / "soft_shelf.toml"
    path.write_text(SOFT_TASK)
    task = Task.from_toml(path)
    assert task.clearance is None and _potential(task).obstacles[0].eta == 2e-3
    assert main(["solve", str(path), "--method", "ipopt", "--json", "-"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["method"] == "ipopt" and payload["reached"]
    ev = task.evaluate(np.array(payload["q"]))
    assert payload["terms"]["obstacle"] == pytest.approx(ev.terms["obstacle"], rel=1e-9)
    assert payload["terms"]["obstacle"] > 0.0 and ev.limits_held


def test_initial_guess_reaches_and_is_an_option(full_body: Human, targets) -> None:
    task = _reach(full_body, targets[1])
    nlp = task_nlp(task)
    p = nlp.parameters(task, task.initial)
    x = nlp.guess(task.initial[nlp.active], p)
    lo, hi = nlp.bounds()
    assert np.all(x >= lo) and np.all(x <= hi)
    assert task.evaluate(nlp.full(x, task.initial)).goal_errors[0] < 1e-6
    with_guess = solve_ipopt(task, task.initial)
    without = solve_ipopt(task, task.initial, initial_guess=False)
    assert with_guess.reached and without.reached
    with pytest.raises(InvalidInput, match="initial_guess"):
        solve_ipopt(task, task.initial, initial_guess="yes")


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


def test_options_are_validated(full_body, targets) -> None:
    task = _reach(full_body, targets[0])
    with pytest.raises(InvalidInput, match="strategy.*constrained"):
        solve_ipopt(task, task.initial, strategy="fastest")
    with pytest.raises(InvalidInput, match="valid:.*distance_weight"):
        solve_ipopt(task, task.initial, gtol=1e-3)
    with pytest.raises(InvalidInput, match="hessian"):
        solve_ipopt(task, task.initial, hessian="bfgs")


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


# Multi-objective tools ------------------------------------------------------------------------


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


def test_predicted_start_for_fused_tasks(full_body, targets) -> None:
    """Position goals with quadratic costs start from the compiled SQP predictor."""
    from posture.solvers.ipopt import _predicted_start

    task = _reach(full_body, targets[0])
    x0 = task.initial[task.active]
    start = _predicted_start(task, task.initial, x0)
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
    assert _predicted_start(torque, torque.initial, x0) is None


@pytest.mark.parametrize("name", ["reach_past_shelf_edge", "reach_into_box"])
def test_nested_with_hard_obstacles_converges(name: str) -> None:
    # The outer problem's clearance rows of y*(z) take a limited-memory Hessian; with the
    # exact Hessian of the objective alone reach_into_box ran into the iteration limits.
    task = Task.from_toml(name)
    result = solve_ipopt(task, task.initial, strategy="nested")
    assert result.status == "converged", result.info["runs"]
    _assert_clear(task, result)
    constrained = solve_ipopt(task, task.initial)
    assert result.objective == pytest.approx(constrained.objective, rel=1e-2)


@pytest.mark.parametrize("name", ["reach_into_box", "look_past_panel"])
def test_obstacle_optimum_does_not_hang_on_rounding(name: str, monkeypatch) -> None:
    # IPOPT's long runs with hard obstacles amplify rounding: with only the runs from the
    # obstacle-free optimum and from x0, a 1e-15 relative change of the distance curvature
    # sent reach_into_box to 4.12 instead of 4.03 in half the runs, and look_past_panel to
    # 11.15 instead of 0.544 in a quarter. The clearing start and the blended start make
    # the best minimum the answer every time.
    task = Task.from_toml(name)
    reference = solve(task, method="projection")
    curvature = terms.ClearanceRows.curvature
    rng = np.random.default_rng(3)

    def noisy(self, ends, rows=None):  # noqa: ANN001, ANN202
        out = curvature(self, ends, rows)
        return out * (1.0 + 1e-15 * rng.standard_normal(np.shape(out)))

    monkeypatch.setattr(terms.ClearanceRows, "curvature", noisy)
    for _ in range(3):
        result = solve_ipopt(task, task.initial)
        _assert_clear(task, result)
        assert result.objective == pytest.approx(reference.objective, rel=1e-3)
