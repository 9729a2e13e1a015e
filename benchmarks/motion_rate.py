"""Reach-motion benchmark: how much faster than real time the operational-space simulation runs.

Scenarios (``posture.motion.simulate_reach`` at the paper's 225 Hz servo rate, default
settings):

- ``full_body`` from its neutral posture (the arm hanging) to a goal in front of the chest,
  with the 7 arm joints, then with the grip's whole chain (13 joints: trunk, clavicle, arm);
- the same arm from a bent start around a ball in the straight path (FIRAS forces on three
  capsules), and around balls that cross it at 0.15 and 0.3 m/s (= V_max), with the default
  ``obstacle_speed = "limited"`` and with ``"free"`` (eq. 30 as written: the obstacles may
  push the hand past V_max);
- a UR5 from example-robot-data (the paper used a PUMA 560), a straight 0.5 m reach;
- the catalogue's obstacle tasks as ``posture motion TASK`` runs them (the whole chain of
  13 joints, each task's ``[motion]`` table: intermediate goals, goal fade, barrier
  damping), and the same tasks with the default settings (the paper's field alone, which
  ends each in a reported local minimum).

Reported per scenario: the outcome, the highest end-effector speed over V_max, the smallest
clearance of a protected link to an obstacle, the highest joint speed, the simulated time
(the time to reach the goal, or to the end of the run), the median wall time over
``--repeat`` runs, the real-time factor (simulated time / wall time; above 1 is faster than
real time) and servo steps per second. With ``--write`` the table is appended to
``benchmarks/RESULTS.md`` with the machine and date.

Run: ``.venv/bin/python benchmarks/motion_rate.py [--repeat 3] [--write]``.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from posture.humans import example_robot_data_file, load_human
from posture.motion import (
    MotionSettings,
    Trajectory,
    load_motion_task,
    simulate_reach,
    simulate_task,
)
from posture.obstacles import LinearMotionPose, Obstacle, Sphere

FREE = MotionSettings(obstacle_speed="free")


def crossing_ball(speed: float, start_y: float) -> Obstacle:
    """A ball moving along +y across the arm's straight path [m/s, m]."""
    return Obstacle(
        primitives=(Sphere(radius=0.04),),
        pose=LinearMotionPose(position=[0.44, start_y, 0.05], velocity=[0.0, speed, 0.0]),
        rho_0=0.08,
    )


RESULTS = Path(__file__).with_name("RESULTS.md")
ARM = (
    "right_shoulder_Z",
    "right_shoulder_X",
    "right_shoulder_Y",
    "right_elbow_Z",
    "right_elbow_Y",
    "right_wrist_Z",
    "right_wrist_X",
)
GOAL = np.array([0.45, -0.25, 0.35])


def scenarios() -> dict[str, Callable[[], Trajectory]]:
    """The benchmark's runs, each a call that simulates one reach."""
    human = load_human("full_body")
    bent = human.posture(dict(zip(ARM, (0.3, 0.2, 0.0, 0.6, 0.6, 0.0, 0.0), strict=True)))
    ball = Obstacle(primitives=(Sphere(radius=0.04, pose=[0.44, -0.27, 0.10]),), rho_0=0.08)
    moving, fast = crossing_ball(0.15, -0.45), crossing_ball(0.3, -0.6)
    robot = load_human(example_robot_data_file("ur_description/urdf/ur5_joint_limited_robot.urdf"))
    q_robot = robot.posture([0.0, -1.2, 1.6, -1.97, -1.57, 0.0])
    robot_goal = robot.frame_position(q_robot, "tool0") + np.array([0.0, 0.5, -0.05])
    runs = {
        "full_body, hanging arm, 7 arm joints": lambda: simulate_reach(
            human, "right_grip", GOAL, joints=ARM
        ),
        "full_body, hanging arm, whole chain (13)": lambda: simulate_reach(
            human, "right_grip", GOAL
        ),
        "full_body arm around a ball": lambda: simulate_reach(
            human, "right_grip", GOAL, q0=bent, joints=ARM, obstacles=[ball]
        ),
        "full_body arm, ball crossing at 0.15 m/s": lambda: simulate_reach(
            human, "right_grip", GOAL, q0=bent, joints=ARM, obstacles=[moving]
        ),
        "full_body arm, ball crossing at 0.15 m/s, free": lambda: simulate_reach(
            human, "right_grip", GOAL, q0=bent, joints=ARM, obstacles=[moving], settings=FREE
        ),
        "full_body arm, ball crossing at 0.3 m/s": lambda: simulate_reach(
            human, "right_grip", GOAL, q0=bent, joints=ARM, obstacles=[fast]
        ),
        "full_body arm, ball crossing at 0.3 m/s, free": lambda: simulate_reach(
            human, "right_grip", GOAL, q0=bent, joints=ARM, obstacles=[fast], settings=FREE
        ),
        "UR5, straight 0.5 m reach": lambda: simulate_reach(robot, "tool0", robot_goal, q0=q_robot),
    }
    for name in CATALOGUE:
        task, settings = load_motion_task(name)
        runs[f"{name} ([motion] table)"] = _task_run(task, settings)
        runs[f"{name} (default settings)"] = _task_run(task, MotionSettings())
    return runs


#: Catalogue tasks with obstacles that ``posture motion`` runs.
CATALOGUE = ("reach_past_shelf_edge", "reach_into_box", "reach_under_table")


def _task_run(task: object, settings: MotionSettings) -> Callable[[], Trajectory]:
    return lambda: simulate_task(task, settings=settings)


def joint_speed(motion: Trajectory) -> float:
    """Highest speed of a moving joint over the motion [rad/s]."""
    idx = [motion.joint_names.index(j) for j in motion.active_joints]
    return float(np.abs(motion.velocity[:, idx]).max())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per scenario (median)")
    parser.add_argument("--write", action="store_true", help="append to benchmarks/RESULTS.md")
    args = parser.parse_args()
    v_max = MotionSettings().v_max
    rate = MotionSettings().rate
    rows = []
    for name, run in scenarios().items():
        walls = []
        for _ in range(max(1, args.repeat)):
            start = time.perf_counter()
            motion = run()
            walls.append(time.perf_counter() - start)
        wall = statistics.median(walls)
        steps = motion.duration * rate
        clearance = min(motion.min_clearance().values(), default=None)
        shown = "-" if clearance is None else f"{clearance * 1e3:.1f}"
        rows.append(
            f"| {name} | {motion.status} | {motion.max_speed / v_max:.4f} | {shown} | "
            f"{joint_speed(motion):.1f} | {motion.duration:.2f} | {wall:.3f} | "
            f"{motion.duration / wall:.1f} | {steps / wall:.0f} |"
        )
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    text = "\n".join(
        [
            "### Reach motion rate (`benchmarks/motion_rate.py`)",
            "",
            f"{dt.date.today()}, {platform.processor() or platform.machine()}, "
            f"{os.cpu_count()} cores, load {load:.1f}; servo {rate:g} Hz, median of "
            f"{args.repeat} runs.",
            "",
            "| scenario | outcome | max speed / V_max | min clearance [mm] | "
            "max joint speed [rad/s] | simulated [s] | wall [s] | real-time factor | steps/s |",
            "|---|---|---|---|---|---|---|---|---|",
            *rows,
            "",
        ]
    )
    print(text)
    if args.write:
        with open(RESULTS, "a") as stream:
            stream.write("\n" + text)


if __name__ == "__main__":
    main()
