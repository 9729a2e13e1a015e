"""IPOPT on CasADi: the four strategies of Mi et al. (2004) as ``method = "ipopt"``.

The task is written in CasADi as a function of the active joints and solved with IPOPT
using exact first and second derivatives, one strategy per option ``strategy``
(:data:`STRATEGIES`): ``constrained`` (their DIS-CONS), ``weighted`` (MOO),
``feasibility_first`` (CONS-DOT) and ``nested`` (DOT-DOT). Hard obstacles are clearance
constraints, soft ones their FIRAS potential in the objective (Khatib 1986).
``posture.solve(task, method="ipopt", ...)`` dispatches to :func:`solve_ipopt`.

Modules, lowest layer first: :mod:`.kinematics` (a Pinocchio model in CasADi),
:mod:`.state` (per-thread NLP cache and Pinocchio data), :mod:`.options` (the typed
:class:`IpoptOptions` and IPOPT's option sets), :mod:`.monitor` (ranking, the iterate
monitor), :mod:`.separation` (hard obstacles as separating-plane rows), :mod:`.nlp`
(:class:`TaskNLP`), :mod:`.phases` (one IPOPT run of one
formulation), :mod:`.nested` (DOT-DOT), :mod:`.strategies` (:func:`solve_ipopt`).
Design notes and measurements: ``docs/design/ipopt.md``.

The names below are loaded on first use, so that importing a lower module (such as
:mod:`.kinematics`, which the CasADi forms of the terms use) does not import the solver.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from posture.solvers.ipopt.nlp import GUESS_STEPS, TaskNLP, task_nlp, task_structure
    from posture.solvers.ipopt.options import (
        DEFAULT_OPTIONS,
        HESSIANS,
        STRATEGIES,
        IpoptOptions,
    )
    from posture.solvers.ipopt.state import human_fingerprint
    from posture.solvers.ipopt.strategies import WEIGHTED_TOLERANCE, solve_ipopt

_HOMES = {
    "DEFAULT_OPTIONS": "options",
    "GUESS_STEPS": "nlp",
    "HESSIANS": "options",
    "STRATEGIES": "options",
    "WEIGHTED_TOLERANCE": "strategies",
    "IpoptOptions": "options",
    "TaskNLP": "nlp",
    "human_fingerprint": "state",
    "solve_ipopt": "strategies",
    "task_nlp": "nlp",
    "task_structure": "nlp",
}

__all__ = [
    "DEFAULT_OPTIONS",
    "GUESS_STEPS",
    "HESSIANS",
    "STRATEGIES",
    "WEIGHTED_TOLERANCE",
    "IpoptOptions",
    "TaskNLP",
    "human_fingerprint",
    "solve_ipopt",
    "task_nlp",
    "task_structure",
]


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{home}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
