"""One IPOPT solve at a time per human model: its entry points hold the human's lock.

IPOPT's NLPs of a model are shared by its solves (bound obstacles, iterate monitor), so the
IPOPT and multi-objective entry points are :func:`serialised`: threads are safe, and run one
after the other. The projection and SciPy solvers keep their workspaces in
:mod:`posture.solvers.state` instead. For parallel IPOPT solves use processes (the study
runner and Dask do), each with its own human.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])


def serialised(solver: F) -> F:
    """Hold ``task.human.solver_lock`` (re-entrant) while ``solver(task, ...)`` runs."""

    @functools.wraps(solver)
    def run(task: Any, *args: Any, **kwargs: Any) -> Any:
        with task.human.solver_lock:
            return solver(task, *args, **kwargs)

    return run  # type: ignore[return-value]


__all__ = ["serialised"]
