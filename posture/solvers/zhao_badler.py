"""``method = "projection"``: posture prediction with the Zhao-Badler projection method.

- Zhao-Badler mode (soft goals only): minimise the weighted potential sum plus cost terms
  over the joint limits and linear joint constraints (eq. 3) with the projection method of
  section 4.1 (:mod:`posture.solvers.projection`). Unreachable goals end at the best
  compromise by the goals' weights, with ``reached = False``.
- Mi et al. mode (hard goals): the method of multipliers around the projection method
  (:mod:`posture.solvers.augmented_lagrangian`), so that hard goals hold to their tolerance
  at the solution and every iterate stays within the limits.
- Metric of the inner solves: tasks of position goals and quadratic joint costs run fused
  and compiled (:mod:`posture.solvers.compiled`); the others with the merit's Newton
  metric where they have joint limits only and every cost term gives its curvature
  (:data:`METRIC`, :func:`newton_applies`), else with the paper's BFGS/DFP updates,
  restarted from a Gauss-Newton H_0.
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
    FeasibilityMerit,
    MeritFunction,
    MultiplierOptions,
    NewtonMerit,
    minimize_restarted,
    projected_newton,
    solve_with_multipliers,
    solve_with_multipliers_newton,
)
from posture.solvers.compiled import compile_task, solve_compiled
from posture.solvers.locking import serialised
from posture.solvers.projection import LinearConstraints, ProjectionOptions
from posture.solvers.reduced import ReducedProblem
from posture.task import Task

STRATEGIES = ("local", "multistart", "sections")

#: Iterations between restarts of the projection method with a fresh H_0.
RESTART_EVERY = 5
#: Metric of the inner solves of tasks off the fused path: ``newton`` (projected Newton
#: on :class:`~posture.solvers.augmented_lagrangian.NewtonMerit`, where it applies) or
#: ``bfgs`` (the paper's variable-metric projection method, restarted).
METRIC = "newton"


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
    warm: bool = False,
) -> _Run:
    """One local solve from x0: plain projection method, or multipliers for hard goals.

    ``warm``: x0 is a previous solution (a warm start); with the Newton metric its basin
    is kept when the solve from it holds every hard constraint (see :func:`_run_newton`).
    """
    fused = compile_task(problem.task, problem.full(x0))
    if fused is not None:
        res, feasible, outer, iterations = solve_compiled(
            fused, x0, max_iterations, gtol, feasibility_first=feasibility_first
        )
        status = res.status if feasible else "infeasible"
        return _Run(res.x, status, feasible, iterations, fused.evaluations, outer)
    if METRIC == "newton" and newton_applies(problem):
        return _run_newton(problem, x0, max_iterations, gtol, warm, feasibility_first)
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


def newton_applies(problem: ReducedProblem) -> bool:
    """Whether the Newton metric covers a task: bounds only, every cost term has curvature."""
    if problem.a_eq.shape[0] or problem.a_in.shape[0]:
        return False
    return NewtonMerit(problem, 1.0).newton_ready()


def _run_newton(
    problem: ReducedProblem,
    x0: np.ndarray,
    max_iterations: int,
    gtol: float,
    warm: bool,
    feasibility_first: bool = False,
) -> _Run:
    """run_local with projected-Newton inner solves (NewtonMerit), the same strategy.

    Hard goals: the method of multipliers from x0, then, if that misses a constraint or
    the task has obstacles, feasibility first (reach the goals alone, then the
    multipliers from there), and the better of the two. From a warm start that already
    ended feasible the second attempt is skipped: a warm start asks for the solution in
    its own basin (the viewer's drag, a study's neighbour), and the detour through the
    obstacles costs five times the warm solve. ``feasibility_first`` (the extra starts of
    the global strategies) skips the first attempt, as the fused path does.
    """
    task = problem.task
    if not task.hard_goals and task.clearance is None:
        merit = NewtonMerit(problem, 1.0)
        res = projected_newton(merit, x0, max_iterations, gtol)
        return _Run(res.x, res.status, True, res.iterations, merit.evaluations, 0)
    options = MultiplierOptions(
        inner=ProjectionOptions(max_iterations=max_iterations, gtol=gtol, update="bfgs")
    )
    out = None
    iterations = evaluations = 0
    if not (feasibility_first and task.hard_goals):
        out = solve_with_multipliers_newton(problem, x0, options)
        iterations, evaluations = out.iterations, out.evaluations
    again = out is None or not out.feasible or (task.clearance is not None and not warm)
    if again and task.hard_goals:
        phase1 = FeasibilityMerit(problem)
        reach = projected_newton(phase1, x0, min(max_iterations, 100), 1e-12)
        second = solve_with_multipliers_newton(problem, reach.x, options, estimate=False)
        iterations += reach.iterations + second.iterations
        evaluations += phase1.evaluations + second.evaluations
        if out is None or _better(second, out, problem):
            out = second
    assert out is not None  # internal invariant: one attempt ran
    status = out.status if out.feasible else "infeasible"
    return _Run(out.x, status, out.feasible, iterations, evaluations, out.outer)


def _inside_soft(task: Task, q: np.ndarray, margins: dict[str, float]) -> bool:
    """Whether a protected link is within a soft obstacle's margin at q."""
    from posture.obstacles.potentials import ObstaclePotential

    kin = task.kinematics(q)
    for term in task.bound_costs:
        if isinstance(term, ObstaclePotential):
            for name, distance in term.clearances(kin).items():
                if distance < margins.get(name, 0.0):
                    return True
    return False


