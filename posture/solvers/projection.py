"""Variable-metric gradient projection for linearly constrained smooth minimisation.

This is the solver of Zhao and Badler (1989), section 4.1: Davidon's variable metric
method with the BFGS inverse-Hessian update (eq. 28), switched to DFP (eq. 29) by
Fletcher's rule, combined with Rosen's gradient projection the way Goldfarb (1969)
combined DFP with it. It solves

    min f(x)  s.t.  lower <= x <= upper,  A_eq x = b_eq,  A_ineq x <= b_ineq

(problem (3) of the paper, with the joint limits as the unit-vector constraints
-x_i <= -l_i and x_i <= u_i). Every iterate is feasible.

The paper's steps map onto :func:`minimize_projection` as follows:

* Step 0: active constraints at x0 are stacked in A_q (equalities first) and H_q^0 is
  built from H_0 = c I by applying eq. 27 once per active constraint.
* Step 1: alpha = (A_q^T A_q)^-1 A_q^T g. The paper writes constraints as a^T x <= b with
  a the outward normal, so at a Kuhn-Tucker point g = -A_q mu with mu >= 0 on the
  inequalities, i.e. ``alpha = -mu``: a *positive* alpha_j says that moving off
  constraint j into the feasible side decreases f, so constraint j wants to be released.
  The reported multipliers are ``mu = -alpha`` (>= 0 for inequalities at a KKT point).
* Step 2: the constraint with the largest alpha_j a_jj^{-1/2} (the norm of the projected
  gradient gained by releasing it) is dropped when ||H_q g|| <= 1/2 c alpha_j a_jj^{-1/2};
  H is updated by eq. 25.
* Step 3: s = -H_q g, the largest feasible step lambda over the inactive inequalities,
  and Powell's inexact line search (eq. 26) with cubic Hermite interpolation on f and
  the directional derivative at both ends of the bracket, 0 < gamma <= min(1, lambda).
* Step 4: if gamma = lambda the blocking constraint is added and H updated by eq. 27.
* Step 5: otherwise the BFGS (eq. 28) or DFP (eq. 29) update on the projected H_q, chosen
  by Fletcher's rule sigma^T y >= y^T H_q y -> BFGS.

(A_q^T A_q)^-1 is maintained by bordering (add) and Schur-complement downdating (drop),
so an iteration costs O(n^2) as the paper says. When only bounds are active, A_q^T A_q is
the identity and the projections reduce to zeroing coordinates, which the code exploits.

Deviations from the text and safeguards, each commented where it occurs:

* The Kuhn-Tucker test of Step 1 uses the projected gradient, ||P_q g|| <= gtol and
  alpha_j a_jj^{-1/2} <= gtol, rather than H_q g = 0: it does not depend on the metric.
  A constraint is also dropped when ||P_q g|| <= gtol while some alpha_j is positive.
* H_0 = c I. Unless ``H0_scale`` is given, c = 1 is replaced at the first step with
  positive curvature by c = sigma^T y / y^T H_q y (Shanno and Phua). c multiplies the
  rank-one term of eq. 25 and the right side of the drop test, which makes the method
  invariant to the scale of H_0; the paper's formulas are the case c = 1.
* The line search accepts gamma = min(1, lambda) when sufficient decrease holds there,
  even if the curvature condition does not (gamma may not exceed the cap). When the f
  differences are at rounding level it uses Hager and Zhang's approximate conditions,
  so f may rise by up to ~1e-14 |f| at such a step.
* s is re-projected onto the null space of the active normals every iteration (O(nq))
  and set exactly to zero at active bounds, so equalities hold to rounding and bounds
  exactly; trial points are clipped to the box.
* H is reset to c P_q when s is not a descent direction or y^T H_q y < 0
  (``n_resets``); updates are skipped when sigma^T y <= 0 (``n_skipped``).
* A blocking constraint whose normal depends on the active ones (degenerate vertex)
  is not added but ignored until the active set changes (``n_degenerate``).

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
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from posture.exceptions import InvalidInput, SolverError
from posture.jit import jit as _jit
from posture.solvers.native import _cholesky, _cholesky_apply

__all__ = [
    "solve_qp",
    "Callback",
    "FunAndGrad",
    "LinearConstraints",
    "ProjectionOptions",
    "ProjectionResult",
    "Status",
    "minimize_projection",
]

#: Why the solver stopped.
Status = Literal["kkt", "max_iterations", "no_descent"]
#: ``x -> (f(x), grad f(x))``; x is (n,), the gradient (n,).
FunAndGrad = Callable[[np.ndarray], tuple[float, np.ndarray]]
#: Called after every iteration with a copy of the new iterate (n,) and its f.
Callback = Callable[[np.ndarray, float], None]

_EPS = float(np.finfo(float).eps)
# ||P_q a||^2 below this means a is (numerically) a combination of the active normals;
# adding it would make A_q^T A_q singular (sin of the angle ~ 1e-5).
_DEPENDENT = 1e-10
# cos of the angle between s and -g below which s is not trusted as a descent direction.
_DESCENT_COS = 1e-10
# sigma^T y below this times ||sigma|| ||y|| carries no usable curvature.
_CURVATURE = 1e-12
# (A_q^T A_q)^-1 is recomputed from scratch after this many bordering/downdating steps
# to shed accumulated rounding; it never happens per iteration.
_REFRESH_EVERY = 64
# Relative size of an f change that is indistinguishable from rounding; below it the
# line search trusts the slope (Hager and Zhang's approximate Wolfe conditions).
_F_ROUNDING = 100.0 * _EPS

_KIND_EQ = "eq"
_KIND_INEQ = "ineq"
_KIND_LOWER = "lower"
_KIND_UPPER = "upper"
_KIND_FIXED = "fixed"


# --------------------------------------------------------------------------------------
# Constraints
# --------------------------------------------------------------------------------------


def _as_vector(value: Any, name: str) -> np.ndarray:
    arr = np.array(value, dtype=float)
    if arr.ndim != 1:
        raise InvalidInput(f"{name} must be a 1-D array, got shape {arr.shape}")
    if np.isnan(arr).any():
        raise InvalidInput(f"{name} contains NaN at index {int(np.isnan(arr).argmax())}")
    arr.flags.writeable = False
    return arr


def _as_system(
    A: Any, b: Any, name_A: str, name_b: str
) -> tuple[np.ndarray | None, np.ndarray | None]:
    if A is None and b is None:
        return None, None
    if A is None or b is None:
        missing = name_A if A is None else name_b
        raise InvalidInput(f"{missing} is missing: give both {name_A} and {name_b}")
    A = np.array(A, dtype=float)
    if A.ndim == 1:
        A = A[None, :]
    if A.ndim != 2:
        raise InvalidInput(f"{name_A} must be a 2-D array (k, n), got shape {A.shape}")
    b = np.array(b, dtype=float).reshape(-1)
    if b.shape[0] != A.shape[0]:
        raise InvalidInput(f"{name_b} has {b.shape[0]} entries but {name_A} has {A.shape[0]} rows")
    if not np.isfinite(A).all():
        raise InvalidInput(f"{name_A} contains non-finite entries")
    if not np.isfinite(b).all():
        raise InvalidInput(f"{name_b} contains non-finite entries")
    A.flags.writeable = False
    b.flags.writeable = False
    return A, b


@dataclass
class _Prepared:
    """Constraints of one dimension n, normalised the way the algorithm wants them.

    General rows are scaled to unit normals (the paper assumes ||a_i|| = 1); ``*_norm``
    keeps the user's row norms to report multipliers in the user's scaling.
    """

    n: int
    lower: np.ndarray  # (n,), -inf where unbounded
    upper: np.ndarray  # (n,), +inf where unbounded
    has_bounds: bool
    fixed: np.ndarray  # (n,) bool, lower == upper
    E: np.ndarray  # (l, n) unit rows
    eb: np.ndarray  # (l,)
    e_norm: np.ndarray  # (l,)
    e_rows: np.ndarray  # (l,) user row index
    G: np.ndarray  # (m, n) unit rows
    gb: np.ndarray  # (m,)
    g_norm: np.ndarray  # (m,)
    g_rows: np.ndarray  # (m,) user row index

    @property
    def has_general(self) -> bool:
        return self.E.shape[0] > 0 or self.G.shape[0] > 0

    def violation(self, x: np.ndarray) -> float:
        """Largest constraint violation at x, in units of distance (unit normals)."""
        v = 0.0
        if self.has_bounds:
            v = max(v, float(np.max(self.lower - x)), float(np.max(x - self.upper)))
        if self.E.shape[0]:
            v = max(v, float(np.max(np.abs(self.E @ x - self.eb))))
        if self.G.shape[0]:
            v = max(v, float(np.max(self.G @ x - self.gb)))
        return v


def _unit_rows(
    A: np.ndarray | None, b: np.ndarray | None, n: int, name: str, equality: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    if A is None or b is None:
        z = np.zeros(0)
        return np.zeros((0, n)), z, z, np.zeros(0, dtype=np.intp)
    if A.shape[1] != n:
        raise InvalidInput(f"{name} has {A.shape[1]} columns but x has {n} entries")
    norms = np.sqrt(np.einsum("ij,ij->i", A, A))
    zero = norms <= 1e-300
    for i in np.flatnonzero(zero):
        # A zero row is 0 = b or 0 <= b: either always true or never.
        bad = (abs(b[i]) > 0.0) if equality else (b[i] < 0.0)
        if bad:
            rel = "=" if equality else "<="
            raise InvalidInput(
                f"row {i} of {name} is zero, so the constraint 0 {rel} {b[i]:g} "
                "cannot hold: the constraints are infeasible"
            )
    keep = np.flatnonzero(~zero)
    return (
        A[keep] / norms[keep, None],
        b[keep] / norms[keep],
        norms[keep],
        keep.astype(np.intp),
    )


@dataclass(frozen=True, eq=False)
class LinearConstraints:
    """Linear constraints lower <= x <= upper, A_eq x = b_eq, A_ineq x <= b_ineq.

    Every part is optional. Bounds may be infinite; lower == upper fixes a variable (it
    is then handled as an equality). General rows need not be normalised: the solver
    scales them to unit normals, as the paper assumes, and reports multipliers in the
    scaling given here.

    Attributes:
        lower: Lower bounds (n,), may contain -inf.
        upper: Upper bounds (n,), may contain +inf.
        A_eq: Equality rows (l, n).
        b_eq: Equality right-hand sides (l,).
        A_ineq: Inequality rows (m, n).
        b_ineq: Inequality right-hand sides (m,).
    """

    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    A_eq: np.ndarray | None = None
    b_eq: np.ndarray | None = None
    A_ineq: np.ndarray | None = None
    b_ineq: np.ndarray | None = None
    _cache: dict[int, _Prepared] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        sizes: dict[str, int] = {}
        for name in ("lower", "upper"):
            value = getattr(self, name)
            if value is not None:
                arr = _as_vector(value, name)
                object.__setattr__(self, name, arr)
                sizes[name] = arr.shape[0]
        if self.lower is not None and np.isposinf(self.lower).any():
            i = int(np.isposinf(self.lower).argmax())
            raise InvalidInput(f"lower[{i}] is +inf: no x satisfies it")
        if self.upper is not None and np.isneginf(self.upper).any():
            i = int(np.isneginf(self.upper).argmax())
            raise InvalidInput(f"upper[{i}] is -inf: no x satisfies it")
        A_eq, b_eq = _as_system(self.A_eq, self.b_eq, "A_eq", "b_eq")
        A_in, b_in = _as_system(self.A_ineq, self.b_ineq, "A_ineq", "b_ineq")
        object.__setattr__(self, "A_eq", A_eq)
        object.__setattr__(self, "b_eq", b_eq)
        object.__setattr__(self, "A_ineq", A_in)
        object.__setattr__(self, "b_ineq", b_in)
        if A_eq is not None:
            sizes["A_eq columns"] = A_eq.shape[1]
        if A_in is not None:
            sizes["A_ineq columns"] = A_in.shape[1]
        if len(set(sizes.values())) > 1:
            shown = ", ".join(f"{k}: {v}" for k, v in sizes.items())
            raise InvalidInput(f"constraint dimensions disagree ({shown})")
        if self.lower is not None and self.upper is not None:
            bad = self.lower > self.upper
            if bad.any():
                i = int(bad.argmax())
                raise InvalidInput(
                    f"lower[{i}] = {self.lower[i]:g} exceeds upper[{i}] = {self.upper[i]:g}"
                )

    @property
    def n(self) -> int | None:
        """Number of variables the constraints fix, or None if none of them does."""
        for arr in (self.lower, self.upper):
            if arr is not None:
                return int(arr.shape[0])
        for arr in (self.A_eq, self.A_ineq):
            if arr is not None:
                return int(arr.shape[1])
        return None

    def is_feasible(self, x: np.ndarray, tol: float = 1e-9) -> bool:
        """Whether x satisfies every constraint to within tol.

        Violations of general rows are measured as distances, i.e. after scaling each
        row to a unit normal, the way the solver sees them.

        Args:
            x: Point to test (n,).
            tol: Allowed violation, >= 0.

        Returns:
            True if no constraint is violated by more than tol.
        """
        x = np.asarray(x, dtype=float)
        if x.ndim != 1:
            raise InvalidInput(f"x must be a 1-D array, got shape {x.shape}")
        prep = self._prepared(x.shape[0])
        return bool(prep.violation(x) <= tol)

    def _prepared(self, n: int) -> _Prepared:
        prep = self._cache.get(n)
        if prep is not None:
            return prep
        size = self.n
        if size is not None and size != n:
            raise InvalidInput(f"x has {n} entries but the constraints are for {size}")
        lower = np.full(n, -np.inf) if self.lower is None else self.lower.copy()
        upper = np.full(n, np.inf) if self.upper is None else self.upper.copy()
        E, eb, e_norm, e_rows = _unit_rows(self.A_eq, self.b_eq, n, "A_eq", True)
        G, gb, g_norm, g_rows = _unit_rows(self.A_ineq, self.b_ineq, n, "A_ineq", False)
        prep = _Prepared(
            n=n,
            lower=lower,
            upper=upper,
            has_bounds=bool(np.isfinite(lower).any() or np.isfinite(upper).any()),
            fixed=lower == upper,
            E=E,
            eb=eb,
            e_norm=e_norm,
            e_rows=e_rows,
            G=G,
            gb=gb,
            g_norm=g_norm,
            g_rows=g_rows,
        )
        for arr in (lower, upper, prep.fixed, E, eb, e_norm, e_rows, G, gb, g_norm, g_rows):
            arr.flags.writeable = False
        self._cache[n] = prep
        return prep


_NO_CONSTRAINTS = LinearConstraints()


# --------------------------------------------------------------------------------------
# Options and result
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ProjectionOptions:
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


_DEFAULT_OPTIONS = ProjectionOptions()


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
        valid = (_KIND_EQ, _KIND_INEQ, _KIND_LOWER, _KIND_UPPER, _KIND_FIXED)
        if kind not in valid:
            raise InvalidInput(f"unknown constraint kind '{kind}'; valid: {valid}")
        for j, (k, i) in enumerate(self.active):
            if k == kind and i == index:
                return float(self.multipliers[j])
        return 0.0


# --------------------------------------------------------------------------------------
# Active set with the recursive (A_q^T A_q)^-1
# --------------------------------------------------------------------------------------


class _ActiveSet:
    """A_q (unit columns, equalities first) and M = (A_q^T A_q)^-1, preallocated."""

    def __init__(self, n: int, m: int):
        self.n = n
        self.A = np.zeros((n, n))  # columns 0..q-1 are a_{i_1} .. a_{i_q}
        self.M = np.zeros((n, n))  # leading q x q block is (A_q^T A_q)^-1
        self.coord = np.zeros(n, dtype=np.intp)  # variable of a bound column
        self.sign = np.zeros(n)  # +-1 of a bound column, 0 for a general one
        self.kind: list[str] = []
        self.index: list[int] = []  # internal row (eq/ineq) or variable (bounds)
        self.q = 0
        self.neq = 0  # leading columns that may never be dropped
        self.n_gen = 0  # general (non-bound) columns
        self.bound_active = np.zeros(n, dtype=bool)
        self.ineq_active = np.zeros(m, dtype=bool)
        self.changes = 0

    def add(self, a: np.ndarray, kind: str, index: int, coord: int, sign: float) -> bool:
        """Border M with column a (unit); False if a depends on the active columns.

        With v = A_q^T a, w = M v and d = 1 - v^T w = ||P_q a||^2 (the Schur complement),
        (A_{q+1}^T A_{q+1})^-1 = [[M + w w^T / d, -w / d], [-w^T / d, 1 / d]].
        """
        q = self.q
        if q == self.n:
            return False
        A, M = self.A, self.M
        fast = coord >= 0 and self.n_gen == 0
        if q and not fast:
            # A bound normal picks one row of A_q: O(q) instead of O(nq).
            v = sign * A[coord, :q] if coord >= 0 else a @ A[:, :q]
            w = M[:q, :q] @ v
            d = 1.0 - float(v @ w)
            # d is computed with an absolute error ~ eps ||M||: an ill-conditioned
            # active set needs a larger margin to call a independent.
            tol = max(_DEPENDENT, 1e-13 * q * float(np.diagonal(M)[:q].max()))
        else:
            # Distinct +-e_i are orthonormal: v = 0, M stays the identity.
            d, tol = 1.0, _DEPENDENT
        if d <= tol:
            return False
        if q and not fast:
            w_d = w / d
            M[:q, :q] += np.multiply.outer(w_d, w)
            M[:q, q] = -w_d
            M[q, :q] = -w_d
        M[q, q] = 1.0 / d
        A[:, q] = a
        self.coord[q] = coord
        self.sign[q] = sign
        self.kind.append(kind)
        self.index.append(index)
        if kind in (_KIND_EQ, _KIND_FIXED):
            # Equalities are only added at Step 0, before any inequality.
            self.neq += 1
        if coord >= 0:
            self.bound_active[coord] = True
        else:
            self.n_gen += 1
            if kind == _KIND_INEQ:
                self.ineq_active[index] = True
        self.q = q + 1
        self._count_change()
        return True

    def remove(self, k: int) -> tuple[np.ndarray, float]:
        """Drop column k; return u = A_q M e_k and M_kk (before the drop).

        u / M_kk = P_{q-1} a_k and a_k^T P_{q-1} a_k = 1 / M_kk, so the eq. 25 term is
        u u^T / M_kk. The new inverse is the Schur complement
        M_rest - M_{rest,k} M_{k,rest} / M_kk.
        """
        q = self.q
        A, M = self.A, self.M
        mk = M[:q, k].copy()
        mkk = float(mk[k])
        u = A[:, :q] @ mk
        M[:q, :q] -= np.multiply.outer(mk / mkk, mk)
        # Shift the trailing rows/columns over the removed one (numpy copes with overlap).
        M[k : q - 1, :q] = M[k + 1 : q, :q]
        M[:q, k : q - 1] = M[:q, k + 1 : q]
        M[q - 1, :q] = 0.0
        M[:q, q - 1] = 0.0
        A[:, k : q - 1] = A[:, k + 1 : q]
        coord = int(self.coord[k])
        self.coord[k : q - 1] = self.coord[k + 1 : q]
        self.sign[k : q - 1] = self.sign[k + 1 : q]
        kind = self.kind.pop(k)
        index = self.index.pop(k)
        if kind in (_KIND_EQ, _KIND_FIXED):
            self.neq -= 1
        if coord >= 0 and kind != _KIND_EQ and kind != _KIND_INEQ:
            self.bound_active[coord] = False
        else:
            self.n_gen -= 1
            if kind == _KIND_INEQ:
                self.ineq_active[index] = False
            if self.n_gen == 0:
                # Only distinct +-e_i remain: A_q^T A_q = I exactly; drop the rounding.
                M[: q - 1, : q - 1] = np.eye(q - 1)
        self.q = q - 1
        self._count_change()
        return u, mkk

    def _count_change(self) -> None:
        self.changes += 1
        if self.changes % _REFRESH_EVERY == 0 and self.q:
            q = self.q
            Aq = self.A[:, :q]
            if self.n_gen == 0:
                self.M[:q, :q] = np.eye(q)
            else:
                self.M[:q, :q] = np.linalg.inv(Aq.T @ Aq)

    def projector(self) -> np.ndarray:
        """P_q = I - A_q (A_q^T A_q)^-1 A_q^T (n, n); O(n^2 q), used only for resets."""
        P = np.eye(self.n)
        q = self.q
        if q:
            Aq = self.A[:, :q]
            P -= Aq @ self.M[:q, :q] @ Aq.T
            P[self.bound_active, :] = 0.0
            P[:, self.bound_active] = 0.0
        return P


# --------------------------------------------------------------------------------------
# Feasible start
# --------------------------------------------------------------------------------------


def _snap(x: np.ndarray, prep: _Prepared, tol: float) -> np.ndarray:
    """Move x onto the constraints it violates or nearly touches (within tol).

    Bounds within tol are set exactly; the equalities and nearly active inequalities
    are then met by the least-norm correction of the free coordinates. Repeated a few
    times because clipping to the bounds can disturb the rows again.
    """
    lower, upper = prep.lower, prep.upper
    x = np.minimum(np.maximum(x, lower), upper)
    for _ in range(4):
        at_lower = x - lower <= tol
        at_upper = upper - x <= tol
        x[at_lower] = lower[at_lower]
        x[at_upper] = upper[at_upper]
        rows = [prep.E]
        rhs = [prep.eb]
        if prep.G.shape[0]:
            near = prep.G @ x - prep.gb >= -tol
            rows.append(prep.G[near])
            rhs.append(prep.gb[near])
        C = np.vstack(rows)
        r = np.concatenate(rhs) - C @ x
        if C.shape[0] == 0 or np.max(np.abs(r)) <= 1e-15 * (1.0 + np.max(np.abs(x))):
            break
        free = ~(at_lower | at_upper)
        if not free.any():
            break
        dx = np.linalg.lstsq(C[:, free], r, rcond=None)[0]
        x[free] += dx
        x = np.minimum(np.maximum(x, lower), upper)
    return x


def _feasible_point(prep: _Prepared) -> np.ndarray:
    """A point satisfying all constraints, from a linear program (HiGHS)."""
    from scipy.optimize import linprog

    n = prep.n
    bounds = np.column_stack([prep.lower, prep.upper])
    res = linprog(
        np.zeros(n),
        A_ub=prep.G if prep.G.shape[0] else None,
        b_ub=prep.gb if prep.G.shape[0] else None,
        A_eq=prep.E if prep.E.shape[0] else None,
        b_eq=prep.eb if prep.E.shape[0] else None,
        bounds=bounds,
        method="highs",
    )
    if res.status == 2:
        raise InvalidInput(
            "the constraints are infeasible: no x satisfies lower <= x <= upper, "
            f"A_eq x = b_eq and A_ineq x <= b_ineq ({res.message})"
        )
    if res.status != 0 or res.x is None:
        raise SolverError(f"could not find a feasible point: {res.message}")
    return np.asarray(res.x, dtype=float)


def _feasible_start(x0: np.ndarray, prep: _Prepared, options: ProjectionOptions) -> np.ndarray:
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
        return _snap(x, prep, tol)
    xf = _snap(_feasible_point(prep), prep, 1e-7 * (1.0 + float(np.max(np.abs(x0)))))
    if prep.violation(xf) > tol:
        raise SolverError(
            f"the feasible point from linear programming violates the constraints by "
            f"{prep.violation(xf):.3g} > feasibility_tol = {tol:g} after correction"
        )

    def distance(z: np.ndarray) -> tuple[float, np.ndarray]:
        d = z - x0
        return 0.5 * float(d @ d), d

    inner = ProjectionOptions(
        max_iterations=20 * prep.n + 50, gtol=1e-12 * (1.0 + float(np.linalg.norm(x0)))
    )
    return _solve(distance, xf, prep, inner, None).x


# --------------------------------------------------------------------------------------
# Line search (eq. 26)
# --------------------------------------------------------------------------------------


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


def _line_search(
    fg: FunAndGrad,
    x: np.ndarray,
    f0: float,
    s: np.ndarray,
    d0: float,
    gmax: float,
    prep: _Prepared,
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
    prep: _Prepared,
    opt: ProjectionOptions,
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
    act = _ActiveSet(n, m)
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
        elif kind == _KIND_EQ:
            a = prep.E[index]
        else:
            a = G[index]
        if not act.add(a, kind, index, coord, sign):
            return False
        if not add_to_H(a, coord):
            H = c * act.projector()
        return True

    for i in np.flatnonzero(prep.fixed):
        activate(_KIND_FIXED, int(i), int(i), 1.0)
    for r in range(prep.E.shape[0]):
        activate(_KIND_EQ, r, -1, 0.0)
    if has_bounds:
        free = ~prep.fixed
        for i in np.flatnonzero(free & (x <= lower)):
            activate(_KIND_LOWER, int(i), int(i), -1.0)
        for i in np.flatnonzero(free & (x >= upper)):
            activate(_KIND_UPPER, int(i), int(i), 1.0)
    if m:
        for r in np.flatnonzero(gb - G @ x <= ftol_feas):
            activate(_KIND_INEQ, int(r), -1, 0.0)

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
                block_kind = _KIND_UPPER if s[jb] > 0.0 else _KIND_LOWER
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
                block_kind = _KIND_INEQ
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
        if gmax == lam and block_kind in (_KIND_LOWER, _KIND_UPPER):
            block_coord = block_index
            block_value = float(
                upper[block_index] if block_kind == _KIND_UPPER else lower[block_index]
            )
        if lam == 0.0:
            gamma, x_new, f_new, g_new, ev = 0.0, x, f, g, 0
            if block_coord >= 0:
                x_new = x.copy()
                x_new[block_coord] = block_value
        else:
            gamma, x_new, f_new, g_new, ev = _line_search(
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
            coord = block_index if block_kind != _KIND_INEQ else -1
            sign = 1.0 if block_kind == _KIND_UPPER else -1.0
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


def _first_order(act: _ActiveSet, g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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
    prep: _Prepared,
    act: _ActiveSet,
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
        if kind == _KIND_EQ:
            labels.append((kind, int(prep.e_rows[index])))
            mult[j] /= prep.e_norm[index]
        elif kind == _KIND_INEQ:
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
    options: ProjectionOptions = _DEFAULT_OPTIONS,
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
    if not isinstance(options, ProjectionOptions):
        raise InvalidInput(f"options must be a ProjectionOptions, got {type(options).__name__}")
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


# --------------------------------------------------------------------------------------
# A strictly convex quadratic over linear inequalities (the Newton-metric step)
# --------------------------------------------------------------------------------------
#
# The method of multipliers with a Newton metric (posture.solvers.augmented_lagrangian)
# takes each step from a quadratic model whose linearised constraints make it a small
# dense QP (tens of variables and rows, a handful active). Goldfarb and Idnani's dual
# active-set method solves it from the unconstrained minimiser by adding violated
# constraints one at a time, each with the same projections as Step 4 of the projection
# method (H_A = H - H N (N^T H N)^-1 N^T H); with few active rows that is a few
# microseconds compiled.
#
# D. Goldfarb and A. Idnani, "A numerically stable dual method for solving strictly convex
# quadratic programs", Math. Programming 27, 1983.


@_jit
def _solve_spd(a, b, out):  # noqa: ANN001, ANN202
    """Out = a^-1 b for a symmetric positive definite a (Cholesky); False if it is not."""
    low = np.zeros(a.shape)
    if not _cholesky(a, low):
        return False
    _cholesky_apply(low, b, out)
    return True


@_jit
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
