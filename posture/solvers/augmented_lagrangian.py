r"""Hard goals for the projection method: an augmented Lagrangian wrapper.

The projection method (Zhao and Badler 1989, section 4.1) handles linear constraints only;
the reach constraint of Mi et al. 2004 (eq. 17, ||x(q) - p|| <= epsilon) is not linear. It
is imposed by the method of multipliers (Hestenes, Powell; Rockafellar's form for
inequalities), whose inner problems are exactly the projection method's problems: a smooth
function over joint limits and linear joint constraints. Every inner iterate is feasible for
the limits, so "limits held throughout" holds by construction.

Two constraint forms are used:

- *Ball residuals* for goals measured in metres (position, line, plane, region): with r(q)
  the goal's residual and rho = ``shrink`` x tolerance,

  .. math::

      e(q) = r \, (1 - \rho / \|r\|)_+ , \qquad e = 0 \iff \|r\| \le \rho,

  an equality e(q) = 0 with a vector multiplier; its Gauss-Newton curvature is well
  conditioned at any distance from the target.
- *Normalised inequalities* g(q) <= 0 (``Goal.constraints``) for angular goals and the
  obstacles' clearances, with the term (max(0, lambda + mu g)^2 - lambda^2) / (2 mu).

Two inner minimisers:

- the paper's variable-metric projection method (:func:`solve_with_multipliers`), whose
  solves start from the inverse of a Gauss-Newton/diagonal Hessian of the merit function
  (Step 0 of the paper lets H_0 be any positive definite matrix), so BFGS starts with the
  right curvature instead of learning it; any linear joint constraints;
- a Newton metric (:func:`solve_with_multipliers_newton`, joint limits only): the merit's
  Hessian (:class:`NewtonMerit`) and, with inequality rows, steps that minimise the
  merit's model with the rows linearised (:meth:`NewtonMerit.direction`), so that a step
  stops at the obstacle a row will meet instead of running through it. The schedule is the
  fused solver's (:mod:`posture.solvers.compiled`): inexact early subproblems, least-squares
  multipliers near feasibility, exact ball Hessians near the target. Measured on the four
  obstacle catalogue tasks: 95-122 iterations instead of 165-2130 (see
  ``benchmarks/obstacle_solves.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from posture.goals import Goal, LineGoal, PlaneGoal, PositionGoal, RegionGoal
from posture.obstacles.kernels import add_point_curvature
from posture.solvers.compiled import NewtonResult
from posture.solvers.compiled import projected_newton as compiled_projected_newton
from posture.solvers.projection import (
    LinearConstraints,
    ProjectionOptions,
    ProjectionResult,
    minimize_projection,
    solve_qp,
)
from posture.solvers.reduced import ReducedProblem

_METRIC_GOALS = (PositionGoal, LineGoal, PlaneGoal, RegionGoal)


@dataclass(frozen=True)
class MultiplierOptions:
    """Settings of the method of multipliers.

    Attributes:
        penalty: Initial penalty mu of ball residuals [1/m^2] (objective units per m^2).
        penalty_angular: Initial penalty of the normalised inequalities (dimensionless).
        growth: Factor applied to a penalty when its violation did not fall by ``decrease``.
        decrease: Required violation ratio between outer iterations.
        max_penalty: Stop (infeasible) once a penalty exceeds this.
        shrink: The ball radius as a fraction of the goal's tolerance (the margin that
            makes the final error hold to the tolerance, not just approach it).
        max_outer: Most outer iterations.
        inner: Options of the inner projection solves (``max_iterations`` is each inner
            solve's budget).
        restart_every: Iterations between restarts of an inner solve with a fresh H_0
            (:func:`minimize_restarted`); 0 chooses 1 (Newton) when the merit function's
            Hessian is exact and 5 otherwise.
    """

    penalty: float = 1e4
    penalty_angular: float = 10.0
    growth: float = 10.0
    decrease: float = 0.25
    max_penalty: float = 1e12
    shrink: float = 0.9
    max_outer: int = 30
    inner: ProjectionOptions = field(
        default_factory=lambda: ProjectionOptions(max_iterations=200, gtol=1e-7, update="bfgs")
    )
    restart_every: int = 0


@dataclass(frozen=True)
class MultiplierResult:
    """Outcome of :func:`solve_with_multipliers`.

    Attributes:
        x: Final variables (n,).
        feasible: Every hard goal within its tolerance.
        converged: Feasible and the last inner solve stopped at a Kuhn-Tucker point.
        status: Status of the last inner solve (``kkt``, ``max_iterations``, ``no_descent``).
        outer: Outer iterations.
        iterations: Inner iterations, all outer iterations together.
        evaluations: Function evaluations.
        violation: Largest hard-goal violation relative to its tolerance (<= 1 feasible).
    """

    x: np.ndarray
    feasible: bool
    converged: bool
    status: str
    outer: int
    iterations: int
    evaluations: int
    violation: float


class MeritFunction:
    """The augmented Lagrangian of a task over its active joints.

    Soft goals and cost terms make f(q); hard goals enter as ball residuals or normalised
    inequalities with multipliers and penalties (see the module docstring).
    """

    def __init__(self, problem: ReducedProblem, shrink: float):
        task = problem.task
        self.problem = problem
        self.task = task
        self.idx = problem.active
        self.ball: list[Goal] = []
        self.angular: list[Goal] = []
        for goal in task.hard_goals:
            (self.ball if isinstance(goal, _METRIC_GOALS) else self.angular).append(goal)
        # Obstacle clearances join the normalised inequalities.
        self.clearance = task.clearance
        self.radius = [shrink * g.tolerance for g in self.ball]
        self.lam_ball = [np.zeros(0) for _ in self.ball]
        self.mu_ball = 0.0
        self.lam_ang = np.zeros(0)
        self.mu_ang = 0.0
        self.evaluations = 0

    # Pieces ------------------------------------------------------------------------------

    def _ball(self, goal: Goal, radius: float, kin) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001
        """Ball residual e (k,) and its Jacobian over x (k, n)."""
        r = goal.residual(kin)
        jac = goal.jacobian(kin)[:, self.idx]
        norm = float(np.sqrt(r @ r))
        if norm <= radius:
            return np.zeros_like(r), np.zeros_like(jac)
        u = r / norm
        s = radius / norm
        # de/dr = I - s (I - u u^T) = (1 - s) I + s u u^T
        e = r * (1.0 - s)
        de = (1.0 - s) * jac + s * np.outer(u, u @ jac)
        return e, de

    def _angular(self, kin) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001
        values, rows = [], []
        for goal in self.angular:
            g, jac = goal.constraints(kin)
            values.append(g)
            rows.append(jac[:, self.idx])
        if self.clearance is not None:
            g, jac = self.clearance.constraints(kin)
            values.append(g)
            rows.append(jac[:, self.idx])
        if not values:
            return np.zeros(0), np.zeros((0, self.idx.size))
        return np.concatenate(values), np.vstack(rows)

    # The merit function --------------------------------------------------------------------

    def __call__(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """Augmented Lagrangian value and gradient over x, (n,)."""
        self.evaluations += 1
        kin = self.task.kinematics(self.problem.full(x))
        f, grad_full = self.task.objective_at(kin)
        grad = grad_full[self.idx]
        mu = self.mu_ball
        for goal, radius, lam in zip(self.ball, self.radius, self.lam_ball, strict=True):
            e, de = self._ball(goal, radius, kin)
            if lam.size == 0:
                lam = np.zeros_like(e)
            f += float(lam @ e) + 0.5 * mu * float(e @ e)
            grad += de.T @ (lam + mu * e)
        if self.angular or self.clearance is not None:
            g, dg = self._angular(kin)
            lam_a = self.lam_ang if self.lam_ang.size else np.zeros_like(g)
            t = np.maximum(0.0, lam_a + self.mu_ang * g)
            f += float(t @ t - lam_a @ lam_a) / (2.0 * self.mu_ang)
            grad += dg.T @ t
        return f, grad

    def violations(self, x: np.ndarray) -> tuple[list[np.ndarray], np.ndarray, float]:
        """Ball residuals, angular constraint values, and the worst error / tolerance."""
        kin = self.task.kinematics(self.problem.full(x))
        balls = [self._ball(g, r, kin)[0] for g, r in zip(self.ball, self.radius, strict=True)]
        ang = self._angular(kin)[0]
        worst = 0.0
        for goal in self.task.hard_goals:
            tol = goal.tolerances()
            for key, err in goal.errors(kin).items():
                worst = max(worst, err / tol[key])
        if self.clearance is not None and not self.clearance.satisfied(kin):
            # A clearance row g = (margin - d) / tolerance > 0 is a violation.
            over = float(ang[-self.clearance.count :].max(initial=0.0))
            worst = max(worst, 1.0 + over)
        return balls, ang, worst

    @property
    def exact(self) -> bool:
        """Whether :meth:`hessian` is exact up to the ball map (every term has curvature)."""
        kin = self.task.kinematics(self.problem.full(self.problem.start(self.task.initial)))
        if any(t.weight and t.curvature(kin) is None for t in self.task.bound_costs):
            return False
        if self.angular or self.clearance is not None:
            return False
        r3 = np.zeros(3)
        for goal in list(self.task.soft_goals) + self.ball:
            v = np.zeros(goal.residual(kin).size) if goal.weight or goal.hard else r3
            if goal.hessian_dot(kin, v) is None:
                return False
        return True

    def hessian(self, x: np.ndarray) -> np.ndarray:
        """Hessian of the merit function at x, (n, n), with the terms the parts provide.

        Cost terms give their diagonal curvature; soft goals 2 w (J^T J + sum_i r_i
        d2 r_i) where they provide the second-order part (``Goal.hessian_dot``), else the
        Gauss-Newton 2 w J^T J; ball residuals mu De^T De plus the multiplier-weighted
        point curvature (the curvature of the ball map itself is left out); angular
        inequalities their Gauss-Newton part on the active set. Not necessarily positive
        definite: see :func:`_inverse`.
        """
        kin = self.task.kinematics(self.problem.full(x))
        idx = self.idx
        n = idx.size
        hess = np.zeros((n, n))
        diag = np.zeros(n)
        for term in self.task.bound_costs:
            curv = term.curvature(kin)
            if curv is not None and term.weight:
                diag += term.weight * curv[idx]
        for goal in self.task.soft_goals:
            if not goal.weight:
                continue
            r = goal.residual(kin)
            jac = goal.jacobian(kin)[:, idx]
            hess += 2.0 * goal.weight * (jac.T @ jac)
            second = goal.hessian_dot(kin, r)
            if second is not None:
                hess += 2.0 * goal.weight * second[np.ix_(idx, idx)]
        for goal, radius, lam in zip(self.ball, self.radius, self.lam_ball, strict=True):
            e, de = self._ball(goal, radius, kin)
            if not np.any(e):
                # Inside the ball the term is flat; keep the metric of its slope outside.
                jac = goal.jacobian(kin)[:, idx]
                hess += self.mu_ball * (jac.T @ jac)
                continue
            # sum_j w_j d2 e_j with w = lambda + mu e: the ball map's own curvature
            # B (strong across the direction to the target, ~ |w| / |r|) through J, plus the
            # point curvature weighted by de/dr^T w.
            r = goal.residual(kin)
            jac = goal.jacobian(kin)[:, idx]
            norm = float(np.linalg.norm(r))
            u, s = r / norm, radius / norm
            w = (lam if lam.size else np.zeros_like(e)) + self.mu_ball * e
            pw = w - u * float(u @ w)
            ball = (radius / norm**2) * (
                float(u @ w) * (np.eye(u.size) - np.outer(u, u)) + np.outer(pw, u) + np.outer(u, pw)
            )
            hess += self.mu_ball * (de.T @ de) + jac.T @ ball @ jac
            second = goal.hessian_dot(kin, w - s * pw)
            if second is not None:
                hess += second[np.ix_(idx, idx)]
        if self.angular or self.clearance is not None:
            g, dg = self._angular(kin)
            lam_a = self.lam_ang if self.lam_ang.size else np.zeros_like(g)
            act = (lam_a + self.mu_ang * g) > 0.0
            hess += self.mu_ang * (dg[act].T @ dg[act])
        hess[np.diag_indices(n)] += diag
        return hess

    # Gauss-Newton part only, kept for callers that want a positive semi-definite model.
    hessian_estimate = hessian


def _inverse(hess: np.ndarray) -> np.ndarray:
    """Inverse of a symmetric matrix with its eigenvalues lifted to be positive.

    The exact Hessian of a posture problem is indefinite away from a minimum (the residual
    times the kinematic curvature); lifting the eigenvalues to a small positive floor keeps
    every step a descent direction, as Step 3 of the projection method needs.
    """
    vals, vecs = np.linalg.eigh(0.5 * (hess + hess.T))
    top = float(np.abs(vals).max(initial=0.0))
    floor = 1e-6 * max(top, 1.0)
    vals = np.where(vals < floor, np.maximum(np.abs(vals), floor), vals)
    return (vecs / vals) @ vecs.T


@dataclass(frozen=True)
class RestartedResult:
    """Outcome of :func:`minimize_restarted`: the last inner result and the totals."""

    last: ProjectionResult
    iterations: int
    restarts: int


def minimize_restarted(
    fun_and_grad,  # noqa: ANN001
    hessian,  # noqa: ANN001
    x0: np.ndarray,
    constraints: LinearConstraints,
    options: ProjectionOptions,
    restart_every: int,
) -> RestartedResult:
    """The projection method restarted every few iterations with a fresh H_0.

    Far from a solution the curvature of a posture problem changes quickly (the arm swings
    through large angles), and BFGS spends most of its iterations relearning it. Restarting
    Step 0 with H_0 = (Gauss-Newton Hessian)^-1 at the current point keeps the metric right;
    between restarts the BFGS updates of eq. 28 refine it. ``restart_every`` large is the
    plain method.

    Args:
        fun_and_grad: Objective, x -> (f, g).
        hessian: x -> Hessian estimate (n, n), symmetric positive definite.
        x0: Feasible start (n,).
        constraints: Linear constraints over x.
        options: Inner options; ``max_iterations`` is the total budget.
        restart_every: Iterations between restarts, >= 1.

    Returns:
        The last inner result (its status tells whether a KKT point was reached).
    """
    budget = options.max_iterations
    inner = replace(options, max_iterations=max(1, min(restart_every, budget)))
    x, total, restarts = np.array(x0, dtype=float), 0, 0
    known: tuple[float, np.ndarray] | None = None
    while True:
        res = minimize_projection(
            fun_and_grad, x, constraints, inner, H0=_inverse(hessian(x)), start=known
        )
        total += res.iterations
        restarts += 1
        x = res.x
        known = (res.fun, res.grad)
        if res.status != "max_iterations" or total >= budget:
            return RestartedResult(res, total, restarts)


def _update_multipliers(
    merit,  # noqa: ANN001 - MeritFunction or NewtonMerit
    balls: list[np.ndarray],
    ang: np.ndarray,
    opt: MultiplierOptions,
    prev_ball: float,
    prev_ang: float,
) -> tuple[float, float]:
    """First-order multiplier updates (Hestenes-Powell; Rockafellar for g <= 0).

    Each penalty grows by ``opt.growth`` when its residual did not fall by
    ``opt.decrease``. Returns the residual norms (ball, angular) for the next call.
    """
    for k, e in enumerate(balls):
        lam = merit.lam_ball[k]
        unset = lam is None or lam.size == 0
        merit.lam_ball[k] = (np.zeros_like(e) if unset else lam) + merit.mu_ball * e
    if ang.size:
        lam_a = merit.lam_ang if merit.lam_ang.size else np.zeros_like(ang)
        merit.lam_ang = np.maximum(0.0, lam_a + merit.mu_ang * ang)
    ball_norm = max((float(np.linalg.norm(e)) for e in balls), default=0.0)
    ang_norm = float(np.maximum(ang, 0.0).max(initial=0.0))
    if ball_norm > opt.decrease * prev_ball:
        merit.mu_ball *= opt.growth
    if ang_norm > opt.decrease * prev_ang:
        merit.mu_ang *= opt.growth
    return ball_norm, ang_norm


def solve_with_multipliers(
    problem: ReducedProblem,
    x0: np.ndarray,
    constraints: LinearConstraints,
    options: MultiplierOptions | None = None,
) -> MultiplierResult:
    """Minimise the task objective subject to its hard goals, within the linear constraints.

    Args:
        problem: The reduced task.
        x0: Feasible start for the linear constraints (n,).
        constraints: Joint limits and linear joint constraints over x.
        options: Method-of-multipliers settings.

    Returns:
        The final point and why the method stopped. An unreachable hard goal ends with
        ``feasible = False`` at the point where the penalty gave up: the best compromise
        the penalty drove towards.
    """
    opt = options or MultiplierOptions()
    merit = MeritFunction(problem, opt.shrink)
    # Newton steps (a restart at every iteration) when the Hessian is exact; otherwise
    # let BFGS learn the missing curvature between restarts.
    restart = 1 if merit.exact else 5
    merit.mu_ball = opt.penalty
    merit.mu_ang = opt.penalty_angular
    x = np.array(x0, dtype=float)
    iterations = 0
    prev_ball, prev_ang = np.inf, np.inf
    res: ProjectionResult | None = None
    outer = 0
    best_x, best_violation = x.copy(), np.inf
    stalled, last_worst = 0, np.inf
    for outer in range(1, opt.max_outer + 1):
        run = minimize_restarted(
            merit, merit.hessian, x, constraints, opt.inner, opt.restart_every or restart
        )
        res = run.last
        iterations += run.iterations
        x = res.x
        balls, ang, worst = merit.violations(x)
        if worst < best_violation:
            best_x, best_violation = x.copy(), worst
        # An unreachable goal: the penalty grows but the error no longer shrinks.
        stalled = stalled + 1 if worst > 1.0 and worst >= 0.95 * last_worst else 0
        last_worst = worst
        if stalled >= 2:
            break
        if worst <= 1.0 and res.status != "max_iterations":
            return MultiplierResult(
                x=x,
                feasible=True,
                converged=res.status == "kkt",
                status=res.status,
                outer=outer,
                iterations=iterations,
                evaluations=merit.evaluations,
                violation=worst,
            )
        prev_ball, prev_ang = _update_multipliers(merit, balls, ang, opt, prev_ball, prev_ang)
        if max(merit.mu_ball, merit.mu_ang) > opt.max_penalty:
            break
    assert res is not None  # internal invariant: max_outer >= 1
    return MultiplierResult(
        x=best_x,
        feasible=best_violation <= 1.0,
        converged=False,
        status=res.status,
        outer=outer,
        iterations=iterations,
        evaluations=merit.evaluations,
        violation=best_violation,
    )


# ------------------------------------------------------------------------------------------
# The Newton metric: projected Newton inner solves on the same merit function
# ------------------------------------------------------------------------------------------


#: Default step bound of the Newton-metric inner solves [rad or m].
MAX_STEP = 0.3
#: A solve that stalls this close to feasibility (largest violation / tolerance) is
#: finished by :func:`_restore`.
RESTORE_WITHIN = 1.1


class NewtonMerit:
    r"""The augmented Lagrangian of :class:`MeritFunction` with its Hessian, in one pass.

    ``merit(x, hessian)`` returns (f, gradient (n,), Hessian (n, n) or None); with
    ``lower``, ``upper`` and ``evaluations`` it is what :func:`projected_newton` (and
    :func:`posture.solvers.compiled.projected_newton`) minimise. The parts of the Hessian:

    - cost terms: their diagonal curvature, or the full matrix of those that give one
      (``hessian(kin)``, e.g. the FIRAS term's);
    - soft goals: 2 w (J^T J + sum_i r_i d2 r_i) where the goal provides the second-order
      part, else the Gauss-Newton 2 w J^T J;
    - ball residuals: mu De^T De, plus within ``exact_within`` tolerances of the target
      the ball map's curvature and the multiplier-weighted point curvature (as
      :meth:`MeritFunction.hessian`); Gauss-Newton beyond, where the second-order terms
      make the Hessian indefinite (the fused solver's rule,
      :data:`posture.solvers.compiled.EXACT_WITHIN`);
    - normalised inequalities g <= 0 with t = max(0, lambda + mu g): mu dg^T dg on the
      rows with t > 0 plus t times a Hessian of g itself: 2 s J^T J for a direction goal
      (g = s ||r||^2 - 1, its Gauss-Newton part), dg^T dg / (2 (g + 1)) (that part along
      dg) for the other squared forms, and for clearance rows the kinematic curvature of
      the distance with the closest point and normal held
      (:meth:`posture.obstacles.ClearanceConstraint.curvature`).

    The inner step is :meth:`direction`, which sees the inequality rows through their
    linearisations (and a link's two end points beside its closest point).

    Args:
        problem: The reduced task.
        shrink: Ball radius as a fraction of each metric goal's tolerance.
        exact_within: Exact ball Hessian within this many tolerances of the target.
    """

    #: Largest joint change of one step [rad or m] (:func:`projected_newton`): with
    #: obstacles the path matters (which side of a board the arm ends on), and the
    #: linearised clearances hold over short steps only (measured on the four obstacle
    #: catalogue tasks: 0.3 rad takes the fewest evaluations of 0.1 - 1 rad and none).
    max_step: float = MAX_STEP

    def __init__(self, problem: ReducedProblem, shrink: float, exact_within: float = 50.0):
        from posture.goals import DirectionGoal

        task = problem.task
        self.problem = problem
        self.task = task
        self.idx = problem.active
        self.lower, self.upper = problem.lower, problem.upper
        self.ball = [g for g in task.hard_goals if isinstance(g, _METRIC_GOALS)]
        self.angular = [g for g in task.hard_goals if not isinstance(g, _METRIC_GOALS)]
        self._direction = [isinstance(g, DirectionGoal) for g in self.angular]
        self.clearance = task.clearance
        self.radius = [shrink * g.tolerance for g in self.ball]
        self.exact_within = [exact_within * g.tolerance for g in self.ball]
        self.lam_ball: list[np.ndarray | None] = [None for _ in self.ball]
        self.mu_ball = 0.0
        self.lam_ang = np.zeros(0)
        self.mu_ang = 0.0
        self.soft = [g for g in task.soft_goals if g.weight]
        self.costs = [t for t in task.bound_costs if t.weight]
        self.evaluations = 0
        self._q = problem.full(problem.start(task.initial))
        self._model: tuple | None = None
        #: Whether the step's model sees the links' end points beside their closest
        #: points (:meth:`direction`).
        self.ends = True

    # Support -----------------------------------------------------------------------------

    def kinematics(self, x: np.ndarray):  # noqa: ANN201
        """Kinematics at variables x."""
        q = self._q
        q[self.idx] = x
        return self.task.kinematics(q.copy())

    def newton_ready(self) -> bool:
        """Whether every weighted cost term gives curvature (else the metric misses it)."""
        kin = self.kinematics(self.problem.start(self.task.initial))
        for term in self.costs:
            if getattr(term, "hessian", None) is None and term.curvature(kin) is None:
                return False
        return True

    @property
    def has_rows(self) -> bool:
        """Whether there are inequality rows (angular hard goals or clearances)."""
        return bool(self.angular) or self.clearance is not None

    def _inequalities(self, kin, ends: bool = False):  # noqa: ANN001, ANN202
        """Rows g (c,) and dg over x (c, n), the clearance state, and the end-point rows.

        With ``ends``, also the clearance rows of the links' end points: (g, dg) of the
        m1 rows and of the m2 rows, each (k,) and (k, n) for the k clearance rows.
        """
        idx = self.idx
        values, rows = [], []
        for goal in self.angular:
            g, jac = goal.constraints(kin)
            values.append(g)
            rows.append(jac[:, idx])
        state, extra = None, None
        if self.clearance is not None:
            state = self.clearance.evaluate(kin, ends=ends, columns=idx)
            k = self.clearance.count
            g = state.g
            values.append(g[:k])
            rows.append(state.jacobian[:k])
            if ends:
                extra = (
                    (g[k : 2 * k], state.jacobian[k : 2 * k]),
                    (g[2 * k :], state.jacobian[2 * k :]),
                )
        if not values:
            return np.zeros(0), np.zeros((0, idx.size)), state, extra
        return np.concatenate(values), np.vstack(rows), state, extra

    # The merit function --------------------------------------------------------------------

    def __call__(self, x: np.ndarray, hessian: bool = False):  # noqa: ANN204
        """Merit value, gradient (n,) and, with ``hessian``, the Hessian (n, n)."""
        self.evaluations += 1
        kin = self.kinematics(x)
        idx = self.idx
        n = idx.size
        f = 0.0
        grad_full = np.zeros(self.task.human.nq)
        h = np.zeros((n, n)) if hessian else None
        diag = np.zeros(n)
        for goal in self.soft:
            r, jac_full = goal.residual(kin), goal.jacobian(kin)
            f += goal.weight * float(r @ r)
            grad_full += 2.0 * goal.weight * (jac_full.T @ r)
            if h is not None:
                jac = jac_full[:, idx]
                h += 2.0 * goal.weight * (jac.T @ jac)
                self._add_second(goal, kin, 2.0 * goal.weight * r, h)
        for term in self.costs:
            v, g_term = term.value_and_gradient(kin)
            f += term.weight * v
            grad_full += term.weight * g_term
            if h is not None:
                full = getattr(term, "hessian", None)
                if full is not None:
                    h += term.weight * full(kin)[np.ix_(idx, idx)]
                else:
                    curv = term.curvature(kin)
                    if curv is not None:
                        diag += term.weight * curv[idx]
        grad = grad_full[idx]
        mu = self.mu_ball
        for k, goal in enumerate(self.ball):
            r = goal.residual(kin)
            jac = goal.jacobian(kin)[:, idx]
            norm = math.sqrt(float(r @ r))
            radius = self.radius[k]
            if norm <= radius:
                if h is not None:
                    h += mu * (jac.T @ jac)
                continue
            lam = self.lam_ball[k]
            if lam is None:
                lam = np.zeros_like(r)
            u = r / norm
            s = radius / norm
            e = r * (1.0 - s)
            de = (1.0 - s) * jac + s * np.outer(u, u @ jac)
            w = lam + mu * e
            f += float(lam @ e) + 0.5 * mu * float(e @ e)
            grad += de.T @ w
            if h is not None:
                h += mu * (de.T @ de)
                if norm < self.exact_within[k]:
                    uw = float(u @ w)
                    pw = w - u * uw
                    ball = (radius / norm**2) * (
                        uw * (np.eye(u.size) - np.outer(u, u)) + np.outer(pw, u) + np.outer(u, pw)
                    )
                    h += jac.T @ ball @ jac
                    self._add_second(goal, kin, w - s * pw, h)
        if h is not None:
            h[np.diag_indices(n)] += diag
        self._model = None
        if not self.has_rows:
            return f, grad, h
        g, dg, state, extra = self._inequalities(kin, ends=h is not None and self.ends)
        lam_a = self.lam_ang if self.lam_ang.size else np.zeros_like(g)
        t = np.maximum(0.0, lam_a + self.mu_ang * g)
        f += float(t @ t - lam_a @ lam_a) / (2.0 * self.mu_ang)
        if h is not None:
            self._inequality_curvature(kin, g, dg, t, state, h)
            # The smooth part of the model and its rows, for direction().
            self._model = (h.copy(), grad.copy(), g, dg, extra, lam_a, self.mu_ang, x.copy())
            act = t > 0.0
            if act.any():
                rows = dg[act]
                h += self.mu_ang * (rows.T @ rows)
        grad += dg.T @ t
        return f, grad, h

    def _add_second(self, goal: Goal, kin, v: np.ndarray, h: np.ndarray) -> None:  # noqa: ANN001
        """H += sum_i v_i d2 r_i / dx dx of a goal's residual, where the goal gives it."""
        if type(goal) is PositionGoal:
            # Kinematics.point_hessian_dot on the variables' columns only, compiled.
            jac = np.ascontiguousarray(kin.jacobian(goal.frame)[:, self.idx])
            add_point_curvature(jac, float(v[0]), float(v[1]), float(v[2]), h)
            return
        second = goal.hessian_dot(kin, v)
        if second is not None:
            h += second[np.ix_(self.idx, self.idx)]

    def _inequality_curvature(self, kin, g, dg, t, state, h) -> None:  # noqa: ANN001
        """Add sum_i t_i (a Hessian of g_i) to h (class docstring)."""
        idx = self.idx
        row = 0
        for goal, direction in zip(self.angular, self._direction, strict=True):
            count = 1 if direction else goal.constraints(kin)[0].size
            for i in range(row, row + count):
                if t[i] <= 0.0:
                    continue
                if direction:
                    r = goal.residual(kin)
                    jac = goal.jacobian(kin)[:, idx]
                    scale = (g[i] + 1.0) / max(float(r @ r), 1e-300)
                    h += t[i] * 2.0 * scale * (jac.T @ jac)
                else:
                    h += t[i] * np.outer(dg[i], dg[i]) / (2.0 * max(g[i] + 1.0, 1e-12))
            row += count
        if state is not None:
            weights = t[row:]
            if np.any(weights > 0.0):
                h += self.clearance.curvature(state, weights)

    def direction(self, h: np.ndarray, g: np.ndarray, free: np.ndarray) -> np.ndarray:
        r"""The inner step, (n,), from the last Hessian evaluation.

        With inequality rows the merit is only piecewise twice differentiable: a row whose
        t = lambda + mu g is zero at x has no curvature there, so a plain Newton step runs
        straight through an obstacle that the row would stop one step later, and the line
        search then cuts the step to a few per cent (measured on ``reach_into_box``: 100
        iterations of 4-5 evaluations each). Instead the step minimises the merit's model
        with every row linearised, over the joint limits and a step bound (``max_step``),

        .. math::

            \min_s\; g_0^T s + \tfrac12 s^T H_0 s
                 + \frac{1}{2\mu} \sum_i \max(0, \lambda_i + \mu \max_k (c_{ik} + a_{ik}^T s))^2

        (H_0, g_0: the smooth part's Hessian, its eigenvalues lifted positive, and
        gradient). A clearance row's pieces k are the linearisations at the link's
        closest point and at its two end points: the link's distance is the smallest of
        its points', so a link lying along a face, whose closest point jumps between its
        ends, is modelled by both (at s = 0 the closest point's piece is the largest, so
        the model has the merit's gradient, and its minimiser is a descent direction).
        With a slack z_i >= max(0, lambda_i / mu + c_ik + a_ik^T s) per row it is a small
        strictly convex QP (:func:`posture.solvers.projection.solve_qp`); pieces that
        cannot reach zero within the step bound are left out.

        Args:
            h: Hessian of the merit at x (n, n) (used when there are no rows).
            g: Gradient at x (n,).
            free: The joints no bound holds (n,) bool (used when there are no rows).
        """
        model = self._model
        if model is None:
            return _newton_step(h, g, free)
        h0, g0, c, a, extra, lam, mu, x = model
        n = g0.size
        cap = self.max_step
        lo = np.maximum(self.lower - x, -cap)
        hi = np.minimum(self.upper - x, cap)
        # Pieces (rows, k): the row itself, then the end points of clearance rows.
        if extra is None:
            cs, as_ = c[:, None], a[:, None, :]
        else:
            first = c.size - extra[0][0].size
            cs = np.repeat(c[:, None], 3, axis=1)
            as_ = np.repeat(a[:, None, :], 3, axis=1)
            for k, (ce, ae) in enumerate(extra, start=1):
                cs[first:, k] = ce
                as_[first:, k] = ae
        shift = cs + (lam / mu)[:, None]
        near = shift + np.abs(as_) @ np.maximum(hi, -lo) > 0.0
        rows = np.flatnonzero(near.any(axis=1))
        count = rows.size
        pieces = np.argwhere(near[rows])  # (j, k): row rows[j], piece k
        m = pieces.shape[0]
        # Variables (s, z); constraints: pieces, z >= 0, lo <= s <= hi.
        cons = np.zeros((m + count + 2 * n, n + count))
        bound = np.empty(m + count + 2 * n)
        cons[:m, :n] = as_[rows[pieces[:, 0]], pieces[:, 1]]
        cons[np.arange(m), n + pieces[:, 0]] = -1.0
        bound[:m] = -shift[rows[pieces[:, 0]], pieces[:, 1]]
        cons[m + np.arange(count), n + np.arange(count)] = -1.0
        bound[m : m + count] = 0.0
        eye = np.eye(n)
        cons[m + count : m + count + n, :n] = eye
        bound[m + count : m + count + n] = hi
        cons[m + count + n :, :n] = -eye
        bound[m + count + n :] = -lo
        hinv = np.zeros((n + count, n + count))
        hinv[:n, :n] = _lifted_inverse(h0)
        hinv[n:, n:] = np.eye(count) / mu
        y = solve_qp(hinv, np.concatenate([g0, np.zeros(count)]), cons, bound)
        if y is None:  # pragma: no cover - a rounding breakdown of the QP
            return _newton_step(h, g, free)
        return y[:n]

    # Feasibility --------------------------------------------------------------------------

    def violations(self, x: np.ndarray) -> tuple[list[np.ndarray], np.ndarray, float]:
        """Ball residuals e, inequality values g and the worst error / tolerance at x."""
        kin = self.kinematics(x)
        balls = []
        for goal, radius in zip(self.ball, self.radius, strict=True):
            r = goal.residual(kin)
            norm = math.sqrt(float(r @ r))
            balls.append(r * max(0.0, 1.0 - radius / norm) if norm > 0.0 else r)
        ang = self._inequalities(kin)[0] if self.has_rows else np.zeros(0)
        worst = 0.0
        for goal in self.task.hard_goals:
            tol = goal.tolerances()
            for key, err in goal.errors(kin).items():
                worst = max(worst, err / tol[key])
        if self.clearance is not None:
            rows = ang[ang.size - self.clearance.count :]
            slack = 1e-9 / self.clearance.tolerances
            if np.any(rows > slack):
                worst = max(worst, 1.0 + float(rows.max()))
        return balls, ang, worst


#: :func:`projected_newton` stops (``no_descent``) when the merit fell by less than
#: STALL_DECREASE (1 + |f|) over the last STALL_WINDOW iterations.
STALL_WINDOW = 10
STALL_DECREASE = 1e-5
#: :func:`solve_with_multipliers_newton` gives up (infeasible) when an inner solve stalls
#: with a hard goal farther than this many tolerances (5 cm for a 0.1 mm reach).
GIVE_UP = 500.0


def _lift(h: np.ndarray) -> np.ndarray:
    """H itself if positive definite, else with its eigenvalues lifted (see _inverse)."""
    try:
        np.linalg.cholesky(h)
        return h
    except np.linalg.LinAlgError:
        vals, vecs = np.linalg.eigh(0.5 * (h + h.T))
        floor = 1e-6 * max(float(np.abs(vals).max(initial=0.0)), 1.0)
        return (vecs * np.maximum(np.abs(vals), floor)) @ vecs.T


def _lifted_inverse(h: np.ndarray) -> np.ndarray:
    """Inverse of h, its eigenvalues lifted positive where it is not positive definite."""
    try:
        low = np.linalg.cholesky(h)
    except np.linalg.LinAlgError:
        vals, vecs = np.linalg.eigh(0.5 * (h + h.T))
        floor = 1e-6 * max(float(np.abs(vals).max(initial=0.0)), 1.0)
        return (vecs / np.maximum(np.abs(vals), floor)) @ vecs.T
    inv_low = np.linalg.inv(low)
    return inv_low.T @ inv_low


def _newton_step(h: np.ndarray, g: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Newton step on the free joints, -Z (Z^T H Z)^-1 Z^T g, eigenvalues lifted positive."""
    s = np.zeros_like(g)
    if free.any():
        s[free] = -np.linalg.solve(_lift(h[np.ix_(free, free)]), g[free])
    return s


def projected_newton(
    merit,  # noqa: ANN001
    x0: np.ndarray,
    max_iterations: int = 100,
    gtol: float = 1e-7,
    delta1: float = 1e-4,
) -> NewtonResult:
    """Projected Newton on the bounds, :func:`posture.solvers.compiled.projected_newton`.

    The same iteration (Bertsekas's eps-active bounds fixed, every other bound released,
    the step taken along the projected arc with Armijo backtracking and quadratic
    interpolation, Powell's delta1), with the generic merit's direction
    (:meth:`NewtonMerit.direction`) and step bound (``merit.max_step`` per joint), and a
    stop (``no_descent``) when the merit fell by less than :data:`STALL_DECREASE`
    (1 + |f|) over :data:`STALL_WINDOW` iterations, which happens when the iterate creeps
    along a kink (a link pressed against an obstacle's edge).
    """
    return compiled_projected_newton(
        merit, x0, max_iterations, gtol, delta1, STALL_WINDOW, STALL_DECREASE, _newton_step
    )


def _estimate_newton_multipliers(merit: NewtonMerit, x: np.ndarray, cutoff: float) -> None:
    """Least-squares multipliers at x: min |Z^T (grad f + De^T lam + dG^T nu)|, nu >= 0.

    f is the objective without the hard terms; the ball rows enter with their residual
    Jacobians, the inequality rows that hold (g >= -``cutoff``) with theirs, and Z keeps
    the joints no bound holds (the fused solver's estimate, with inequalities). Negative
    inequality multipliers are clipped to zero. At a Kuhn-Tucker point this is the
    exact multiplier, so a warm start from a solved posture needs no penalty detour.
    """
    kin = merit.kinematics(x)
    idx = merit.idx
    _, grad = merit.problem.objective(x)
    rows, sizes = [], []
    for goal in merit.ball:
        rows.append(goal.jacobian(kin)[:, idx])
        sizes.append(goal.residual(kin).size)
    g = None
    if merit.angular or merit.clearance is not None:
        g, dg, _, _ = merit._inequalities(kin)
        near = g >= -cutoff
        rows.append(dg[near])
    if not rows:
        return
    a = np.vstack(rows)
    held = ((x <= merit.lower) & (grad > 0.0)) | ((x >= merit.upper) & (grad < 0.0))
    a[:, held] = 0.0
    normal = a @ a.T + 1e-12 * np.eye(a.shape[0])
    try:
        np.linalg.cholesky(normal)
    except np.linalg.LinAlgError:
        return
    sol = -np.linalg.solve(normal, a @ grad)
    start = 0
    for k, size in enumerate(sizes):
        merit.lam_ball[k] = sol[start : start + size]
        start += size
    if g is not None:
        lam = np.zeros(g.size)
        lam[near] = np.maximum(sol[start:], 0.0)
        merit.lam_ang = lam


def _restore(merit: NewtonMerit, x: np.ndarray) -> tuple[np.ndarray, float]:
    """Gauss-Newton projection of a nearly feasible x onto the hard constraints.

    The method of multipliers approaches its constraints from the infeasible side; where
    the merit is not smooth (a link along an obstacle's edge) the last micrometres can
    stall the inner solves. Each step here is the smallest joint change (within the
    limits) that satisfies the linearised constraints: the balls' tangent half-spaces at
    95 % of the tolerance, the inequalities with a 1e-4 (in tolerances) margin. A few
    micrometres' correction changes the objective by its multipliers times as much.

    Returns:
        The last point and its worst violation / tolerance (<= 1: feasible).
    """
    idx = merit.idx
    worst = merit.violations(x)[2]
    for _ in range(3):
        if worst <= 1.0:
            break
        kin = merit.kinematics(x)
        rows, bounds = [], []
        for goal in merit.ball:
            r = goal.residual(kin)
            norm = math.sqrt(float(r @ r))
            if norm > 0.0:
                rows.append((r / norm) @ goal.jacobian(kin)[:, idx])
                bounds.append(0.95 * goal.tolerance - norm)
        if merit.has_rows:
            g, dg, _, _ = merit._inequalities(kin)
            near = g > -1.0
            rows.extend(dg[near])
            bounds.extend(-1e-4 - g[near])
        n = idx.size
        eye = np.eye(n)
        cons = np.vstack([np.array(rows).reshape(-1, n), eye, -eye])
        rhs = np.concatenate([np.array(bounds), merit.upper - x, x - merit.lower])
        step = solve_qp(eye, np.zeros(n), cons, rhs)
        if step is None:  # pragma: no cover - the linearisation has no feasible step
            break
        x = np.clip(x + step, merit.lower, merit.upper)
        worst = merit.violations(x)[2]
    return x, worst


def solve_with_multipliers_newton(
    problem: ReducedProblem,
    x0: np.ndarray,
    options: MultiplierOptions | None = None,
    estimate: bool = True,
) -> MultiplierResult:
    """:func:`solve_with_multipliers` with projected-Newton inner solves (bounds only).

    The inner problems are the same augmented Lagrangians; each is minimised over the
    joint limits by :func:`posture.solvers.compiled.projected_newton` on
    :class:`NewtonMerit` (a Newton metric instead of the BFGS/DFP estimate of the
    projection method). As in the fused solver (:mod:`posture.solvers.compiled`), the
    early subproblems are inexact (Kuhn-Tucker tolerance ``INNER_GTOL``, divided by 10 at
    each outer iteration down to ``options.inner.gtol``; the subproblem that meets every
    hard constraint is then solved to ``gtol``) and a start within ``ESTIMATE_WITHIN``
    tolerances of every hard goal begins with least-squares multipliers.

    Args:
        problem: The reduced task; its linear constraints must be bounds only.
        x0: Start within the bounds (n,).
        options: Settings (``inner.max_iterations`` caps each inner solve at 100).
        estimate: Whether to estimate the multipliers at a start near feasibility.

    Returns:
        The final point and why the method stopped (as :func:`solve_with_multipliers`).
    """
    from posture.solvers.compiled import ESTIMATE_WITHIN, EXACT_WITHIN, INNER_GTOL

    opt = options or MultiplierOptions()
    merit = NewtonMerit(problem, opt.shrink, EXACT_WITHIN)
    merit.mu_ball = opt.penalty
    merit.mu_ang = opt.penalty_angular
    gtol = opt.inner.gtol
    inner = min(opt.inner.max_iterations, 100)
    x = np.clip(np.array(x0, dtype=float), merit.lower, merit.upper)
    iterations = 0
    prev_ball, prev_ang = np.inf, np.inf
    best: tuple[float, np.ndarray, str] | None = None
    stalled, last_worst = 0, np.inf
    tol = max(gtol, INNER_GTOL)
    if estimate and merit.violations(x)[2] <= ESTIMATE_WITHIN:
        _estimate_newton_multipliers(merit, x, 1.0)
    outer = 0
    status = "max_iterations"
    for outer in range(1, opt.max_outer + 1):
        res = projected_newton(merit, x, inner, tol)
        iterations += res.iterations
        balls, ang, worst = merit.violations(res.x)
        if worst <= 1.0 and res.status != "max_iterations" and tol > gtol:
            res = projected_newton(merit, res.x, inner, gtol)
            iterations += res.iterations
            balls, ang, worst = merit.violations(res.x)
        tol = max(gtol, 0.1 * tol)
        x, status = res.x, res.status
        if best is None or worst < best[0]:
            best = (worst, x.copy(), status)
        # An unreachable goal: the penalty grows but the error no longer shrinks.
        stalled = stalled + 1 if worst > 1.0 and worst >= 0.95 * last_worst else 0
        last_worst = worst
        if stalled >= 2:
            break
        # Blocked: the inner solve stalled (creeping along an obstacle) with a hard goal
        # still far away, or found no descent at all (a link through a thin board, where
        # the distance is flat); a larger penalty only presses harder (measured: 3 outer
        # iterations of 30-100 inner ones without progress on three catalogue tasks).
        if status == "no_descent" and (worst > GIVE_UP or (worst > 1.0 and res.iterations <= 1)):
            break
        if status == "no_descent" and 1.0 < worst <= RESTORE_WITHIN:
            x, worst = _restore(merit, x)
            if worst < best[0]:
                best = (worst, x.copy(), status)
        if worst <= 1.0 and status != "max_iterations":
            return MultiplierResult(
                x=x,
                feasible=True,
                converged=status == "kkt",
                status=status,
                outer=outer,
                iterations=iterations,
                evaluations=merit.evaluations,
                violation=worst,
            )
        prev_ball, prev_ang = _update_multipliers(merit, balls, ang, opt, prev_ball, prev_ang)
        if max(merit.mu_ball, merit.mu_ang) > opt.max_penalty:
            break
    assert best is not None  # internal invariant: max_outer >= 1
    return MultiplierResult(
        x=best[1],
        feasible=best[0] <= 1.0,
        converged=False,
        status=best[2],
        outer=outer,
        iterations=iterations,
        evaluations=merit.evaluations,
        violation=best[0],
    )


class FeasibilityMerit:
    """Sum of squared hard-goal residuals with its Hessian (Mi et al.'s CONS-DOT phase 1).

    The interface of :class:`NewtonMerit`. The Hessian is 2 (J^T J + sum_i r_i d2 r_i)
    where the goal provides the second-order part, else Gauss-Newton 2 J^T J.
    """

    #: Largest joint change of one step (as :attr:`NewtonMerit.max_step`).
    max_step: float = MAX_STEP

    def __init__(self, problem: ReducedProblem):
        self.problem = problem
        self.task = problem.task
        self.idx = problem.active
        self.lower, self.upper = problem.lower, problem.upper
        self.goals = problem.task.hard_goals
        self.evaluations = 0

    def __call__(self, x: np.ndarray, hessian: bool = False):  # noqa: ANN204
        """Value, gradient (n,) and, with ``hessian``, the Hessian (n, n)."""
        self.evaluations += 1
        kin = self.task.kinematics(self.problem.full(x))
        idx = self.idx
        n = idx.size
        f, grad = 0.0, np.zeros(n)
        h = 1e-9 * np.eye(n) if hessian else None
        for goal in self.goals:
            r = goal.residual(kin)
            jac = goal.jacobian(kin)[:, idx]
            f += float(r @ r)
            grad += 2.0 * (jac.T @ r)
            if h is not None:
                h += 2.0 * (jac.T @ jac)
                second = goal.hessian_dot(kin, r)
                if second is not None:
                    h += 2.0 * second[np.ix_(idx, idx)]
        return f, grad, h
