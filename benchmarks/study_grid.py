"""Reach-study grid benchmark: targets per second of wall time, beside pink, and agreement.

Grid: a box lattice over the region in front of and around the right shoulder (x 0..0.8,
y -0.8..0.2, z -0.4..0.8 m from the pelvis) whose step is chosen so that it holds about
``--targets`` targets (10,000 by default). Task: the catalogue's ``reach_right_hand``
(full_body, right grip within 0.1 mm as a hard goal, quadratic discomfort, 13 active
joints). Every run goes the same way: the study's serpentine sweep order, its chunks
(``--chunk`` targets, the first of each cold), warm starts from the solved neighbour, a
local process pool of ``--workers`` processes (default: every core), wall time from start
to the last row (worker start-up included on every side).

- posture: ``run_study`` once per method of ``--methods`` (default ``projection,ipopt``),
  rows into a SQLite store as ``posture study`` does;
- pink (``pin-pink`` with ``daqp``): :class:`peers.PinkPeer` built once per worker (the
  reduced 13-joint model, one Configuration, LM damping, the stall stop), each target
  warm-started from the previous one's posture when that was reached and retried from
  the start posture when a warm attempt misses (as the study does); nothing is stored.

Agreement: a seeded random subset of ``--agreement`` targets (500) is solved by an
independent solver (``--agree-with``: ``ipopt``, IPOPT cold, i.e. no SQP predictor and no
previous solution, from the task's start; or ``pink``), one target at a time, and judged
directly on Pinocchio (grip within the tolerance, limits held); its reached/unreached
verdicts are compared with each study's rows.

Each run is recorded under ``benchmarks/runs/`` (unless ``--no-record``);
``benchmarks/tables.py`` writes the RESULTS.md tables from the records of a commit.

Run (the issue's figure): ``.venv/bin/python benchmarks/study_grid.py``; a quick check:
``--targets 200 --agreement 50``.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))
from peers import PinkPeer, RunRecord, markdown  # noqa: E402

import posture  # noqa: E402
from posture.study.chunks import plan_chunks  # noqa: E402
from posture.study.runner import run_study  # noqa: E402
from posture.study.spec import Study  # noqa: E402
from posture.study.store import ResultStore  # noqa: E402
from posture.task import Task  # noqa: E402

TASK = "reach_right_hand"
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


def study_for(targets: int, method: str, chunk: int) -> Study:
    mapping = {
        "name": f"bench-{targets}",
        "task": TASK,
        "grid": {
            "kind": "box",
            "start": START.tolist(),
            "stop": STOP.tolist(),
            "step": grid_step(targets),
        },
        # A warm attempt is one local solve; the cold solve that follows a failed one keeps
        # the solver's fallback starts (what `posture study` users are advised to set).
        "solver": {"chunk": chunk, "warm_options": {"starts": 1}},
        "methods": [method],
    }
    return Study.from_dict(mapping, source=str(Path(__file__).resolve()), name="bench")


# Worker-side peers (one per process, built on first use or by the pool's initializer) ----

_WORKER: dict = {}


def _task() -> Task:
    if "task" not in _WORKER:
        _WORKER["task"] = Task.from_toml(TASK)
    return _WORKER["task"]


def _pink() -> PinkPeer:
    if "pink" not in _WORKER:
        _WORKER["pink"] = PinkPeer(_task())
    return _WORKER["pink"]


def _pink_init() -> None:
    _pink()


def _verdict(task: Task, q: np.ndarray, target: np.ndarray) -> bool:
    """Reached and within limits, judged on Pinocchio alone (not posture's Goal.reached)."""
    human = task.human
    model = human.model
    if "data" not in _WORKER:
        _WORKER["data"] = model.createData()
        _WORKER["fid"] = model.getFrameId(task.goals[0].frame)
    data, fid = _WORKER["data"], _WORKER["fid"]
    pin.framesForwardKinematics(model, data, q)
    distance = float(np.linalg.norm(data.oMf[fid].translation - target))
    held = bool(np.all(q >= model.lowerPositionLimit - 1e-9))
    held = held and bool(np.all(q <= model.upperPositionLimit + 1e-9))
    return distance <= task.goals[0].tolerance + 1e-9 and held


def pink_chunk(
    points: list[tuple[float, float, float]],
) -> list[tuple[bool, float, bool, np.ndarray]]:
    """Solve a chunk with pink in sweep order: (reached, seconds, retried, q) per target."""
    peer = _pink()
    start = peer.task.initial
    out = []
    q_warm = None
    for point in points:
        peer.set_target(point)
        t0 = time.perf_counter()
        q, extra = peer.solve(q_warm)
        retried = q_warm is not None and not extra["pink_reached"]
        if retried:  # a failed warm attempt: once more from the start, as the study does
            q, extra = peer.solve(start)
        elapsed = time.perf_counter() - t0
        reached = extra["pink_reached"] and peer.task.human.within_limits(q, tol=1e-9)
        q_warm = q if reached else None
        out.append((reached, elapsed, retried, q))
    return out


def run_pink(study: Study, workers: int) -> dict:
    chunks = plan_chunks(study)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers, initializer=_pink_init) as pool:
        results = list(pool.map(pink_chunk, [list(c.points) for c in chunks]))
    wall = time.perf_counter() - t0
    flat = [r for res in results for r in res]
    task = _task()  # after the timer: posture's objective of pink's reached postures
    return {
        "wall_s": wall,
        "reached": [ok for ok, _, _, _ in flat],
        "solve_s": float(sum(t for _, t, _, _ in flat)),
        "solve_ms_median": 1e3 * float(np.median([t for _, t, _, _ in flat])),
        "retried": int(sum(r for _, _, r, _ in flat)),
        "objective_median": float(
            np.median([task.evaluate(q).objective for ok, _, _, q in flat if ok] or [np.nan])
        ),
    }


