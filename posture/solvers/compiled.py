r"""The projection method with the exact-Hessian metric, fused for common posture tasks.

Most posture tasks are position goals (soft, or hard reach constraints) with quadratic
discomfort or effort over joint limits. For those, this module evaluates the merit function,
its gradient and its exact Hessian in one pass on Pinocchio (no goal or cost objects in the
loop), and runs the projection method of Zhao and Badler (section 4.1, after Goldfarb) on
the bound constraints with one change: at every iteration the metric H is the inverse of the
exact Hessian restricted to the free joints (its eigenvalues lifted to stay positive) instead
of the BFGS/DFP estimate of it. With bound constraints only, H_q of eq. 27 applied to that
inverse Hessian is exactly Z (Z^T \nabla^2 P Z)^{-1} Z^T (Z the free coordinates), so
Steps 1-4 are the paper's — the Kuhn-Tucker test and drop rule on the active bounds, the
largest feasible step lambda, Powell's line search (delta1 = 1e-4, delta2 = 0.5) with cubic
Hermite interpolation, adding the blocking bound — and Step 5's quasi-Newton update becomes a
Newton metric: quadratic instead of superlinear convergence, and far fewer iterations when
the arm swings through large angles. The reusable minimiser with the paper's BFGS/DFP
updates is :mod:`posture.solvers.projection`; tasks this module does not cover use it.

Hard goals use the method of multipliers with ball residuals exactly as
:mod:`posture.solvers.augmented_lagrangian` describes; the Hessian includes the ball map's
curvature and the multiplier-weighted kinematic curvature
(:meth:`posture.humans.Kinematics.point_hessian_dot`).

:func:`solve_compiled` runs this algorithm compiled to machine code by numba
(:mod:`posture.solvers.native`) when it can, about 16 times faster than the NumPy code here,
which stays as the reference implementation (``engine = "numpy"``) and the fallback.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from posture.costs import DiscomfortCost, EffortCost
from posture.goals import PositionGoal
from posture.jit import numba
from posture.solvers import native
from posture.task import Task

#: Which implementation :func:`solve_compiled` runs: ``auto`` (native when numba is
#: installed and the joints are supported), ``native`` or ``numpy``.
ENGINES = ("auto", "native", "numpy")

#: First inner Kuhn-Tucker tolerance of the method of multipliers, divided by 10 at each
#: outer iteration down to ``gtol``: inexact early subproblems, as in Conn, Gould and Toint's
#: augmented-Lagrangian methods; the subproblem that meets the goals is then solved to
#: ``gtol``. Measured on the reach suite: median 25 iterations instead of 29.5.
INNER_GTOL = 1e-2
#: Exact Hessian of a hard goal's ball term within this many tolerances of its target,
#: Gauss-Newton beyond (measured: exact everywhere takes 40 iterations, this 25).
EXACT_WITHIN = 50.0
#: Least-squares multipliers at the start when every hard goal is within this many
#: tolerances: a solved posture restarts at its Kuhn-Tucker point (one iteration instead of
#: the 18 of a penalty detour). Further out the estimate is poor (measured: 35 iterations
#: instead of 11 for warm starts 2 cm away).
ESTIMATE_WITHIN = 50.0

_LWA = pin.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class NewtonResult:
    """Outcome of one projected-Newton solve.

    Attributes:
        x: Final variables, (n,).
        f: Merit value at x.
        g: Merit gradient at x, (n,).
        status: ``kkt``, ``max_iterations`` or ``no_descent``.
        iterations: Iterations (Step 3 passes).
        evaluations: Merit evaluations.
    """

    x: np.ndarray
    f: float
    g: np.ndarray
    status: str
    iterations: int
    evaluations: int


class CompiledTask:
    """Fused merit function of a task made of position goals and quadratic joint costs.

    Use :func:`compile_task`, which returns ``None`` for tasks outside this form.
    """

    def __init__(self, task: Task, q_fixed: np.ndarray, shrink: float = 0.9):
        human = task.human
        self.human = human
        self.model = human.model
        self.data = human.solver_data
        self.idx = task.active
        self.q = q_fixed.copy()
        self.lower = human.lower[self.idx].copy()
        self.upper = human.upper[self.idx].copy()
        idx = self.idx
        # Quadratic joint costs: f = sum_i w_i(d_i) d_i^2 with d = x - c.
        self.quad: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        for term in task.bound_costs:
            if not term.weight:
                continue
            if isinstance(term, DiscomfortCost):
                self.quad.append(
                    (
                        term._neutral[idx],
                        term.weight * term._below[idx],
                        term.weight * term._above[idx],
                    )
                )
            else:  # EffortCost (checked by compile_task)
                w = term.weight * term._weights[idx]
                self.quad.append((term._reference[idx], w, w))
        self.soft = [
            (human.frame_id(g.frame), g.target.copy(), g.weight)
            for g in task.goals
            if not g.hard and g.weight
        ]
        self.hard = [(human.frame_id(g.frame), g.target.copy()) for g in task.hard_goals]
        self.radius = [shrink * g.tolerance for g in task.hard_goals]
        self.tolerance = [g.tolerance for g in task.hard_goals]
        self.exact_within = [EXACT_WITHIN * g.tolerance for g in task.hard_goals]
        self.lam = [np.zeros(3) for _ in self.hard]
        self.mu = 0.0
        self.evaluations = 0
        self._eye3 = np.eye(3)

    def retarget(self, task: Task, q_fixed: np.ndarray) -> CompiledTask:
        """A copy for another task of the same structure, with its targets and fixed joints.

        The same structure: goal frames, kinds, weights and tolerances, bound costs and
        active joints (:func:`compile_task` checks them).
        """
        twin = copy.copy(self)
        twin.q = q_fixed.copy()
        twin.soft = [
            (fid, g.target.copy(), w)
            for (fid, _, w), g in zip(
                self.soft, [g for g in task.goals if not g.hard and g.weight], strict=True
            )
        ]
        twin.hard = [
            (fid, g.target.copy()) for (fid, _), g in zip(self.hard, task.hard_goals, strict=True)
        ]
        twin.lam = [np.zeros(3) for _ in self.hard]
        twin.mu = 0.0
        twin.evaluations = 0
        return twin

    def native_problem(self) -> tuple | None:
        """The task as the arrays of :func:`posture.solvers.native.solve`, or None.

        None when numba is missing or a joint on the goals' chains is not supported. The
        chains, goal table and work buffers are built once per (human, goals, variables)
        and kept in ``human.solver_cache``; only the fixed joint values and targets change.
        """
        if numba is None:
            return None
        fids = [fid for fid, _, _ in self.soft] + [fid for fid, _ in self.hard]
        key = ("native", tuple(fids), tuple(self.idx.tolist()))
        cache = self.human.solver_cache
        if key not in cache:
            chains = native.native_chains(self.model, fids)
            if chains is None:
                cache[key] = None
            else:
                where = {int(qi): i for i, qi in enumerate(chains.q_index)}
                var = np.array([where.get(int(qi), -1) for qi in self.idx], dtype=np.int64)
                m, n = chains.parent.size, self.idx.size
                work = (
                    np.zeros((m, 3, 3)),
                    np.zeros((m, 3)),
                    np.zeros((m, 3)),
                    np.zeros(3),
                    np.zeros((6, n)),
                    np.zeros((3, n)),
                    np.zeros((len(fids), 3)),
                )
                cache[key] = (chains, var, work)
        entry = cache[key]
        if entry is None:
            return None
        chains, var, work = entry[:3]
        model = (
            chains.parent,
            chains.kind,
            chains.axis,
            chains.rotation,
            chains.translation,
            var,
            self.q[chains.q_index].copy(),
            chains.frame_joint,
            chains.frame_offset,
            chains.ancestor,
        )
        target = np.array([t for _, t, _ in self.soft] + [t for _, t in self.hard])
        weight, hard, radius, exact, tolerance, quad = self._static()
        return model, (target.reshape(-1, 3), weight, hard, radius, exact), quad, tolerance, work

    def _static(self) -> tuple:
        """The target-independent arrays of :meth:`native_problem`.

        Kept on the object, so that :meth:`retarget` copies share them.
        """
        static = self.__dict__.get("_static_arrays")
        if static is not None:
            return static
        k_soft, k = len(self.soft), len(self.soft) + len(self.hard)
        weight = np.array([w for _, _, w in self.soft] + [0.0] * len(self.hard))
        hard = np.arange(k) >= k_soft
        radius = np.zeros(k)
        radius[k_soft:] = self.radius
        exact = np.zeros(k)
        exact[k_soft:] = self.exact_within
        tolerance = np.ones(k)
        tolerance[k_soft:] = self.tolerance
        n = self.idx.size
        if self.quad:
            quad = tuple(np.array([t[i] for t in self.quad]).reshape(-1, n) for i in range(3))
        else:
            quad = (np.zeros((0, n)), np.zeros((0, n)), np.zeros((0, n)))
        static = (weight, hard, radius, exact, tolerance, quad)
        self._static_arrays = static
        return static

    def predict(self, x0: np.ndarray) -> np.ndarray | None:
        """The SQP predictor's posture on the hard goals' targets (native only), or None.

        A posture near the constrained minimum that meets every hard goal to within 10
        tolerances (:func:`posture.solvers.native._predict`); None without hard goals,
        without the native kernels, or if the predictor did not converge.
        """
        problem = self.native_problem() if self.hard else None
        if problem is None:
            return None
        model, goals, quad, _, work = problem
        counter = np.zeros(1, dtype=np.int64)
        x, ok, _ = native._predict(
            np.clip(np.asarray(x0, dtype=float), self.lower, self.upper),
            self.lower,
            self.upper,
            model,
            goals,
            quad,
            work,
            60,
            10.0 * min(self.tolerance),
            5e-2,
            counter,
        )
        return x if ok else None

    def _frame(self, fid: int) -> tuple[np.ndarray, np.ndarray]:
        pos = pin.updateFramePlacement(self.model, self.data, fid).translation
        jac = pin.getFrameJacobian(self.model, self.data, fid, _LWA)[:, self.idx]
        return pos, jac

    def _curvature(self, jac: np.ndarray, v: np.ndarray) -> np.ndarray:
        # Kinematics.point_hessian_dot on the active columns (parents come first in idx):
        # entry (a, b), a <= b, is w_a . (J_b x v) = -w_a . (skew(v) J_b).
        skew = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
        m = -(jac[3:].T @ (skew @ jac[:3]))
        upper = np.triu(np.ones(m.shape, dtype=bool))
        return np.where(upper, m, m.T)

    def __call__(self, x: np.ndarray, hessian: bool = False):  # noqa: ANN204
        """Merit value, gradient (n,) and, with ``hessian``, the Hessian (n, n)."""
        self.evaluations += 1
        q = self.q
        q[self.idx] = x
        pin.computeJointJacobians(self.model, self.data, q)
        n = x.size
        f = 0.0
        g = np.zeros(n)
        h = np.zeros((n, n)) if hessian else None
        diag = np.zeros(n)
        for centre, below, above in self.quad:
            d = x - centre
            w = np.where(d < 0.0, below, above)
            wd = w * d
            f += float(wd @ d)
            g += 2.0 * wd
            diag += 2.0 * w
        for fid, target, weight in self.soft:
            pos, jac = self._frame(fid)
            r = pos - target
            jp = jac[:3]
            f += weight * float(r @ r)
            g += 2.0 * weight * (jp.T @ r)
            if h is not None:
                h += 2.0 * weight * (jp.T @ jp + self._curvature(jac, r))
        mu = self.mu
        for k, (fid, target) in enumerate(self.hard):
            pos, jac = self._frame(fid)
            r = pos - target
            jp = jac[:3]
            norm = math.sqrt(float(r @ r))
            radius = self.radius[k]
            if norm <= radius:
                if h is not None:
                    h += mu * (jp.T @ jp)
                continue
            eye3 = self._eye3
            u = r / norm
            s = radius / norm
            e = r * (1.0 - s)
            de = (1.0 - s) * jp + s * np.outer(u, u @ jp)
            w = self.lam[k] + mu * e
            f += float(self.lam[k] @ e) + 0.5 * mu * float(e @ e)
            g += de.T @ w
            if h is not None:
                h += mu * (de.T @ de)
                # Far from the target the second-order terms make the Hessian indefinite
                # and the steps poor: use Gauss-Newton there (measured on the reach suite:
                # half the iterations of the exact Hessian at every distance).
                if norm < self.exact_within[k]:
                    uw = float(u @ w)
                    pw = w - u * uw
                    ball = (radius / norm**2) * (
                        uw * (eye3 - np.outer(u, u)) + np.outer(pw, u) + np.outer(u, pw)
                    )
                    h += jp.T @ ball @ jp + self._curvature(jac, w - s * pw)
        if h is not None:
            h[np.diag_indices(n)] += diag
        return f, g, h

    def feasibility(self) -> CompiledTask:
        """The same human and goals with the hard goals as unit-weight soft goals, no costs.

        Minimising it is the first phase of Mi et al.'s CONS-DOT: a posture that reaches,
        from which the constrained search starts.
        """
        twin = copy.copy(self)
        twin.__dict__.pop("_static_arrays", None)
        twin.data = self.model.createData()
        twin.q = self.q.copy()
        twin.quad = []
        twin.soft = [(fid, target, 1.0) for fid, target in self.hard]
        twin.hard = []
        twin.lam, twin.radius, twin.tolerance = [], [], []
        twin.evaluations = 0
        return twin

    def errors(self, x: np.ndarray) -> list[np.ndarray]:
        """Raw residuals r of the hard goals at x, each (3,) [m]."""
        q = self.q
        q[self.idx] = x
        pin.framesForwardKinematics(self.model, self.data, q)
        return [self.data.oMf[fid].translation - t for fid, t in self.hard]


def compile_task(task: Task, q_fixed: np.ndarray) -> CompiledTask | None:
    """A :class:`CompiledTask` if the task has only the terms it fuses, else None.

    Fused: position goals (soft or hard), discomfort with exponent 2 and effort with
    exponent 2, joint limits; no linear joint constraints.
    """
    if task.constraints or task.obstacles:
        return None
    if not all(type(g) is PositionGoal for g in task.goals):
        return None
    bound = task.bound_costs
    # A sweep or a viewer solves copies of one task that differ in their targets only
    # (Task.with_goal_target shares the bound costs): reuse the compiled structure.
    key = (
        "fused",
        id(bound),
        tuple((g.frame, g.hard, g.weight, g.tolerance) for g in task.goals),
        task.active.tobytes(),
    )
    cache = task.human.solver_cache
    entry = cache.get(key)
    if entry is not None and entry[0] is bound:
        return entry[1].retarget(task, q_fixed)
    for term in bound:
        if type(term) not in (DiscomfortCost, EffortCost) or term.exponent != 2.0:
            return None
    merit = CompiledTask(task, q_fixed)
    if len(cache) > 64:  # many task structures in one process: keep the newest
        for stale in [k for k in cache if k[0] == "fused"][:32]:
            del cache[stale]
    merit._static()
    cache[key] = (bound, merit.retarget(task, q_fixed))
    return merit


def _newton_direction(h: np.ndarray, g: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Newton step on the free joints: -Z (Z^T H Z)^-1 Z^T g, eigenvalues lifted positive."""
    s = np.zeros_like(g)
    all_free = bool(free.all())
    if not all_free and not free.any():
        return s
    hf = h if all_free else h[np.ix_(free, free)]
    gf = g if all_free else g[free]
    try:
        np.linalg.cholesky(hf)  # positive definite: the plain Newton step
        step = -np.linalg.solve(hf, gf)
    except np.linalg.LinAlgError:
        vals, vecs = np.linalg.eigh(hf)
        floor = 1e-6 * max(float(np.abs(vals).max()), 1.0)
        vals = np.maximum(np.abs(vals), floor)
        step = -(vecs @ ((vecs.T @ gf) / vals))
    if all_free:
        return step
    s[free] = step
    return s


