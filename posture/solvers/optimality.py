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
    grad = np.asarray(grad_full, dtype=float)[active]
    if not (math.isfinite(float(grad.sum())) and math.isfinite(float(x.sum()))):
        return Optimality(math.nan, math.inf, False, math.nan, 0, math.inf)
    scale = max(1.0, float(np.abs(grad).max())) if grad.size else 1.0
    rows = _Rows(x.size)
    violation = 0.0
    holds = True
    balls = []  # (normal column, first tangent column, tangent basis (k, k-1), radius, tol)
    for goal in task.hard_goals:
        tolerances = goal.tolerances()
        if type(goal).constraints is Goal.constraints:
            # Mi et al.'s eq. 17 on a residual in metres: the ball ||r|| <= tolerance.
            r = np.asarray(goal.residual(kin), dtype=float)
            radius = math.sqrt(float(r @ r))
            errors = {"position": radius} if len(tolerances) == 1 else goal.errors(kin)
            if radius >= GOAL_ACTIVE * goal.tolerance:
                d = np.asarray(goal.jacobian(kin), dtype=float)[:, active]
                frame = _frame(r / radius)  # (k, k): u, then the tangents
                columns = d.T @ frame
                normal = rows.add(columns[:, :1], free=False)
                first = rows.add(columns[:, 1:], free=True, penalised=True)
                balls.append((normal, first, frame[:, 1:], radius, goal.tolerance))
        else:
            errors = goal.errors(kin)
            values, jac = goal.constraints(kin)
            ratio = np.sqrt(np.maximum(0.0, np.asarray(values, dtype=float) + 1.0))
            keep = ratio >= GOAL_ACTIVE  # error / tolerance
            if keep.any():
                rows.add(np.asarray(jac, dtype=float)[keep][:, active].T, free=False)
        for key, err in errors.items():
            violation = max(violation, (err - tolerances[key]) / tolerances[key])
            holds = holds and err <= tolerances[key] + 1e-9  # Goal.reached's slack
    clearance = task.clearance
    if clearance is not None:
        g, jac = clearance.constraints(kin)
        keep = np.asarray(g, dtype=float) >= -CLEARANCE_ACTIVE
        if keep.any():
            rows.add(np.asarray(jac, dtype=float)[keep][:, active].T, free=False)
        if g.size:
            violation = max(violation, float(g.max()))
        holds = holds and clearance.satisfied(kin)
    a_eq, b_eq, a_in, b_in = task.linear
    if a_eq.shape[0]:
        worst = float(np.abs(a_eq @ q - b_eq).max())
        rows.add(a_eq[:, active].T, free=True)
        violation = max(violation, worst)
        holds = holds and worst <= LINEAR_SLACK
    if a_in.shape[0]:
        r = a_in @ q - b_in
        keep = r >= -LINEAR_ACTIVE
        if keep.any():
            rows.add(a_in[keep][:, active].T, free=False)
        worst = float(r.max())
        violation = max(violation, worst)
        holds = holds and worst <= LINEAR_SLACK
    below, above = float((lo - x).max(initial=0.0)), float((x - hi).max(initial=0.0))
    violation = max(violation, below, above)
    holds = holds and max(below, above) <= 1e-9
    constraints = rows.count
    # Bounds within the residual's reach: their columns help the estimate of the others.
    band = TOLERANCE * scale
    eye = np.eye(x.size)
    at_lower, at_upper = x - lo <= band, hi - x <= band
    if at_lower.any():
        rows.add(-eye[:, at_lower], free=False)
    if at_upper.any():
        rows.add(eye[:, at_upper], free=False)
    basis, lam = rows.multipliers(-grad)  # of the unnormalised columns
    lagrangian = grad + basis[:, :constraints] @ lam[:constraints]
    pg = np.minimum(np.maximum(x - lagrangian, lo), hi) - x
    residual = float(np.abs(pg).max()) / scale if pg.size else 0.0
    shift = 0.0
    for normal, first, tangents, radius, tolerance in balls:
        k = tangents.shape[1]
        part = basis[:, first : first + k] @ lam[first : first + k]
        if float(np.abs(part).max(initial=0.0)) <= TOLERANCE * scale:
            continue  # the tangential multipliers are within the residual's tolerance
        # The multiplier vector on r, nu = nu_u u + T nu_t, and |u - nu / |nu||.
        nu_u, nu_t = float(lam[normal]), lam[first : first + k]
        tangential = float(nu_t @ nu_t)
        norm = math.sqrt(nu_u**2 + tangential)
        gap = math.sqrt((1.0 - nu_u / norm) ** 2 + tangential / norm**2)
        shift = max(shift, radius * gap / tolerance)
    active_rows = int(np.count_nonzero(np.abs(basis).max(axis=0) > 0.0)) if basis.size else 0
    return Optimality(residual, max(0.0, violation), bool(holds), scale, active_rows, shift)


