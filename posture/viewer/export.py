"""The viewer's posture export: the shown posture and what it achieves, as JSON.

Format ``posture.viewer/1``: the keys of ``posture solve --json`` plus the task, the human and
its body, the method, the solver outcome, the goals as moved and the ergonomic scores.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from posture.result import Result
from posture.task import Evaluation, Task
from posture.viewer.panels import joint_rows


def export_payload(
    task: Task,
    method: str,
    q: np.ndarray,
    ev: Evaluation,
    result: Result | None,
    scores: Mapping[str, Any],
) -> dict[str, Any]:
    """The posture ``q`` (nq,) of ``task`` and what it achieves, as a JSON-ready mapping.

    The keys of ``posture solve --json`` (``joint_names``, ``q``, ``reached``,
    ``goal_errors``, ``cost``, ``objective``, ``terms``, ``limits_held``, ``goals``) plus
    ``format``, ``task``, ``human``, ``method``, ``solver`` (status, iterations, time;
    ``null`` for a shown posture), ``goal_specs`` (the goals as moved), ``near_limits`` and
    the ergonomic ``scores``.
    """
    human = task.human
    body = human.body
    payload: dict[str, Any] = {
        "format": "posture.viewer/1",
        "task": task.name,
        "human": {
            "name": human.name,
            "body": None
            if body is None
            else {"stature": body.stature, "mass": body.mass, "sex": body.sex},
        },
        "method": method,
        "joint_names": list(human.joint_names),
        "q": [float(v) for v in q],
        "reached": bool(ev.reached),
        "goal_errors": [float(e) for e in ev.goal_errors],
        "cost": float(ev.cost),
        "objective": float(ev.objective),
        "terms": {k: float(v) for k, v in ev.terms.items()},
        "limits_held": bool(ev.limits_held),
        "goals": [_jsonable(d) for d in ev.goal_details],
        "goal_specs": [_goal_spec(g) for g in task.goals],
        "solver": None
        if result is None
        else {
            "status": result.status,
            "iterations": int(result.iterations),
            "time_s": float(result.time_s),
        },
        "near_limits": [r.name for r in joint_rows(human, q, task.active) if r.near_limit],
    }
    payload.update(_jsonable(scores))
    return payload


def _goal_spec(goal: Any) -> dict[str, Any]:
    spec: dict[str, Any] = {"kind": goal.kind, "frame": goal.frame}
    for field in dataclasses.fields(goal):
        if field.name in ("kind", "frame") or not field.init:
            continue
        spec[field.name] = _jsonable(getattr(goal, field.name))
    return spec


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value
