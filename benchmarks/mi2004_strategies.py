"""Mi et al. 2004 Tables 2-3 in spirit: the four IPOPT strategies next to SLSQP and projection.

Suites (each task: a hard reach goal with a 0.1 mm tolerance and quadratic discomfort,
start at neutral):

- ``mi10``: the ten target points of Mi et al. on ``iowa15`` (``tasks/mi2004_pointNN``);
- ``reach``: seeded reachable targets for the right grip of ``full_body`` (the targets of
  ``benchmarks/reach_suite.py``);
- ``path``: targets 5 mm apart on a line, each solve warm-started from the solver's previous
  posture (a viewer dragging a target, a reach-envelope sweep); IPOPT also gets the
  previous result's multipliers (``warm_start=``);
- ``obstacles``: the catalogue's four hard-obstacle tasks and seeded reaches with an obstacle
  on the forearm of their obstacle-free optimum (:func:`obstacle_tasks`): IPOPT
  ``constrained`` and projection, feasibility (reached and every margin held), time with
  and without the obstacles, and how their optima compare.

Solvers, interleaved per target so that machine noise hits all alike:

- ``ipopt <strategy>`` for ``constrained`` (DIS-CONS), ``weighted`` (MOO),
  ``feasibility_first`` (CONS-DOT) and ``nested`` (DOT-DOT), in CasADi's virtual machine;
- ``ipopt <strategy> (C)`` with the NLP compiled to C (``compile = True``), and
  ``ipopt constrained, no initial guess (C)`` without the reaching start of
  ``TaskNLP.guess`` (``initial_guess = False``), to show its share;
- ``posture slsqp`` and ``posture projection`` (``posture.solve``);
- ``scipy SLSQP``: plain SciPy SLSQP with analytic Jacobians written directly on Pinocchio
  (no posture code), the reference of the speed target.

The NLP of a structure is built (and compiled) once, before timing; build times are
reported separately. Reported per solver: median and p95 solve time, success (hard goal
within tolerance, limits held), median distance and discomfort, the share of targets whose
discomfort is within 1e-4 relative of the best any solver found, and the median time
relative to scipy SLSQP. For ``mi10`` a per-point table (the paper's Tables 2 and 3) too.

Run: ``.venv/bin/python benchmarks/mi2004_strategies.py --targets 100``
(``--nested-targets`` limits the slow nested strategy, ``--suites`` picks suites,
``--solvers`` picks solvers by label prefix). Each run is recorded under
``benchmarks/runs/`` (unless ``--no-record``); ``benchmarks/tables.py`` writes the RESULTS.md
tables from the records of a commit.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy import optimize

import posture
from posture import PositionGoal, Task
from posture.costs import DiscomfortCost
from posture.solvers.ipopt import STRATEGIES, solve_ipopt

sys.path.insert(0, str(Path(__file__).resolve().parent))
from peers import RunRecord, make_targets, markdown  # noqa: E402


@dataclass
class Outcome:
    time_s: float
    distance: float
    discomfort: float
    reached: bool
    limits: bool
    q: np.ndarray


def _outcome(task: Task, q: np.ndarray, elapsed: float) -> Outcome:
    ev = task.evaluate(q)
    goal = task.goals[0]
    return Outcome(
        elapsed,
        float(ev.goal_errors[0]),
        float(ev.terms["discomfort"]),
        bool(ev.goal_details[0]["reached"]) and goal.hard,
        bool(ev.limits_held),
        q,
    )


#: ``(task, q0, warm) -> Outcome``; ``warm``: q0 is the runner's previous solution.
Runner = Callable[[Task, np.ndarray, bool], Outcome]


def ipopt_solver(strategy: str, compile: bool, **options: object) -> Runner:
    last: list = [None]

    def run(task: Task, q0: np.ndarray, warm: bool) -> Outcome:
        t0 = time.perf_counter()
        previous = last[0] if warm else None
        res = solve_ipopt(
            task, q0, strategy=strategy, compile=compile, warm_start=previous, **options
        )
        elapsed = time.perf_counter() - t0
        last[0] = res
        return _outcome(task, res.q, elapsed)

    return run


def posture_solver(method: str) -> Runner:
    def run(task: Task, q0: np.ndarray, warm: bool) -> Outcome:
        t0 = time.perf_counter()
        res = posture.solve(task, method=method, q0=q0)
        return _outcome(task, res.q, time.perf_counter() - t0)

    return run


def scipy_slsqp(task: Task, q0: np.ndarray, warm: bool = False) -> Outcome:
    """Plain SLSQP on Pinocchio: min discomfort s.t. ||x(q) - p||^2 <= tol^2, limits."""
    human, goal = task.human, task.goals[0]
    model, data = human.model, human.model.createData()
    fid = human.frame_id(goal.frame)
    chain = np.array(task.active)
    below, above = human.weights_below[chain], human.weights_above[chain]
    neutral = human.neutral[chain]
    bounds = optimize.Bounds(human.lower[chain], human.upper[chain])
    tol, target = goal.tolerance, goal.target

    def full(x: np.ndarray) -> np.ndarray:
        q = np.array(q0, dtype=float)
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
            np.clip(np.asarray(q0)[chain], bounds.lb, bounds.ub),
            jac=True,
            method="SLSQP",
            bounds=bounds,
            constraints=[{"type": "ineq", "fun": reach, "jac": reach_jac}],
            options={"maxiter": 500, "ftol": 1e-10},
        )
    elapsed = time.perf_counter() - t0
    return _outcome(task, full(np.clip(res.x, bounds.lb, bounds.ub)), elapsed)


def mi_tasks() -> list[Task]:
    """The ten task files' targets on the first file's loaded model, as a study runs them.

    Ten loaded files would be ten copies of the model, and a model's first solve costs
    about 1 ms of set-up (its fingerprint and Pinocchio data, :func:`model_setup`), which
    would be measured with every point; SciPy SLSQP has no such set-up.
    """
    files = [Task.from_toml(f"mi2004_point{k:02d}") for k in range(1, 11)]
    base = files[0]
    for task in files[1:]:  # the files differ in their target only
        goal, first = task.goals[0], base.goals[0]
        same = (goal.frame, goal.hard, goal.tolerance) == (first.frame, first.hard, first.tolerance)
        assert same and len(task.goals) == 1 and repr(task.costs) == repr(base.costs), task.name
    return [base.with_goal_target(0, task.goals[0].target) for task in files]


def model_setup(repeats: int = 5) -> float:
    """Median extra time of IPOPT's first solve on a freshly loaded model [s]."""
    extra = []
    for _ in range(repeats):
        task = Task.from_toml("mi2004_point01")
        t0 = time.perf_counter()
        solve_ipopt(task, task.initial, compile=True)
        first = time.perf_counter() - t0
        t0 = time.perf_counter()
        solve_ipopt(task, task.initial, compile=True)
        extra.append(first - (time.perf_counter() - t0))
    return float(np.median(extra))


