"""Randomised obstacle tasks: boxes, cylinders, crates and shelves across the hand's path.

Issue 15 goal 1: a seeded suite of obstacle tasks, each solved by ``projection`` (local,
the default strategy), ``projection`` multistart, ``ipopt``, interleaved target by target
with set-up (task building, one warm-up solve per task) outside the timers. Per solver:
median and p90 time of ``--repeats`` solves [ms], reached and clear shares, and the share
of tasks whose objective is within 1e-3 relative of the best reached-and-clear objective
over every solver (the goal's criterion); per path of the projection method (``compiled``:
clearance rows on the fused kernels, ``screened``: no obstacle acts at the obstacle-free
minimum, ``newton``: the NumPy path) the count and median time.

Each task: the right grip of ``full_body`` to a reachable target (the grip at a random
in-limits posture of the right arm and trunk, in front of the body), hard within 0.1 mm,
discomfort; one obstacle, hard or soft (half each), of one of four shapes placed where the
arm goes: a box or a cylinder across the straight path from the hanging hand to the target,
an open crate around the target, or a shelf board just above it. Tasks whose target lies
inside an obstacle's margin are drawn again.

Run: ``.venv/bin/python benchmarks/obstacle_suite.py [--count 50] [--seed 0] [--repeats 3]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import peers  # noqa: E402

import posture  # noqa: E402
from posture import Task  # noqa: E402

LINKS = ["right_upper_arm", "right_forearm", "right_hand"]
#: The columns of the per-path and per-kind tables after their label.
COUNT_COLUMNS = [("tasks", "tasks", "d"), ("median_ms", "median [ms]", ".2f")]
SOLVERS = {
    "projection": {"method": "projection"},
    "projection multistart": {"method": "projection", "strategy": "multistart", "starts": 8},
    "ipopt": {"method": "ipopt"},
}


def _obstacle(rng: np.random.Generator, hand: np.ndarray, target: np.ndarray) -> dict:
    shape = rng.choice(["box", "cylinder", "crate", "shelf"])
    hard = bool(rng.random() < 0.5)
    common = {"name": str(shape), "margin": 0.01, "links": LINKS, "hard": hard}
    if not hard:
        common["rho_0"] = 0.05
    if shape in ("box", "cylinder"):
        along = hand + rng.uniform(0.4, 0.7) * (target - hand)
        centre = along + rng.normal(scale=0.03, size=3)
        if shape == "box":
            size = rng.uniform([0.05, 0.2, 0.02], [0.2, 0.5, 0.08]).tolist()
            return {
                **common,
                "primitive": "box",
                "size": size,
                "pose": {"position": centre.tolist(), "rpy": [0, 0, rng.uniform(-0.5, 0.5)]},
            }
        size = [float(rng.uniform(0.02, 0.05)), float(rng.uniform(0.2, 0.5))]
        axis = rng.normal(size=3)
        return {
            **common,
            "primitive": "cylinder",
            "size": size,
            "pose": {"position": centre.tolist(), "axis": (axis / np.linalg.norm(axis)).tolist()},
        }
    if shape == "shelf":
        above = target + [0.0, 0.0, rng.uniform(0.06, 0.12)]
        return {
            **common,
            "primitive": "box",
            "size": [0.35, 0.6, 0.02],
            "pose": {"position": (above + [rng.uniform(0.0, 0.15), 0, 0]).tolist()},
        }
    # An open crate whose floor lies below the target: 4 walls and a floor.
    w, d, h, t = rng.uniform(0.25, 0.4), rng.uniform(0.25, 0.4), rng.uniform(0.15, 0.25), 0.015
    floor = target - [0.0, 0.0, rng.uniform(0.05, 0.1)]
    parts = [
        {
            "name": "floor",
            "primitive": "box",
            "size": [w, d, t],
            "pose": {"position": [0, 0, -t / 2]},
        },
        {
            "name": "near",
            "primitive": "box",
            "size": [t, d, h],
            "pose": {"position": [-w / 2, 0, h / 2]},
        },
        {
            "name": "far",
            "primitive": "box",
            "size": [t, d, h],
            "pose": {"position": [w / 2, 0, h / 2]},
        },
        {
            "name": "left",
            "primitive": "box",
            "size": [w, t, h],
            "pose": {"position": [0, d / 2, h / 2]},
        },
        {
            "name": "right",
            "primitive": "box",
            "size": [w, t, h],
            "pose": {"position": [0, -d / 2, h / 2]},
        },
    ]
    return {**common, "pose": {"position": floor.tolist()}, "parts": parts}


def make_tasks(count: int, seed: int) -> list[Task]:
    """``count`` seeded obstacle tasks whose targets are clear of their obstacles."""
    rng = np.random.default_rng(seed)
    base = peers.reach_task()
    human = base.human
    hand = human.frame_position(human.neutral, "right_grip")
    targets = peers.random_targets(base, 50 * count, seed)
    tasks: list[Task] = []
    for target in targets:
        if len(tasks) == count:
            break
        if target[0] < 0.25 or target[2] < -0.3:  # in front of the body, not at the feet
            continue
        spec = {
            "human": "full_body",
            "goals": [
                {
                    "kind": "position",
                    "frame": "right_grip",
                    "target": target.tolist(),
                    "hard": True,
                    "tolerance": 1e-4,
                }
            ],
            "costs": [{"kind": "discomfort"}],
            "obstacles": [_obstacle(rng, hand, target)],
        }
        task = Task.from_dict(spec, name=f"obstacle-{len(tasks)}")
        if not _target_clear(task, target):
            continue
        tasks.append(task)
    return tasks


def _target_clear(task: Task, target: np.ndarray) -> bool:
    """Whether a 4 cm ball around the target keeps the obstacle's margin."""
    for obstacle in task.obstacles:
        for found in obstacle.segment_distances(target, target, 0.04):
            if found is not None and found.distance < obstacle.margin:
                return False
    return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--count", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--no-record", action="store_true")
    args = parser.parse_args()
    tasks = make_tasks(args.count, args.seed)
    rows: dict[str, list[dict]] = {name: [] for name in SOLVERS}
    for task in tasks:
        out = {}
        for options in SOLVERS.values():
            posture.solve(task, **options)  # warm-up: the structures' first build
        for name, options in SOLVERS.items():
            times = []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                res = posture.solve(task, **options)
                times.append(time.perf_counter() - t0)
            out[name] = {
                "ms": 1e3 * statistics.median(times),
                "reached": bool(res.reached),
                "clear": bool(res.info.get("clear", True)),
                "objective": float(res.objective),
                "path": res.info.get("path", ""),
                "hard": bool(task.obstacles[0].hard),
                "shape": task.obstacles[0].name,
            }
        ok = [o["objective"] for o in out.values() if o["reached"] and o["clear"]]
        best = min(ok) if ok else np.nan
        for name, o in out.items():
            o["near_best"] = bool(
                o["reached"] and o["clear"] and o["objective"] <= best + 1e-3 * abs(best)
            )
            rows[name].append(o)
    summary = []
    for name, entries in rows.items():
        ms = [e["ms"] for e in entries]
        summary.append(
            {
                "solver": name,
                "tasks": len(entries),
                "median_ms": statistics.median(ms),
                "p90_ms": float(np.percentile(ms, 90)),
                "max_ms": max(ms),
                "reached": sum(e["reached"] for e in entries) / len(entries),
                "clear": sum(e["clear"] for e in entries) / len(entries),
                "near_best": sum(e["near_best"] for e in entries) / len(entries),
            }
        )
    paths = {}
    for e in rows["projection"]:
        paths.setdefault(e["path"], []).append(e["ms"])
    path_rows = [
        {"solver": p, "tasks": len(v), "median_ms": statistics.median(v)}
        for p, v in sorted(paths.items())
    ]
    hard_rows = []
    for hard in (True, False):
        for name in SOLVERS:
            sel = [e["ms"] for e in rows[name] if e["hard"] == hard]
            if sel:
                hard_rows.append(
                    {
                        "solver": f"{name} ({'hard' if hard else 'soft'})",
                        "tasks": len(sel),
                        "median_ms": statistics.median(sel),
                    }
                )
    columns = [
        ("solver", "solver", ""),
        ("tasks", "tasks", "d"),
        ("median_ms", "median [ms]", ".2f"),
        ("p90_ms", "p90 [ms]", ".2f"),
        ("max_ms", "max [ms]", ".1f"),
        ("reached", "reached", "%"),
        ("clear", "clear", "%"),
        ("near_best", "within 1e-3 of best", "%"),
    ]
    path_columns = [("solver", "projection path", ""), *COUNT_COLUMNS]
    kind_columns = [("solver", "solver", ""), *COUNT_COLUMNS]
    for rows_, columns_ in (
        (summary, columns),
        (path_rows, path_columns),
        (hard_rows, kind_columns),
    ):
        print("\n".join(peers.markdown(rows_, columns_)))
        print()
    if not args.no_record:
        record = peers.RunRecord("obstacle_suite", {**vars(args)})
        record.add_table(
            "obstacle_suite",
            "Randomised obstacle tasks",
            summary,
            ("projection", "median_ms"),
            columns,
            ("median_ms", "p90_ms"),
        )
        record.add_table(
            "obstacle_paths", "Projection paths", path_rows, ("compiled", "median_ms"), path_columns
        )
        record.add_table(
            "obstacle_kinds",
            "Hard and soft obstacles",
            hard_rows,
            ("projection (hard)", "median_ms"),
            kind_columns,
        )
        print("recorded", record.save())


if __name__ == "__main__":
    main()
