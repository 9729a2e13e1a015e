"""One solve at a time per human model: the solvers' entry points hold its lock.

A :class:`~posture.humans.Human` keeps state its solves share: the Pinocchio data of its
kinematics, the solvers' data and compiled work buffers (``solver_cache``), and the IPOPT
NLPs of its model, whose bound obstacles and iterate monitor are per solve. Two threads
solving tasks of one human at once would overwrite each other's (wrong postures from the
projection method, an aborted process from IPOPT: ``tests/solvers/test_locking.py``), so
every solver entry point is :func:`serialised`: threads are safe, and run one after the
other. For parallel solves use processes (the study runner and Dask do), each with its
own human.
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