def projected_newton(
    merit: CompiledTask,
    x0: np.ndarray,
    max_iterations: int = 100,
    gtol: float = 1e-7,
    delta1: float = 1e-4,
    stall_window: int = 0,
    stall_decrease: float = 1e-5,
    step=None,  # noqa: ANN001
) -> NewtonResult:
    """Projected Newton on the bounds (module docstring), from x0.

    Each iteration: the bounds whose multiplier holds the iterate (x on or within eps of the
    bound, gradient pushing outward; Bertsekas's eps-active set) stay fixed, every other
    bound is released at once; the Newton step on the free joints is taken along the
    projected arc clip(x + gamma s), gamma from 1 by Armijo backtracking with quadratic
    interpolation (Powell's sufficient decrease, eq. 26, delta1 = 1e-4). Stops at a
    Kuhn-Tucker point: projected gradient within ``gtol``.

    Other merits (``merit(x, hessian) -> (f, g, h)`` with ``lower``, ``upper`` and
    ``evaluations``, e.g. :class:`posture.solvers.augmented_lagrangian.NewtonMerit`) may
    bring their own ``direction(h, g, free)`` and a per-joint step bound ``max_step``.

    Args:
        merit: The merit function.
        x0: Start (n,); clipped to the bounds.
        max_iterations: Most iterations.
        gtol: Kuhn-Tucker tolerance on the projected gradient.
        delta1: Sufficient-decrease constant.
        stall_window: If > 0, stop (``no_descent``) when the merit fell by less than
            ``stall_decrease`` (1 + |f|) over this many iterations (creeping along a kink).
        stall_decrease: See ``stall_window``.
        step: ``step(h, g, free)``, the Newton step used when the merit brings no
            ``direction`` (default: Cholesky, eigenvalues lifted if indefinite).

    Returns:
        The final point and why the method stopped.
    """
    direction = getattr(merit, "direction", None) or step or _newton_direction
    cap = getattr(merit, "max_step", math.inf)
    lo, hi = merit.lower, merit.upper
    x = np.clip(x0, lo, hi)
    f, g, h = merit(x, hessian=True)
    status = "max_iterations"
    it = 0
    history = [f]
    while True:
        # Projected gradient: what is left of -g after the bounds that hold x.
        pg = np.clip(x - g, lo, hi) - x
        pgn = math.sqrt(float(pg @ pg))
        if pgn <= gtol:
            status = "kkt"
            break
        if it >= max_iterations:
            break
        eps = min(1e-3, pgn)
        binding = ((x <= lo + eps) & (g > 0.0)) | ((x >= hi - eps) & (g < 0.0))
        s = direction(h, g, ~binding)
        top = float(np.abs(s).max(initial=0.0))
        if top > cap:
            s *= cap / top
        found = None
        gamma = 1.0
        for trial in range(12):
            xt = np.clip(x + gamma * s, lo, hi)
            ft, gt, ht = merit(xt, hessian=trial == 0)
            decrease = float(g @ (xt - x))
            if decrease < 0.0 and ft <= f + delta1 * decrease:
                found = (xt, ft, gt, ht)
                break
            # Quadratic model along the arc through f(0), its slope and f(gamma).
            slope = float(g @ s)
            denom = 2.0 * (ft - f - slope * gamma)
            trial_gamma = -slope * gamma * gamma / denom if denom > 0.0 else 0.5 * gamma
            gamma = min(max(trial_gamma, 0.1 * gamma), 0.5 * gamma)
            if gamma < 1e-12:
                break
        it += 1
        if found is None:
            status = "no_descent"
            break
        moved = float(np.abs(found[0] - x).max())
        gained = f - found[1]
        x, f, g, h = found
        if h is None:
            f, g, h = merit(x, hessian=True)
        # Rounding-level progress: the projected gradient cannot get below gtol in this
        # floating-point neighbourhood (the active set flips between equally good faces).
        if moved <= 1e-12 * (1.0 + float(np.abs(x).max())) or gained <= 1e-15 * (1.0 + abs(f)):
            status = "kkt" if pgn <= 1e3 * gtol else "no_descent"
            break
        history.append(f)
        if stall_window and len(history) > stall_window:
            if history[-stall_window - 1] - f <= stall_decrease * (1.0 + abs(f)):
                status = "no_descent"
                break
    return NewtonResult(x, f, g, status, it, merit.evaluations)


