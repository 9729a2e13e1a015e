"""Reach-suite benchmark: posture's solvers side by side with pink, SciPy SLSQP and IPOPT.

Task: the right grip of ``full_body`` within 0.1 mm (a hard goal), quadratic discomfort with
the default weights, start at neutral; 13 active joints (trunk and right arm). Suites
(``--suites``, both by default, each seeded by ``--seed``):

- ``random``: the grip at uniformly random in-limits postures of the 13 joints, nothing
  filtered (:func:`peers.random_targets`): targets the benchmark does not choose;
- ``front``: the suite of the earlier RESULTS.md sections, the same draws kept only when
  the grip is more than 0.15 m in front of the pelvis (:func:`peers.make_targets`).

Solvers, interleaved target by target so that machine noise hits all alike, each set up
once before the first timing and warmed by one untimed solve (posture caches its compiled
task structures per human; the peers keep their models, data and pink Configuration):

- ``posture <method>`` for each of ``--methods`` (default ``projection``);
- ``posture ipopt`` (its defaults: the SQP predictor's start) and ``posture ipopt cold (no
  predictor)`` (``initial_guess = False``, no previous solution), unless ``--no-ipopt``;
- ``pink + daqp``: :class:`peers.PinkPeer`, a reduced model of the 13 joints, one
  Configuration, FrameTask + PostureTask towards the neutral, stall stop;
- ``scipy SLSQP``: :class:`peers.ScipySlsqpPeer`, plain SLSQP on Pinocchio.

Every final posture is judged by posture's :meth:`Task.evaluate`: success (reached and
limits held), the objective (discomfort) of the successful solves, the share of targets
within 1e-3 relative of the best objective any solver found, and the medians' ratios to
pink and to SLSQP. pink's own stop verdicts are listed below its table.

Each run is recorded under ``benchmarks/runs/`` (unless ``--no-record``);
``benchmarks/tables.py`` writes the RESULTS.md tables from the records of a commit.

Run: ``.venv/bin/python benchmarks/reach_suite.py --targets 200``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import peers  # noqa: E402
from peers import (  # noqa: E402
    IPOPT_RUNNERS,
    Outcome,
    PinkPeer,
    PostureRunner,
    RunRecord,
    ScipySlsqpPeer,
    make_targets,
    markdown,
    random_targets,
    summarise,
)

import posture  # noqa: E402
from posture import Task  # noqa: E402

__all__ = ["make_targets"]  # re-exported for older callers

PINK = "pink + daqp"
SLSQP = "scipy SLSQP"
SUITES = ("random", "front")


def suite_targets(task: Task, suite: str, count: int, seed: int) -> np.ndarray:
    if suite == "random":
        return random_targets(task, count, seed)
    if suite == "front":
        return make_targets(task.human, count, seed)
    raise SystemExit(f"--suites: unknown suite '{suite}'; valid: {', '.join(SUITES)}")


def solvers(task: Task, methods: list[str], ipopt: bool, compile_ipopt: bool) -> dict:
    """Label -> ``run(task) -> Outcome``, every peer set up here (outside the timers)."""
    out = {f"posture {m}": PostureRunner(m).run for m in methods}
    if ipopt:
        for label, options in IPOPT_RUNNERS.items():
            out[label] = PostureRunner("ipopt", compile=compile_ipopt, **options).run
    out[PINK] = PinkPeer(task).run
    out[SLSQP] = ScipySlsqpPeer(task).run
    return out


def pink_notes(outcomes: list[Outcome]) -> str:
    stops = {r: sum(o.extra["stop"] == r for o in outcomes) for r in ("reached", "stalled")}
    stops["max_steps"] = len(outcomes) - sum(stops.values())
    steps = [o.extra["steps"] for o in outcomes]
    objective = np.median([o.objective for o in outcomes])
    return (
        f"pink: its own verdict reached on {stops['reached']} of {len(outcomes)} targets, "
        f"stalled on {stops['stalled']}, hit 500 steps on {stops['max_steps']}; a median of "
        f"{np.median(steps):.0f} steps (max {max(steps)}); median discomfort of every final "
        f"posture (posture's Task.evaluate) {objective:.4f}."
    )


def run_suite(
    suite: str, task: Task, args: argparse.Namespace
) -> tuple[list[dict], list[str], str]:
    targets = suite_targets(task, suite, args.targets, args.seed)
    tasks = [task.with_goal_target(0, t) for t in targets]  # set-up, outside the timers
    runs = solvers(task, args.methods, not args.no_ipopt, args.ipopt_compile)
    for run in runs.values():
        run(tasks[0])  # warm-up: caches, NLP builds, kernels
    outcomes: dict[str, list[Outcome]] = {name: [] for name in runs}
    for i, t in enumerate(tasks):
        for name, run in runs.items():
            outcomes[name].append(run(t))
        print(f"  {suite}: {i + 1}/{len(tasks)}", file=sys.stderr, end="\r")
    print(file=sys.stderr)
    rows = summarise(outcomes, {"pink": PINK, "slsqp": SLSQP})
    notes = [pink_notes(outcomes[PINK])]
    for row in rows:
        if "statuses" in row:
            notes.append(
                f"{row['solver']} statuses: "
                + ", ".join(f"{k} {v}" for k, v in sorted(row["statuses"].items()))
            )
    title = (
        f"Reach suite `{suite}`: {len(tasks)} targets (seed {args.seed}), right grip of "
        "full_body, hard reach 0.1 mm, quadratic discomfort"
    )
    return rows, notes, title


PAPER_SECONDS = {"zb1989_fig4": 2.6, "zb1989_fig5": 13.0, "zb1989_fig6_box": 2.0}


def zhao_badler_scenarios(methods: list[str], repeats: int) -> list[dict]:
    """Median time of the paper's three scenarios (the paper: Jack on an IRIS 4D/70GT)."""
    rows = []
    for name, paper in PAPER_SECONDS.items():
        task = Task.from_toml(name)
        row = {"solver": name, "dof": int(task.active.size), "paper_s": paper}
        for method in methods:
            posture.solve(task, method=method)  # warm-up
            times, res = [], None
            for _ in range(repeats):
                res = posture.solve(task, method=method)
                times.append(res.time_s)
            row[f"{method}_ms"] = 1e3 * float(np.median(times))
            row[f"{method}_reached"] = bool(res.reached)
        rows.append(row)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--targets", type=int, default=200, help="targets per suite")
    parser.add_argument("--suites", default=",".join(SUITES), help="comma-separated")
    parser.add_argument("--methods", default="projection", help="posture methods, comma-separated")
    parser.add_argument("--seed", type=int, default=0, help="seed of the targets")
    parser.add_argument("--no-ipopt", action="store_true", help="skip the two IPOPT rows")
    parser.add_argument(
        "--ipopt-compile", action="store_true", help="IPOPT rows with compile = true (C code)"
    )
    parser.add_argument(
        "--zb-repeats", type=int, default=20, help="solves of each Zhao-Badler scenario (0: skip)"
    )
    parser.add_argument("--no-record", action="store_true", help="do not write a run record")
    args = parser.parse_args()
    args.methods = [m for m in args.methods.split(",") if m]

    record = RunRecord("reach_suite", {**vars(args)})
    task = peers.reach_task()
    key = (f"posture {args.methods[0]}", "median_ms")
    out = []
    for suite in [s for s in args.suites.split(",") if s]:
        rows, notes, title = run_suite(suite, task, args)
        record.add_table(
            suite, title, rows, key, spread=("median_ms", "ratio_pink", "ratio_slsqp"), notes=notes
        )
        out += [f"### {title}", "", *markdown(rows, peers.SOLVER_COLUMNS), "", *notes, ""]
    if args.zb_repeats:
        rows = zhao_badler_scenarios(args.methods, args.zb_repeats)
        columns = [("solver", "scenario", ""), ("dof", "DOF", ""), ("paper_s", "paper [s]", "")]
        for m in args.methods:
            columns += [(f"{m}_ms", f"{m} [ms]", ".2f"), (f"{m}_reached", f"{m} reached", "")]
        title = f"Zhao-Badler 1989 scenarios, median of {args.zb_repeats} solves"
        record.add_table(
            "zhao_badler",
            title,
            rows,
            ("zb1989_fig4", f"{args.methods[0]}_ms"),
            columns=columns,
            spread=[f"{m}_ms" for m in args.methods],
        )
        out += [f"### {title}", "", *markdown(rows, columns), ""]
    print("\n".join(out))
    if not args.no_record:
        print(f"recorded: {record.save()}")


if __name__ == "__main__":
    main()
