"""Strictly convex QPs over linear inequalities: Goldfarb and Idnani's dual active-set method.

The Newton-metric steps of the method of multipliers (:meth:`~posture.solvers.projection.
merit.NewtonMerit.direction`) and the feasibility restoration minimise small dense QPs (tens
of variables and rows, a handful active). The dual method starts from the unconstrained
minimiser and adds violated constraints one at a time, each with the projections of Step 4
of the projection method (H_A = H - H N (N^T H N)^-1 N^T H).

D. Goldfarb and A. Idnani, "A numerically stable dual method for solving strictly convex
quadratic programs", Math. Programming 27, 1983.
"""

from __future__ import annotations

import math

import numpy as np

from posture.jit import F1, F2, F, I
from posture.jit import jit as _jit
from posture.solvers.projection.kernels import cholesky, cholesky_apply


@_jit
def _solve_spd(a, b, out):  # noqa: ANN001, ANN202
    """Out = a^-1 b for a symmetric positive definite a (Cholesky); False if it is not."""
    low = np.zeros(a.shape)
    if not cholesky(a, low):
        return False
    cholesky_apply(low, b, out)
    return True


@_jit(export=(F2, F1, F2, F1, F1, F, I))
def _dual_qp(hinv, p, c, b, x, tol, max_steps):  # noqa: ANN001, ANN202
    """Goldfarb-Idnani: min 1/2 x^T Q x + p^T x s.t. c x <= b, with hinv = Q^-1.

    Returns the number of steps, or a negative code: -2 step limit, -3 a singular active
    set, -4 infeasible (as far as rounding tells).
    """
    n = p.shape[0]
    m = c.shape[0]
    for i in range(n):
        s = 0.0
        for k in range(n):
            s -= hinv[i, k] * p[k]
        x[i] = s
    # hc[:, j] = Q^-1 c_j; the Gram entries c_a . Q^-1 c_b are formed on demand.
    hc = np.empty((n, m))
    for j in range(m):
        for i in range(n):
            s = 0.0
            for k in range(n):
                s += hinv[i, k] * c[j, k]
            hc[i, j] = s
    hnorm = 0.0
    for i in range(n):
        hnorm = max(hnorm, hinv[i, i])
    scale = np.empty(m)
    cnorm = np.empty(m)
    for j in range(m):
        s = 0.0
        for k in range(n):
            s += c[j, k] * c[j, k]
        cnorm[j] = s
        scale[j] = math.sqrt(s) if s > 0.0 else 1.0
    active = np.empty(n + 1, dtype=np.int64)
    is_active = np.zeros(m, dtype=np.bool_)
    u = np.zeros(n + 1)
    z = np.empty(n)
    q = 0
    steps = 0
    while True:
        # The most violated constraint (in distance units) enters.
        worst, jp = tol, -1
        for j in range(m):
            if is_active[j]:
                continue
            s = -b[j]
            for k in range(n):
                s += c[j, k] * x[k]
            s /= scale[j]
            if s > worst:
                worst, jp = s, j
        if jp < 0:
            return steps
        up = 0.0
        while True:
            steps += 1
            if steps > max_steps:
                return -2
            # With the normal n = -c_p of c_p x <= b_p: r = (N^T H N)^-1 N^T H n, the
            # change of the active multipliers, and z = H_A n, the primal direction.
            r = np.zeros(q)
            if q > 0:
                sm = np.empty((q, q))
                rhs = np.empty(q)
                for a in range(q):
                    ja = active[a]
                    s = 0.0
                    for k in range(n):
                        s += c[ja, k] * hc[k, jp]
                    rhs[a] = s
                    for bb in range(a, q):
                        jb = active[bb]
                        s = 0.0
                        for k in range(n):
                            s += c[ja, k] * hc[k, jb]
                        sm[a, bb] = s
                        sm[bb, a] = s
                if not _solve_spd(sm, rhs, r):
                    return -3
            for i in range(n):
                s = -hc[i, jp]
                for a in range(q):
                    s += hc[i, active[a]] * r[a]
                z[i] = s
            # Partial (dual) step: an active multiplier reaches zero first.
            t1, kdrop = math.inf, -1
            rmax = 0.0
            for a in range(q):
                rmax = max(rmax, abs(r[a]))
            for a in range(q):
                if r[a] > 1e-12 * rmax and u[a] / r[a] < t1:
                    t1, kdrop = u[a] / r[a], a
            # Full step: c_p x = b_p. z = 0 to rounding (c_p depends on the active
            # normals): a dual step only.
            zn = 0.0
            for i in range(n):
                zn -= z[i] * c[jp, i]
            slack = b[jp]
            for k in range(n):
                slack -= c[jp, k] * x[k]
            t2 = -slack / zn if zn > 1e-12 * cnorm[jp] * hnorm else math.inf
            t = min(t1, t2)
            if t == math.inf:
                return -4
            if t2 < math.inf:
                for i in range(n):
                    x[i] += t * z[i]
            for a in range(q):
                u[a] -= t * r[a]
            up += t
            if t == t2:
                active[q] = jp
                is_active[jp] = True
                u[q] = up
                q += 1
                break
            is_active[active[kdrop]] = False
            for a in range(kdrop, q - 1):
                active[a] = active[a + 1]
                u[a] = u[a + 1]
            q -= 1


def solve_qp(
    hessian_inverse: np.ndarray,
    gradient: np.ndarray,
    rows: np.ndarray,
    bounds: np.ndarray,
    tol: float = 1e-12,
    max_steps: int = 500,
) -> np.ndarray | None:
    """Minimise 1/2 x^T Q x + p^T x subject to rows x <= bounds (Goldfarb and Idnani).

    Args:
        hessian_inverse: Q^-1, (n, n), Q symmetric positive definite.
        gradient: p, (n,).
        rows: Constraint rows, (m, n).
        bounds: Right-hand sides, (m,).
        tol: Largest violation accepted, in distance units (rows scaled to unit norm).
        max_steps: Most active-set changes.

    Returns:
        The minimiser (n,), or None if the method failed (an infeasible set or a
        rounding breakdown).
    """
    x = np.empty(gradient.shape[0])
    steps = _dual_qp(
        np.ascontiguousarray(hessian_inverse, dtype=float),
        np.ascontiguousarray(gradient, dtype=float),
        np.ascontiguousarray(rows, dtype=float).reshape(-1, gradient.shape[0]),
        np.ascontiguousarray(bounds, dtype=float),
        x,
        tol,
        max_steps,
    )
    return x if steps >= 0 else None


__all__ = ["solve_qp"]
