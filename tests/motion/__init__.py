"""Tests of the reach motion (posture.motion, Khatib 1986): the arm, goal and helpers they share."""

from __future__ import annotations

import functools

import numpy as np

import posture
from posture.motion import MotionSettings, Trajectory, simulate_task_file
from posture.obstacles import LinkSet, Obstacle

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
V_MAX = MotionSettings().v_max


ARM_LINKS = ("right_upper_arm", "right_forearm", "right_hand")


def free_clearance(human, motion: Trajectory, obstacle: Obstacle, links) -> float:
    """Smallest clearance the obstacle-free motion would have had (moving obstacles too)."""
    link_set = LinkSet(human, links)
    return min(
        link_set.clearance(human.kinematics(q), obstacle, t)
        for q, t in zip(motion.q[::3], motion.times[::3], strict=True)
    )


#: Catalogue obstacle tasks of `posture motion`, with the obstacle that holds the hand when
#: they run without their [motion] tables (the paper's field, no intermediate goal).
CATALOGUE = {
    "reach_past_shelf_edge": "shelf_board",
    "reach_into_box": "crate",
    "reach_under_table": "table_top",
}


@functools.cache
def catalogue_motion(name: str) -> tuple[posture.Task, Trajectory]:
    """`posture motion NAME`: the catalogue task with its [motion] table (run once)."""
    return simulate_task_file(name)
