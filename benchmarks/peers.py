"""Peer solvers and run records shared by the benchmarks (not part of the package).

Every peer is set up once per task structure, outside any timer, as posture caches its
compiled task structures per human; only the per-target work is timed:

- :class:`PinkPeer`: pink differential IK (``pin-pink`` with ``daqp``) on a reduced Pinocchio
  model that holds exactly the task's active joints (the others locked at the task's
  start posture), one ``pink.Configuration`` re-used for every target, a FrameTask on the
  goal frame plus a PostureTask towards the discomfort's neutral, and a stall stop;
- :class:`ScipySlsqpPeer`: plain SciPy SLSQP with analytic Jacobians written directly on
  Pinocchio (no posture code): minimise discomfort subject to ||x(q) - p||^2 <= tol^2 and
  the joint limits;
- :class:`PostureRunner`: ``posture.solve`` with a method and options (IPOPT with and
  without its SQP predictor: :data:`IPOPT_RUNNERS`).

Every final posture is judged by posture's own :meth:`posture.task.Task.evaluate`
(objective, hard goals, limits), so that all objectives are on one scale.

Run records: :func:`record_run` writes one JSON file per benchmark invocation under
``benchmarks/runs/`` (machine, date, commit, arguments, every table's rows);
``benchmarks/tables.py`` turns the records of a commit into RESULTS.md tables.
"""

from __future__ import annotations

import datetime as dt
import json
import os
import platform
import subprocess
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from scipy import optimize

import posture
from posture import PositionGoal, Task
from posture.costs import DiscomfortCost

FRAME = "right_grip"
TOLERANCE = 1e-4  # [m]
RUNS = Path(__file__).with_name("runs")


# Suites ----------------------------------------------------------------------------------


def reach_task(human: posture.Human | None = None) -> Task:
    """The suites' task: right grip of ``full_body`` within 0.1 mm (hard), discomfort."""
    human = human or posture.load_human("full_body")
    return Task(
        human=human,
        goals=(PositionGoal(frame=FRAME, target=[0.4, -0.2, 0.2], hard=True, tolerance=TOLERANCE),),
        costs=(DiscomfortCost(),),
    )


def make_targets(human: posture.Human, count: int, seed: int = 0) -> np.ndarray:
    """The ``front`` suite: grip positions of random chain postures, kept if x > 0.15 m.

    The suite of the earlier RESULTS.md sections (in front of the body, away from the
    trunk), shape (count, 3) [m].
    """
    rng = np.random.default_rng(seed)
    chain = np.array(human.chain(FRAME))
    lo, hi = human.lower[chain], human.upper[chain]
    targets = []
    while len(targets) < count:
        q = human.neutral.copy()
        q[chain] = lo + rng.random(chain.size) * (hi - lo)
        p = human.frame_position(q, FRAME)
        if p[0] > 0.15:
            targets.append(p)
    return np.array(targets)


def random_targets(task: Task, count: int, seed: int) -> np.ndarray:
    """The ``random`` suite: the goal frame at uniformly random in-limits postures.

    Each posture draws every active joint of ``task`` uniformly within its limits (the
    other joints at the task's start); nothing is filtered, so every target is reachable
    by construction and none is chosen by the benchmark. Shape (count, 3) [m].
    """
    rng = np.random.default_rng(seed)
    human, active = task.human, task.active
    lo, hi = human.lower[active], human.upper[active]
    frame = task.goals[0].frame
    out = np.empty((count, 3))
    for i in range(count):
        q = task.initial.copy()
        q[active] = lo + rng.random(active.size) * (hi - lo)
        out[i] = human.frame_position(q, frame)
    return out


# Outcomes --------------------------------------------------------------------------------


@dataclass
class Outcome:
    """One solve, judged by posture's :meth:`Task.evaluate`.

    Attributes:
        time_s: Timed solve [s].
        q: Final posture, (nq,).
        reached: Hard goals within tolerance.
        limits: Joint limits held (1e-9).
        objective: Task objective at ``q`` (posture's own cost).
        distance: Headline error of the first goal [m].
        extra: Peer-specific facts (pink: its own reached verdict, steps, stop reason).
    """

    time_s: float
    q: np.ndarray
    reached: bool
    limits: bool
    objective: float
    distance: float
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.reached and self.limits


