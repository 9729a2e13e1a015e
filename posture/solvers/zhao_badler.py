"""``method = "projection"``: posture prediction with the Zhao-Badler projection method.

- Zhao-Badler mode (soft goals only): minimise the weighted potential sum plus cost terms
  over the joint limits and linear joint constraints (eq. 3) with the projection method of
  section 4.1 (:mod:`posture.solvers.projection`). Unreachable goals end at the best
  compromise by the goals' weights, with ``reached = False``.
- Mi et al. mode (hard goals): the method of multipliers around the projection method
  (:mod:`posture.solvers.augmented_lagrangian`), so that hard goals hold to their tolerance
  at the solution and every iterate stays within the limits.
- Strategies: ``local`` (from q0 only), ``multistart`` (deterministic seeded starts) and
  ``sections`` (pre-solved starting postures over workspace sections, after Mi et al.'s
  GA-DOT with its 16 sections; :mod:`posture.solvers.global_search`). The predicted posture is
  the lowest-cost one found among the starts that reach every hard goal.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from posture.exceptions import InvalidInput
from posture.result import Result
from posture.solvers.augmented_lagrangian import (
    MeritFunction,
    MultiplierOptions,
    minimize_restarted,
    solve_with_multipliers,
)
from posture.solvers.compiled import compile_task, solve_compiled
from posture.solvers.projection import LinearConstraints, ProjectionOptions
from posture.solvers.reduced import ReducedProblem
from posture.task import Task

STRATEGIES = ("local", "multistart", "sections")

#: Iterations between restarts of the projection method with a fresh H_0.
RESTART_EVERY = 5


@dataclass(frozen=True)
class _Run:
    x: np.ndarray
    status: str
    feasible: bool
    iterations: int
    evaluations: int
    outer: int


def _constraints(problem: ReducedProblem) -> LinearConstraints:
    return LinearConstraints(
        lower=problem.lower,
        upper=problem.upper,
        A_eq=problem.a_eq if problem.a_eq.shape[0] else None,
        b_eq=problem.b_eq if problem.a_eq.shape[0] else None,
        A_ineq=problem.a_in if problem.a_in.shape[0] else None,
        b_ineq=problem.b_in if problem.a_in.shape[0] else None,
    )


def run_local(
    problem: ReducedProblem,
    x0: np.ndarray,
    constraints: LinearConstraints | None,
    max_iterations: int,
    gtol: float,
    feasibility_first: bool = False,
) -> _Run:
    """One local solve from x0: plain projection method, or multipliers for hard goals."""
    fused = compile_task(problem.task, problem.full(x0))
    if fused is not None:
        res, feasible, outer, iterations = solve_compiled(
            fused, x0, max_iterations, gtol, feasibility_first=feasibility_first
        )
        status = res.status if feasible else "infeasible"
        return _Run(res.x, status, feasible, iterations, fused.evaluations, outer)
    if constraints is None:
        constraints = _constraints(problem)
    inner = ProjectionOptions(max_iterations=max_iterations, gtol=gtol, update="bfgs")
    if not problem.task.hard_goals and problem.task.clearance is None:
        merit = MeritFunction(problem, 1.0)
        run = minimize_restarted(
            merit, merit.hessian, x0, constraints, inner, 1 if merit.exact else RESTART_EVERY
        )
        res = run.last
        return _Run(res.x, res.status, True, run.iterations, merit.evaluations, 0)
    options = MultiplierOptions(inner=inner)
    out = solve_with_multipliers(problem, x0, constraints, options)
    iterations, evaluations = out.iterations, out.evaluations
    # With obstacles, always also try feasibility first: the clearance constraints make
    # the penalty path from far away end in another basin than the one next to the goal.
    if (not out.feasible or problem.task.clearance is not None) and problem.task.hard_goals:
        # Feasibility first (Mi et al.'s CONS-DOT): reach the hard goals alone, then
        # minimise the cost under every constraint from there.
        reach = minimize_restarted(
            problem.feasibility,
            _feasibility_hessian(problem),
            x0,
            constraints,
            replace(inner, gtol=1e-12),
            RESTART_EVERY,
        )
        second = solve_with_multipliers(problem, reach.last.x, constraints, options)
        iterations += reach.iterations + second.iterations
        evaluations += reach.last.n_evaluations + second.evaluations
        if _better(second, out, problem):
            out = second
    status = out.status if out.feasible else "infeasible"
    return _Run(out.x, status, out.feasible, iterations, evaluations, out.outer)


def _better(new, old, problem: ReducedProblem) -> bool:  # noqa: ANN001
    """Feasible beats infeasible; then the lower objective; then the smaller violation."""
    if new.feasible != old.feasible:
        return bool(new.feasible)
    if new.feasible:
        return problem.objective(new.x)[0] < problem.objective(old.x)[0]
    return new.violation < old.violation


def _feasibility_hessian(problem: ReducedProblem):  # noqa: ANN202
    """Gauss-Newton Hessian of the sum of squared hard-goal residuals, x -> (n, n)."""

    def hessian(x: np.ndarray) -> np.ndarray:
        kin = problem.task.kinematics(problem.full(x))
        n = problem.n
        hess = 1e-9 * np.eye(n)
        for goal in problem.task.hard_goals:
            jac = goal.jacobian(kin)[:, problem.active]
            hess += 2.0 * (jac.T @ jac)
        return hess

    return hessian


def solve_projection(
    task: Task,
    q0: np.ndarray,
    max_iterations: int = 500,
    starts: int = 4,
    seed: int = 0,
    strategy: str = "local",
    gtol: float = 1e-7,
) -> Result:
    """Predict a posture with the projection method.

    Args:
        task: The task.
        q0: Start posture (nq,), within limits (a warm start when it is a previous solution).
        max_iterations: Most iterations of each inner projection solve.
        starts: Starts of the ``multistart`` and ``sections`` strategies (q0 included).
        seed: Seed of the ``multistart`` starts.
        strategy: ``local``, ``multistart`` or ``sections``.
        gtol: Kuhn-Tucker tolerance on the projected gradient.

    Returns:
        The :class:`Result` of the best start.
    """
    if strategy not in STRATEGIES:
        raise InvalidInput(f"strategy: '{strategy}' is not one of {', '.join(STRATEGIES)}")
    t0 = time.perf_counter()
    problem = ReducedProblem(task, q0)
    # The fused path needs no constraint object; the generic one builds it in run_local.
    constraints = None
    x0 = problem.start(q0)
    candidates = [x0]
    if strategy != "local" and starts > 1:
        from posture.solvers.global_search import section_starts, seeded_starts

        extra = (
            seeded_starts(problem, x0, starts - 1, seed)
            if strategy == "multistart"
            else section_starts(task, problem, starts - 1)
        )
        candidates += extra
    best: tuple[tuple[bool, float], Any, _Run] | None = None
    total_iterations = total_evaluations = 0

    def fallback() -> list[np.ndarray]:
        # Fallback starts, tried only if the search from q0 misses a goal: a hard goal on
        # another branch of the arm's configurations, or soft goals stuck at a local
        # minimum of the potential sum (for goals that cannot hold, the lowest compromise
        # wins).
        if strategy != "local" or starts <= 1:
            return []
        from posture.solvers.global_search import seeded_starts

        return seeded_starts(problem, x0, starts - 1, seed)

    tried = 0
    queue = list(candidates)
    while queue:
        x_start = queue.pop(0)
        tried += 1
        run = run_local(
            problem, x_start, constraints, max_iterations, gtol, feasibility_first=tried > 1
        )
        total_iterations += run.iterations
        total_evaluations += run.evaluations
        ev = task.evaluate(problem.full(run.x))
        hard_ok = ev.feasible
        key = (not hard_ok, ev.objective if hard_ok else ev.hard_violation())
        if best is None or key < best[0]:
            best = (key, ev, run)
        if not queue and tried == len(candidates) and not (best[1].reached and best[1].clear):
            queue = fallback()
    assert best is not None  # internal invariant: at least one start
    (infeasible, _), ev, run = best
    status = "infeasible" if infeasible else ("kkt" if run.status == "infeasible" else run.status)
    return Result(
        q=ev.q,
        joint_names=task.human.joint_names,
        reached=ev.reached,
        goal_errors=ev.goal_errors,
        cost=ev.cost,
        objective=ev.objective,
        terms=ev.terms,
        iterations=total_iterations,
        time_s=time.perf_counter() - t0,
        status=status,
        method="projection",
        goal_details=ev.goal_details,
        lower=task.human.lower,
        upper=task.human.upper,
        info={
            "evaluations": total_evaluations,
            "outer": run.outer,
            "starts": tried,
            "strategy": strategy,
            "clear": ev.clear,
            "clearances": ev.clearances,
        },
    )
