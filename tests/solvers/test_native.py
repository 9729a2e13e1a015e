"""The numba kernels: own kinematics against Pinocchio, merit and solves against NumPy."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from posture import PositionGoal, Task, load_human
from posture.costs import DiscomfortCost, EffortCost
from posture.humans import Human, example_robot_data_file
from posture.solvers import native
from posture.solvers.compiled import compile_task, solve_compiled
from posture.solvers.reduced import ReducedProblem
from tests.utils import one_dof_chain


def _ur5() -> pin.Model:
    path = example_robot_data_file("ur_description/urdf/ur5_robot.urdf")
    return pin.buildModelFromUrdf(str(path))


MODELS = {
    "full_body": (lambda: load_human("full_body").model, ["right_grip", "left_grip", "gaze"]),
    "female_p5": (lambda: load_human("full_body", preset="female_p5").model, ["right_grip"]),
    "iowa15": (lambda: load_human("iowa15").model, None),
    "ur5": (_ur5, ["tool0"]),
    "all_one_dof_joints": (one_dof_chain, ["tip"]),
}


def _kinematics(model: pin.Model, fids: list[int], q: np.ndarray, var: np.ndarray):  # noqa: ANN202
    chains = native.native_chains(model, fids)
    assert chains is not None
    m = chains.parent.size
    o_rot, o_pos, o_axis = np.zeros((m, 3, 3)), np.zeros((m, 3)), np.zeros((m, 3))
    native._forward(
        q[chains.q_index], chains.parent, chains.kind, chains.axis, chains.rotation,
        chains.translation, o_rot, o_pos, o_axis,
    )  # fmt: skip
    where = {int(qi): i for i, qi in enumerate(chains.q_index)}
    chain_var = np.array([where.get(int(v), -1) for v in var], dtype=np.int64)
    out = []
    for f in range(len(fids)):
        pos, jac = np.zeros(3), np.zeros((6, var.size))
        native._frame_jacobian(
            f, chain_var, chains.kind, chains.frame_joint, chains.frame_offset,
            chains.ancestor, o_rot, o_pos, o_axis, pos, jac,
        )  # fmt: skip
        out.append((pos, jac))
    return out


@pytest.mark.parametrize("name", sorted(MODELS))
def test_chain_kinematics_match_pinocchio(name: str) -> None:
    build, frames = MODELS[name]
    model = build()
    data = model.createData()
    names = frames or [model.frames[-1].name]
    fids = [model.getFrameId(f) for f in names]
    var = np.arange(model.nq)
    rng = np.random.default_rng(3)
    lo = np.maximum(model.lowerPositionLimit, -np.pi)  # unbounded joints: one turn
    hi = np.minimum(model.upperPositionLimit, np.pi)
    for _ in range(5):
        q = lo + rng.random(model.nq) * (hi - lo)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        for fid, (pos, jac) in zip(fids, _kinematics(model, fids, q, var), strict=True):
            expected = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            np.testing.assert_allclose(pos, data.oMf[fid].translation, atol=1e-12)
            np.testing.assert_allclose(jac, expected, atol=1e-12)


def test_unsupported_joint_keeps_numpy() -> None:
    model = pin.buildModelFromUrdf(
        str(example_robot_data_file("ur_description/urdf/ur5_robot.urdf")),
        pin.JointModelFreeFlyer(),
    )
    assert native.native_chains(model, [model.getFrameId("tool0")]) is None


def _task(human: Human, hard_target: np.ndarray, soft_target: np.ndarray) -> Task:
    goals = (
        PositionGoal(frame="right_grip", target=hard_target, hard=True, tolerance=1e-3),
        PositionGoal(frame="left_grip", target=soft_target, weight=3.0),
    )
    costs = (DiscomfortCost(weight=0.5), EffortCost(weight=0.2))
    return Task(human=human, goals=goals, costs=costs)


@pytest.mark.parametrize("distance", [0.0005, 0.02, 0.3])  # inside the ball, near, far
def test_merit_value_gradient_hessian_match_numpy(full_body: Human, distance: float) -> None:
    """Soft and hard goals, two quadratic costs: the compiled merit is the NumPy one."""
    rng = np.random.default_rng(11)
    base = full_body.frame_position(full_body.neutral, "right_grip")
    task = _task(full_body, base + distance * np.array([0.6, 0.0, 0.8]), np.array([0.3, 0.3, 0]))
    problem = ReducedProblem(task, task.initial)
    x = problem.start(task.initial) + rng.normal(size=problem.n) * 0.05
    x = np.clip(x, problem.lower, problem.upper)
    merit = compile_task(task, task.initial)
    assert merit is not None
    merit.lam = [rng.normal(size=3) * 0.1]
    merit.mu = 1e3
    f_ref, g_ref, h_ref = merit(x, hessian=True)
    model, goals, quad, _, work = merit.native_problem()
    lam = np.array(merit.lam)
    lam = np.vstack([np.zeros((1, 3)), lam])  # soft goal first, then the hard one
    g, h = np.zeros(problem.n), np.zeros((problem.n, problem.n))
    f = native._merit(x, True, 0, model, goals, quad, lam, merit.mu, work, g, h)
    assert f == pytest.approx(f_ref, rel=1e-12)
    np.testing.assert_allclose(g, g_ref, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(h, h_ref, rtol=1e-10, atol=1e-10)
    # Feasibility mode: the hard goal alone, unit weight.
    twin = merit.feasibility()
    f_ref, g_ref, h_ref = twin(x, hessian=True)
    f = native._merit(x, True, 1, model, goals, quad, lam, 0.0, work, g, h)
    assert f == pytest.approx(f_ref, rel=1e-12)
    np.testing.assert_allclose(g, g_ref, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(h, h_ref, rtol=1e-10, atol=1e-10)


def _reach_suite(human: Human, count: int) -> list[np.ndarray]:
    rng = np.random.default_rng(5)
    chain = np.array(human.chain("right_grip"))
    lo, hi = human.lower[chain], human.upper[chain]
    targets = []
    while len(targets) < count:
        q = human.neutral.copy()
        q[chain] = lo + rng.random(chain.size) * (hi - lo)
        p = human.frame_position(q, "right_grip")
        if p[0] > 0.15:
            targets.append(p)
    targets.append(np.array([1.5, -0.3, 0.2]))  # out of reach: the best compromise
    return targets


def test_solves_match_numpy(full_body: Human) -> None:
    """The same algorithm: same verdicts, same postures (to rounding), same iterations."""
    goal = PositionGoal(frame="right_grip", target=np.zeros(3), hard=True, tolerance=1e-4)
    base = Task(human=full_body, goals=(goal,), costs=(DiscomfortCost(),))
    same_path = 0
    targets = _reach_suite(full_body, 12)
    for target in targets:
        task = base.with_goal_target(0, target)
        problem = ReducedProblem(task, task.initial)
        x0 = problem.start(task.initial)
        out = {}
        for engine in ("numpy", "native"):
            merit = compile_task(task, problem.full(x0))
            res, feasible, _, iterations = solve_compiled(
                merit, x0, 500, 1e-7, engine=engine, predictor=False
            )
            objective = task.evaluate(problem.full(res.x)).objective
            out[engine] = (res.x, feasible, iterations, objective)
        (x_np, ok_np, it_np, obj_np), (x_nb, ok_nb, it_nb, obj_nb) = out.values()
        assert ok_np == ok_nb
        assert obj_nb == pytest.approx(obj_np, rel=1e-6)
        # Rounding differences may flip the last step's stop test (kkt or no_descent at
        # the same point) or one line-search test on a long path.
        if np.abs(x_np - x_nb).max() < 1e-7 and abs(it_np - it_nb) <= 2:
            same_path += 1
    assert not out["native"][1]  # the last target is out of reach
    assert same_path >= len(targets) - 1


def test_engine_is_validated(full_body: Human) -> None:
    task = _task(full_body, np.array([0.4, -0.2, 0.2]), np.array([0.3, 0.3, 0.0]))
    merit = compile_task(task, task.initial)
    x0 = ReducedProblem(task, task.initial).start(task.initial)
    with pytest.raises(ValueError, match="engine: 'gpu' is not one of auto, native, numpy"):
        solve_compiled(merit, x0, engine="gpu")


def test_predictor_reaches_the_ball_minimum(full_body: Human) -> None:
    """SQP predictor + equality polish + ball shift: the same minima, fewer iterations."""
    goal = PositionGoal(frame="right_grip", target=np.zeros(3), hard=True, tolerance=1e-4)
    base = Task(human=full_body, goals=(goal,), costs=(DiscomfortCost(),))
    targets = _reach_suite(full_body, 30)
    close, its_with, its_without = 0, [], []
    for target in targets:
        task = base.with_goal_target(0, target)
        problem = ReducedProblem(task, task.initial)
        x0 = problem.start(task.initial)
        out = {}
        for predictor in (False, True):
            merit = compile_task(task, problem.full(x0))
            res, feasible, _, iterations = solve_compiled(merit, x0, predictor=predictor)
            ev = task.evaluate(problem.full(res.x))
            out[predictor] = (feasible, ev, iterations)
        (ok_a, ev_a, it_a), (ok_b, ev_b, it_b) = out[False], out[True]
        assert ok_a == ok_b
        if not ok_b:
            continue
        assert ev_b.reached and ev_b.goal_errors[0] <= 1e-4
        assert np.all(ev_b.q[task.active] >= full_body.lower[task.active])
        assert np.all(ev_b.q[task.active] <= full_body.upper[task.active])
        # On the tolerance ball (0.9 tol), not at the target: the first-order shift worked.
        assert ev_b.goal_errors[0] > 0.85e-4
        if abs(ev_b.objective / ev_a.objective - 1.0) < 1e-4 or ev_b.objective < ev_a.objective:
            close += 1
        its_with.append(it_b)
        its_without.append(it_a)
    assert close >= 0.9 * len(its_with)  # another local minimum now and then
    assert np.median(its_with) < np.median(its_without)


def test_predictor_alone_meets_the_goal_with_kkt_multipliers(full_body: Human) -> None:
    goal = PositionGoal(frame="right_grip", target=np.zeros(3), hard=True, tolerance=1e-4)
    task = Task(human=full_body, goals=(goal,), costs=(DiscomfortCost(),))
    task = task.with_goal_target(0, _reach_suite(full_body, 1)[0])
    problem = ReducedProblem(task, task.initial)
    x0 = problem.start(task.initial)
    merit = compile_task(task, problem.full(x0))
    model, goals, quad, _, work = merit.native_problem()
    counter = np.zeros(1, dtype=np.int64)
    x, ok, iterations = native._predict(
        x0, merit.lower, merit.upper, model, goals, quad, work, 60, 1e-6, 1e-4, counter
    )
    assert ok and 0 < iterations < 60
    assert np.all(x >= merit.lower) and np.all(x <= merit.upper)
    assert np.linalg.norm(merit.errors(x)[0]) <= 1e-6
    # Stationary on the constraint: least-squares multipliers leave no free gradient.
    lam = np.zeros((1, 3))
    assert native._estimate_multipliers(x, merit.lower, merit.upper, model, goals, quad, work, lam)
    merit.lam, merit.mu = [np.zeros(3)], 0.0
    _, g, _ = merit(x)
    jac = merit._frame(merit.hard[0][0])[1][:3]
    stationarity = g + jac.T @ lam[0]
    free = (x > merit.lower + 1e-9) & (x < merit.upper - 1e-9)
    assert np.abs(stationarity[free]).max() < 1e-3 * max(1.0, np.abs(g).max())


def test_compiled_structure_is_reused_across_targets(full_body: Human) -> None:
    """Tasks that differ in their targets share one compiled structure, not its state."""
    from posture.solvers.compiled import CompiledTask

    base = _task(full_body, np.array([0.4, -0.2, 0.2]), np.array([0.3, 0.3, 0.0]))
    other = base.with_goal_target(0, [0.45, -0.3, 0.1]).with_goal_target(1, [0.2, 0.35, 0.1])
    first = compile_task(base, base.initial)
    second = compile_task(other, other.initial)
    fresh = CompiledTask(other, other.initial)
    np.testing.assert_array_equal(second.hard[0][1], [0.45, -0.3, 0.1])
    np.testing.assert_array_equal(second.soft[0][1], [0.2, 0.35, 0.1])
    np.testing.assert_array_equal(first.hard[0][1], [0.4, -0.2, 0.2])  # untouched
    x0 = ReducedProblem(other, other.initial).start(other.initial)
    a, ok_a, _, _ = solve_compiled(second, x0)
    b, ok_b, _, _ = solve_compiled(fresh, x0)
    assert ok_a and ok_b
    np.testing.assert_allclose(a.x, b.x, atol=1e-12)
    # Another weight is another structure.
    heavier = other.replace(costs=(DiscomfortCost(weight=2.0), EffortCost(weight=0.2)))
    assert compile_task(heavier, heavier.initial).quad[0][1][0] == pytest.approx(
        2.0 * fresh.quad[0][1][0] / 0.5
    )
