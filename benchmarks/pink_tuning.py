"""How pink's benchmark set-up was chosen: LM damping, PostureTask cost, stall window.

Tuning targets (seed ``--seed``, 11 by default: no suite of ``reach_suite.py`` uses it):
``--targets`` of the ``random`` suite and as many of the ``front`` suite, all reachable;
and as many unreachable ones (2 m from the right shoulder in random directions) that
show what the stall stop costs when a target cannot be reached. Rows:

- ``previous set-up``: what ``reach_suite.py`` did before issue 15: the full 36-joint
  model, a new ``pink.Configuration`` and tasks built inside the timer for each target,
  a uniform PostureTask cost of 1e-3, no LM damping, 500 steps, no stall stop;
- :class:`peers.PinkPeer` with each LM damping and PostureTask cost of a small grid
  (stall window 30), then each stall window at the chosen damping and cost.

Reported per row: success on the reachable targets (judged by posture's
:meth:`Task.evaluate`), median and p95 time and steps there, median discomfort of the
final postures, and the median time and steps on the unreachable targets.

Run: ``.venv/bin/python benchmarks/pink_tuning.py`` (recorded under ``benchmarks/runs/``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))
from peers import (  # noqa: E402
    FRAME,
    TOLERANCE,
    Outcome,
    PinkPeer,
    RunRecord,
    StallStop,
    judge,
    make_targets,
    markdown,
    random_targets,
    reach_task,
)

from posture import Task  # noqa: E402


def previous_setup(task: Task, target: np.ndarray) -> Outcome:
    """The reach suite's pink before issue 15 (36 joints, set-up timed, no stall stop)."""
    import pink
    from pink.tasks import FrameTask, PostureTask

    human = task.human
    model, fid = human.model, human.frame_id(FRAME)
    t0 = time.perf_counter()
    configuration = pink.Configuration(model, model.createData(), human.neutral.copy())
    frame_task = FrameTask(FRAME, position_cost=1.0, orientation_cost=0.0)
    frame_task.set_target(pin.SE3(np.eye(3), target))
    posture_task = PostureTask(cost=1e-3)
    posture_task.set_target(human.neutral)
    steps, reached = 0, False
    for _ in range(500):
        if np.linalg.norm(configuration.data.oMf[fid].translation - target) <= TOLERANCE:
            reached = True
            break
        velocity = pink.solve_ik(
            configuration, [frame_task, posture_task], 1.0, solver="daqp", safety_break=False
        )
        configuration.integrate_inplace(velocity, 1.0)
        steps += 1
    elapsed = time.perf_counter() - t0
    stop = "reached" if reached else "max_steps"
    return judge(task, configuration.q, elapsed, pink_reached=reached, steps=steps, stop=stop)


def unreachable_targets(task: Task, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    shoulder = task.human.frame_position(task.initial, "right_shoulder")
    directions = rng.normal(size=(count, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    return shoulder + 2.0 * directions


def row(label: str, reach: list[Outcome], far: list[Outcome]) -> dict:
    times = np.array([o.time_s for o in reach])
    return {
        "solver": label,
        "success": float(np.mean([o.success for o in reach])),
        "median_ms": 1e3 * float(np.median(times)),
        "p95_ms": 1e3 * float(np.percentile(times, 95)),
        "steps_median": float(np.median([o.extra["steps"] for o in reach])),
        "stalled": int(sum(o.extra["stop"] == "stalled" for o in reach)),
        "objective_median": float(np.median([o.objective for o in reach])),
        "far_median_ms": 1e3 * float(np.median([o.time_s for o in far])) if far else None,
        "far_steps_median": float(np.median([o.extra["steps"] for o in far])) if far else None,
        "far_reached": int(sum(o.reached for o in far)),
    }


LABEL = "reduced, lm_damping {lm:g}, posture cost {cost:g}, stall window {window}"
#: The benchmarks' set-up (:class:`peers.PinkPeer`'s defaults): the key row of the record.
CHOSEN = LABEL.format(lm=0.1, cost=1e-3, window=30)

COLUMNS = [
    ("solver", "set-up", ""),
    ("success", "success (reachable)", "%"),
    ("median_ms", "median [ms]", ".2f"),
    ("p95_ms", "p95 [ms]", ".2f"),
    ("steps_median", "median steps", ".0f"),
    ("stalled", "stalled (reachable)", ""),
    ("objective_median", "median discomfort", ".4f"),
    ("far_median_ms", "unreachable: median [ms]", ".2f"),
    ("far_steps_median", "unreachable: median steps", ".0f"),
    ("far_reached", "unreachable: reached", ""),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--targets", type=int, default=30, help="targets of each kind")
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--no-record", action="store_true", help="do not write a run record")
    args = parser.parse_args()

    task = reach_task()
    reach = np.vstack(
        [
            random_targets(task, args.targets, args.seed),
            make_targets(task.human, args.targets, args.seed),
        ]
    )
    far = unreachable_targets(task, args.targets, args.seed)
    reach_tasks = [task.with_goal_target(0, t) for t in reach]
    far_tasks = [task.with_goal_target(0, t) for t in far]

    rows = [
        row(
            "previous set-up (36 joints, set-up timed, no LM, 500 steps)",
            [previous_setup(t, t.goals[0].target) for t in reach_tasks],
            [],
        )
    ]
    settings = [(lm, cost, 30) for lm in (0.0, 0.03, 0.1, 0.3, 1.0) for cost in (1e-3, 1e-2)]
    settings += [(0.1, 1e-3, window) for window in (5, 10, 20, 500)]
    for lm, cost, window in settings:
        peer = PinkPeer(task, posture_cost=cost, lm_damping=lm, stop=StallStop(window=window))
        peer.run(reach_tasks[0])  # warm-up
        label = LABEL.format(lm=lm, cost=cost, window=window)
        rows.append(
            row(label, [peer.run(t) for t in reach_tasks], [peer.run(t) for t in far_tasks])
        )
        print(f"  {label}", file=sys.stderr)
    title = (
        f"pink set-up: {len(reach_tasks)} reachable tuning targets (seed {args.seed}, half "
        f"`random`, half `front`), {len(far_tasks)} unreachable (2 m from the shoulder)"
    )
    print("\n".join([f"### {title}", "", *markdown(rows, COLUMNS)]))
    if not args.no_record:
        record = RunRecord("pink_tuning", {**vars(args)})
        record.add_table(
            "pink",
            title,
            rows,
            (CHOSEN, "median_ms"),
            columns=COLUMNS,
            spread=("median_ms", "success"),
        )
        print(f"recorded: {record.save()}")


if __name__ == "__main__":
    main()