def _hardened_start(task: Task, q0: np.ndarray, max_iterations: int, gtol: float) -> Any:
    """For soft obstacles: the solution with them held as hard ones, a start for the soft task.

    From far away the FIRAS potential's barrier is no barrier for a line search: a link can
    step across a thin obstacle and the search then ends inside it (measured: the catalogue's
    under-table reach with its table made soft ended at a potential of 9.6e6 from the
    neutral posture, 8 from this start; the shelf and box reaches 23 % and 9 % lower
    objectives). The clearance constraints keep every iterate's links out, so their
    solution is on the right side of every obstacle. None without soft obstacles.
    """
    import dataclasses

    soft = [o for o in task.obstacles if not o.hard]
    if not soft:
        return None
    held = task.replace(
        obstacles=tuple(o if o.hard else dataclasses.replace(o, hard=True) for o in task.obstacles)
    )
    return solve_projection(held, q0, max_iterations, strategy="local", gtol=gtol)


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


@serialised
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
    # A start other than the task's initial posture is a warm start (a previous solution).
    warm = not np.array_equal(q0[task.active], task.initial[task.active])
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
    hardened = _hardened_start(task, q0, max_iterations, gtol) if not warm else None
    soft = {o.name: o.margin for o in task.obstacles if not o.hard}
    if hardened is not None:
        candidates.insert(1, problem.start(hardened.q))
        total_iterations += hardened.iterations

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
        # The hardened start is a solution already: continue from it (as a warm start).
        continued = hardened is not None and tried == 2
        run = run_local(
            problem,
            x_start,
            constraints,
            max_iterations,
            gtol,
            feasibility_first=tried > 1 and not continued,
            warm=(warm and tried == 1) or continued,
        )
        total_iterations += run.iterations
        total_evaluations += run.evaluations
        ev = task.evaluate(problem.full(run.x))
        hard_ok = ev.feasible
        # A link inside a soft obstacle's margin (a line search stepped across its
        # barrier) ranks after every posture that keeps the links out.
        inside = hard_ok and soft and _inside_soft(task, ev.q, soft)
        key = (not hard_ok, inside, ev.objective if hard_ok else ev.hard_violation())
        if best is None or key < best[0]:
            best = (key, ev, run)
        done = best[1].reached and best[1].clear and not best[0][1]
        if not queue and tried == len(candidates) and not done:
            queue = fallback()
    assert best is not None  # internal invariant: at least one start
    (infeasible, _, _), ev, run = best
    status = "infeasible" if infeasible else ("kkt" if run.status == "infeasible" else run.status)
    return Result.from_evaluation(
        ev,
        task.human,
        iterations=total_iterations,
        time_s=time.perf_counter() - t0,
        status=status,
        method="projection",
        info={
            "evaluations": total_evaluations,
            "outer": run.outer,
            "starts": tried,
            "strategy": strategy,
            "clear": ev.clear,
            "clearances": ev.clearances,
        },
    )
