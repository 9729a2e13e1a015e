"""The projection method of Zhao and Badler (1989), section 4.1, as written.

Davidon's variable-metric method with the BFGS inverse-Hessian update (eq. 28), switched to
DFP (eq. 29) by Fletcher's rule, combined with Rosen's gradient projection as Goldfarb (1969)
combined DFP with it, for

    min f(x)  s.t.  lower <= x <= upper,  A_eq x = b_eq,  A_ineq x <= b_ineq

(problem (3) of the paper). Every iterate is feasible. :func:`minimize_projection` runs
Steps 0-5 (:func:`_solve`); :func:`minimize_restarted` restarts it every few iterations from
H_0 = (Gauss-Newton Hessian)^-1. Deviations from the text and safeguards are commented where
they occur and listed in ``docs/design/projection.md``.

References:
    J. Zhao and N. I. Badler, "Real time inverse kinematics with joint limits and
    spatial constraints", Tech. Rep. MS-CIS-89-09, University of Pennsylvania, 1989.
    D. Goldfarb, "Extension of Davidon's variable metric method to maximization under
    linear inequality and equality constraints", SIAM J. Appl. Math. 17, 1969.
    R. Fletcher, "A new approach to variable metric algorithms", Comput. J. 13, 1970.
    M. J. D. Powell, "Some global convergence properties of a variable metric algorithm
    for minimization without exact line searches", SIAM-AMS Proc. 9, 1976.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from posture.exceptions import InvalidInput, SolverError
from posture.solvers.budget import expired
from posture.solvers.projection.constraints import (
    KIND_EQ,
    KIND_FIXED,
    KIND_INEQ,
    KIND_LOWER,
    KIND_UPPER,
    ActiveSet,
    LinearConstraints,
    PreparedConstraints,
    feasible_point,
    snap,
)
from posture.solvers.projection.linesearch import FunAndGrad
from posture.solvers.projection.newton import STALL_DECREASE, STALL_WINDOW
from posture.solvers.projection.steps import Callback, run_steps

__all__ = [
    "BFGSOptions",
    "ProjectionResult",
    "RestartedResult",
    "Status",
    "minimize_projection",
    "minimize_restarted",
]

#: Why the solver stopped.
Status = Literal["kkt", "max_iterations", "no_descent", "failed"]

_NO_CONSTRAINTS = LinearConstraints()


# --------------------------------------------------------------------------------------
# Options and result
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BFGSOptions:
    """Settings of :func:`minimize_projection`.

    Attributes:
        max_iterations: Most steps (Step 3-5 passes; drops do not count), >= 0.
        gtol: Kuhn-Tucker tolerance, > 0, in units of the gradient. The solver stops
            with status "kkt" when ||P_q g||_2 <= gtol (P_q projects onto the null space
            of the active normals) and every active inequality has
            alpha_j a_jj^{-1/2} <= gtol (alpha = -mu for unit normals), i.e. releasing
            it would not expose a projected gradient larger than gtol.
        xtol: Step tolerance, >= 0: stop ("no_descent") when a step that adds no
            constraint has ||x_{i+1} - x_i|| <= xtol (1 + ||x_i||).
        delta1: Sufficient-decrease constant of eq. 26, 0 < delta1 < 0.5.
        delta2: Curvature constant of eq. 26, delta1 < delta2 < 1.
        H0_scale: c in H_0 = c I. None: start from I and rescale H once by
            sigma^T y / y^T H_q y after the first step with positive curvature, whether
            or not it adds a constraint (Shanno and Phua).
        max_line_search: Most function evaluations in one line search, >= 1.
        feasibility_tol: Violation (distance units) up to which x0 counts as feasible
            and is snapped onto the constraints it nearly touches, > 0.
        record_history: Keep f at x0 and after every iteration in the result.
        update: Quasi-Newton update: "fletcher" (the paper: BFGS, eq. 28, when
            sigma^T y >= y^T H_q y, else DFP, eq. 29), or always "bfgs" or "dfp".
    """

    max_iterations: int = 200
    gtol: float = 1e-8
    xtol: float = 1e-12
    delta1: float = 1e-4
    delta2: float = 0.5
    H0_scale: float | None = None
    max_line_search: int = 20
    feasibility_tol: float = 1e-9
    record_history: bool = False
    update: Literal["fletcher", "bfgs", "dfp"] = "fletcher"

    def __post_init__(self) -> None:
        if int(self.max_iterations) != self.max_iterations or self.max_iterations < 0:
            raise InvalidInput(
                f"max_iterations must be an integer >= 0, got {self.max_iterations!r}"
            )
        if not self.gtol > 0.0:
            raise InvalidInput(f"gtol must be > 0, got {self.gtol!r}")
        if not self.xtol >= 0.0:
            raise InvalidInput(f"xtol must be >= 0, got {self.xtol!r}")
        if not 0.0 < self.delta1 < 0.5:
            raise InvalidInput(f"delta1 must be in (0, 0.5), got {self.delta1!r}")
        if not self.delta1 < self.delta2 < 1.0:
            raise InvalidInput(
                f"delta2 must be in (delta1, 1) = ({self.delta1:g}, 1), got {self.delta2!r}"
            )
        if self.H0_scale is not None and not (math.isfinite(self.H0_scale) and self.H0_scale > 0.0):
            raise InvalidInput(
                f"H0_scale must be None or a finite number > 0, got {self.H0_scale!r}"
            )
        if int(self.max_line_search) != self.max_line_search or self.max_line_search < 1:
            raise InvalidInput(
                f"max_line_search must be an integer >= 1, got {self.max_line_search!r}"
            )
        if self.update not in ("fletcher", "bfgs", "dfp"):
            raise InvalidInput(f"update must be 'fletcher', 'bfgs' or 'dfp', got {self.update!r}")
        if not self.feasibility_tol > 0.0:
            raise InvalidInput(f"feasibility_tol must be > 0, got {self.feasibility_tol!r}")


_DEFAULT_OPTIONS = BFGSOptions()


@dataclass(frozen=True, eq=False)
class ProjectionResult:
    """Outcome of :func:`minimize_projection`.

    Multiplier sign convention: with n_j the user's outward normal of active constraint
    j (row ``A_eq[i]``, row ``A_ineq[i]``, -e_i for ``lower[i]``, +e_i for ``upper[i]``
    and for a fixed variable), ``grad + sum_j multipliers[j] * n_j`` is the projected
    gradient (zero at a Kuhn-Tucker point). Inequality multipliers are then >= 0; a
    negative one is a constraint the solver would release. In the paper's notation
    ``multipliers = -alpha`` (unit normals, rescaled by the user's row norms).

    Attributes:
        x: Final iterate (n,), feasible.
        fun: f(x).
        grad: Gradient at x (n,).
        status: "kkt" (Kuhn-Tucker point to gtol), "max_iterations", "no_descent"
            (line search failed, step below xtol, or a restarted solve that stalled), or
            "failed" (:func:`minimize_restarted` only: the merit is not finite at x0).
        message: Human-readable reason for the stop.
        iterations: Steps taken (Step 3-5 passes).
        n_evaluations: Calls of fun_and_grad (each gives f and g).
        active: Active constraints at x as (kind, index) with kind one of "eq", "ineq"
            (index = user row), "lower", "upper", "fixed" (index = variable).
        multipliers: Lagrange multipliers of ``active``, same order (q,).
        projected_grad: P_q grad, the gradient in the null space of the active
            normals (n,).
        n_bfgs: BFGS updates (eq. 28).
        n_dfp: DFP updates (eq. 29).
        n_added: Constraints added by Step 4 (not counting those active at x0).
        n_dropped: Constraints dropped by Step 2.
        n_resets: Times H was reset to c P_q (not a descent direction or not positive
            definite).
        n_skipped: Quasi-Newton updates skipped for lack of positive curvature
            sigma^T y (possible only when the step was capped at gamma = 1).
        n_degenerate: Blocking constraints not added because their normal depends
            linearly on the active ones (degenerate vertex); they are ignored until
            the active set changes.
        history: f at x0 and after every iteration, when options.record_history.
    """

    x: np.ndarray
    fun: float
    grad: np.ndarray
    status: Status
    message: str
    iterations: int
    n_evaluations: int
    active: tuple[tuple[str, int], ...]
    multipliers: np.ndarray
    projected_grad: np.ndarray
    n_bfgs: int
    n_dfp: int
    n_added: int
    n_dropped: int
    n_resets: int
    n_skipped: int
    n_degenerate: int = 0
    history: tuple[float, ...] | None = None

    @property
    def success(self) -> bool:
        """Whether a Kuhn-Tucker point was reached."""
        return self.status == "kkt"

    def kkt_residual(self) -> float:
        """Norm of the projected gradient ||P_q g||_2 at x (gradient units)."""
        return float(np.linalg.norm(self.projected_grad))

    def multiplier(self, kind: str, index: int) -> float:
        """Multiplier of one constraint, 0.0 if it is not active.

        Args:
            kind: "eq", "ineq", "lower", "upper" or "fixed".
            index: User row (eq, ineq) or variable index (bounds).

        Returns:
            The multiplier in the convention of the class docstring.
        """
        valid = (KIND_EQ, KIND_INEQ, KIND_LOWER, KIND_UPPER, KIND_FIXED)
        if kind not in valid:
            raise InvalidInput(f"unknown constraint kind '{kind}'; valid: {valid}")
        for j, (k, i) in enumerate(self.active):
            if k == kind and i == index:
                return float(self.multipliers[j])
        return 0.0


def _feasible_start(x0: np.ndarray, prep: PreparedConstraints, options: BFGSOptions) -> np.ndarray:
    """x0 if feasible (snapped exactly onto what it nearly touches), else a projection.

    Bounds alone: clip. General constraints: the least-distance problem
    min 1/2 ||x - x0||^2 is solved by this very method, started from a vertex found by
    linear programming; its result is the start.
    """
    tol = options.feasibility_tol
    x = np.minimum(np.maximum(x0, prep.lower), prep.upper)
    if not prep.has_general:
        return x
    if prep.violation(x) <= tol:
        return snap(x, prep, tol)
    xf = snap(feasible_point(prep), prep, 1e-7 * (1.0 + float(np.max(np.abs(x0)))))
    if prep.violation(xf) > tol:
        raise SolverError(
            f"the feasible point from linear programming violates the constraints by "
            f"{prep.violation(xf):.3g} > feasibility_tol = {tol:g} after correction"
        )

    def distance(z: np.ndarray) -> tuple[float, np.ndarray]:
        d = z - x0
        return 0.5 * float(d @ d), d

    inner = BFGSOptions(
        max_iterations=20 * prep.n + 50, gtol=1e-12 * (1.0 + float(np.linalg.norm(x0)))
    )
    return _solve(distance, xf, prep, inner, None).x


def _solve(
    fg: FunAndGrad,
    x: np.ndarray,
    prep: PreparedConstraints,
    opt: BFGSOptions,
    callback: Callback | None,
    H0: np.ndarray | None = None,
    start: tuple[float, np.ndarray] | None = None,
) -> ProjectionResult:
    """Steps 0-5 from a feasible x (:func:`~posture.solvers.projection.steps.run_steps`)."""
    out = run_steps(fg, x, prep, opt, callback, H0, start)
    run = out.run
    return _result(
        prep,
        run.act,
        run.x,
        run.f,
        run.g,
        out.status,
        out.message,
        out.iterations,
        run.n_eval,
        out.alpha,
        out.projected_grad,
        (
            run.n_bfgs,
            run.n_dfp,
            run.n_added,
            run.n_dropped,
            run.n_resets,
            run.n_skipped,
            run.n_degenerate,
        ),
        out.history,
    )


def _result(
    prep: PreparedConstraints,
    act: ActiveSet,
    x: np.ndarray,
    f: float,
    g: np.ndarray,
    status: Status,
    message: str,
    iterations: int,
    n_eval: int,
    alpha: np.ndarray,
    pg: np.ndarray,
    counts: tuple[int, int, int, int, int, int, int],
    history: list[float] | None,
) -> ProjectionResult:
    labels: list[tuple[str, int]] = []
    mult = -np.asarray(alpha, dtype=float)  # mu = -alpha (unit normals)
    for j, (kind, index) in enumerate(zip(act.kind, act.index, strict=True)):
        if kind == KIND_EQ:
            labels.append((kind, int(prep.e_rows[index])))
            mult[j] /= prep.e_norm[index]
        elif kind == KIND_INEQ:
            labels.append((kind, int(prep.g_rows[index])))
            mult[j] /= prep.g_norm[index]
        else:
            labels.append((kind, int(index)))
    n_bfgs, n_dfp, n_added, n_dropped, n_resets, n_skipped, n_degenerate = counts
    return ProjectionResult(
        x=x.copy(),
        fun=float(f),
        grad=g.copy(),
        status=status,
        message=message,
        iterations=iterations,
        n_evaluations=n_eval,
        active=tuple(labels),
        multipliers=mult,
        projected_grad=np.array(pg, dtype=float),
        n_bfgs=n_bfgs,
        n_dfp=n_dfp,
        n_added=n_added,
        n_dropped=n_dropped,
        n_resets=n_resets,
        n_skipped=n_skipped,
        n_degenerate=n_degenerate,
        history=None if history is None else tuple(history),
    )


def minimize_projection(
    fun_and_grad: FunAndGrad,
    x0: np.ndarray,
    constraints: LinearConstraints | None = None,
    options: BFGSOptions = _DEFAULT_OPTIONS,
    callback: Callback | None = None,
    H0: np.ndarray | None = None,
    start: tuple[float, np.ndarray] | None = None,
) -> ProjectionResult:
    """Minimise a smooth f over linear constraints (Zhao and Badler 1989, sec. 4.1).

    Args:
        fun_and_grad: ``x -> (f(x), grad f(x))`` with x (n,) and the gradient (n,). It
            must not modify x. It is called once at x0 and one or more times per
            iteration (the line search evaluates f and g together at every trial).
        x0: Start (n,). If it violates the constraints by more than
            ``options.feasibility_tol`` it is replaced by its projection: clipped to
            the bounds, or, with general constraints, the (numerically) nearest
            feasible point.
        constraints: The linear constraints; None means unconstrained.
        options: Tolerances and line-search constants.
        callback: Called after every iteration with a copy of the iterate (n,) and f.
        H0: Initial inverse-Hessian approximation H_0 of Step 0, (n, n) symmetric
            positive definite; None uses c I (``options.H0_scale``). A good H_0, e.g. the
            inverse of a Gauss-Newton Hessian, saves most of the iterations BFGS would
            spend learning the curvature. c, the scale of resets and of the drop test, is
            then trace(H_0) / n.
        start: (f(x0), grad f(x0)) when the caller already has them (a restart from the
            previous result); used only if x0 is feasible as given.

    Returns:
        The final iterate, why the solver stopped, counts, and the active constraints
        with their multipliers.

    Raises:
        InvalidInput: Malformed x0/constraints/options, infeasible constraints, or a
            non-finite f or gradient at the start.
        SolverError: No feasible start could be computed.
    """
    if not callable(fun_and_grad):
        raise InvalidInput("fun_and_grad must be callable")
    if callback is not None and not callable(callback):
        raise InvalidInput("callback must be callable or None")
    if constraints is None:
        constraints = _NO_CONSTRAINTS
    elif not isinstance(constraints, LinearConstraints):
        raise InvalidInput(
            f"constraints must be a LinearConstraints, got {type(constraints).__name__}"
        )
    if not isinstance(options, BFGSOptions):
        raise InvalidInput(f"options must be a BFGSOptions, got {type(options).__name__}")
    x0 = np.array(x0, dtype=float)
    if x0.ndim != 1 or x0.shape[0] == 0:
        raise InvalidInput(f"x0 must be a non-empty 1-D array, got shape {x0.shape}")
    if not np.isfinite(x0).all():
        raise InvalidInput(f"x0 has a non-finite entry at {int((~np.isfinite(x0)).argmax())}")
    if H0 is not None:
        H0 = np.array(H0, dtype=float)
        n = x0.shape[0]
        if H0.shape != (n, n) or not np.isfinite(H0).all():
            raise InvalidInput(f"H0 must be a finite ({n}, {n}) matrix, got shape {H0.shape}")
        if not np.all(np.diagonal(H0) > 0.0):
            raise InvalidInput("H0 must be positive definite (its diagonal is not positive)")
    prep = constraints._prepared(x0.shape[0])
    x = _feasible_start(x0, prep, options)
    if start is not None and not np.array_equal(x, x0):
        start = None
    return _solve(fun_and_grad, x, prep, options, callback, H0, start)


def _inverse(hess: np.ndarray) -> np.ndarray | None:
    """Inverse of a symmetric matrix with its eigenvalues lifted to be positive.

    None if the matrix has a non-finite entry.

    The exact Hessian of a posture problem is indefinite away from a minimum (the residual
    times the kinematic curvature); lifting the eigenvalues to a small positive floor keeps
    every step a descent direction, as Step 3 of the projection method needs.
    """
    if not np.isfinite(hess).all():
        return None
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
    options: BFGSOptions,
    restart_every: int,
) -> RestartedResult:
    """The projection method restarted every few iterations with a fresh H_0.

    Far from a solution the curvature of a posture problem changes quickly (the arm swings
    through large angles), and BFGS spends most of its iterations relearning it. Restarting
    Step 0 with H_0 = (Gauss-Newton Hessian)^-1 at the current point keeps the metric right;
    between restarts the BFGS updates of eq. 28 refine it. ``restart_every`` large is the
    plain method. Stops (``no_descent``) when the merit fell by less than
    ``STALL_DECREASE`` (1 + |f|) over the last ``STALL_WINDOW`` iterations (the stall rule
    of :func:`~posture.solvers.projection.newton.projected_newton`) while its projected
    gradient did not halve.

    Args:
        fun_and_grad: Objective, x -> (f, g).
        hessian: x -> Hessian estimate (n, n), symmetric positive definite.
        x0: Feasible start (n,).
        constraints: Linear constraints over x.
        options: Inner options; ``max_iterations`` is the total budget.
        restart_every: Iterations between restarts, >= 1.

    Returns:
        The last inner result (its status tells whether a KKT point was reached;
        ``failed`` when the merit is not finite at the start, bounds-only constraints).
    """
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return _restarted(fun_and_grad, hessian, x0, constraints, options, restart_every)


def _restarted(
    fun_and_grad,  # noqa: ANN001
    hessian,  # noqa: ANN001
    x0: np.ndarray,
    constraints: LinearConstraints,
    options: BFGSOptions,
    restart_every: int,
) -> RestartedResult:
    budget = options.max_iterations
    inner = replace(options, max_iterations=max(1, min(restart_every, budget)))
    x, total, restarts = np.array(x0, dtype=float), 0, 0
    known: tuple[float, np.ndarray] | None = None
    prep = constraints._prepared(x.shape[0])
    if not prep.has_general:
        # The start's merit, once (the first restart reuses it): a value or gradient that
        # is not finite (a weight so large that it overflows) ends the solve, ``failed``.
        x = np.minimum(np.maximum(x, prep.lower), prep.upper)
        f0, g0 = fun_and_grad(x)
        g0 = np.asarray(g0, dtype=float)
        if not (math.isfinite(f0) and np.isfinite(g0).all()):
            return RestartedResult(_failed(x, f0, g0, prep.n), 0, 0)
        known = (float(f0), g0)
    # (iterations so far, f, ||P_q g||) after each restart, for the stall rule.
    history: list[tuple[int, float, float]] = []
    while True:
        # A non-finite Hessian (an overflowing weight) gives None: the plain method, c I.
        h0 = _inverse(hessian(x))
        res = minimize_projection(fun_and_grad, x, constraints, inner, H0=h0, start=known)
        total += res.iterations
        restarts += 1
        x = res.x
        known = (res.fun, res.grad)
        if res.status != "max_iterations" or total >= budget or expired():
            return RestartedResult(res, total, restarts)
        if _stalled(history, total, res.fun, res.kkt_residual()):
            res = replace(
                res,
                status="no_descent",
                message=f"merit fell by less than {STALL_DECREASE:g} (1 + |f|) over the "
                f"last {STALL_WINDOW} iterations",
            )
            return RestartedResult(res, total, restarts)


def _failed(x: np.ndarray, f: float, g: np.ndarray, n: int) -> ProjectionResult:
    """The result of a solve whose merit is not finite at its start."""
    return ProjectionResult(
        x=x.copy(),
        fun=float(f),
        grad=g.copy(),
        status="failed",
        message="the merit is not finite at the start (an overflowing weight or value)",
        iterations=0,
        n_evaluations=1,
        active=(),
        multipliers=np.zeros(0),
        projected_grad=np.zeros(n),
        n_bfgs=0,
        n_dfp=0,
        n_added=0,
        n_dropped=0,
        n_resets=0,
        n_skipped=0,
    )


def _stalled(history: list[tuple[int, float, float]], total: int, f: float, pg: float) -> bool:
    """Append (total, f, ||P_q g||); whether the solve stalled over the last STALL_WINDOW.

    Stalled: f fell by less than STALL_DECREASE (1 + |f|) and the projected gradient did
    not halve over the window. A restarted solve creeping along a kink of the merit (an
    angular constraint's max(0, .) at the edge of its tolerance) gains 1e-7 of its value
    per restart for hundreds of restarts at a projected gradient of order one; a solve
    that converges slowly but surely (the gradient still shrinking) goes on.
    """
    history.append((total, f, pg))
    if not math.isfinite(f):
        return False
    for k in range(len(history) - 2, -1, -1):
        then, f_then, pg_then = history[k]
        if total - then >= STALL_WINDOW:
            since = min(entry[2] for entry in history[k + 1 :])
            return f_then - f <= STALL_DECREASE * (1.0 + abs(f)) and since > 0.5 * pg_then
    return False
    for then, f_then in reversed(history[:-1]):
        if total - then >= STALL_WINDOW:
            return f_then - f <= STALL_DECREASE * (1.0 + abs(f))
    return False