def reach_tasks(count: int, seed: int) -> list[Task]:
    human = posture.load_human("full_body")
    base = Task(
        human=human,
        goals=(PositionGoal(frame="right_grip", target=[0.4, -0.2, 0.2], hard=True),),
        costs=(DiscomfortCost(),),
    )
    return [base.with_goal_target(0, t) for t in make_targets(human, count, seed)]


def path_tasks(count: int, seed: int) -> list[Task]:
    """Targets 5 mm apart on a straight line between two reachable grip positions."""
    base = reach_tasks(1, seed)[0]
    human = base.human
    ends = make_targets(human, 2, seed + 1)
    length = float(np.linalg.norm(ends[1] - ends[0]))
    steps = np.linspace(0.0, 1.0, count)
    if length > 0.005 * (count - 1):
        steps *= 0.005 * (count - 1) / length
    return [base.with_goal_target(0, ends[0] + t * (ends[1] - ends[0])) for t in steps]


def solvers(compiled: bool) -> dict[str, Runner]:
    out: dict[str, Runner] = {}
    for strategy in STRATEGIES:
        out[f"ipopt {strategy}"] = ipopt_solver(strategy, False)
    if compiled:
        for strategy in ("constrained", "weighted", "feasibility_first"):
            out[f"ipopt {strategy} (C)"] = ipopt_solver(strategy, True)
        # The same without the cheap reaching start (TaskNLP.guess): its share of the speed.
        out["ipopt constrained, no initial guess (C)"] = ipopt_solver(
            "constrained", True, initial_guess=False
        )
    out["posture projection"] = posture_solver("projection")
    out["posture slsqp"] = posture_solver("slsqp")
    out["scipy SLSQP"] = scipy_slsqp
    return out