def _frame(u: np.ndarray) -> np.ndarray:
    """An orthonormal basis (k, k) whose first column is the unit vector u (Householder)."""
    k = u.size
    v = u.copy()
    v[0] += 1.0 if u[0] >= 0.0 else -1.0
    h = np.eye(k) - (2.0 / float(v @ v)) * np.outer(v, v)
    h[:, 0] = u  # the reflection maps e_0 to -sign(u_0) u
    return h


class _Rows:
    """The active constraint gradients over x (columns), each with its sign rule."""

    def __init__(self, n: int) -> None:
        self.blocks: list[np.ndarray] = []
        self.free: list[bool] = []
        self.penalised: list[bool] = []
        self.count = 0
        self.n = n

    def add(self, columns: np.ndarray, free: bool, penalised: bool = False) -> int:
        """Append columns (n, c) (multipliers >= 0 unless ``free``); the first's index.

        ``penalised``: their multipliers are kept small (:data:`PENALTY`) where other
        columns can do their work (a ball goal's tangential multipliers, see
        :func:`measure`).
        """
        first = self.count
        self.blocks.append(columns)
        c = columns.shape[1]
        self.free += [free] * c
        self.penalised += [penalised] * c
        self.count += c
        return first

    def multipliers(self, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The columns (n, k) and the multipliers (k,) of min ||N lambda - target||_2."""
        if not self.count:
            return np.zeros((self.n, 0)), np.zeros(0)
        basis = self.blocks[0] if len(self.blocks) == 1 else np.hstack(self.blocks)
        norms = np.sqrt((basis * basis).sum(axis=0))
        top = float(norms.max())
        usable = norms > 1e-12 * max(1.0, top)
        lam = np.zeros(self.count)
        if top == 0.0:
            return basis, lam
        a = basis[:, usable] / norms[usable]
        rhs = target
        penalised = np.flatnonzero(np.array(self.penalised)[usable])
        if penalised.size:
            # Tikhonov rows on the penalised columns: among equally good fits (a plane
            # goal's row in a line goal's span, a bound's), the one without them. Solved
            # as least squares (not normal equations: such fits make the Gram matrix
            # singular but for PENALTY^2).
            extra = np.zeros((penalised.size, a.shape[1]))
            extra[np.arange(penalised.size), penalised] = PENALTY
            a = np.vstack([a, extra])
            rhs = np.concatenate([target, np.zeros(penalised.size)])
        lam[usable] = nnls(a, rhs, np.array(self.free)[usable]) / norms[usable]
        return basis, lam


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
    free = np.zeros(k, dtype=bool) if free is None else np.asarray(free, dtype=bool)
    x = np.linalg.lstsq(a, b, rcond=None)[0]
    if (x[~free] >= 0.0).all():
        return x
    passive = free.copy()
    x = np.zeros(k)
    if passive.any():
        x[passive] = np.linalg.lstsq(a[:, passive], b, rcond=None)[0]
    tol = 1e-12 * max(1.0, float(np.abs(a).max())) * max(1.0, float(np.abs(b).max()))
    for _ in range(3 * k + 10):
        w = a.T @ (b - a @ x)
        candidates = ~passive & (w > tol)
        if not candidates.any():
            break
        passive[int(np.argmax(np.where(candidates, w, -np.inf)))] = True
        for _ in range(k + 1):
            z = np.zeros(k)
            z[passive] = np.linalg.lstsq(a[:, passive], b, rcond=None)[0]
            bad = passive & ~free & (z <= 0.0)
            if not bad.any():
                x = z
                break
            alpha = float(np.min(x[bad] / (x[bad] - z[bad])))
            x = x + alpha * (z - x)
            passive &= free | (x > 1e-15)
            x[~passive] = 0.0
    return x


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