def independent_verdict(job: tuple[str, tuple[float, float, float]]) -> bool:
    """One target solved by the independent solver, cold from the task's start."""
    solver, point = job
    target = np.array(point, dtype=float)
    task = _task()
    if solver == "pink":
        peer = _pink()
        peer.set_target(target)
        q, _ = peer.solve()
    else:
        # IPOPT with no help: no SQP predictor, no previous solution.
        q = posture.solve(task.with_goal_target(0, target), method="ipopt", initial_guess=False).q
    return _verdict(task, q, target)


def independent(study: Study, solver: str, count: int, workers: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    picks = rng.choice(study.grid.count, size=min(count, study.grid.count), replace=False)
    jobs = [(solver, tuple(float(v) for v in study.grid.points[i])) for i in picks]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers) as pool:
        verdicts = list(pool.map(independent_verdict, jobs, chunksize=8))
    return {
        "picks": [int(i) for i in picks],
        "verdicts": verdicts,
        "wall_s": time.perf_counter() - t0,
    }


def agreement(store: Path, check: dict) -> dict:
    with ResultStore.open(store) as db:
        rows = {r["idx"]: r for r in db.rows()}
    mine = [bool(rows[i]["reached"]) for i in check["picks"]]
    theirs = check["verdicts"]
    return {
        "agree": float(np.mean([a == b for a, b in zip(mine, theirs, strict=True)])),
        "study_only": int(sum(a and not b for a, b in zip(mine, theirs, strict=True))),
        "other_only": int(sum(b and not a for a, b in zip(mine, theirs, strict=True))),
    }


def run_posture(study: Study, store: Path, workers: int) -> dict:
    t0 = time.perf_counter()
    run = run_study(study, store, workers=workers, progress=False)
    wall = time.perf_counter() - t0
    with ResultStore.open(store) as db:
        rows = list(db.rows())
    return {
        "wall_s": wall,
        "reached": int(run.reached),
        "solve_s": float(sum(r["time_s"] for r in rows)),
        "solve_ms_median": 1e3 * float(np.median([r["time_s"] for r in rows])),
        "warm": int(sum(r["start"] == "warm" for r in rows)),
        "cold": int(sum(r["start"] == "cold" for r in rows)),
        "retried": int(sum((r["tries"] or 0) > 1 for r in rows)),
        "unreached_solve_s": float(sum(r["time_s"] for r in rows if not r["reached"])),
        "objective_median": float(
            np.median([r["objective"] for r in rows if r["reached"]] or [np.nan])
        ),
    }


