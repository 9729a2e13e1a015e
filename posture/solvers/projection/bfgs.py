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
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from posture.exceptions import InvalidInput, SolverError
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
from posture.solvers.projection.linesearch import FunAndGrad, line_search

__all__ = [
    "BFGSOptions",
    "Callback",
    "FunAndGrad",
    "ProjectionResult",
    "RestartedResult",
    "Status",
    "minimize_projection",
    "minimize_restarted",
]

#: Why the solver stopped.
Status = Literal["kkt", "max_iterations", "no_descent"]
#: Called after every iteration with a copy of the new iterate (n,) and its f.
Callback = Callable[[np.ndarray, float], None]

# cos of the angle between s and -g below which s is not trusted as a descent direction.
_DESCENT_COS = 1e-10
# sigma^T y below this times ||sigma|| ||y|| carries no usable curvature.
_CURVATURE = 1e-12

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
        status: "kkt" (Kuhn-Tucker point to gtol), "max_iterations", or "no_descent"
            (line search failed or step below xtol).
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


# --------------------------------------------------------------------------------------
# The algorithm
# --------------------------------------------------------------------------------------


def _bfgs_update(H: np.ndarray, sigma: np.ndarray, Hy: np.ndarray, sy: float, yHy: float) -> None:
    """Eq. 28 in place: H += ((1 + y'Hy/s'y) s s' - s (Hy)' - Hy s') / s'y.

    Written as H += w s' + s w' with w = (1 + y'Hy/s'y) s / (2 s'y) - Hy / s'y, so the
    rank-two term is formed once and is exactly symmetric.
    """
    inv = 1.0 / sy
    w = sigma * (0.5 * (1.0 + yHy * inv) * inv) - Hy * inv
    W = np.multiply.outer(w, sigma)
    W += W.T
    H += W


def _dfp_update(H: np.ndarray, sigma: np.ndarray, Hy: np.ndarray, sy: float, yHy: float) -> None:
    """Eq. 29 in place: H += s s' / s'y - Hy (Hy)' / y'Hy."""
    H += np.multiply.outer(sigma / sy, sigma)
    H -= np.multiply.outer(Hy / yHy, Hy)


def _evaluate_start(fg: FunAndGrad, x: np.ndarray) -> tuple[float, np.ndarray]:
    out = fg(x)
    try:
        f, g = out
    except (TypeError, ValueError):
        raise InvalidInput(
            f"fun_and_grad must return a pair (f, gradient), got {type(out).__name__}"
        ) from None
    f = float(f)
    g = np.array(g, dtype=float)
    if g.shape != x.shape:
        raise InvalidInput(
            f"fun_and_grad returned a gradient of shape {g.shape}, expected {x.shape}"
        )
    if not math.isfinite(f) or not np.isfinite(g).all():
        raise InvalidInput("fun_and_grad returned a non-finite f or gradient at x0")
    return f, g