def solve_compiled(
    merit: CompiledTask,
    x0: np.ndarray,
    max_iterations: int = 100,
    gtol: float = 1e-7,
    penalty: float = 1e4,
    max_outer: int = 30,
    feasibility_first: bool = False,
    engine: str = "auto",
    predictor: bool = True,
) -> tuple[NewtonResult, bool, int, int]:
    """Soft goals: one projected-Newton solve. Hard goals: the method of multipliers.

    Hard goals follow Mi et al.'s strategies: the method of multipliers from x0 (their
    DIS-CONS, with multipliers), and if that misses a goal, feasibility first (CONS-DOT):
    reach the targets alone, then minimise the cost from there. If the targets cannot be
    reached from x0 even alone, the closest posture found is returned (the best
    compromise) without further cost minimisation. ``feasibility_first`` skips the first
    attempt (for extra starts, where a quick "out of reach" verdict matters most).

    ``engine`` picks the implementation (:data:`ENGINES`): the same algorithm in NumPy here
    or compiled by numba (:mod:`posture.solvers.native`, ``auto`` when available).

    Returns:
        The last inner result, whether every hard goal is within tolerance, the outer
        iterations and the total inner iterations.
    """
    if engine not in ENGINES:
        raise ValueError(f"engine: '{engine}' is not one of {', '.join(ENGINES)}")
    problem = merit.native_problem() if engine != "numpy" else None
    if engine == "native" and problem is None:
        raise ValueError("engine: 'native' needs numba and revolute/prismatic joints")
    if problem is not None:
        model, goals, quad, tolerance, work = problem
        x, f, status, feasible, outer, total, evaluations = native.solve(
            np.ascontiguousarray(x0, dtype=float),
            merit.lower,
            merit.upper,
            max_iterations,
            gtol,
            penalty,
            max_outer,
            feasibility_first,
            model,
            goals,
            quad,
            tolerance,
            work,
            INNER_GTOL,
            ESTIMATE_WITHIN,
            predictor,
        )
        merit.evaluations += int(evaluations)
        res = NewtonResult(
            x, f, np.zeros_like(x), native.STATUS[status], int(total), merit.evaluations
        )
        return res, bool(feasible), int(outer), int(total)
    # Inner solves converge in tens of iterations when they converge at all; the cap keeps
    # unreachable targets, whose penalty problems grow ill-conditioned, cheap.
    inner = min(max_iterations, 100)
    if not merit.hard:
        res = projected_newton(merit, x0, max_iterations, gtol)
        return res, True, 0, res.iterations
    res, feasible, outer, total = None, False, 0, 0
    if not feasibility_first:
        res, feasible, outer, total = _multipliers(merit, x0, inner, gtol, penalty, max_outer)
        if feasible:
            return res, feasible, outer, total
    # Feasibility first (CONS-DOT). Penalty searches that start far away can stall on a
    # fold of the arm.
    phase1 = merit.feasibility()
    reach = projected_newton(phase1, x0, inner, 1e-12)
    merit.evaluations += phase1.evaluations
    total += reach.iterations
    raw = merit.errors(reach.x)
    if any(float(np.linalg.norm(r)) > t for r, t in zip(raw, merit.tolerance, strict=True)):
        # Out of reach from here: the closest posture is the best compromise.
        f, g, _ = merit(reach.x)
        closest = NewtonResult(reach.x, f, g, reach.status, reach.iterations, merit.evaluations)
        return closest, False, outer, total
    merit.lam = [np.zeros(3) for _ in merit.hard]
    res2, feasible2, outer2, total2 = _multipliers(
        merit, reach.x, inner, gtol, penalty, max_outer, estimate=False
    )
    total += total2
    if feasible2 or res is None or not feasible:
        return res2, feasible2, outer + outer2, total
    return res, feasible, outer, total


