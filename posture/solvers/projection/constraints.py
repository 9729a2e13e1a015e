"""Linear constraints of the projection method and its active set (Zhao and Badler eq. 3).

The joint limits are the unit-vector constraints -x_i <= -l_i and x_i <= u_i; general rows
are scaled to unit normals, as the paper assumes. :class:`ActiveSet` keeps A_q and
(A_q^T A_q)^-1 by bordering (add) and Schur-complement downdating (drop), O(n^2) a change.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from posture.exceptions import InvalidInput, SolverError

# ||P_q a||^2 below this means a is (numerically) a combination of the active normals;
# adding it would make A_q^T A_q singular (sin of the angle ~ 1e-5).
_DEPENDENT = 1e-10
# (A_q^T A_q)^-1 is recomputed from scratch after this many bordering/downdating steps
# to shed accumulated rounding; it never happens per iteration.
_REFRESH_EVERY = 64

KIND_EQ = "eq"
KIND_INEQ = "ineq"
KIND_LOWER = "lower"
KIND_UPPER = "upper"
KIND_FIXED = "fixed"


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
class PreparedConstraints:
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
        """Whether there are general (non-bound) rows."""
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
    _cache: dict[int, PreparedConstraints] = field(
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

    def _prepared(self, n: int) -> PreparedConstraints:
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
        prep = PreparedConstraints(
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
# Active set with the recursive (A_q^T A_q)^-1
# --------------------------------------------------------------------------------------


class ActiveSet:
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
        if kind in (KIND_EQ, KIND_FIXED):
            # Equalities are only added at Step 0, before any inequality.
            self.neq += 1
        if coord >= 0:
            self.bound_active[coord] = True
        else:
            self.n_gen += 1
            if kind == KIND_INEQ:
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
        if kind in (KIND_EQ, KIND_FIXED):
            self.neq -= 1
        if coord >= 0 and kind != KIND_EQ and kind != KIND_INEQ:
            self.bound_active[coord] = False
        else:
            self.n_gen -= 1
            if kind == KIND_INEQ:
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


def snap(x: np.ndarray, prep: PreparedConstraints, tol: float) -> np.ndarray:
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


def feasible_point(prep: PreparedConstraints) -> np.ndarray:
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


__all__ = [
    "KIND_EQ",
    "KIND_FIXED",
    "KIND_INEQ",
    "KIND_LOWER",
    "KIND_UPPER",
    "ActiveSet",
    "LinearConstraints",
    "PreparedConstraints",
    "feasible_point",
    "snap",
]
