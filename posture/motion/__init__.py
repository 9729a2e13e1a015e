"""Obstacle-aware reach motion in operational space (Khatib 1986).

:func:`simulate_reach` drives an end effector to a goal point with the velocity-limited
servo of eqs. 13-15 and the joint torques of eq. 30 (motion, FIRAS obstacle repulsion,
joint-limit barriers), integrated at a fixed servo rate; :func:`simulate_task_file` runs a
task file's reach with the settings of its ``[motion]`` table.

Modules: ``settings`` (:class:`MotionSettings` and the ``[motion]`` table), ``simulation``
(the servo and the integration loop), ``operational`` (the damped kinetic-energy matrix and
the barrier's stiffness), ``trajectory`` (the result and its JSON), ``tasks`` (tasks and task
files). docs/design/motion.md explains the choices.
"""

from posture.motion.operational import kinetic_energy_matrix, stable_rho_min
from posture.motion.settings import (
    AVOIDANCE,
    JOINT_LIMITS,
    OBSTACLE_SPEEDS,
    MotionSettings,
    motion_settings_from_spec,
)
from posture.motion.simulation import simulate_reach
from posture.motion.tasks import load_motion_task, simulate_task, simulate_task_file
from posture.motion.trajectory import STATUSES, Trajectory

__all__ = [
    "AVOIDANCE",
    "JOINT_LIMITS",
    "OBSTACLE_SPEEDS",
    "STATUSES",
    "MotionSettings",
    "Trajectory",
    "kinetic_energy_matrix",
    "load_motion_task",
    "motion_settings_from_spec",
    "simulate_reach",
    "simulate_task",
    "simulate_task_file",
    "stable_rho_min",
]