def judge(task: Task, q: np.ndarray, elapsed: float, **extra: Any) -> Outcome:
    """The :class:`Outcome` of posture ``q`` for ``task`` (outside any timer)."""
    ev = task.evaluate(q)
    hard = [d["reached"] for d in ev.goal_details if d["hard"]]
    return Outcome(
        elapsed,
        np.array(q, dtype=float),
        bool(all(hard)),
        bool(ev.limits_held),
        float(ev.objective),
        float(ev.goal_errors[0]),
        dict(extra),
    )


def _check_reach_task(task: Task) -> None:
    """The peers solve one position goal under the default quadratic discomfort."""
    ok = (
        len(task.goals) == 1
        and isinstance(task.goals[0], PositionGoal)
        and len(task.costs) == 1
        and isinstance(task.costs[0], DiscomfortCost)
        and task.costs[0].neutral is None
        and task.costs[0].weights is None
        and task.costs[0].exponent == 2.0
        and not task.obstacles
        and not task.constraints
    )
    if not ok:
        raise ValueError("peers solve one position goal with the default quadratic discomfort")


# pink ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class StallStop:
    """When pink's differential-IK loop stops.

    Attributes:
        tolerance: Reached when the goal frame is this close to the target [m].
        window: Steps within which the best error so far must improve.
        improvement: Stalled when ``window`` steps have not brought the error below
            ``(1 - improvement)`` times the best error before them.
        max_steps: Most steps.

    On 60 tuning targets (seed 11, 30 of each suite, not a suite's seed) pink reached all
    with no stall stop; a window of 5 steps stopped 8 of them early, 10 and 20 steps 2,
    30 steps none (a reach error can plateau for 20 steps and then fall).
    """

    tolerance: float = TOLERANCE
    window: int = 30
    improvement: float = 1e-3
    max_steps: int = 500


