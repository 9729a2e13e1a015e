"""Statuses that tell the truth (issue 15, goal 3): how many reached solves verify, at what cost.

Reports, for each method (default ``projection`` and ``ipopt``):

- ``catalogue``: every catalogue task solved once; per task the status, the first-order
  residual and target shift at the returned posture (``Result.info["first_order"]``), the
  solver's own stop reason, CPU and wall time; then the counts of ``converged`` and
  ``stalled`` among the reached solves;
- ``grid``: ``--targets`` seeded right-hand targets (``reach_right_hand``, a box in front of
  the right shoulder, cold solves): the status counts among the reached, the median and
  largest residual.

With ``--cost``, the price of the check on the fused path: ``--targets`` reach solves with
the check and with it stubbed out, alternated (A B A B) in one process, median per solve,
and the check alone.

Run: ``.venv/bin/python benchmarks/statuses.py [--methods projection,ipopt] [--targets 200]
[--seed 15] [--cost]``. The machine is shared: compare the alternated runs, not absolute
times.
"""

from __future__ import annotations

import argparse
import collections
import time

import numpy as np

import posture
from posture.solvers import optimality
from posture.task import Task, catalogue_tasks

#: The grid's box [m] (pelvis frame): reachable and unreachable targets of the right grip.
LOW, HIGH = np.array([0.15, -0.65, -0.25]), np.array([0.75, 0.15, 0.65])


def catalogue(method: str) -> collections.Counter:
    """Solve every catalogue task once; print one line each; counts among the reached."""
    counts: collections.Counter = collections.Counter()
    for name, path in sorted(catalogue_tasks().items()):
        task = Task.from_toml(path)
        cpu, wall = time.thread_time(), time.perf_counter()
        result = posture.solve(task, method=method)
        cpu, wall = time.thread_time() - cpu, time.perf_counter() - wall
        first = result.info["first_order"]
        print(
            f"  {name:22s} {result.status:11s} reached={result.reached!s:5} "
            f"residual={result.optimality:.1e} shift={first['target_shift']:.1e} "
            f"stop={result.info.get('stop')} cpu={cpu:.3f}s wall={wall:.3f}s"
        )
        if result.reached:
            counts[result.status] += 1
    return counts


def grid(method: str, targets: np.ndarray) -> tuple[collections.Counter, collections.Counter]:
    """Cold solves of the right-hand targets: (all statuses, statuses of the reached)."""
    task = Task.from_toml("reach_right_hand")
    every: collections.Counter = collections.Counter()
    reached: collections.Counter = collections.Counter()
    residuals = []
    for target in targets:
        result = posture.solve(task.with_goal_target(0, target), method=method)
        every[result.status] += 1
        if result.reached:
            reached[result.status] += 1
            residuals.append(result.optimality)
    res = np.array(residuals)
    print(
        f"  {len(targets)} targets: {dict(every)}; reached: {dict(reached)}; residual median "
        f"{np.median(res):.1e}, max {res.max():.1e}"
    )
    return every, reached


def cost(targets: np.ndarray) -> None:
    """The check's price on fused reach solves: with it and stubbed, alternated."""
    task = Task.from_toml("reach_right_hand")
    tasks = [task.with_goal_target(0, t) for t in targets]
    real = optimality.measure
    stub = optimality.Optimality(0.0, 0.0, True, 1.0, 0)

    def run() -> float:
        start = time.perf_counter()
        for t in tasks:
            posture.solve(t)
        return (time.perf_counter() - start) / len(tasks) * 1e3

    for t in tasks:  # warm-up
        posture.solve(t)
    try:
        for rnd in range(3):
            optimality.measure = real
            with_check = run()
            optimality.measure = lambda task, q: stub
            without = run()
            print(
                f"  round {rnd}: with the check {with_check:.3f} ms, stubbed {without:.3f} ms "
                f"({with_check / without:.2f}x)"
            )
    finally:
        optimality.measure = real
    postures = [posture.solve(t).q for t in tasks]
    start = time.perf_counter()
    for t, q in zip(tasks, postures, strict=True):
        real(t, q)
    print(f"  the check alone: {(time.perf_counter() - start) / len(tasks) * 1e3:.3f} ms")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--methods", default="projection,ipopt")
    parser.add_argument("--targets", type=int, default=200)
    parser.add_argument("--seed", type=int, default=15)
    parser.add_argument("--cost", action="store_true")
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    targets = LOW + rng.random((args.targets, 3)) * (HIGH - LOW)
    for method in args.methods.split(","):
        print(f"{method}: catalogue")
        counts = catalogue(method)
        print(
            f"  reached: converged {counts['converged']}, stalled {counts['stalled']}; "
            f"{dict(counts)}"
        )
        print(f"{method}: grid")
        grid(method, targets)
    if args.cost:
        print("cost of the check (projection, fused path)")
        cost(targets[:50])


if __name__ == "__main__":
    main()
