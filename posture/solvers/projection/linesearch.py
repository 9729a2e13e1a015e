"""Powell's inexact line search of the projection method (Zhao and Badler eq. 26)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from posture.solvers.projection.constraints import PreparedConstraints

#: ``x -> (f(x), grad f(x))``; x is (n,), the gradient (n,).
FunAndGrad = Callable[[np.ndarray], tuple[float, np.ndarray]]

_EPS = float(np.finfo(float).eps)
# Relative size of an f change that is indistinguishable from rounding; below it the
# line search trusts the slope (Hager and Zhang's approximate Wolfe conditions).
_F_ROUNDING = 100.0 * _EPS


def _cubic_step(a: float, fa: float, da: float, b: float, fb: float, db: float) -> float | None:
    """Minimiser of the cubic Hermite interpolant of (f, f') at a and b, or None."""
    if not (math.isfinite(fa) and math.isfinite(fb)):
        return None
    d1 = da + db - 3.0 * (fa - fb) / (a - b)
    disc = d1 * d1 - da * db
    if disc < 0.0:
        return None
    d2 = math.copysign(math.sqrt(disc), b - a)
    den = db - da + 2.0 * d2
    if den == 0.0:
        return None
    t = b - (b - a) * (db + d2 - d1) / den
    return t if math.isfinite(t) else None


def line_search(
    fg: FunAndGrad,
    x: np.ndarray,
    f0: float,
    s: np.ndarray,
    d0: float,
    gmax: float,
    prep: PreparedConstraints,
    block_coord: int,
    block_value: float,
    force: bool,
    delta1: float,
    delta2: float,
    max_evals: int,
) -> tuple[float, np.ndarray, float, np.ndarray, int] | tuple[None, None, None, None, int]:
    """Powell's conditions (eq. 26) on gamma in (0, gmax], gmax = min(1, lambda).

    The first trial is gmax, the biggest admissible step. If f does not decrease
    enough there, the bracket [lo, hi] (lo satisfies sufficient decrease with too
    negative a slope, hi does not decrease enough) is sectioned at the minimiser of the
    cubic Hermite interpolant of f and f' at both ends, kept 10% away from the ends.
    At gmax itself sufficient decrease suffices: the step cannot be longer.

    Returns:
        (gamma, x_new, f_new, g_new, evaluations), or Nones and the evaluation count.
    """
    lower, upper = prep.lower, prep.upper
    clip = prep.has_bounds
    lo, f_lo, d_lo = 0.0, f0, d0
    x_lo: np.ndarray | None = None
    g_lo: np.ndarray | None = None
    hi, f_hi, d_hi = gmax, math.inf, 0.0
    f_round = _F_ROUNDING * abs(f0)
    gamma = gmax
    evals = 0
    while evals < max_evals:
        xt = x + gamma * s
        if clip:
            # Iterates never leave the box, also by rounding.
            np.maximum(xt, lower, out=xt)
            np.minimum(xt, upper, out=xt)
            if gamma == gmax and block_coord >= 0:
                xt[block_coord] = block_value
        ft, gt = fg(xt)
        evals += 1
        ft = float(ft)
        gt = np.array(gt, dtype=float)  # copy: callers may reuse their gradient buffer
        dt = float(gt @ s)
        if force:
            # The step to the blocking constraint is at rounding level: take it.
            return gamma, xt, ft, gt, evals
        if not (math.isfinite(ft) and math.isfinite(dt)):
            hi, f_hi, d_hi = gamma, math.inf, 0.0
            gamma = lo + 0.1 * (hi - lo)
            continue
        ok = ft <= f0 + delta1 * gamma * d0
        if not ok and ft - f0 <= f_round and dt <= (2.0 * delta1 - 1.0) * d0:
            # f differences are rounding noise; the slope condition is what a quadratic
            # model of sufficient decrease gives (approximate Wolfe, Hager-Zhang 2005).
            ok = True
        if ok:
            if dt >= delta2 * d0 or gamma == gmax:
                return gamma, xt, ft, gt, evals
            lo, f_lo, d_lo, x_lo, g_lo = gamma, ft, dt, xt, gt
        else:
            hi, f_hi, d_hi = gamma, ft, dt
        width = hi - lo
        if width * float(np.max(np.abs(s))) <= 4.0 * _EPS * (1.0 + float(np.max(np.abs(x)))):
            break
        t = _cubic_step(lo, f_lo, d_lo, hi, f_hi, d_hi)
        a, b = lo + 0.1 * width, hi - 0.1 * width
        gamma = 0.5 * (lo + hi) if t is None else min(max(t, a), b)
    if x_lo is not None and g_lo is not None:
        # Sufficient decrease holds at lo; only the curvature condition is missing.
        return lo, x_lo, f_lo, g_lo, evals
    return None, None, None, None, evals


__all__ = ["FunAndGrad", "line_search"]