def run_suite(
    name: str,
    tasks: list[Task],
    runners: dict[str, Runner],
    nested: int,
    warm: bool = False,
) -> tuple[dict[str, list[Outcome | None]], dict[str, float]]:
    """Solve every task with every runner (cold from the initial posture, or ``warm``
    from each runner's previous solution)."""
    builds: dict[str, float] = {}
    for label, run in runners.items():
        # Build (and compile) each NLP once, outside the timings.
        t0 = time.perf_counter()
        run(tasks[0], tasks[0].initial, False)
        builds[label] = time.perf_counter() - t0
    outcomes: dict[str, list[Outcome | None]] = {label: [] for label in runners}
    previous = {label: tasks[0].initial for label in runners}
    for i, task in enumerate(tasks):
        for label, run in runners.items():
            if label.startswith("ipopt nested") and i >= nested:
                outcomes[label].append(None)
                continue
            out = run(task, previous[label] if warm else task.initial, warm and i > 0)
            if warm and out.reached:
                previous[label] = out.q
            outcomes[label].append(out)
        print(f"  {name}: {i + 1}/{len(tasks)}", file=sys.stderr, end="\r")
    print(file=sys.stderr)
    return outcomes, builds


TABLE_COLUMNS = [
    ("solver", "solver", ""),
    ("n", "n", ""),
    ("median_ms", "median [ms]", ".2f"),
    ("p95_ms", "p95 [ms]", ".2f"),
    ("success", "success", "%"),
    ("distance_median", "median distance [m]", ".1e"),
    ("discomfort_median", "median discomfort", ".4f"),
    ("within_best", "within 1e-4 of best", "%"),
    ("ratio_slsqp", "median / scipy SLSQP", ".2f"),
    ("first_call_s", "first call [s]", ".2f"),
]


def table_rows(
    outcomes: dict[str, list[Outcome | None]], builds: dict[str, float]
) -> list[dict[str, object]]:
    count = len(next(iter(outcomes.values())))
    best = np.full(count, np.inf)
    for outs in outcomes.values():
        for i, o in enumerate(outs):
            if o is not None and o.reached and o.limits:
                best[i] = min(best[i], o.discomfort)
    reference = np.median([o.time_s for o in outcomes["scipy SLSQP"] if o is not None])
    rows = []
    for label, outs in outcomes.items():
        done = [(i, o) for i, o in enumerate(outs) if o is not None]
        times = np.array([o.time_s for _, o in done])
        ok = np.array([o.reached and o.limits for _, o in done])
        close = np.mean(
            [o.discomfort <= best[i] * (1 + 1e-4) + 1e-12 for i, o in done if np.isfinite(best[i])]
        )
        rows.append(
            {
                "solver": label,
                "n": len(done),
                "median_ms": 1e3 * float(np.median(times)),
                "p95_ms": 1e3 * float(np.percentile(times, 95)),
                "success": float(ok.mean()),
                "distance_median": float(np.median([o.distance for _, o in done])),
                "discomfort_median": float(np.median([o.discomfort for _, o in done])),
                "within_best": float(close),
                "ratio_slsqp": float(np.median(times) / reference),
                "first_call_s": builds[label],
            }
        )
    return rows


def table(
    title: str,
    outcomes: dict[str, list[Outcome | None]],
    builds: dict[str, float],
    record: RunRecord | None = None,
    name: str = "",
) -> list[str]:
    rows = table_rows(outcomes, builds)
    if record is not None:
        key = "posture projection" if "posture projection" in outcomes else rows[0]["solver"]
        record.add_table(
            name,
            title,
            rows,
            (str(key), "median_ms"),
            columns=TABLE_COLUMNS,
            spread=("median_ms", "ratio_slsqp"),
        )
    return [f"#### {title}", "", *markdown(rows, TABLE_COLUMNS)]


def per_point(outcomes: dict[str, list[Outcome | None]]) -> list[str]:
    # The virtual-machine runs of each strategy, else the C code ones (--solvers).
    strategies = [s for s in STRATEGIES if f"ipopt {s}" in outcomes or f"ipopt {s} (C)" in outcomes]
    labels = [f"ipopt {s}" if f"ipopt {s}" in outcomes else f"ipopt {s} (C)" for s in strategies]
    if not labels:
        return []
    head = " | ".join(f"{s} dist [m] | {s} disc | {s} [ms]" for s in labels)
    lines = [
        "#### Mi et al. 2004 ten targets on iowa15, per point (Tables 2 and 3)",
        "",
        f"| point | {head} |",
        "|---" * (1 + 3 * len(labels)) + "|",
    ]
    for i in range(len(outcomes[labels[0]])):
        cells = []
        for label in labels:
            o = outcomes[label][i]
            cells += (
                ["-", "-", "-"]
                if o is None
                else [f"{o.distance:.1e}", f"{o.discomfort:.4f}", f"{1e3 * o.time_s:.1f}"]
            )
        lines.append(f"| {i + 1} | " + " | ".join(cells) + " |")
    return lines


