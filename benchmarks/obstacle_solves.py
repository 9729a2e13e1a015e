"""Posture solves off the fused path: the obstacle catalogue tasks, cold and warm.

For each task (default: the four obstacle tasks of the catalogue) and each inner metric of
the method of multipliers (the projection option ``metric``: ``newton``, the
Newton-metric inner solves with linearised clearance rows, and ``bfgs``, the paper's
variable-metric projection method restarted from a Gauss-Newton H_0, as before), it
reports:

- ``cold``: ``posture.solve(task)`` from the task's initial posture: median and best of
  ``--repeats`` runs [ms], iterations, merit evaluations, starts, objective, the smallest
  clearance minus the obstacle's margin [m] and whether every hard goal and clearance
  holds;
- ``warm``: ``--drags`` re-solves, each warm-started from the previous posture while goal 0
  is dragged by 5 mm per event along a seeded random walk (the viewer's case): median and
  worst time [ms], median iterations, and whether every one stayed feasible;
- ``no obstacles``: the same task without its obstacles (the fused path for position goals
  and discomfort).

The distance queries are timed alone too: all (link, primitive) rows of a task in one
:meth:`posture.obstacles.ClearanceConstraint.evaluate` against the pair-by-pair Python
queries (:meth:`posture.obstacles.LinkSet.distances`).

Run: ``.venv/bin/python benchmarks/obstacle_solves.py [--tasks a,b] [--repeats 3]
[--drags 10] [--metrics newton,bfgs]``. The machine is shared: the median is the figure
to quote, the best the one least disturbed by other processes.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

import posture
from posture.task import Task

OBSTACLE_TASKS = ("reach_past_shelf_edge", "reach_into_box", "reach_under_table", "look_past_panel")
STEP = 0.005  # [m] per drag event


def _timed(fn: Callable[[], posture.Result], repeats: int) -> tuple[list[float], posture.Result]:
    times, result = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    assert result is not None
    return times, result


def _clearance_gap(task: Task, q: np.ndarray) -> float:
    """Smallest clearance minus the obstacle's margin [m] (>= -1e-9: clear; nan: none)."""
    ev = task.evaluate(q)
    margins = {o.name: o.margin for o in task.obstacles}
    gaps = [ev.clearances[name] - margins[name] for name in ev.clearances]
    return min(gaps, default=float("nan"))


def cold(task: Task, repeats: int, metric: str = "newton") -> str:
    posture.solve(task, metric=metric)  # compile and load the kernels once
    times, res = _timed(lambda: posture.solve(task, metric=metric), repeats)
    ev = task.evaluate(res.q)
    return (
        f"median {1e3 * float(np.median(times)):7.1f} ms  best {1e3 * min(times):7.1f} ms  "
        f"its {res.iterations:4d}  evals {res.info['evaluations']:4d}  "
        f"starts {res.info['starts']}  objective {res.objective:.10f}  "
        f"clearance - margin {_clearance_gap(task, res.q):+.1e} m  feasible {ev.feasible}"
    )


def warm(task: Task, drags: int, seed: int = 0, metric: str = "newton") -> str:
    q = posture.solve(task, metric=metric).q
    target = task.goals[0].target.copy()
    rng = np.random.default_rng(seed)
    times, its, feasible = [], [], True
    for _ in range(drags):
        target = target + STEP * rng.normal(size=3) / np.sqrt(3.0)
        moved = task.with_goal_target(0, target)
        t0 = time.perf_counter()
        res = posture.solve(moved, q0=q, metric=metric)
        times.append(time.perf_counter() - t0)
        its.append(res.iterations)
        feasible &= moved.evaluate(res.q).feasible
        q = res.q
    return (
        f"median {1e3 * float(np.median(times)):7.1f} ms  worst {1e3 * max(times):7.1f} ms  "
        f"its {int(np.median(its)):4d}  feasible {feasible}"
    )


def distance_queries(task: Task, repeats: int = 200) -> str:
    clearance = task.clearance
    kin = task.kinematics(task.initial)
    link_set = clearance._links
    clearance.evaluate(kin)
    t0 = time.perf_counter()
    for _ in range(repeats):
        clearance.evaluate(kin)
    batched = (time.perf_counter() - t0) / repeats
    t0 = time.perf_counter()
    for _ in range(max(1, repeats // 10)):
        for obstacle, protected in zip(clearance.obstacles, clearance._protected, strict=True):
            link_set.distances(kin, obstacle, clearance.time, None, protected)
    single = (time.perf_counter() - t0) / max(1, repeats // 10)
    return (
        f"{clearance.count} rows: all at once {1e6 * batched:6.0f} us, pair by pair "
        f"{1e6 * single:6.0f} us ({single / batched:4.1f}x)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--tasks", default=",".join(OBSTACLE_TASKS))
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--drags", type=int, default=10)
    parser.add_argument("--metrics", default="newton,bfgs")
    args = parser.parse_args()
    metrics = args.metrics.split(",")
    for name in args.tasks.split(","):
        task = Task.from_toml(name)
        print(f"== {name}")
        if task.clearance is not None:
            print(f"  distances      {distance_queries(task)}")
        for metric in metrics:
            print(f"  {metric:6s} cold   {cold(task, args.repeats, metric)}")
            if args.drags:
                print(f"  {metric:6s} warm   {warm(task, args.drags, metric=metric)}")
        free = task.replace(obstacles=(), links=None)
        print(f"  no obstacles   {cold(free, args.repeats)}")


if __name__ == "__main__":
    main()
