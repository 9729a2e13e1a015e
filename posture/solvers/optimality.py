r"""First-order optimality of a returned posture, whatever solver produced it.

The problem a task poses over its active joints x = q[active] (n of them) is

.. math::

    \min_x f(x) \quad \text{s.t.} \quad c_i(x) \le 0 \ (\text{hard goals, clearances}),
    \quad A_{eq} x = b_{eq}, \quad A_{in} x \le b_{in}, \quad l \le x \le u,

f the objective (soft goals and weighted cost terms, ``Task.objective``), c the hard goals'
constraints (``Goal.constraints``) and the hard obstacles' clearance rows ((margin - d) /
tolerance, ``ClearanceConstraint``), A the linear joint constraints.

:func:`measure` estimates the multipliers at the returned x from the gradients alone: the
least-squares fit min ||grad f + N lambda||_2 over the *active* rows N (unit-normalised
columns), lambda >= 0 for inequalities and bounds, free for equalities (:func:`nnls`).
With g_L = grad f + N_c lambda_c (every active row but the bounds) the residual is the
scaled infinity norm of the Lagrangian's projected gradient,

.. math::

    \text{residual} = \frac{\| P_{[l, u]}(x - g_L) - x \|_\infty}{\max(1, \|\nabla f\|_\infty)},

where the projection onto the box takes the bounds' multipliers exactly (a component of g_L
pushing into an active bound leaves no residual). The posture is a verified first-order
point (``Optimality.optimal``) when the residual is at most :data:`TOLERANCE`, every hard
ball goal's target shift (below) at most :data:`TARGET_SHIFT` and every constraint holds.

Hard ball goals (Mi et al. eq. 17 on a residual r in metres: ||r|| <= tolerance) enter as
the residual's rows, J_r^T nu with nu = nu_u u + T nu_t (u = r / ||r||, T the tangents),
nu_u >= 0 and nu_t free but kept small (:data:`PENALTY`). At a KKT point of the ball nu_t
= 0. A tangential part that matters (J_r^T T nu_t above the residual's tolerance) makes x
the first-order point of the task with that goal's target moved by ||r|| |u - nu / |nu||;
``target_shift`` is the largest such move relative to the goal's tolerance. The
normalised ball constraint's own gradient, 2 r^T J_r / tol^2, turns by 1 / ||r|| per metre
the hand moves: a posture rounded by 1e-10 m would fail a strict test on it.

Active rows. A hard-goal row is active when the goal's error is at least
:data:`GOAL_ACTIVE` of its tolerance: the conditions are then those of the task with that
goal's ball at its achieved error (a radius between half the tolerance and the tolerance:
the projection method aims at 0.9 of it, IPOPT at the tolerance), and a goal well inside
its ball takes no multiplier. A clearance row is active within :data:`CLEARANCE_ACTIVE`
tolerances of its margin, a linear inequality within :data:`LINEAR_ACTIVE`, a bound within
the residual's own tolerance. These choices and the tolerances are justified in
``docs/design/projection.md`` ("Statuses").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from posture.goals import Goal
from posture.jit import B1, F1, F2, I1, F
from posture.jit import jit as _jit
from posture.task import Task

__all__ = [
    "CLEARANCE_ACTIVE",
    "GOAL_ACTIVE",
    "LINEAR_ACTIVE",
    "LINEAR_SLACK",
    "TARGET_SHIFT",
    "TOLERANCE",
    "Optimality",
    "details",
    "final_status",
    "measure",
    "nnls",
]

#: Largest scaled residual of a first-order point (see the module docstring).
TOLERANCE = 1e-6
#: Largest target shift of a hard ball goal, as a fraction of its tolerance.
TARGET_SHIFT = 1e-2
#: Weight of the tangential multipliers of the ball goals in the least-squares estimate
#: (relative to the unit-normalised columns): it moves the fit by about PENALTY^2.
PENALTY = 1e-4
#: A hard-goal row is active when the goal's error is at least this fraction of its tolerance.
GOAL_ACTIVE = 0.5
#: A clearance row is active when d - margin is at most this many of its tolerances.
CLEARANCE_ACTIVE = 0.5
#: A linear inequality row is active within this distance of its bound [rad or m].
LINEAR_ACTIVE = 1e-6
#: A linear row holds to this [rad or m] (bounds to 1e-9, as ``Human.within_limits``).
LINEAR_SLACK = 1e-8


@dataclass(frozen=True)
class Optimality:
    """First-order optimality of a posture (:func:`measure`).

    Attributes:
        residual: Scaled infinity norm of the Lagrangian's projected gradient (the module
            docstring's formula), dimensionless; NaN when it could not be computed.
        violation: Worst constraint violation: hard goals and clearances in their
            tolerances ((error - tolerance) / tolerance, (margin - d) / tolerance), linear
            rows and bounds in [rad or m]; 0 when every constraint holds.
        holds: Every hard goal within its tolerance, every clearance kept (1e-9 m), every
            linear row (:data:`LINEAR_SLACK`) and bound (1e-9) held.
        scale: max(1, ||grad f||_inf), the residual's divisor.
        active: Number of active constraint rows (bounds included).
        target_shift: Largest displacement of a hard ball goal's target, relative to its
            tolerance, that makes the posture a first-order point (0: none needed).
    """

    residual: float
    violation: float
    holds: bool
    scale: float
    active: int
    target_shift: float = 0.0

    @property
    def optimal(self) -> bool:
        """Residual and target shift within tolerance, every constraint held."""
        return self.holds and self.residual <= TOLERANCE and self.target_shift <= TARGET_SHIFT


def measure(task: Task, q: np.ndarray) -> Optimality:
    """First-order optimality of posture ``q`` for ``task`` (see the module docstring).

    Args:
        task: The task.
        q: The posture, (nq,) [rad or m]; the joints outside ``task.active`` are fixed.

    Returns:
        The :class:`Optimality`; evaluates the task's kinematics at q (not thread-safe on
        one human: hold :func:`posture.solvers.state.evaluation_lock` where solvers run
        concurrently).
    """
    human = task.human
    q = np.asarray(q, dtype=float)
    active = task.active
    x = q[active]
    lo, hi = human.lower[active], human.upper[active]
    kin = task.kinematics(q)
    _, grad_full = task.objective_at(kin)
    grad = np.ascontiguousarray(grad_full[active], dtype=float)
    if not (math.isfinite(float(grad.sum())) and math.isfinite(float(x.sum()))):
        return Optimality(math.nan, math.inf, False, math.nan, 0, math.inf)
    violation = 0.0
    holds = True
    ball_d, ball_r, ball_tol = [], [], []  # hard ball goals: J_r^T (n, k), r (k,), tolerance
    rows, free = [], []  # other active rows: gradients (n, c), multiplier sign free
    for goal in task.hard_goals:
        tolerances = goal.tolerances()
        if type(goal).constraints is Goal.constraints:
            # Mi et al.'s eq. 17 on a residual in metres: the ball ||r|| <= tolerance.
            r = np.asarray(goal.residual(kin), dtype=float)
            radius = math.sqrt(float(r @ r))
            errors = {"position": radius} if len(tolerances) == 1 else goal.errors(kin)
            if radius >= GOAL_ACTIVE * goal.tolerance:
                ball_d.append(goal.jacobian(kin)[:, active].T)
                ball_r.append(r)
                ball_tol.append(goal.tolerance)
        else:
            errors = goal.errors(kin)
            values, jac = goal.constraints(kin)
            ratio = np.sqrt(np.maximum(0.0, np.asarray(values, dtype=float) + 1.0))
            keep = ratio >= GOAL_ACTIVE  # error / tolerance
            if keep.any():
                rows.append(np.asarray(jac, dtype=float)[keep][:, active].T)
                free.append(np.zeros(int(keep.sum()), dtype=bool))
        for key, err in errors.items():
            violation = max(violation, (err - tolerances[key]) / tolerances[key])
            holds = holds and err <= tolerances[key] + 1e-9  # Goal.reached's slack
    clearance = task.clearance
    if clearance is not None:
        g, jac = clearance.constraints(kin)
        keep = np.asarray(g, dtype=float) >= -CLEARANCE_ACTIVE
        if keep.any():
            rows.append(np.asarray(jac, dtype=float)[keep][:, active].T)
            free.append(np.zeros(int(keep.sum()), dtype=bool))
        if g.size:
            violation = max(violation, float(g.max()))
        holds = holds and clearance.satisfied(kin)
    a_eq, b_eq, a_in, b_in = task.linear
    if a_eq.shape[0]:
        worst = float(np.abs(a_eq @ q - b_eq).max())
        rows.append(a_eq[:, active].T)
        free.append(np.ones(a_eq.shape[0], dtype=bool))
        violation = max(violation, worst)
        holds = holds and worst <= LINEAR_SLACK
    if a_in.shape[0]:
        r = a_in @ q - b_in
        keep = r >= -LINEAR_ACTIVE
        if keep.any():
            rows.append(a_in[keep][:, active].T)
            free.append(np.zeros(int(keep.sum()), dtype=bool))
        worst = float(r.max())
        violation = max(violation, worst)
        holds = holds and worst <= LINEAR_SLACK
    below, above = float((lo - x).max(initial=0.0)), float((x - hi).max(initial=0.0))
    violation = max(violation, below, above)
    holds = holds and max(below, above) <= 1e-9
    n = x.size
    residual, shift, count = _first_order(
        grad,
        np.ascontiguousarray(x),
        np.ascontiguousarray(lo),
        np.ascontiguousarray(hi),
        np.ascontiguousarray(np.hstack(ball_d)) if ball_d else np.zeros((n, 0)),
        np.concatenate(ball_r) if ball_r else np.zeros(0),
        np.array([r.size for r in ball_r], dtype=np.int64),
        np.array(ball_tol, dtype=float),
        np.ascontiguousarray(np.hstack(rows)) if rows else np.zeros((n, 0)),
        np.concatenate(free) if free else np.zeros(0, dtype=np.bool_),
        TOLERANCE,
        PENALTY,
    )
    scale = max(1.0, float(np.abs(grad).max())) if n else 1.0
    return Optimality(residual, max(0.0, violation), bool(holds), scale, int(count), shift)


@_jit(export=(F1, F1, F1, F1, F2, F1, I1, F1, F2, B1, F, F))
def _first_order(grad, x, lo, hi, ball_d, ball_r, ball_k, ball_tol, rows, free, tol, penalty):  # noqa: ANN001, ANN202
    """The residual, the target shift and the number of active columns (module docstring).

    Columns: per ball goal J_r^T u (multiplier >= 0) and J_r^T t_j for the tangents t_j of
    the Householder frame of u = r / ||r|| (free, with Tikhonov rows ``penalty``), then
    ``rows`` (>= 0 unless ``free``), then the bounds within ``tol * scale`` of x (>= 0).
    """
    n = x.shape[0]
    scale = 1.0
    for i in range(n):
        scale = max(scale, abs(grad[i]))
    band = tol * scale
    n_ball = ball_d.shape[1]
    n_rows = rows.shape[1]
    n_bounds = 0
    for i in range(n):
        if x[i] - lo[i] <= band:
            n_bounds += 1
        if hi[i] - x[i] <= band:
            n_bounds += 1
    k = n_ball + n_rows + n_bounds
    basis = np.zeros((n, k))
    signed = np.ones(k, dtype=np.bool_)  # multiplier >= 0
    tangent = np.zeros(k, dtype=np.bool_)
    start = 0
    for b in range(ball_k.shape[0]):
        m = ball_k[b]
        r = ball_r[start : start + m]
        radius = math.sqrt(np.sum(r * r))
        # Householder: H = I - 2 v v^T / v^T v with v = u + sign(u_0) e_0 maps e_0 to
        # -sign(u_0) u; its other columns are orthonormal tangents of u.
        v = r / radius
        sign = 1.0 if v[0] >= 0.0 else -1.0
        v[0] += sign
        vv = np.sum(v * v)
        for j in range(m):
            col = start + j
            if j == 0:
                frame = r / radius
            else:
                frame = -2.0 * v[j] / vv * v
                frame[j] += 1.0
            for i in range(n):
                s = 0.0
                for a in range(m):
                    s += ball_d[i, start + a] * frame[a]
                basis[i, col] = s
            if j > 0:
                signed[col] = False
                tangent[col] = True
        start += m
    for c in range(n_rows):
        for i in range(n):
            basis[i, n_ball + c] = rows[i, c]
        signed[n_ball + c] = not free[c]
    c = n_ball + n_rows
    for i in range(n):
        if x[i] - lo[i] <= band:
            basis[i, c] = -1.0
            c += 1
        if hi[i] - x[i] <= band:
            basis[i, c] = 1.0
            c += 1
    # Unit columns (zero ones dropped), Tikhonov rows on the tangents, then the fit.
    norms = np.zeros(k)
    count = 0
    for j in range(k):
        norms[j] = math.sqrt(np.sum(basis[:, j] ** 2))
    top = 0.0
    for j in range(k):
        top = max(top, norms[j])
    use = np.zeros(k, dtype=np.bool_)
    for j in range(k):
        use[j] = norms[j] > 1e-12 * max(1.0, top)
        if use[j]:
            count += 1
    idx = np.flatnonzero(use)
    n_tan = 0
    for j in idx:
        if tangent[j]:
            n_tan += 1
    a = np.zeros((n + n_tan, idx.size))
    rhs = np.zeros(n + n_tan)
    for i in range(n):
        rhs[i] = -grad[i]
    t = 0
    for col in range(idx.size):
        j = idx[col]
        for i in range(n):
            a[i, col] = basis[i, j] / norms[j]
        if tangent[j]:
            a[n + t, col] = penalty
            t += 1
    lam_used = _nnls(a, rhs, signed[idx])
    lam = np.zeros(k)
    for col in range(idx.size):
        lam[idx[col]] = lam_used[col] / norms[idx[col]]
    # The Lagrangian's gradient without the bounds, projected onto the box.
    residual = 0.0
    for i in range(n):
        g = grad[i]
        for j in range(n_ball + n_rows):
            g += basis[i, j] * lam[j]
        p = min(max(x[i] - g, lo[i]), hi[i]) - x[i]
        residual = max(residual, abs(p))
    residual /= scale
    # Target shift of each ball goal whose tangential multipliers matter.
    shift = 0.0
    start = 0
    for b in range(ball_k.shape[0]):
        m = ball_k[b]
        r = ball_r[start : start + m]
        radius = math.sqrt(np.sum(r * r))
        part = 0.0
        for i in range(n):
            s = 0.0
            for j in range(1, m):
                s += basis[i, start + j] * lam[start + j]
            part = max(part, abs(s))
        if part > tol * scale:
            nu_u = lam[start]
            tangential = 0.0
            for j in range(1, m):
                tangential += lam[start + j] ** 2
            norm = math.sqrt(nu_u * nu_u + tangential)
            gap = math.sqrt((1.0 - nu_u / norm) ** 2 + tangential / norm**2)
            shift = max(shift, radius * gap / ball_tol[b])
        start += m
    return residual, shift, count


@_jit(export=(F2, F1, B1))
def _nnls(a, b, signed):  # noqa: ANN001, ANN202
    """Min ||a x - b||_2 s.t. x_j >= 0 where ``signed`` (Lawson and Hanson), (k,).

    First the unconstrained least squares, kept when it has the signs; the unsigned entries
    stay in the passive set.
    """
    k = a.shape[1]
    if k == 0:
        return np.zeros(0)
    x = np.linalg.lstsq(a, b)[0]
    ok = True
    for j in range(k):
        if signed[j] and x[j] < 0.0:
            ok = False
    if ok:
        return x
    passive = ~signed
    x = np.zeros(k)
    if passive.any():
        idx = np.flatnonzero(passive)
        sol = np.linalg.lstsq(np.ascontiguousarray(a[:, idx]), b)[0]
        for c in range(idx.size):
            x[idx[c]] = sol[c]
    top = 1.0
    for j in range(k):
        for i in range(a.shape[0]):
            top = max(top, abs(a[i, j]))
    bmax = 1.0
    for i in range(b.shape[0]):
        bmax = max(bmax, abs(b[i]))
    tol = 1e-12 * top * bmax
    for _ in range(3 * k + 10):
        w = a.T @ (b - a @ x)
        best, pick = tol, -1
        for j in range(k):
            if not passive[j] and w[j] > best:
                best, pick = w[j], j
        if pick < 0:
            break
        passive[pick] = True
        for _ in range(k + 1):
            idx = np.flatnonzero(passive)
            sol = np.linalg.lstsq(np.ascontiguousarray(a[:, idx]), b)[0]
            z = np.zeros(k)
            for c in range(idx.size):
                z[idx[c]] = sol[c]
            alpha = np.inf
            for j in idx:
                if signed[j] and z[j] <= 0.0:
                    alpha = min(alpha, x[j] / (x[j] - z[j]))
            if alpha == np.inf:
                x = z
                break
            x = x + alpha * (z - x)
            for j in range(k):
                if signed[j] and x[j] <= 1e-15:
                    passive[j] = False
                    x[j] = 0.0
    return x


def nnls(a: np.ndarray, b: np.ndarray, free: np.ndarray | None = None) -> np.ndarray:
    """Least squares with sign constraints, min ||a x - b||_2 s.t. x_j >= 0 unless free.

    Lawson and Hanson's active-set method with the free entries always in the passive set;
    first the unconstrained solution, kept when it has the signs.

    Args:
        a: (m, k).
        b: (m,).
        free: Entries without a sign constraint, (k,) bool; default none.

    Returns:
        x, (k,).
    """
    k = a.shape[1]
    signed = np.ones(k, dtype=np.bool_) if free is None else ~np.asarray(free, dtype=np.bool_)
    a = np.ascontiguousarray(a, dtype=float)
    return _nnls(a, np.ascontiguousarray(b, dtype=float), signed)


def final_status(
    optimality: Optimality, feasible: bool, *, timed_out: bool = False, error: bool = False
) -> str:
    """The :data:`posture.result.STATUSES` key of a returned posture.

    ``converged`` when the posture is a verified first-order point (``optimality.optimal``)
    however the solver stopped; otherwise ``time_limit`` when the budget ran out,
    ``infeasible`` when a hard goal or clearance does not hold (``feasible`` False),
    ``failed`` when the solver reported an error, else ``stalled``.

    Args:
        optimality: :func:`measure` at the returned posture.
        feasible: Every hard goal and hard obstacle holds (``Evaluation.feasible``).
        timed_out: The solve's time limit ran out before it finished.
        error: The solver reported an error.
    """
    if feasible and optimality.optimal:
        return "converged"
    if timed_out:
        return "time_limit"
    if not feasible:
        return "infeasible"
    return "failed" if error else "stalled"


def details(optimality: Optimality) -> dict[str, float | int | bool]:
    """The measurement as a JSON-ready mapping (``Result.info["first_order"]``)."""
    return {
        "residual": optimality.residual,
        "tolerance": TOLERANCE,
        "target_shift": optimality.target_shift,
        "target_shift_tolerance": TARGET_SHIFT,
        "violation": optimality.violation,
        "holds": optimality.holds,
        "scale": optimality.scale,
        "active": optimality.active,
    }