CATALOGUE_OBSTACLE_TASKS = (
    "reach_past_shelf_edge",
    "reach_into_box",
    "reach_under_table",
    "look_past_panel",
)


def obstacle_tasks(count: int, seed: int) -> list[tuple[str, Task]]:
    """The catalogue's hard-obstacle tasks, then seeded reaches with an obstacle in the way.

    Each synthetic task is a reach of the suite with one primitive (sphere, box, cylinder,
    cone in turn, randomly oriented) placed on the forearm of its obstacle-free optimum,
    so that the obstacle always matters; margin 1 cm for the arm's three links.
    """
    from posture.obstacles import Box, Cone, Cylinder, Obstacle, Sphere

    out = [(name, Task.from_toml(name)) for name in CATALOGUE_OBSTACLE_TASKS]
    rng = np.random.default_rng(seed)
    shapes = (
        ("sphere", lambda: Sphere(radius=0.05)),
        ("box", lambda: Box(half_extents=[0.05, 0.04, 0.06])),
        ("cylinder", lambda: Cylinder(radius=0.03, length=0.2)),
        ("cone", lambda: Cone(radius=0.05, height=0.1)),
    )
    for i, free in enumerate(reach_tasks(count, seed + 7)):
        q = solve_ipopt(free, free.initial).q
        elbow = free.human.frame_position(q, "right_elbow")
        wrist = free.human.frame_position(q, "right_wrist")
        centre = elbow + rng.uniform(0.3, 0.7) * (wrist - elbow) + rng.normal(size=3) * 0.03
        kind, make = shapes[i % len(shapes)]
        obstacle = Obstacle(
            primitives=(make(),),
            name=kind,
            pose={"position": centre.tolist(), "rpy": rng.uniform(-1.0, 1.0, 3).tolist()},
            margin=0.01,
            hard=True,
            links=("right_upper_arm", "right_forearm", "right_hand"),
        )
        out.append((f"reach{i}_{kind}", free.replace(obstacles=(obstacle,))))
    return out


OBSTACLE_COLUMNS = [
    ("solver", "solver", ""),
    ("n", "n", ""),
    ("feasible", "feasible (reached, every margin held)", "%"),
    ("median_ms", "median [ms]", ".1f"),
    ("p95_ms", "p95 [ms]", ".1f"),
    ("free_median_ms", "median without obstacles [ms]", ".2f"),
    ("with_without", "median with / without", ".0f"),
]