class PinkPeer:
    """pink on the task's active joints, set up once; :meth:`solve` is what is timed.

    Args:
        task: A task of the suites' structure (one position goal, default discomfort);
            only its structure is used, targets come through :meth:`set_target`.
        posture_cost: PostureTask cost of the heaviest discomfort weight [cost/rad]; each
            joint's cost is this times sqrt(w_i / max w), with w_i the mean of the joint's
            two discomfort weights, so the PostureTask's quadratic is the discomfort's
            shape (symmetrised) towards the same neutral. 1e-2 leaves a reach error
            above 0.1 mm on most targets.
        lm_damping: The FrameTask's Levenberg-Marquardt damping: without it (pink's
            default) full steps oscillate on far targets and about 70 % are never
            reached; 0.1 reached all of 40 tuning targets (seed 11, not a suite's seed)
            in a median of 7 steps.
        solver: qpsolvers back-end of pink's QP.
        stop: The stall stop.

    Only the configuration limits are passed to pink (velocity limits, pink's other
    default, do not apply to a posture and only add QP rows).
    """

    def __init__(
        self,
        task: Task,
        posture_cost: float = 1e-3,
        lm_damping: float = 0.1,
        solver: str = "daqp",
        stop: StallStop | None = None,
    ):
        import pink
        from pink.tasks import FrameTask, PostureTask

        _check_reach_task(task)
        self._pink = pink
        human = task.human
        self.task = task
        self.solver = solver
        self.stop = stop or StallStop(tolerance=task.goals[0].tolerance)
        active = set(int(i) for i in task.active)
        model = human.model
        lock = [j for j in range(1, model.njoints) if model.idx_qs[j] not in active]
        self.model = pin.buildReducedModel(model, lock, task.initial)
        #: Index in the human's q of each coordinate of the reduced model's q.
        self.index = np.array([human.joint_index(n) for n in self.model.names[1:]], dtype=int)
        self.frame = task.goals[0].frame
        self.fid = self.model.getFrameId(self.frame)
        self.configuration = pink.Configuration(
            self.model, self.model.createData(), task.initial[self.index]
        )
        self.frame_task = FrameTask(
            self.frame, position_cost=1.0, orientation_cost=0.0, lm_damping=lm_damping
        )
        weights = 0.5 * (human.weights_below + human.weights_above)[self.index]
        cost = posture_cost * np.sqrt(weights / weights.max())
        self.posture_task = PostureTask(cost=cost)
        self.posture_task.set_target(human.neutral[self.index])
        self.tasks = [self.frame_task, self.posture_task]
        self.limits = [self.model.configuration_limit]  # set by pink.Configuration
        self.target = np.zeros(3)

    def set_target(self, target: Sequence[float]) -> None:
        """The goal frame's target [m] (set-up, outside the timer)."""
        self.target = np.array(target, dtype=float)
        self.frame_task.set_target(pin.SE3(np.eye(3), self.target))

    def full(self, q_reduced: np.ndarray) -> np.ndarray:
        """The human's posture (nq,) of a reduced posture: locked joints at the start."""
        q = self.task.initial.copy()
        q[self.index] = q_reduced
        return q

    def solve(self, q0: np.ndarray | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Iterate differential IK from ``q0`` (the human's (nq,); default the task's start).

        Returns:
            The final posture (nq,) and ``{"pink_reached", "steps", "stop"}``; ``stop`` is
            ``"reached"``, ``"stalled"`` or ``"max_steps"``.
        """
        configuration = self.configuration
        start = self.task.initial if q0 is None else q0
        configuration.update(np.asarray(start, dtype=float)[self.index])
        stop, target, fid = self.stop, self.target, self.fid
        solve_ik, tasks, limits, solver = self._pink.solve_ik, self.tasks, self.limits, self.solver
        reason, steps = "max_steps", 0
        best, since = np.inf, 0  # best error before the current window, steps since then
        while True:
            err = float(np.linalg.norm(configuration.data.oMf[fid].translation - target))
            if err <= stop.tolerance:
                reason = "reached"
                break
            if err < (1.0 - stop.improvement) * best:
                best, since = err, 0
            elif since >= stop.window:
                reason = "stalled"
                break
            if steps >= stop.max_steps:
                break
            velocity = solve_ik(
                configuration, tasks, 1.0, solver=solver, limits=limits, safety_break=False
            )
            configuration.integrate_inplace(velocity, 1.0)
            steps += 1
            since += 1
        q = self.full(configuration.q)
        return q, {"pink_reached": reason == "reached", "steps": steps, "stop": reason}

    def run(self, task: Task, q0: np.ndarray | None = None) -> Outcome:
        """Set the target of ``task`` (untimed), solve (timed), judge (untimed)."""
        self.set_target(task.goals[0].target)
        t0 = time.perf_counter()
        q, extra = self.solve(q0)
        elapsed = time.perf_counter() - t0
        return judge(task, q, elapsed, **extra)


# SciPy SLSQP -----------------------------------------------------------------------------


class ScipySlsqpPeer:
    """Plain SciPy SLSQP on Pinocchio over the task's active joints (no posture code).

    Args:
        task: A task of the suites' structure; its target is read per :meth:`run`.
    """

    def __init__(self, task: Task):
        _check_reach_task(task)
        human = task.human
        self.human = human
        self.model, self.data = human.model, human.model.createData()
        self.fid = human.frame_id(task.goals[0].frame)
        self.chain = np.array(task.active)
        self.below = human.weights_below[self.chain]
        self.above = human.weights_above[self.chain]
        self.neutral = human.neutral[self.chain]
        self.bounds = optimize.Bounds(human.lower[self.chain], human.upper[self.chain])

    def run(self, task: Task, q0: np.ndarray | None = None) -> Outcome:
        """Minimise from ``q0`` (default the task's start) to the target of ``task``."""
        model, data, fid, chain = self.model, self.data, self.fid, self.chain
        goal = task.goals[0]
        tol, target = goal.tolerance, np.asarray(goal.target, dtype=float)
        base = np.array(task.initial if q0 is None else q0, dtype=float)
        below, above, neutral, bounds = self.below, self.above, self.neutral, self.bounds

        def full(x: np.ndarray) -> np.ndarray:
            q = base.copy()
            q[chain] = x
            return q

        def cost(x: np.ndarray) -> tuple[float, np.ndarray]:
            d = x - neutral
            w = np.where(d < 0.0, below, above)
            return float(w @ d**2), 2.0 * w * d

        def reach(x: np.ndarray) -> np.ndarray:
            pin.framesForwardKinematics(model, data, full(x))
            r = data.oMf[fid].translation - target
            return np.array([1.0 - (r @ r) / tol**2])

        def reach_jac(x: np.ndarray) -> np.ndarray:
            pin.computeJointJacobians(model, data, full(x))
            pin.updateFramePlacements(model, data)
            r = data.oMf[fid].translation - target
            jac = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3, chain]
            return (-2.0 * r @ jac / tol**2)[None, :]

        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = optimize.minimize(
                cost,
                np.clip(base[chain], bounds.lb, bounds.ub),
                jac=True,
                method="SLSQP",
                bounds=bounds,
                constraints=[{"type": "ineq", "fun": reach, "jac": reach_jac}],
                options={"maxiter": 500, "ftol": 1e-10},
            )
        elapsed = time.perf_counter() - t0
        return judge(task, full(np.clip(res.x, bounds.lb, bounds.ub)), elapsed)


# posture ---------------------------------------------------------------------------------


class PostureRunner:
    """``posture.solve(task, method, q0, **options)``, timed around the call alone."""

    def __init__(self, method: str, **options: Any):
        self.method = method
        self.options = options

    def run(self, task: Task, q0: np.ndarray | None = None) -> Outcome:
        t0 = time.perf_counter()
        res = posture.solve(task, method=self.method, q0=q0, **self.options)
        elapsed = time.perf_counter() - t0
        return judge(task, res.q, elapsed, status=res.status)


#: IPOPT rows: the method's defaults (the SQP predictor's start), and a cold solve (no
#: predictor, no previous solution: ``initial_guess = False``, no ``warm_start``).
IPOPT_RUNNERS: dict[str, dict[str, Any]] = {
    "posture ipopt": {},
    "posture ipopt cold (no predictor)": {"initial_guess": False},
}


# Summaries -------------------------------------------------------------------------------


def summarise(
    outcomes: dict[str, list[Outcome]],
    references: dict[str, str],
    close: float = 1e-3,
) -> list[dict[str, Any]]:
    """One row per solver: times, success, objective, closeness to the best, ratios.

    Args:
        outcomes: Solver label -> one :class:`Outcome` per target, in target order.
        references: Ratio name (e.g. ``"pink"``) -> solver label its median divides by.
        close: Relative tolerance of "within the best objective".

    Returns:
        Rows with ``solver``, ``n``, ``median_ms``, ``p95_ms``, ``success``,
        ``objective_median`` (of the successful solves), ``within_best`` (share of the
        targets whose successful objective is within ``close`` relative of the lowest
        successful objective any solver found), ``ratio_<name>``; for pink also
        ``pink_reached`` (its own verdict) and the stop reasons.
    """
    count = len(next(iter(outcomes.values())))
    best = np.full(count, np.inf)
    for outs in outcomes.values():
        for i, o in enumerate(outs):
            if o.success:
                best[i] = min(best[i], o.objective)
    medians = {k: float(np.median([o.time_s for o in v])) for k, v in outcomes.items()}
    rows = []
    for label, outs in outcomes.items():
        times = np.array([o.time_s for o in outs])
        good = [o.objective for o in outs if o.success]
        within = [
            o.success and o.objective <= best[i] + close * abs(best[i]) + 1e-12
            for i, o in enumerate(outs)
            if np.isfinite(best[i])
        ]
        row: dict[str, Any] = {
            "solver": label,
            "n": len(outs),
            "median_ms": 1e3 * medians[label],
            "p95_ms": 1e3 * float(np.percentile(times, 95)),
            "success": float(np.mean([o.success for o in outs])),
            "objective_median": float(np.median(good)) if good else float("nan"),
            "objective_median_all": float(np.median([o.objective for o in outs])),
            "within_best": float(np.mean(within)) if within else float("nan"),
        }
        for name, ref in references.items():
            if ref in medians:
                row[f"ratio_{name}"] = medians[label] / medians[ref]
        if outs and "pink_reached" in outs[0].extra:
            row["pink_reached"] = float(np.mean([o.extra["pink_reached"] for o in outs]))
            row["steps_median"] = float(np.median([o.extra["steps"] for o in outs]))
            for reason in ("reached", "stalled", "max_steps"):
                row[f"stop_{reason}"] = int(sum(o.extra["stop"] == reason for o in outs))
        if outs and "status" in outs[0].extra:
            statuses: dict[str, int] = {}
            for o in outs:
                statuses[o.extra["status"]] = statuses.get(o.extra["status"], 0) + 1
            row["statuses"] = statuses
        rows.append(row)
    return rows


#: Columns of the solver tables: (row key, header, format); formats are str.format specs,
#: "%" a share shown in percent.
SOLVER_COLUMNS: list[tuple[str, str, str]] = [
    ("solver", "solver", ""),
    ("n", "n", ""),
    ("median_ms", "median [ms]", ".2f"),
    ("p95_ms", "p95 [ms]", ".2f"),
    ("success", "success", "%"),
    ("objective_median", "median objective (successful)", ".4f"),
    ("within_best", "within 1e-3 of best", "%"),
    ("ratio_pink", "median / pink", ".2f"),
    ("ratio_slsqp", "median / SLSQP", ".2f"),
]


def cell(value: Any, fmt: str) -> str:
    """One table cell."""
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "-"
    if fmt == "%":
        return f"{100 * value:.1f} %"
    return format(value, fmt) if fmt else str(value)


def markdown(rows: list[dict[str, Any]], columns: list[tuple[str, str, str]]) -> list[str]:
    """A Markdown table of ``rows``."""
    lines = [
        "| " + " | ".join(h for _, h, _ in columns) + " |",
        "|" + "---|" * len(columns),
    ]
    for row in rows:
        lines.append("| " + " | ".join(cell(row.get(k), f) for k, _, f in columns) + " |")
    return lines


# Run records -----------------------------------------------------------------------------


def _git(*args: str) -> str:
    try:
        out = subprocess.run(
            ["git", *args],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=30,
            check=True,
        )
    except (OSError, subprocess.SubprocessError):
        return ""
    return out.stdout.strip()


def _versions() -> dict[str, str]:
    from importlib import metadata

    out = {"python": platform.python_version()}
    for dist in ("pin", "numpy", "scipy", "numba", "casadi", "pin-pink", "daqp", "qpsolvers"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            pass
    return out


def machine() -> dict[str, Any]:
    """The machine of a run: ``uname -a``, cores, load averages when the run started."""
    return {
        "uname": " ".join(p for p in platform.uname() if p),
        "nproc": len(os.sched_getaffinity(0)),
        "cpu_count": os.cpu_count(),
        "load_average": list(os.getloadavg()),
    }


@dataclass
class RunRecord:
    """What one benchmark invocation measured; :meth:`save` writes it under ``runs/``.

    Attributes:
        benchmark: Script name (``reach_suite``, ``study_grid``, ``mi2004_strategies``).
        args: The parsed command-line arguments.
        tables: One entry per result table: ``name``, ``title``, ``key`` (``solver`` and
            ``field`` of the figure that orders runs: posture's median time), ``columns``,
            ``spread`` (fields whose min-max over runs is shown), ``rows``, ``notes``.
    """

    benchmark: str
    args: dict[str, Any]
    tables: list[dict[str, Any]] = field(default_factory=list)
    started: str = field(default_factory=lambda: dt.datetime.now(dt.timezone.utc).isoformat())
    machine: dict[str, Any] = field(default_factory=machine)

    def add_table(
        self,
        name: str,
        title: str,
        rows: list[dict[str, Any]],
        key: tuple[str, str],
        columns: list[tuple[str, str, str]] = SOLVER_COLUMNS,
        spread: Sequence[str] = ("median_ms",),
        notes: Sequence[str] = (),
    ) -> None:
        self.tables.append(
            {
                "name": name,
                "title": title,
                "key": {"solver": key[0], "field": key[1]},
                "columns": [list(c) for c in columns],
                "spread": list(spread),
                "rows": rows,
                "notes": list(notes),
            }
        )

    def save(self, directory: Path = RUNS) -> Path:
        """Write the record as ``<UTC time>_<benchmark>_<commit>.json``; returns its path."""
        commit = _git("rev-parse", "HEAD")
        record = {
            "benchmark": self.benchmark,
            "started": self.started,
            "finished": dt.datetime.now(dt.timezone.utc).isoformat(),
            "commit": commit,
            "dirty": bool(_git("status", "--porcelain", "--untracked-files=no")),
            "machine": {**self.machine, "load_average_end": list(os.getloadavg())},
            "versions": _versions(),
            "args": self.args,
            "tables": self.tables,
        }
        directory.mkdir(parents=True, exist_ok=True)
        stamp = dt.datetime.now(dt.timezone.utc).strftime("%Y%m%dT%H%M%S%fZ")
        path = directory / f"{stamp}_{self.benchmark}_{commit[:10] or 'nogit'}.json"
        path.write_text(json.dumps(record, indent=1, default=_json_default) + "\n")
        return path


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON: {type(value).__name__}")


def interleave(
    targets: Sequence[Task], solvers: dict[str, Callable[[Task], Outcome]]
) -> dict[str, list[Outcome]]:
    """Solve every task with every solver, target by target (machine noise hits all)."""
    out: dict[str, list[Outcome]] = {name: [] for name in solvers}
    for task in targets:
        for name, run in solvers.items():
            out[name].append(run(task))
    return out
