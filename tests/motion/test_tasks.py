"""Reach motions of tasks, task files and the catalogue's obstacle tasks."""

from __future__ import annotations

import numpy as np
import pytest

import posture
from posture.exceptions import InvalidInput, TaskFileError
from posture.motion import MotionSettings, load_motion_task, simulate_task, simulate_task_file
from tests.motion import ARM, CATALOGUE, GOAL, V_MAX, catalogue_motion


def test_simulate_task(full_body, start):
    task = posture.Task(
        human=full_body,
        goals=[posture.PositionGoal(frame="right_grip", target=GOAL)],
        initial=start,
        active_joints=ARM,
    )
    motion = simulate_task(task)
    assert motion.reached and motion.active_joints == ARM
    with pytest.raises(InvalidInput, match="needs a position or pose goal"):
        simulate_task(
            task.replace(
                goals=(posture.PlaneGoal(frame="right_grip", point=GOAL, normal=[0, 0, 1]),)
            )
        )


@pytest.mark.parametrize("name", CATALOGUE)
def test_catalogue_obstacle_tasks_reach_their_goals(name):
    """`posture motion TASK` with the task's [motion] table: reached, within every invariant."""
    task, motion = catalogue_motion(name)
    settings = motion.settings
    assert motion.reached, motion.message
    assert motion.final_error <= settings.goal_tolerance
    assert motion.duration < 0.6 * settings.duration
    assert motion.max_speed <= 1.001 * settings.v_max
    assert motion.limits_held()
    assert motion.check(speed_tolerance=0.001) == []
    # Every protected link kept its margin from every obstacle (the task's clearance).
    for obstacle in task.obstacles:
        assert motion.min_clearance()[obstacle.name] > obstacle.margin, obstacle.name
    # The hand went by each intermediate goal.
    for via in settings.via:
        near = np.linalg.norm(motion.end_effector - np.array(via), axis=1).min()
        assert near <= settings.via_tolerance
    # Locked joints did not move.
    locked = [i for i, name in enumerate(motion.joint_names) if name not in motion.active_joints]
    assert np.all(motion.q[:, locked] == motion.q[0, locked])


@pytest.mark.parametrize(("name", "holder"), CATALOGUE.items(), ids=CATALOGUE.keys())
def test_catalogue_obstacle_tasks_stall_quickly_without_their_motion_table(name, holder):
    """The paper's field alone: a local minimum in front of (or short of) the obstacle.

    Reported within a few simulated seconds, with what holds the hand.
    """
    _, motion = simulate_task_file(name, settings=MotionSettings())
    assert motion.status == "local_minimum", motion.message
    assert motion.duration < 6.0
    assert motion.final_error > 0.03
    assert f"held back by obstacle '{holder}'" in motion.message
    assert "local minimum" in motion.message and "via" in motion.message
    assert motion.max_speed <= 1.001 * V_MAX and motion.limits_held()
    assert min(motion.min_clearance().values()) > 0.0


def test_look_at_task_is_not_a_reach_motion():
    with pytest.raises(InvalidInput, match="the task has direction goals only"):
        simulate_task_file("look_past_panel")


def test_task_file_motion_table(tmp_path):
    task, settings = load_motion_task("reach_into_box")
    assert task.name == "reach_into_box" and len(settings.via) == 1 and settings.goal_fade > 0.0
    path = tmp_path / "t.toml"
    path.write_text(
        'human = "full_body"\n[[goals]]\nkind = "position"\nframe = "right_grip"\n'
        "target = [0.4, -0.2, 0.1]\n[motion]\nvia = [[0.1, 0.2]]\n"
    )
    with pytest.raises(TaskFileError, match="point 0: expected 3 numbers") as info:
        simulate_task_file(path)
    assert info.value.field == "motion.via" and str(path) in str(info.value)