def obstacle_table(count: int, seed: int, record: RunRecord | None = None) -> list[str]:
    """IPOPT (constrained) and projection on hard-obstacle tasks, and without the obstacles."""
    rows = []
    for name, task in obstacle_tasks(count, seed):
        free = task.replace(obstacles=())
        entry = {"name": name}
        for label, run in (
            ("ipopt", lambda t: solve_ipopt(t, t.initial)),
            ("projection", lambda t: posture.solve(t, method="projection")),
        ):
            run(free)  # build the NLPs outside the timings
            t0 = time.perf_counter()
            res = run(task)
            entry[label] = (time.perf_counter() - t0, res)
            t0 = time.perf_counter()
            run(free)
            entry[f"{label} free"] = time.perf_counter() - t0
        rows.append(entry)

    def feasible(res: object) -> bool:
        return bool(res.reached and res.info.get("clear", False))  # type: ignore[attr-defined]

    table_rows = []
    for label in ("ipopt", "projection"):
        times = np.array([r[label][0] for r in rows])
        free_times = np.array([r[f"{label} free"] for r in rows])
        table_rows.append(
            {
                "solver": label,
                "n": len(rows),
                "feasible": float(np.mean([feasible(r[label][1]) for r in rows])),
                "median_ms": 1e3 * float(np.median(times)),
                "p95_ms": 1e3 * float(np.percentile(times, 95)),
                "free_median_ms": 1e3 * float(np.median(free_times)),
                "with_without": float(np.median(times / free_times)),
            }
        )
    title = (
        f"Hard obstacles: {len(CATALOGUE_OBSTACLE_TASKS)} catalogue tasks and {count} "
        "reaches with an obstacle on the obstacle-free forearm"
    )
    lines = [f"#### {title}", "", *markdown(table_rows, OBSTACLE_COLUMNS)]
    both = [r for r in rows if feasible(r["ipopt"][1]) and feasible(r["projection"][1])]
    rel = np.array([r["ipopt"][1].objective / r["projection"][1].objective - 1 for r in both])
    note = (
        f"Objective of IPOPT relative to projection where both are feasible ({len(both)} "
        f"tasks): the same within 1e-3 on {100 * np.mean(np.abs(rel) <= 1e-3):.0f} %, "
        f"IPOPT lower on {100 * np.mean(rel < -1e-3):.0f} %, higher on "
        f"{100 * np.mean(rel > 1e-3):.0f} % (different local optima); catalogue tasks: "
        + ", ".join(
            f"{r['name']} {r['ipopt'][1].objective / r['projection'][1].objective - 1:+.1e}"
            for r in rows[: len(CATALOGUE_OBSTACLE_TASKS)]
        )
        + "."
    )
    if record is not None:
        record.add_table(
            "obstacles",
            title,
            table_rows,
            ("projection", "median_ms"),
            columns=OBSTACLE_COLUMNS,
            spread=("median_ms",),
            notes=[note],
        )
    return [*lines, "", note]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--targets", type=int, default=100, help="targets of the reach suite")
    parser.add_argument("--nested-targets", type=int, default=20, help="nested runs per suite")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--mi-rounds", type=int, default=3, help="solves of each Mi target")
    parser.add_argument("--suites", default="mi10,reach,path,obstacles")
    parser.add_argument("--path-targets", type=int, default=40, help="targets of the path")
    parser.add_argument(
        "--obstacle-targets", type=int, default=16, help="synthetic tasks of the obstacles suite"
    )
    parser.add_argument("--no-compile", action="store_true", help="skip the compiled variants")
    parser.add_argument(
        "--solvers",
        default="",
        help="only these solvers (comma-separated label prefixes, e.g. 'ipopt constrained,scipy')",
    )
    parser.add_argument("--no-record", action="store_true", help="do not write a run record")
    args = parser.parse_args()
    record = RunRecord("mi2004_strategies", {**vars(args)})

    runners = solvers(compiled=not args.no_compile)
    if args.solvers:
        wanted = [w.strip() for w in args.solvers.split(",") if w.strip()]
        runners = {k: v for k, v in runners.items() if any(k.startswith(w) for w in wanted)}
        if "scipy SLSQP" not in runners:
            runners["scipy SLSQP"] = scipy_slsqp  # the reference of the ratios
    lines = [
        f"### IPOPT strategies (Mi et al. 2004) vs SLSQP and projection, "
        f"{dt.date.today().isoformat()}",
        "",
        f"Machine: {platform.machine()}, {os.cpu_count()} cores (shared), Python "
        f"{platform.python_version()}, pin {pin.__version__}; seed {args.seed}; hard reach "
        "0.1 mm, quadratic discomfort, start at neutral; times exclude the first call "
        "(NLP build / C compilation, last column).",
        "",
    ]
    suites = args.suites.split(",")
    if "mi10" in suites:
        # Each point solved --mi-rounds times (interleaved with the other solvers), so
        # that the medians of this small suite are not those of ten noisy samples.
        rounds = args.mi_rounds
        tasks = mi_tasks() * rounds
        outcomes, builds = run_suite("mi10", tasks, runners, args.nested_targets)
        title = "Mi et al. 2004 ten targets, iowa15"
        if rounds > 1:
            title += f", each solved {rounds} times"
        lines += table(title, outcomes, builds, record, "mi10") + [""]
        lines += per_point({k: v[:10] for k, v in outcomes.items()}) + [""]
        lines += [
            "First IPOPT solve on a freshly loaded model: "
            f"{1e3 * model_setup():.2f} ms more than the next (the model's fingerprint and "
            "Pinocchio data; the suite runs the ten targets on one loaded model).",
            "",
        ]
    if "reach" in suites:
        tasks = reach_tasks(args.targets, args.seed)
        outcomes, builds = run_suite("reach", tasks, runners, args.nested_targets)
        lines += table(
            f"Reach suite, {args.targets} targets, right grip of full_body",
            outcomes,
            builds,
            record,
            "reach",
        ) + [""]
    if "path" in suites:
        tasks = path_tasks(args.path_targets, args.seed)
        outcomes, builds = run_suite("path", tasks, runners, args.nested_targets, warm=True)
        lines += table(
            f"Warm-started path, {args.path_targets} targets 5 mm apart, each solve started "
            "from the solver's previous posture",
            outcomes,
            builds,
            record,
            "path",
        ) + [""]
    if "obstacles" in suites:
        lines += obstacle_table(args.obstacle_targets, args.seed, record) + [""]
    print("\n".join(lines))
    if not args.no_record:
        print(f"recorded: {record.save()}")


if __name__ == "__main__":
    main()
