"""IPOPT on hard-obstacle tasks: separating planes (now) against distance callbacks (before).

Tasks: the catalogue's four hard-obstacle tasks, then seeded reaches with one randomly
oriented primitive on the forearm of their obstacle-free optimum
(``mi2004_strategies.obstacle_tasks``: sphere, box, cylinder, cone in turn; the cylinder
and the cone have no separating planes and take the callback path both times).

For each task, interleaved in one process (``--repeats`` rounds, each solver once per
round, after one warm-up solve that builds the NLPs):

- ``callbacks``: IPOPT ``constrained`` on ``TaskNLP(task, planes=False)``: the distances as
  NumPy callbacks of the symbolic end points, the clearing phase and three starts (the
  method before the separating planes);
- ``planes``: ``TaskNLP(task)``, the separating-plane rows in SX
  (:mod:`posture.solvers.ipopt.separation`);
- ``planes (C)``: the same compiled to C (``compile = True``; the first build is not timed);
- ``projection``: ``posture.solve(task)``, for the optimum only.

Reported: median wall and process (CPU) time [ms], IPOPT iterations, the objective's
relative difference to the best feasible one of the four, and whether every hard goal and
margin holds (``Task.evaluate``). The machine is shared: CPU time is the steadier figure.

Run: ``.venv/bin/python benchmarks/ipopt_obstacles.py [--synthetic 8] [--repeats 3]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import posture
from posture.solvers.ipopt import IpoptOptions, TaskNLP
from posture.solvers.ipopt.strategies import _solve_with
from posture.task import Task

sys.path.insert(0, str(Path(__file__).parent))
from mi2004_strategies import obstacle_tasks  # noqa: E402


def _timed(solve) -> tuple[float, float, posture.Result]:
    c0, t0 = time.process_time(), time.perf_counter()
    result = solve()
    return time.perf_counter() - t0, time.process_time() - c0, result


def run(task: Task, repeats: int) -> dict[str, tuple[list[float], list[float], posture.Result]]:
    vm, compiled = IpoptOptions(), IpoptOptions(compile=True)
    before, after = TaskNLP(task, planes=False), TaskNLP(task)
    solvers = {
        "callbacks": lambda: _solve_with(before, task, task.initial, vm, time.perf_counter()),
        "planes": lambda: _solve_with(after, task, task.initial, vm, time.perf_counter()),
        "planes (C)": lambda: _solve_with(after, task, task.initial, compiled, time.perf_counter()),
        "projection": lambda: posture.solve(task),
    }
    out: dict[str, tuple[list[float], list[float], posture.Result]] = {}
    for label, solve in solvers.items():
        out[label] = ([], [], solve())  # warm-up: NLPs built (and compiled) here
    for _ in range(repeats):
        for label, solve in solvers.items():
            wall, cpu, result = _timed(solve)
            out[label][0].append(wall)
            out[label][1].append(cpu)
            out[label] = (out[label][0], out[label][1], result)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--synthetic", type=int, default=8, help="seeded obstacle reaches")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print(
        "| task | solver | wall [ms] | CPU [ms] | iterations | objective - best (rel) | "
        "feasible |\n| --- | --- | --- | --- | --- | --- | --- |"
    )
    for name, task in obstacle_tasks(args.synthetic, args.seed):
        results = run(task, args.repeats)
        feasible = {k: task.evaluate(r.q).feasible for k, (_, _, r) in results.items()}
        best = min((r.objective for k, (_, _, r) in results.items() if feasible[k]), default=np.nan)
        for label, (walls, cpus, result) in results.items():
            gap = (result.objective - best) / abs(best) if np.isfinite(best) else np.nan
            print(
                f"| {name} | {label} | {1e3 * np.median(walls):.1f} | "
                f"{1e3 * np.median(cpus):.1f} | {result.iterations} | {gap:+.1e} | "
                f"{feasible[label]} |"
            )


if __name__ == "__main__":
    main()
