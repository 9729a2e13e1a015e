r"""Multi-objective tools for posture studies (Mi et al. 2004).

Normalisation, weighted sum, lexicographic ordering and Pareto fronts: Mi et al. write
that "the problem is formulated as a multi-objective optimization". The objectives of a
task are its cost terms (unweighted: the task's ``weight`` of a term is ignored here, the
tools choose the weights) named as in :attr:`posture.result.Result.terms`
(``"discomfort"``, ``"torque"``, ...), plus ``"goals"`` (the weighted soft-goal
potentials) and ``"distance"`` (the squared hard-goal residuals; choosing it turns the
hard goals into an objective instead of constraints, as Mi et al.'s MOO does). Every
scalarisation is one IPOPT problem over the active joints, built once per task structure
and objective set (:class:`posture.solvers.ipopt.TaskNLP`) and warm-started along a
sweep:

* :func:`payoff_table`: each objective minimised alone; its diagonal is the utopia point
  z^U and the worst value of each objective in the table the (estimated) nadir z^N, so
  that the normalised objective (f - z^U) / (z^N - z^U) is in about [0, 1];
* :func:`weighted_sum`: min sum_i w_i (f_i - z_i^U) / (z_i^N - z_i^U);
* :func:`lexicographic`: min f_1, then min f_2 s.t. f_1 <= f_1* + slack, and so on;
* :func:`pareto_front`: a sweep of weighted sums over the simplex (two or three
  objectives), or an epsilon-constraint sweep (min f_1 s.t. f_2 <= epsilon, which also
  finds non-convex parts of the front), returned as a :class:`ParetoFront` that plots
  itself with matplotlib.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from posture.exceptions import InvalidInput, SolverError
from posture.result import Result
from posture.solvers.ipopt.monitor import hard_reached
from posture.solvers.ipopt.nlp import TaskNLP, task_nlp
from posture.solvers.ipopt.options import IpoptOptions, nlpsol_options
from posture.solvers.ipopt.strategies import ipopt_result
from posture.task import Task

__all__ = [
    "ParetoFront",
    "PayoffTable",
    "lexicographic",
    "objective_names",
    "pareto_front",
    "payoff_table",
    "weighted_sum",
]

#: Objectives that are not cost terms.
SPECIAL = ("goals", "distance")


def objective_names(task: Task) -> tuple[str, ...]:
    """Names of the objectives of a task.

    Its cost terms (named as in ``Result.terms``), then ``"goals"`` if it has soft goals and
    ``"distance"`` if it has hard goals.
    """
    names: list[str] = []
    for term in task.bound_costs:
        # The naming of Task.evaluate, so that names match Result.terms.
        names.append(term.kind if term.kind not in names else f"{term.kind}_{len(names)}")
    if task.soft_goals:
        names.append("goals")
    if task.hard_goals:
        names.append("distance")
    return tuple(names)


class _Scalarised:
    """min sum_i w_i (f_i - u_i) / s_i s.t. f_i <= bound_i, hard goals, linear constraints."""

    def __init__(self, task: Task, names: Sequence[str], settings: IpoptOptions):
        nlp = task_nlp(task)
        ca = nlp._ca
        valid = objective_names(task)
        for name in names:
            if name not in valid:
                raise InvalidInput(
                    f"objectives: '{name}' is not an objective of this task; valid: "
                    + ", ".join(valid)
                )
        if len(set(names)) != len(names) or not names:
            raise InvalidInput(f"objectives: expected distinct names, got {list(names)}")
        self.nlp = nlp
        self.task = task
        self.names = tuple(names)
        self.mode = "reach" if "distance" in names else "ball"
        if not nlp.has_hard:
            self.mode = None
        term_index = {n: i for i, n in enumerate(valid[: len(task.bound_costs)])}
        exprs = []
        for name in names:
            if name == "goals":
                exprs.append(nlp.soft)
            elif name == "distance":
                exprs.append(ca.dot(nlp.t, nlp.t))
            else:
                exprs.append(nlp.term_values[term_index[name]])
        k = len(names)
        self.values_expr = ca.vertcat(*exprs)
        w, u, s = ca.SX.sym("w", k), ca.SX.sym("u", k), ca.SX.sym("s", k)
        f = ca.dot(w, (self.values_expr - u) / s)
        if "goals" not in names:
            # Soft goals not studied as an objective keep their weighted potential.
            f += nlp.soft
        g, lbg, ubg = nlp.constraints(self.mode)
        self.lbg, self.ubg = np.concatenate([lbg, np.full(k, -np.inf)]), ubg
        options = nlpsol_options(settings)
        key = "mo_" + "_".join(self.names)
        self.solver = nlp.solver(
            key,
            f,
            ca.vertcat(g, self.values_expr),
            mode=self.mode,
            extra=ca.vertcat(w, u, s),
            options=options,
            compile=settings.compile,
        )
        x_all = ca.vertcat(nlp.x, nlp.slacks(self.mode))
        self._values = nlp.function("values", [x_all, nlp.p], [self.values_expr])
        self.lbx, self.ubx = nlp.bounds(self.mode)
        self._ubg_base = ubg

    def solve(
        self,
        x0: np.ndarray,
        p: np.ndarray,
        weights: np.ndarray,
        utopia: np.ndarray,
        scale: np.ndarray,
        bounds: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
        """Solve one scalarisation: x (n,), objective values (k,), IPOPT stats."""
        k = len(self.names)
        ub = np.full(k, np.inf) if bounds is None else np.asarray(bounds, dtype=float)
        start = self.nlp.start(x0, p, self.mode)
        extra = np.concatenate([weights, utopia, scale])
        # Hard obstacles: their clearance rows follow (TaskNLP.solver appends them).
        lbg, ubg = self.nlp.with_clearance(self.lbg, np.concatenate([self._ubg_base, ub]))
        # The NLP is this thread's (posture.solvers.ipopt.state): bind this task's obstacles.
        self.nlp.bind(self.task)
        out = self.solver(
            x0=start,
            p=np.concatenate([p, extra]),
            lbx=self.lbx,
            ubx=self.ubx,
            lbg=lbg,
            ubg=ubg,
        )
        stats = self.solver.stats()
        xs = np.array(out["x"], dtype=float).reshape(-1)
        lo, hi = self.nlp.bounds()
        n = self.nlp.active.size
        xs[:n] = np.clip(xs[:n], lo, hi)
        values = np.array(self._values(xs, p), dtype=float).reshape(-1)
        info = {
            "ipopt_status": str(stats.get("return_status")),
            "iterations": int(stats.get("iter_count", 0)),
            "success": bool(stats.get("success", False)),
        }
        return xs[:n], values, info


def _setup(
    task: Task, names: Sequence[str] | None, q0: Any, options: Mapping[str, Any]
) -> tuple[_Scalarised, np.ndarray, np.ndarray, np.ndarray]:
    settings = IpoptOptions.from_mapping(options)
    names = tuple(names) if names is not None else objective_names(task)
    problem = _Scalarised(task, names, settings)
    nlp = problem.nlp
    nlp.bind(task)  # hard obstacles of this task (a shared NLP may have served another)
    start = task.initial.copy()
    if q0 is not None:
        given = task.human.posture(q0, "q0")
        start[task.active] = given[task.active]
        if not task.human.within_limits(start, tol=1e-9):
            raise InvalidInput("q0: the start posture violates joint limits")
    p = nlp.parameters(task, start)
    lo, hi = nlp.bounds()
    return problem, p, np.clip(start[nlp.active], lo, hi), start


def _as_result(
    task: Task,
    nlp: TaskNLP,
    x: np.ndarray,
    q0: np.ndarray,
    t0: float,
    iterations: int,
    info: dict[str, Any],
) -> Result:
    ev = task.evaluate(nlp.full(x, q0))
    ok = hard_reached(ev)
    status = (
        "converged" if ok and info.get("success", True) else ("infeasible" if not ok else "failed")
    )
    return ipopt_result(task, ev, iterations, time.perf_counter() - t0, status, info)


# Normalisation ----------------------------------------------------------------------------


@dataclass(frozen=True)
class PayoffTable:
    """Each objective minimised alone: the utopia and nadir points of the objectives.

    Attributes:
        names: Objective names, (k,).
        table: ``table[i, j]`` = objective j at the minimiser of objective i, (k, k).
        postures: Minimiser of each objective, (k, nq).
        utopia: z^U, the best value of each objective (the diagonal), (k,).
        nadir: z^N, the worst value of each objective over the table, (k,) (the usual
            payoff-table estimate of the nadir point).
    """

    names: tuple[str, ...]
    table: np.ndarray
    postures: np.ndarray
    utopia: np.ndarray
    nadir: np.ndarray

    @property
    def scale(self) -> np.ndarray:
        """z^N - z^U, floored so that a constant objective does not divide by 0, (k,)."""
        span = self.nadir - self.utopia
        return np.where(span > 1e-12 * np.maximum(1.0, np.abs(self.utopia)), span, 1.0)

    def normalise(self, values: Any) -> np.ndarray:
        """(f - z^U) / (z^N - z^U), in about [0, 1] on the Pareto front, (..., k)."""
        return (np.asarray(values, dtype=float) - self.utopia) / self.scale


def payoff_table(
    task: Task,
    objectives: Sequence[str] | None = None,
    *,
    q0: Any = None,
    **options: Any,
) -> PayoffTable:
    """Minimise each objective alone and collect every objective at each minimiser.

    The other objectives get weight 1e-6, so that a minimiser is not weakly dominated.

    Args:
        task: The task (hard goals are constraints unless ``"distance"`` is an objective).
        objectives: Names (default :func:`objective_names`).
        q0: Start posture (default the task's initial posture).
        **options: Options of :func:`posture.solvers.ipopt.solve_ipopt` (``tolerance``,
            ``max_iterations``, ``compile``, ...; ``strategy`` is not used).

    Returns:
        The :class:`PayoffTable`.
    """
    problem, p, x0, start = _setup(task, objectives, q0, options)
    k = len(problem.names)
    table, postures = np.zeros((k, k)), np.zeros((k, task.human.nq))
    zeros, ones = np.zeros(k), np.ones(k)
    for i in range(k):
        w = np.full(k, 1e-6)
        w[i] = 1.0
        x, values, _ = problem.solve(x0, p, w, zeros, ones)
        table[i], postures[i] = values, problem.nlp.full(x, start)
    return PayoffTable(
        names=problem.names,
        table=table,
        postures=postures,
        utopia=np.diag(table).copy(),
        nadir=table.max(axis=0),
    )


# Scalarisations ---------------------------------------------------------------------------


def _weights(names: tuple[str, ...], weights: Mapping[str, float] | Sequence[float]) -> np.ndarray:
    if isinstance(weights, Mapping):
        unknown = sorted(set(weights) - set(names))
        if unknown:
            raise InvalidInput(
                f"weights: '{unknown[0]}' is not one of the objectives {', '.join(names)}"
            )
        w = np.array([float(weights.get(n, 0.0)) for n in names])
    else:
        w = np.array([float(v) for v in weights])
        if w.shape != (len(names),):
            raise InvalidInput(f"weights: expected {len(names)} values (for {', '.join(names)})")
    if np.any(w < 0.0) or not np.all(np.isfinite(w)) or not np.any(w > 0.0):
        raise InvalidInput(f"weights: expected finite values >= 0, not all 0, got {w.tolist()}")
    return w


def weighted_sum(
    task: Task,
    weights: Mapping[str, float] | Sequence[float],
    *,
    objectives: Sequence[str] | None = None,
    normalisation: PayoffTable | None | str = "payoff",
    q0: Any = None,
    **options: Any,
) -> Result:
    """Minimise a weighted sum of (normalised) objectives, the hard goals as constraints.

    Args:
        task: The task.
        weights: By objective name (others 0), or one per objective in order.
        objectives: Names (default: the keys of ``weights`` if a mapping, else all).
        normalisation: A :class:`PayoffTable`, ``"payoff"`` (compute one first) or
            ``None`` (raw values).
        q0: Start posture.
        **options: IPOPT options as for :func:`payoff_table`.

    Returns:
        A :class:`~posture.result.Result`; ``info["objectives"]`` holds each objective.
    """
    t0 = time.perf_counter()
    if objectives is None and isinstance(weights, Mapping):
        objectives = [n for n in objective_names(task) if n in weights] or list(weights)
    problem, p, x0, start = _setup(task, objectives, q0, options)
    w = _weights(problem.names, weights)
    table = _normalisation(task, problem.names, normalisation, q0, options)
    utopia = table.utopia if table is not None else np.zeros(len(w))
    scale = table.scale if table is not None else np.ones(len(w))
    x, values, info = problem.solve(x0, p, w, utopia, scale)
    info.update(
        {"objectives": dict(zip(problem.names, values.tolist(), strict=True)), "weights": w}
    )
    return _as_result(task, problem.nlp, x, start, t0, info["iterations"], info)


def _normalisation(
    task: Task,
    names: tuple[str, ...],
    normalisation: PayoffTable | None | str,
    q0: Any,
    options: Mapping[str, Any],
) -> PayoffTable | None:
    if normalisation is None:
        return None
    if isinstance(normalisation, PayoffTable):
        if normalisation.names != names:
            raise InvalidInput(
                f"normalisation: the payoff table is for {list(normalisation.names)}, "
                f"not {list(names)}"
            )
        return normalisation
    if normalisation == "payoff":
        return payoff_table(task, names, q0=q0, **options)
    raise InvalidInput(
        f"normalisation: expected a PayoffTable, 'payoff' or None, got {normalisation!r}"
    )


def lexicographic(
    task: Task,
    order: Sequence[str],
    *,
    slack: float = 1e-3,
    q0: Any = None,
    **options: Any,
) -> Result:
    """Lexicographic ordering: min f_1; then min f_2 s.t. f_1 <= f_1* + slack |f_1*|; ...

    Args:
        task: The task.
        order: Objective names, most important first.
        slack: Relative degradation each earlier objective may take, >= 0 (an absolute
            1e-9 floor keeps a zero optimum feasible).
        q0: Start posture.
        **options: IPOPT options as for :func:`payoff_table`.

    Returns:
        A :class:`~posture.result.Result`; ``info["objectives"]`` holds each objective and
        ``info["stages"]`` the optimum of each stage.
    """
    t0 = time.perf_counter()
    if not (isinstance(slack, (int, float)) and slack >= 0.0):
        raise InvalidInput(f"slack: expected a number >= 0, got {slack!r}")
    problem, p, x, start = _setup(task, order, q0, options)
    k = len(problem.names)
    bounds = np.full(k, np.inf)
    zeros, ones = np.zeros(k), np.ones(k)
    iterations, stages = 0, []
    values = np.zeros(k)
    info: dict[str, Any] = {}
    for i in range(k):
        w = np.zeros(k)
        w[i] = 1.0
        x, values, info = problem.solve(x, p, w, zeros, ones, bounds)
        iterations += info["iterations"]
        stages.append(float(values[i]))
        bounds[i] = values[i] + slack * abs(values[i]) + 1e-9
    info.update(
        {
            "objectives": dict(zip(problem.names, values.tolist(), strict=True)),
            "stages": dict(zip(problem.names, stages, strict=True)),
        }
    )
    return _as_result(task, problem.nlp, x, start, t0, iterations, info)


# Pareto fronts ----------------------------------------------------------------------------


@dataclass(frozen=True)
class ParetoFront:
    """A sampled Pareto front of two or three objectives.

    Attributes:
        names: Objective names, (k,).
        weights: Scalarisation of each point: simplex weights (weighted sum) or the
            epsilon bounds (epsilon method), (m, k).
        values: Objective values, (m, k).
        postures: Postures, (m, nq).
        reached: Whether the hard goals held at each point, (m,).
        table: The payoff table used for normalisation.
        method: ``"weighted_sum"`` or ``"epsilon"``.
        iterations: IPOPT iterations of each point, (m,).
        time_s: Wall time of the sweep (payoff table included) [s].
    """

    names: tuple[str, ...]
    weights: np.ndarray
    values: np.ndarray
    postures: np.ndarray
    reached: np.ndarray
    table: PayoffTable
    method: str
    iterations: np.ndarray
    time_s: float
    info: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def normalised(self) -> np.ndarray:
        """Values normalised by the payoff table, (m, k)."""
        return self.table.normalise(self.values)

    def nondominated(self, rtol: float = 1e-6) -> np.ndarray:
        """Mask of the points no other reached point dominates, (m,).

        Args:
            rtol: Relative tolerance (of the objective's range) below which two values
                count as equal.
        """
        vals = self.normalised
        tol = rtol
        m = len(vals)
        keep = np.array(self.reached, dtype=bool)
        for i in range(m):
            if not keep[i]:
                continue
            for j in range(m):
                if j == i or not self.reached[j]:
                    continue
                if np.all(vals[j] <= vals[i] + tol) and np.any(vals[j] < vals[i] - tol):
                    keep[i] = False
                    break
        return keep

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping of the front."""
        return {
            "names": list(self.names),
            "method": self.method,
            "weights": self.weights.tolist(),
            "values": self.values.tolist(),
            "postures": self.postures.tolist(),
            "reached": [bool(r) for r in self.reached],
            "nondominated": [bool(r) for r in self.nondominated()],
            "utopia": self.table.utopia.tolist(),
            "nadir": self.table.nadir.tolist(),
            "iterations": [int(i) for i in self.iterations],
            "time_s": float(self.time_s),
        }

    def plot(self, ax: Any = None, *, normalised: bool = False, **style: Any) -> Any:
        """Plot the front with matplotlib: a line for two objectives, a 3-D scatter for three.

        Args:
            ax: Axes to draw on (a 3-D axes for three objectives); default: a new figure.
            normalised: Plot the normalised values instead of the raw ones.
            **style: Passed to ``plot`` / ``scatter``.

        Returns:
            The axes.
        """
        import matplotlib.pyplot as plt

        vals = self.normalised if normalised else self.values
        keep = self.nondominated()
        k = len(self.names)
        if k == 2:
            if ax is None:
                _, ax = plt.subplots(figsize=(5, 4))
            order = np.argsort(vals[:, 0])
            ax.plot(vals[order, 0], vals[order, 1], "-", color="0.7", zorder=1)
            ax.scatter(vals[keep, 0], vals[keep, 1], zorder=2, label="Pareto optimal", **style)
            if np.any(~keep):
                ax.scatter(
                    vals[~keep, 0], vals[~keep, 1], marker="x", color="0.5", label="dominated"
                )
            ax.set_xlabel(self.names[0])
            ax.set_ylabel(self.names[1])
        else:
            if ax is None:
                fig = plt.figure(figsize=(6, 5))
                ax = fig.add_subplot(projection="3d")
            ax.scatter(vals[keep, 0], vals[keep, 1], vals[keep, 2], **style)
            ax.set_xlabel(self.names[0])
            ax.set_ylabel(self.names[1])
            ax.set_zlabel(self.names[2])
        ax.set_title(f"Pareto front ({self.method.replace('_', ' ')})")
        return ax


def _simplex(k: int, points: int) -> np.ndarray:
    """Weights on the simplex: ``points`` per edge (a lattice for k = 3), (m, k)."""
    steps = points - 1
    grid = [
        np.array(c, dtype=float) / steps
        for c in itertools.product(range(points), repeat=k)
        if sum(c) == steps
    ]
    return np.array(sorted(grid, key=lambda w: tuple(-w)))


def pareto_front(
    task: Task,
    objectives: Sequence[str],
    *,
    points: int = 11,
    method: str = "weighted_sum",
    q0: Any = None,
    **options: Any,
) -> ParetoFront:
    """Sample the Pareto front between two or three objectives.

    ``weighted_sum`` sweeps normalised weights over the simplex (``points`` per edge;
    for three objectives a triangular lattice of points (points + 1) / 2 points), each
    solve warm-started from the previous one. ``epsilon`` minimises the first objective
    with the others bounded by ``points`` levels between their utopia and nadir values
    (for three objectives a ``points`` x ``points`` grid), which also samples non-convex
    parts of the front that no weighted sum reaches.

    Args:
        task: The task (hard goals are constraints unless ``"distance"`` is studied).
        objectives: Two or three objective names (:func:`objective_names`).
        points: Samples per objective axis, >= 2.
        method: ``"weighted_sum"`` or ``"epsilon"``.
        q0: Start posture.
        **options: IPOPT options as for :func:`payoff_table`.

    Returns:
        The :class:`ParetoFront`.
    """
    t0 = time.perf_counter()
    names = tuple(objectives)
    if len(names) not in (2, 3):
        raise InvalidInput(f"objectives: a Pareto front needs 2 or 3 objectives, got {len(names)}")
    if isinstance(points, bool) or not isinstance(points, int) or points < 2:
        raise InvalidInput(f"points: expected an integer >= 2, got {points!r}")
    if method not in ("weighted_sum", "epsilon"):
        raise InvalidInput(f"method: '{method}' is not one of weighted_sum, epsilon")
    table = payoff_table(task, names, q0=q0, **options)
    problem, p, x, start = _setup(task, names, q0, options)
    k = len(names)
    if method == "weighted_sum":
        scalarisations = _simplex(k, points)
    else:
        levels = [np.linspace(table.nadir[i], table.utopia[i], points) for i in range(1, k)]
        scalarisations = np.array(
            [[np.inf, *combo] for combo in itertools.product(*levels)], dtype=float
        )
    values, postures, reached, iterations = [], [], [], []
    zeros = np.zeros(k)
    x_first = x
    for row in scalarisations:
        if method == "weighted_sum":
            w = np.maximum(row, 1e-6)  # a zero weight would leave weakly dominated points
            args: tuple = (w, table.utopia, table.scale)
        else:
            w = np.zeros(k)
            w[0] = 1.0
            w[1:] = 1e-6
            bounds = row.copy()
            bounds[1:] += 1e-9 * np.maximum(1.0, np.abs(bounds[1:]))
            args = (w, zeros, np.ones(k), bounds)
        # Warm start from the previous point; if IPOPT fails from there, from the start.
        x_new, vals, info = problem.solve(x, p, *args)
        if not info["success"]:
            x_cold, vals_cold, info_cold = problem.solve(x_first, p, *args)
            info_cold["iterations"] += info["iterations"]
            if info_cold["success"]:
                x_new, vals, info = x_cold, vals_cold, info_cold
        x = x_new
        q = problem.nlp.full(x, start)
        values.append(vals)
        postures.append(q)
        reached.append(hard_reached(task.evaluate(q)) and info["success"])
        iterations.append(info["iterations"])
    if not values:  # pragma: no cover - the lattice always has points
        raise SolverError("internal error: empty Pareto sweep")
    return ParetoFront(
        names=names,
        weights=scalarisations,
        values=np.array(values),
        postures=np.array(postures),
        reached=np.array(reached, dtype=bool),
        table=table,
        method=method,
        iterations=np.array(iterations, dtype=int),
        time_s=time.perf_counter() - t0,
    )
