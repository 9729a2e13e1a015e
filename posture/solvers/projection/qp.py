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

import numpy as np

from posture.solvers.projection.kernels import dual_qp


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
    steps = dual_qp(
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
