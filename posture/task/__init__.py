"""Tasks: what a solver works on, built in code or read from task files."""

from __future__ import annotations

from typing import Any

from posture.task.linear import LinearConstraint
from posture.task.methods import METHODS, STRATEGIES
from posture.task.task import Evaluation, Task

#: Names of the task-file module, loaded on first use (PEP 562): pydantic and the schemas
#: cost more to import than the rest of the package.
_FILES = (
    "TaskSpec",
    "as_posture",
    "catalogue_tasks",
    "read_toml_file",
    "resolve_task_path",
    "task_arguments",
)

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


def __getattr__(name: str) -> Any:
    if name in _FILES:
        from posture.task import files

        return getattr(files, name)
    raise AttributeError(f"module 'posture.task' has no attribute {name!r}")
