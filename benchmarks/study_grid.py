"""Reach-study grid benchmark: targets per second of wall time, beside pink, and agreement.

Grid: a box lattice over the issue's region in front of and around the right shoulder
(x 0..0.8, y -0.8..0.2, z -0.4..0.8 m from the pelvis) whose step is chosen so that it holds
about ``--targets`` targets (10,000 by default). Task: the catalogue's ``reach_right_hand``
(full_body, right grip within 0.1 mm as a hard goal, quadratic discomfort). Both runs go the
same way on this machine: the study's serpentine sweep order, its chunks (``--chunk``
targets, the first of each cold), warm starts from the solved neighbour, a local process pool
of ``--workers`` processes (default: every core), wall time from start to the last row.

- posture: ``run_study`` with ``--method`` (default: the task's, ``projection``), rows into
  a SQLite store as ``posture study`` does;
- pink (``pin-pink`` with ``daqp``): a FrameTask on the grip plus a PostureTask towards
  neutral, iterated as differential IK until the grip is within 0.1 mm (at most 500
  steps), each target warm-started from the previous one's final posture when it was reached;
  nothing is stored.

Agreement: a seeded random subset of ``--agreement`` targets (500) is solved cold by posture's
SLSQP baseline, one target at a time, and its reached/unreached verdicts are compared with the
study's rows (the issue asks for >= 99 %).

Run (the issue's figure): ``.venv/bin/python benchmarks/study_grid.py --write``; a quick check:
``--targets 200``. ``--write`` appends the table to ``benchmarks/RESULTS.md``.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pinocchio as pin

import posture
from posture.study.chunks import plan_chunks
from posture.study.runner import run_study
from posture.study.spec import Study
from posture.study.store import ResultStore

RESULTS = Path(__file__).with_name("RESULTS.md")
FRAME = "right_grip"
TOLERANCE = 1e-4  # [m]
START = np.array([0.0, -0.8, -0.4])  # [m]
STOP = np.array([0.8, 0.2, 0.8])  # [m]


def grid_step(targets: int) -> float:
    """The largest lattice step [m] whose box over START..STOP holds >= ``targets`` targets."""
    extent = STOP - START

    def count(step: float) -> float:
        return float(np.prod(np.floor(extent / step + 1e-9) + 1))

    lo, hi = 1e-4, float(extent.max()) * 2.0  # count(lo) >= targets > count(hi)
    for _ in range(80):  # the count is monotone in the step: bisect
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if count(mid) >= targets else (lo, mid)
    return lo


def study_for(targets: int, method: str | None, chunk: int) -> Study:
    mapping = {
        "name": f"bench-{targets}",
        "task": "reach_right_hand",
        "grid": {
            "kind": "box",
            "start": START.tolist(),
            "stop": STOP.tolist(),
            "step": grid_step(targets),
        },
        # A warm attempt is one local solve; the cold solve that follows a failed one keeps
        # the solver's fallback starts (what `posture study` users are advised to set).
        "solver": {"chunk": chunk, "warm_options": {"starts": 1}},
    }
    if method:
        mapping["methods"] = [method]
    return Study.from_dict(mapping, source=str(Path(__file__).resolve()), name="bench")


# pink, in worker processes -------------------------------------------------------------

_PINK: dict = {}


def _pink_setup() -> dict:
    if not _PINK:
        human = posture.load_human("full_body")
        _PINK["human"] = human
        _PINK["fid"] = human.frame_id(FRAME)
    return _PINK


def pink_chunk(points: list[tuple[float, float, float]]) -> list[tuple[bool, float]]:
    """Solve a chunk with pink in sweep order; returns (reached, seconds) per target."""
    import pink
    from pink.tasks import FrameTask, PostureTask

    ctx = _pink_setup()
    human, fid = ctx["human"], ctx["fid"]
    model = human.model
    out = []
    q_start = human.neutral.copy()
    for point in points:
        t0 = time.perf_counter()
        target = np.array(point)
        configuration = pink.Configuration(model, model.createData(), q_start.copy())
        frame_task = FrameTask(FRAME, position_cost=1.0, orientation_cost=0.0)
        frame_task.set_target(pin.SE3(np.eye(3), target))
        posture_task = PostureTask(cost=1e-3)
        posture_task.set_target(human.neutral)
        reached = False
        for _ in range(500):
            if np.linalg.norm(configuration.data.oMf[fid].translation - target) <= TOLERANCE:
                reached = True
                break
            velocity = pink.solve_ik(
                configuration, [frame_task, posture_task], 1.0, solver="daqp", safety_break=False
            )
            configuration.integrate_inplace(velocity, 1.0)
        reached = reached and human.within_limits(configuration.q, tol=1e-9)
        # Warm start the next target from this one when it was reached, as the study does.
        q_start = configuration.q.copy() if reached else human.neutral.copy()
        out.append((reached, time.perf_counter() - t0))
    return out


def run_pink(study: Study, workers: int) -> tuple[float, list[bool]]:
    chunks = plan_chunks(study)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers) as pool:
        results = list(pool.map(pink_chunk, [list(c.points) for c in chunks]))
    wall = time.perf_counter() - t0
    return wall, [ok for res in results for ok, _ in res]


# SLSQP agreement -----------------------------------------------------------------------


def _slsqp_verdict(target: tuple[float, float, float]) -> bool:
    from posture.task import Task

    if "task" not in _PINK:
        _PINK["task"] = Task.from_toml("reach_right_hand")
    task = _PINK["task"].with_goal_target(0, target)
    return bool(posture.solve(task, method="slsqp").reached)


def agreement(study: Study, store: Path, count: int, workers: int, seed: int) -> dict:
    with ResultStore.open(store) as db:
        rows = {r["idx"]: r for r in db.rows()}
    rng = np.random.default_rng(seed)
    picks = rng.choice(study.grid.count, size=min(count, study.grid.count), replace=False)
    targets = [tuple(float(v) for v in study.grid.points[i]) for i in picks]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers) as pool:
        verdicts = list(pool.map(_slsqp_verdict, targets, chunksize=8))
    wall = time.perf_counter() - t0
    mine = [bool(rows[int(i)]["reached"]) for i in picks]
    same = [a == b for a, b in zip(mine, verdicts, strict=True)]
    return {
        "count": len(picks),
        "agree": float(np.mean(same)),
        "study_only": int(sum(a and not b for a, b in zip(mine, verdicts, strict=True))),
        "slsqp_only": int(sum(b and not a for a, b in zip(mine, verdicts, strict=True))),
        "slsqp_wall_s": wall,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--targets", type=int, default=10_000)
    parser.add_argument("--method", default=None, help="posture method (default: the task's)")
    parser.add_argument("--workers", type=int, default=None, help="default: every core")
    parser.add_argument("--chunk", type=int, default=32)
    parser.add_argument("--agreement", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-pink", action="store_true")
    parser.add_argument("--write", action="store_true", help="append to benchmarks/RESULTS.md")
    args = parser.parse_args()

    workers = args.workers or len(os.sched_getaffinity(0))
    study = study_for(args.targets, args.method, args.chunk)
    method = study.methods[0]
    with tempfile.TemporaryDirectory() as tmp:
        store = Path(tmp) / "bench.sqlite"
        t0 = time.perf_counter()
        run = run_study(study, store, workers=workers, progress=False)
        wall = time.perf_counter() - t0
        with ResultStore.open(store) as db:
            rows = list(db.rows())
        starts = {s: sum(r["start"] == s for r in rows) for s in ("warm", "cold")}
        retried = sum((r["tries"] or 0) > 1 for r in rows)
        solve_s = {
            verdict: sum(r["time_s"] for r in rows if r["reached"] == verdict)
            for verdict in (True, False)
        }
        unreached = sum(not r["reached"] for r in rows)
        agree = (
            agreement(study, store, args.agreement, workers, args.seed) if args.agreement else None
        )
    pink_wall, pink_reached = (None, []) if args.no_pink else run_pink(study, workers)

    n = study.grid.count
    lines = [
        f"### Study grid: {n} targets, right grip of full_body, hard reach 0.1 mm, "
        f"quadratic discomfort",
        "",
        f"Machine: {platform.machine()}, {os.cpu_count()} cores ({workers} workers), Python "
        f"{platform.python_version()}, pin {pin.__version__}; date {dt.date.today().isoformat()}"
        f"; box {START.tolist()}..{STOP.tolist()} m, step {grid_step(args.targets) * 1000:.1f} "
        f"mm, chunk {args.chunk}, serpentine sweep with warm starts.",
        "",
        "| solver | wall [s] | targets/s (wall) | reached |",
        "|---|---|---|---|",
        f"| posture {method} (`posture study`, SQLite store) | {wall:.2f} | {n / wall:.1f} | "
        f"{100 * run.reached / n:.1f} % |",
    ]
    if pink_wall is not None:
        lines.append(
            f"| pink + daqp (same chunks and warm starts, no store) | {pink_wall:.2f} | "
            f"{n / pink_wall:.1f} | {100 * np.mean(pink_reached):.1f} % |"
        )
    lines += [
        "",
        f"posture rows: {starts['warm']} kept a warm start, {starts['cold']} a cold one; "
        f"{retried} targets were solved twice (warm start failed or its cost jumped). "
        f"Solve time (summed over workers): {solve_s[True]:.1f} s for the {n - unreached} "
        f"reached targets, {solve_s[False]:.1f} s for the {unreached} unreached ones.",
    ]
    if agree is not None:
        lines.append(
            f"Reached/unreached agreement with cold SLSQP on {agree['count']} random targets: "
            f"{100 * agree['agree']:.1f} % ({agree['study_only']} reached only by the study, "
            f"{agree['slsqp_only']} only by SLSQP; SLSQP took {agree['slsqp_wall_s']:.1f} s)."
        )
    text = "\n".join(lines) + "\n"
    print(text)
    if args.write:
        with open(RESULTS, "a") as stream:
            stream.write("\n" + text)


if __name__ == "__main__":
    main()