def _solve(
    fg: FunAndGrad,
    x: np.ndarray,
    prep: PreparedConstraints,
    opt: BFGSOptions,
    callback: Callback | None,
    H0: np.ndarray | None = None,
    start: tuple[float, np.ndarray] | None = None,
) -> ProjectionResult:
    n = prep.n
    lower, upper = prep.lower, prep.upper
    has_bounds = prep.has_bounds
    G, gb = prep.G, prep.gb
    m = G.shape[0]
    d1, d2 = opt.delta1, opt.delta2
    gtol, xtol = opt.gtol, opt.xtol
    max_it, max_ls = opt.max_iterations, opt.max_line_search
    update = opt.update
    ftol_feas = opt.feasibility_tol

    x = np.array(x, dtype=float)
    if start is not None:
        f, g = float(start[0]), np.array(start[1], dtype=float)
        n_eval = 0
    else:
        f, g = _evaluate_start(fg, x)
        n_eval = 1
    history: list[float] | None = [f] if opt.record_history else None

    # ---- Step 0: active set at x0 and H_q^0 by eq. 27 applied q times to H_0 = c I.
    if H0 is not None:
        auto_scale = False
        H = 0.5 * (H0 + H0.T)
        c = float(np.trace(H)) / n
    else:
        auto_scale = opt.H0_scale is None
        c = 1.0 if auto_scale else float(opt.H0_scale)
        H = np.eye(n) * c
    act = ActiveSet(n, m)
    eye = np.eye(n)

    def add_to_H(a: np.ndarray, coord: int) -> bool:
        """Eq. 27: H <- H - H a a^T H / a^T H a; False if a^T H a is not positive."""
        nonlocal H
        Ha = H[:, coord] * a[coord] if coord >= 0 else H @ a
        aHa = float(a @ Ha)
        if not aHa > 1e-14 * c:
            return False
        H -= np.multiply.outer(Ha / aHa, Ha)
        if coord >= 0:
            # H_q a = 0 exactly for a bound normal: keep the zero row/column exact.
            H[coord, :] = 0.0
            H[:, coord] = 0.0
        return True

    def activate(kind: str, index: int, coord: int, sign: float) -> bool:
        nonlocal H
        if coord >= 0:
            a = eye[coord] * sign
        elif kind == KIND_EQ:
            a = prep.E[index]
        else:
            a = G[index]
        if not act.add(a, kind, index, coord, sign):
            return False
        if not add_to_H(a, coord):
            H = c * act.projector()
        return True

    for i in np.flatnonzero(prep.fixed):
        activate(KIND_FIXED, int(i), int(i), 1.0)
    for r in range(prep.E.shape[0]):
        activate(KIND_EQ, r, -1, 0.0)
    if has_bounds:
        free = ~prep.fixed
        for i in np.flatnonzero(free & (x <= lower)):
            activate(KIND_LOWER, int(i), int(i), -1.0)
        for i in np.flatnonzero(free & (x >= upper)):
            activate(KIND_UPPER, int(i), int(i), 1.0)
    if m:
        for r in np.flatnonzero(gb - G @ x <= ftol_feas):
            activate(KIND_INEQ, int(r), -1, 0.0)

    ratio = np.empty(n)
    ratio_g = np.empty(m)
    ignore_b = np.zeros(n, dtype=bool)  # degenerate blockers, see Step 4
    ignore_g = np.zeros(m, dtype=bool)
    n_ignored = n_degenerate = 0
    n_bfgs = n_dfp = n_added = n_dropped = n_resets = n_skipped = 0
    first_update = True
    it = 0
    status: Status = "max_iterations"
    message = ""
    alpha = np.zeros(0)
    pg = g
    fresh = True  # alpha and pg belong to the current x and active set

    while True:
        fresh = True
        # ---- Step 1: alpha = (A_q^T A_q)^-1 A_q^T g and the projected gradient.
        q = act.q
        neq = act.neq
        if q == 0:
            alpha = np.zeros(0)
            pg = g
        elif act.n_gen == 0:
            # Only +-e_i columns: A_q^T A_q = I, alpha_j = sign_j g_i, P_q zeroes them.
            idx = act.coord[:q]
            alpha = act.sign[:q] * g[idx]
            pg = g.copy()
            pg[idx] = 0.0
        else:
            Aq = act.A[:, :q]
            Mq = act.M[:q, :q]
            alpha = Mq @ (g @ Aq)
            pg = g - Aq @ alpha
            pg[act.bound_active] = 0.0
            if q >= pg.size:
                # n independent normals leave no null space: P_q = 0 exactly. With nearly
                # parallel rows the rounding of (A_q^T A_q)^-1 would leave a residual that
                # no step can remove (found by the property test: two equalities in 2-D).
                pg[:] = 0.0
        pgn = math.sqrt(float(pg @ pg))
        # Release score alpha_j a_jj^{-1/2} of the droppable (inequality) columns: the
        # norm of the projected gradient after releasing j alone (Goldfarb 1969).
        k = -1
        rmax = 0.0
        if q > neq:
            r = alpha[neq:q]
            if act.n_gen:
                r = r / np.sqrt(np.diagonal(act.M)[neq:q])
            kk = int(r.argmax())
            rmax = float(r[kk])
            k = neq + kk
        if pgn <= gtol and rmax <= gtol:
            status = "kkt"
            message = "Kuhn-Tucker point: projected gradient and multipliers within gtol"
            break
        if it >= max_it:
            status = "max_iterations"
            message = f"reached max_iterations = {max_it}"
            break
        # H_q g = H_q P_q g in exact arithmetic; using P_q g keeps the rounding of
        # H_q a_j ~ 0 times the (possibly large) alpha out of the direction.
        Hg = H @ pg
        hgn = math.sqrt(float(Hg @ Hg))

        # ---- Step 2: drop the constraint that most wants release (eq. 25).
        if rmax > gtol and (pgn <= gtol or hgn <= 0.5 * c * rmax):
            u, mkk = act.remove(k)
            # P_{q-1} a a^T P_{q-1} / a^T P_{q-1} a = u u^T / M_kk; scaled by c so that
            # the released direction gets the metric of the rest of H.
            H += np.multiply.outer(u * (c / mkk), u)
            # u is orthogonal to the remaining bound normals only to rounding (unless
            # only bounds were active): keep their rows/columns of H exactly zero.
            H[act.bound_active, :] = 0.0
            H[:, act.bound_active] = 0.0
            n_dropped += 1
            if n_ignored:
                ignore_b[:] = False
                ignore_g[:] = False
                n_ignored = 0
            continue

        # ---- Step 3: s = -H_q g, largest feasible step lambda, line search.
        s = -Hg
        if q:
            if act.n_gen:
                Aq = act.A[:, :q]
                # Keep s exactly in the null space of the active normals; H_q a = 0 only
                # holds to rounding and equalities must hold at every iterate.
                s -= Aq @ (act.M[:q, :q] @ (s @ Aq))
            # s_i = 0 exactly at active bounds: iterates stay on them and the ratio
            # test below can skip them by s_i != 0.
            s[act.bound_active] = 0.0
        gs = float(g @ s)
        sn = math.sqrt(float(s @ s))
        if not gs < -_DESCENT_COS * pgn * sn:
            # H_q lost positive definiteness on the null space: restart from c P_q.
            H = c * act.projector()
            s = -c * pg
            gs = -c * pgn * pgn
            sn = c * pgn
            n_resets += 1
        lam = math.inf
        block_kind = ""
        block_index = -1
        if has_bounds:
            # Bounds +-e_i: lambda_i = (u_i - x_i) / s_i or (l_i - x_i) / s_i. Active
            # bounds have s_i = 0 exactly. A bound approached at a rounding-level rate
            # is implied by the active constraints (degenerate vertex): it cannot block,
            # and clipping keeps x_i on it.
            t = np.where(s > 0.0, upper, lower)
            t -= x
            ratio.fill(math.inf)
            moving = np.abs(s) > 1e-13 * sn
            if n_ignored:
                moving &= ~ignore_b
            np.divide(t, s, out=ratio, where=moving)
            jb = int(ratio.argmin())
            if ratio[jb] < lam:
                lam = max(float(ratio[jb]), 0.0)
                block_kind = KIND_UPPER if s[jb] > 0.0 else KIND_LOWER
                block_index = jb
        if m:
            Gs = G @ s
            slack = gb - G @ x
            np.maximum(slack, 0.0, out=slack)
            moving = Gs > 1e-13 * sn
            moving &= ~act.ineq_active
            if n_ignored:
                moving &= ~ignore_g
            ratio_g.fill(math.inf)
            np.divide(slack, Gs, out=ratio_g, where=moving)
            jg = int(ratio_g.argmin())
            if ratio_g[jg] < lam:
                lam = float(ratio_g[jg])
                block_kind = KIND_INEQ
                block_index = jg
        gmax = min(1.0, lam)
        # A step to the blocking constraint at rounding level is taken without the
        # line-search test, which rounding would decide.
        force = (
            gmax == lam
            and block_index >= 0
            and gmax * sn < 1e-8
            and gmax * sn <= 1e-14 * (1.0 + float(np.abs(x).max()))
        )
        block_coord = -1
        block_value = 0.0
        if gmax == lam and block_kind in (KIND_LOWER, KIND_UPPER):
            block_coord = block_index
            block_value = float(
                upper[block_index] if block_kind == KIND_UPPER else lower[block_index]
            )
        if lam == 0.0:
            gamma, x_new, f_new, g_new, ev = 0.0, x, f, g, 0
            if block_coord >= 0:
                x_new = x.copy()
                x_new[block_coord] = block_value
        else:
            gamma, x_new, f_new, g_new, ev = line_search(
                fg,
                x,
                f,
                s,
                gs,
                gmax,
                prep,
                block_coord,
                block_value,
                force,
                d1,
                d2,
                max_ls,
            )
        n_eval += ev
        fresh = False
        if gamma is None or x_new is None or f_new is None or g_new is None:
            status = "no_descent"
            message = "line search found no step satisfying sufficient decrease"
            break
        sigma = x_new - x
        y = g_new - g
        x, f, g = x_new, f_new, g_new
        it += 1
        added = gamma == lam and block_index >= 0
        sy = float(sigma @ y)
        ss = float(sigma @ sigma)
        if first_update and auto_scale and sy > 0.0:
            # Shanno-Phua: H_q is still c P_q; choose c from the first measured
            # curvature, sigma^T y / y^T P_q y, whether or not the step hit a constraint.
            Hy = H @ y
            yHy = float(y @ Hy)
            if yHy > 0.0:
                rho = sy / yHy
                H *= rho
                c *= rho
                first_update = False

        if added:
            # ---- Step 4: add the blocking constraint and apply eq. 27 to H_q^i.
            coord = block_index if block_kind != KIND_INEQ else -1
            sign = 1.0 if block_kind == KIND_UPPER else -1.0
            if activate(block_kind, block_index, coord, sign if coord >= 0 else 0.0):
                n_added += 1
                if n_ignored:
                    ignore_b[:] = False
                    ignore_g[:] = False
                    n_ignored = 0
            else:
                # Degenerate vertex: the blocking normal is (numerically) a combination
                # of the active ones, so it is implied by them and s approaches it only
                # at a rounding-level rate. Ignore it until the active set changes; the
                # clipping to the bounds keeps every iterate feasible.
                if coord >= 0:
                    ignore_b[coord] = True
                else:
                    ignore_g[block_index] = True
                n_ignored += 1
                n_degenerate += 1
        else:
            # ---- Step 5: BFGS (eq. 28) or DFP (eq. 29) by Fletcher's rule.
            yy = float(y @ y)
            if sy > _CURVATURE * math.sqrt(ss * yy):
                Hy = H @ y
                yHy = float(y @ Hy)
                if yHy < 0.0:
                    # H_q is not positive definite on the null space any more.
                    c = sy / yy
                    H = c * act.projector()
                    n_resets += 1
                elif (sy >= yHy and update != "dfp") or update == "bfgs":
                    _bfgs_update(H, sigma, Hy, sy, yHy)
                    n_bfgs += 1
                else:
                    _dfp_update(H, sigma, Hy, sy, yHy)
                    n_dfp += 1
            else:
                n_skipped += 1
        _record(history, callback, x, f)
        if not added and math.sqrt(ss) <= xtol * (1.0 + math.sqrt(float(x @ x))):
            status = "no_descent"
            message = f"step below xtol = {xtol:g}"
            break

    if not fresh:
        # The loop ended after a step: multipliers of the final point and active set.
        alpha, pg = _first_order(act, g)
    return _result(
        prep,
        act,
        x,
        f,
        g,
        status,
        message,
        it,
        n_eval,
        alpha,
        pg,
        (n_bfgs, n_dfp, n_added, n_dropped, n_resets, n_skipped, n_degenerate),
        history,
    )


def _record(
    history: list[float] | None, callback: Callback | None, x: np.ndarray, f: float
) -> None:
    if history is not None:
        history.append(f)
    if callback is not None:
        callback(x.copy(), f)


def _first_order(act: ActiveSet, g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Step 1 quantities: alpha (q,) and the projected gradient P_q g (n,)."""
    q = act.q
    if q == 0:
        return np.zeros(0), g.copy()
    Aq = act.A[:, :q]
    alpha = act.M[:q, :q] @ (g @ Aq)
    pg = g - Aq @ alpha
    pg[act.bound_active] = 0.0
    return alpha, pg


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
    options: BFGSOptions,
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