def _worst(merit: CompiledTask, x: np.ndarray) -> float:
    """Largest hard-goal error at x, in tolerances."""
    raw = merit.errors(x)
    return max(float(np.linalg.norm(r)) / t for r, t in zip(raw, merit.tolerance, strict=True))


def _estimate_multipliers(merit: CompiledTask, x: np.ndarray) -> None:
    """Least-squares multipliers at x: min |Z^T (grad f + J^T lam)| (native twin)."""
    lam, mu = merit.lam, merit.mu
    merit.lam, merit.mu = [np.zeros(3) for _ in merit.hard], 0.0
    _, g, _ = merit(x)
    merit.lam, merit.mu = lam, mu
    held = ((x <= merit.lower) & (g > 0.0)) | ((x >= merit.upper) & (g < 0.0))
    rows = np.vstack([merit._frame(fid)[1][:3] for fid, _ in merit.hard])
    rows[:, held] = 0.0
    normal = rows @ rows.T + 1e-12 * np.eye(rows.shape[0])
    try:
        np.linalg.cholesky(normal)
    except np.linalg.LinAlgError:
        return
    sol = -np.linalg.solve(normal, rows @ g)
    merit.lam = [sol[3 * k : 3 * k + 3] for k in range(len(merit.hard))]


def _multipliers(
    merit: CompiledTask,
    x0: np.ndarray,
    max_iterations: int,
    gtol: float,
    penalty: float,
    max_outer: int,
    estimate: bool = True,
) -> tuple[NewtonResult, bool, int, int]:
    """The method of multipliers with projected-Newton inner solves."""
    merit.mu = penalty
    x = np.array(x0, dtype=float)
    prev = math.inf
    total = 0
    stalled, last_worst = 0, math.inf
    best: tuple[float, NewtonResult] | None = None
    tol = max(gtol, INNER_GTOL)
    if estimate and _worst(merit, x) <= ESTIMATE_WITHIN:
        _estimate_multipliers(merit, x)
    for outer in range(1, max_outer + 1):
        res = projected_newton(merit, x, max_iterations, tol)
        total += res.iterations
        worst = _worst(merit, res.x)
        if worst <= 1.0 and res.status != "max_iterations" and tol > gtol:
            res = projected_newton(merit, res.x, max_iterations, gtol)
            total += res.iterations
            worst = _worst(merit, res.x)
        tol = max(gtol, 0.1 * tol)
        x = res.x
        raw = merit.errors(x)
        if best is None or worst < best[0]:
            best = (worst, res)
        # An unreachable goal: the penalty grows but the error no longer shrinks.
        stalled = stalled + 1 if worst > 1.0 and worst >= 0.95 * last_worst else 0
        last_worst = worst
        if stalled >= 2:
            break
        if worst <= 1.0 and res.status != "max_iterations":
            return res, True, outer, total
        norm = 0.0
        for k, r in enumerate(raw):
            dist = float(np.linalg.norm(r))
            e = r * max(0.0, 1.0 - merit.radius[k] / dist) if dist > 0.0 else r
            merit.lam[k] = merit.lam[k] + merit.mu * e
            norm = max(norm, float(np.linalg.norm(e)))
        if norm > 0.25 * prev:
            merit.mu *= 10.0
        prev = norm
        if merit.mu > 1e12:
            break
    assert best is not None  # internal invariant: max_outer >= 1
    return best[1], best[0] <= 1.0, outer, total