COLUMNS = [
    ("solver", "solver", ""),
    ("wall_s", "wall [s]", ".2f"),
    ("targets_per_s", "targets/s (wall)", ".1f"),
    ("solve_ms_median", "median solve [ms]", ".3f"),
    ("solve_ms_mean", "mean solve [ms] (summed over workers / targets)", ".3f"),
    ("reached", "reached", "%"),
    ("objective_median", "median objective (reached)", ".4f"),
    ("ratio_pink", "throughput / pink", ".2f"),
    ("agreement", "agreement with the independent solver", "%"),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--targets", type=int, default=10_000)
    parser.add_argument("--methods", default="projection,ipopt", help="posture methods")
    parser.add_argument("--workers", type=int, default=None, help="default: every core")
    parser.add_argument("--chunk", type=int, default=32)
    parser.add_argument("--agreement", type=int, default=500, help="targets (0: skip)")
    parser.add_argument("--agree-with", choices=("ipopt", "pink"), default="ipopt")
    parser.add_argument("--seed", type=int, default=0, help="seed of the agreement subset")
    parser.add_argument("--no-pink", action="store_true")
    parser.add_argument("--no-record", action="store_true", help="do not write a run record")
    args = parser.parse_args()
    args.methods = [m for m in args.methods.split(",") if m]
    args.workers = args.workers or len(os.sched_getaffinity(0))
    workers = args.workers

    record = RunRecord("study_grid", {**vars(args)})
    studies = {m: study_for(args.targets, m, args.chunk) for m in args.methods}
    first = studies[args.methods[0]]
    n = first.grid.count
    rows, notes = [], []
    with tempfile.TemporaryDirectory() as tmp:
        results = {}
        for method, study in studies.items():
            store = Path(tmp) / f"bench-{method}.sqlite"
            results[method] = (run_posture(study, store, workers), store)
        check = (
            independent(first, args.agree_with, args.agreement, workers, args.seed)
            if args.agreement
            else None
        )
        for method, (res, store) in results.items():
            row = {
                "solver": f"posture {method} (`posture study`, SQLite store)",
                "wall_s": res["wall_s"],
                "targets_per_s": n / res["wall_s"],
                "solve_ms_median": res["solve_ms_median"],
                "solve_ms_mean": 1e3 * res["solve_s"] / n,
                "reached": res["reached"] / n,
                "objective_median": res["objective_median"],
            }
            if check is not None:
                agree = agreement(store, check)
                row["agreement"] = agree["agree"]
                notes.append(
                    f"posture {method}: {res['warm']} rows kept a warm start, {res['cold']} a "
                    f"cold one, {res['retried']} targets solved twice; "
                    f"{res['unreached_solve_s']:.1f} s of the {res['solve_s']:.1f} s summed "
                    f"solve time went to the {n - res['reached']} unreached targets; against "
                    f"{args.agree_with}: {agree['study_only']} reached only by the study, "
                    f"{agree['other_only']} only by {args.agree_with}."
                )
            rows.append(row)
    if check is not None:
        label = (
            "IPOPT cold (no SQP predictor, no previous solution)"
            if args.agree_with == "ipopt"
            else "pink (reduced model, stall stop, cold from the start)"
        )
        notes.append(
            f"Agreement: {len(check['picks'])} random targets (seed {args.seed}) solved by "
            f"{label}, judged on Pinocchio (grip within 0.1 mm, limits held); it reached "
            f"{100 * np.mean(check['verdicts']):.1f} % of them in {check['wall_s']:.1f} s."
        )
    if not args.no_pink:
        pk = run_pink(first, workers)
        rows.append(
            {
                "solver": "pink + daqp (reduced model, same chunks and warm starts, no store)",
                "wall_s": pk["wall_s"],
                "targets_per_s": n / pk["wall_s"],
                "solve_ms_median": pk["solve_ms_median"],
                "solve_ms_mean": 1e3 * pk["solve_s"] / n,
                "reached": float(np.mean(pk["reached"])),
                "objective_median": pk["objective_median"],
            }
        )
        notes.append(f"pink: {pk['retried']} warm attempts missed and were retried cold.")
        for row in rows:
            row["ratio_pink"] = row["targets_per_s"] / rows[-1]["targets_per_s"]
    title = (
        f"Study grid: {n} targets, right grip of full_body, hard reach 0.1 mm, quadratic "
        f"discomfort; {workers} workers, step {grid_step(args.targets) * 1000:.1f} mm, chunk "
        f"{args.chunk}, serpentine sweep with warm starts"
    )
    key = (rows[0]["solver"], "wall_s")
    record.add_table(
        "study",
        title,
        rows,
        key,
        columns=COLUMNS,
        spread=("targets_per_s", "ratio_pink"),
        notes=notes,
    )
    print("\n".join([f"### {title}", "", *markdown(rows, COLUMNS), "", *notes]))
    if not args.no_record:
        print(f"recorded: {record.save()}")


if __name__ == "__main__":
    main()
