"""Projected Newton on the joint limits: the one Newton loop of the NumPy merits.

Each iteration fixes the bounds that hold the iterate (Bertsekas's eps-active set), releases
every other bound, and takes the Newton step of the free joints along the projected arc with
Armijo backtracking (Powell's sufficient decrease, Zhao and Badler eq. 26, delta1 = 1e-4).
With bound constraints only, H_q of eq. 27 applied to the inverse Hessian is
Z (Z^T H Z)^-1 Z^T, so this is the paper's Steps 1-4 with a Newton metric in place of Step
5's quasi-Newton update. The compiled form of this loop is ``kernels._projected_newton``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from posture.solvers.budget import expired

#: :func:`projected_newton` stops (``no_descent``) when the merit fell by less than
#: STALL_DECREASE (1 + |f|) over the last STALL_WINDOW iterations.
STALL_WINDOW = 10
STALL_DECREASE = 1e-5


@dataclass(frozen=True)
class NewtonResult:
    """Outcome of one projected-Newton solve.

    Attributes:
        x: Final variables, (n,).
        f: Merit value at x.
        g: Merit gradient at x, (n,).
        status: ``kkt``, ``max_iterations``, ``no_descent``, ``time_limit`` or ``failed``
            (the merit is not finite at the start).
        iterations: Iterations (Step 3 passes).
        evaluations: Merit evaluations.
    """

    x: np.ndarray
    f: float
    g: np.ndarray
    status: str
    iterations: int
    evaluations: int


def lift(h: np.ndarray) -> np.ndarray:
    """H itself if positive definite, else with its eigenvalues lifted to a positive floor."""
    try:
        np.linalg.cholesky(h)
        return h
    except np.linalg.LinAlgError:
        return _eigen_lift(h)


def _eigen_lift(h: np.ndarray) -> np.ndarray:
    vals, vecs = np.linalg.eigh(0.5 * (h + h.T))
    floor = 1e-6 * max(float(np.abs(vals).max(initial=0.0)), 1.0)
    return (vecs * np.maximum(np.abs(vals), floor)) @ vecs.T


def lifted_inverse(h: np.ndarray) -> np.ndarray:
    """Inverse of h, its eigenvalues lifted positive where it is not positive definite.

    A matrix with a non-finite entry, or whose eigenvalues do not converge, gives the
    identity (the metric of a gradient step).
    """
    if not np.isfinite(h).all():
        return np.eye(h.shape[0])
    try:
        low = np.linalg.cholesky(h)
    except np.linalg.LinAlgError:
        try:
            vals, vecs = np.linalg.eigh(0.5 * (h + h.T))
        except np.linalg.LinAlgError:
            return np.eye(h.shape[0])
        floor = 1e-6 * max(float(np.abs(vals).max(initial=0.0)), 1.0)
        return (vecs / np.maximum(np.abs(vals), floor)) @ vecs.T
    inv_low = np.linalg.inv(low)
    return inv_low.T @ inv_low


def newton_step(
    h: np.ndarray, g: np.ndarray, free: np.ndarray, cap: float = math.inf
) -> np.ndarray:
    """Newton step on the free joints, -Z (Z^T H Z)^-1 Z^T g, eigenvalues lifted positive.

    With a step bound ``cap``, a step longer than it is recomputed with the eigenvalues
    floored at ||Z^T g|| / cap (a Levenberg-Marquardt damping that makes ||s||_2 <= cap):
    directions of strong curvature keep their Newton step, nearly flat ones (a
    rank-deficient Gauss-Newton matrix: an unreachable goal, more joints than residuals)
    no longer swamp it. Scaling the undamped step down instead points it along those flat
    directions, where the gradient has almost no component, and the solve creeps. Near a
    minimum ||g|| -> 0 and the step is Newton's.

    Where no Newton step can be formed (a Hessian with a non-finite entry, eigenvalues
    that do not converge) it is the steepest-descent step -Z Z^T g: the line search and
    the step bound then scale it.
    """
    s = np.zeros_like(g)
    if free.any():
        hf = h[np.ix_(free, free)]
        gf = g[free]
        if not (np.isfinite(hf).all() and np.isfinite(gf).all()):
            s[free] = -np.nan_to_num(gf, nan=0.0, posinf=0.0, neginf=0.0)
            return s
        try:
            s[free] = -np.linalg.solve(lift(hf), gf)
        except np.linalg.LinAlgError:
            # Cholesky can pass on a numerically singular H (condition ~1e17) that LU then
            # refuses: lift its eigenvalues as for an indefinite one (condition <= 1e6).
            try:
                s[free] = -np.linalg.solve(_eigen_lift(hf), gf)
            except np.linalg.LinAlgError:
                s[free] = -gf
                return s
        if float(np.abs(s).max()) > cap:
            s[free] = _damped(hf, gf, cap)
    return s


def _damped(h: np.ndarray, g: np.ndarray, cap: float) -> np.ndarray:
    """-(H lifted, eigenvalues >= ||g|| / cap)^-1 g: a step of length at most cap."""
    try:
        vals, vecs = np.linalg.eigh(0.5 * (h + h.T))
    except np.linalg.LinAlgError:
        return -g * (cap / max(float(np.abs(g).max()), 1e-300))
    top = float(np.abs(vals).max(initial=0.0))
    floor = max(1e-6 * max(top, 1.0), math.sqrt(float(g @ g)) / cap)
    return -(vecs / np.maximum(np.abs(vals), floor)) @ (vecs.T @ g)


def projected_newton(
    merit,  # noqa: ANN001
    x0: np.ndarray,
    max_iterations: int = 100,
    gtol: float = 1e-7,
    delta1: float = 1e-4,
) -> NewtonResult:
    """Projected Newton on the bounds (module docstring), from x0.

    The merit is ``merit(x, hessian) -> (f, g (n,), h (n, n) or None)`` with ``lower``,
    ``upper`` and ``evaluations``; it may bring its own step ``direction(h, g, free)``
    (default :func:`newton_step`) and a per-joint step bound ``max_step``. Stops at a
    Kuhn-Tucker point (projected gradient within ``gtol``), or (``no_descent``) when the
    merit fell by less than :data:`STALL_DECREASE` (1 + |f|) over :data:`STALL_WINDOW`
    iterations (creeping along a kink, a link pressed against an obstacle's edge).

    A merit value or gradient that is not finite at x0 (a weight so large that it
    overflows) ends the solve at once with status ``failed``; a trial point where it is not
    finite fails the sufficient-decrease test, so the line search backtracks.

    Args:
        merit: The merit function.
        x0: Start (n,); clipped to the bounds.
        max_iterations: Most iterations.
        gtol: Kuhn-Tucker tolerance on the projected gradient.
        delta1: Sufficient-decrease constant.

    Returns:
        The final point and why the method stopped.
    """
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return _projected_newton(merit, x0, max_iterations, gtol, delta1)


def _projected_newton(
    merit,  # noqa: ANN001
    x0: np.ndarray,
    max_iterations: int,
    gtol: float,
    delta1: float,
) -> NewtonResult:
    stall_window, stall_decrease = STALL_WINDOW, STALL_DECREASE
    cap = getattr(merit, "max_step", math.inf)
    direction = getattr(merit, "direction", None) or (
        lambda h, g, free: newton_step(h, g, free, cap)
    )
    lo, hi = merit.lower, merit.upper
    x = np.clip(x0, lo, hi)
    f, g, h = merit(x, hessian=True)
    if not (math.isfinite(f) and np.isfinite(g).all()):
        return NewtonResult(x, f, g, "failed", 0, merit.evaluations)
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
        if expired():  # the solve's time budget (posture.solvers.budget)
            status = "time_limit"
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
            if decrease < 0.0 and ft <= f + delta1 * decrease and np.isfinite(gt).all():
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
        if not np.isfinite(h).all():
            # Overflow in the curvature alone: keep the gradient's metric.
            h = np.eye(x.size)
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


__all__ = [
    "STALL_DECREASE",
    "STALL_WINDOW",
    "NewtonResult",
    "lift",
    "lifted_inverse",
    "newton_step",
    "projected_newton",
]
