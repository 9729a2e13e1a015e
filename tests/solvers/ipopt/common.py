"""Helpers of the IPOPT tests: reach tasks, obstacle tasks and their checks."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from posture import (
    PositionGoal,
    Task,
)
from posture.costs import (
    DiscomfortCost,
)
from posture.humans import Human
from posture.obstacles import (
    Box,
    Cone,
    Cylinder,
    HalfSpace,
    NEllipsoid,
    Obstacle,
    ObstaclePotential,
    Point,
    Sphere,
)
from posture.task import catalogue_tasks

ca = pytest.importorskip("casadi", reason="method 'ipopt' is an optional extra (posture[ipopt])")

from posture.humans.symbolic import SymbolicKinematics  # noqa: E402
from posture.obstacles import symbolic as obstacle_forms  # noqa: E402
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


def _clearance_function(task: Task) -> tuple[ca.Function, obstacle_forms.ClearanceRows]:
    """q -> (c, dc/dq): the symbolic end points of the links through the clearance rows."""
    layout = obstacle_forms.clearance_layout(task.clearance)
    kin = SymbolicKinematics.from_human(task.human)
    ends = ca.Function("ends", [kin.q], [obstacle_forms.capsule_ends(layout[0], kin)])
    rows = obstacle_forms.ClearanceRows(layout)
    rows.bind(task.clearance)
    q = ca.MX.sym("q", task.human.nq)
    c = rows.function()(ends(q))
    return ca.Function("c", [q], [c, ca.jacobian(c, q)]), rows


PRIMITIVES = [
    Box(half_extents=[0.1, 0.2, 0.15]),
    Sphere(radius=0.1),
    Cylinder(radius=0.1, length=0.3),
    Cone(radius=0.1, height=0.2),
    NEllipsoid(half_extents=[0.1, 0.15, 0.2]),
    HalfSpace(),
    Point(),
]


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


def _ends(task: Task, q: np.ndarray) -> np.ndarray:
    layout = obstacle_forms.clearance_layout(task.clearance)
    kin = SymbolicKinematics.from_human(task.human)
    return np.array(
        kin.function("ends", [obstacle_forms.capsule_ends(layout[0], kin)])(q), dtype=float
    )


def _soft(task: Task) -> Task:
    """The task with every obstacle soft (its FIRAS potential instead of a constraint)."""
    return task.replace(obstacles=tuple(dataclasses.replace(o, hard=False) for o in task.obstacles))


def _potential(task: Task) -> ObstaclePotential:
    (term,) = [t for t in task.bound_costs if isinstance(t, ObstaclePotential)]
    return term


def _potential_function(
    term: ObstaclePotential, kin: SymbolicKinematics
) -> tuple[ca.Function, obstacle_forms.FirasPotential]:
    """q -> (U, dU/dq, d2U/dq2) through the symbolic end points and the FIRAS callback."""
    layout = obstacle_forms.clearance_layout(term)
    ends = kin.function("ends", [obstacle_forms.capsule_ends(layout[0], kin)])
    potential = obstacle_forms.FirasPotential(layout)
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


def _assert_soft_solution(task: Task, result, reference) -> None:
    """Hard goals reached, limits held, no worse than the projection method (1e-3)."""
    assert result.status in ("converged", "stalled") and result.hard_goals_reached(), result.info
    assert result.limits_held(tol=0.0)
    assert result.objective == pytest.approx(task.evaluate(result.q).objective, rel=1e-12)
    assert result.objective <= reference.objective * (1 + 1e-3), result.info
    assert result.terms["obstacle"] > 0.0  # the obstacles shape the posture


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
