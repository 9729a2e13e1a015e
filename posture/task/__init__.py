"""Tasks: what a solver works on, built in code or read from task files."""

from posture.task.files import (
    TaskSpec,
    as_posture,
    catalogue_tasks,
    read_toml_file,
    resolve_task_path,
    task_arguments,
)
from posture.task.linear import LinearConstraint
from posture.task.methods import METHODS, STRATEGIES
from posture.task.task import Evaluation, Task

__all__ = [
    "METHODS",
    "STRATEGIES",
    "Evaluation",
    "LinearConstraint",
    "Task",
    "TaskSpec",
    "as_posture",
    "catalogue_tasks",
    "read_toml_file",
    "resolve_task_path",
    "task_arguments",
]
