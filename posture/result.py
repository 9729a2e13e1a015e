"""The result of a posture prediction."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: What a returned posture is (``Result.status``); see ``docs/design/projection.md``
#: ("Statuses") and :mod:`posture.solvers.optimality`.
STATUSES = {
    "converged": "a verified first-order point: every hard goal and constraint holds and "
    "the optimality residual checked at q is within its tolerance",
    "stalled": "every hard goal and constraint holds, but the optimality residual at q is "
    "above its tolerance (the solver stopped short of a verified optimum)",
    "infeasible": "a hard goal could not be met; q is the best compromise found",
    "time_limit": "the time limit ran out; q is the best posture found so far",
    "failed": "the solver reported an error; q is the best point found",
}


@dataclass(frozen=True)
class Result:
    """A predicted posture and what it achieves.

    Attributes:
        q: Posture in the human's joint order, (nq,) [rad or m].
        joint_names: Joint names in q order.
        reached: Whether every goal is within its tolerance.
        goal_errors: Headline error of each goal, in task order ([m] or [rad]).
        cost: Sum of the weighted cost terms.
        objective: Cost plus the weighted soft-goal potentials (what was minimised).
        terms: Unweighted value of each cost term, by kind.
        iterations: Solver iterations (all phases and starts).
        time_s: Wall time of the solve [s].
        status: What q is (a key of :data:`STATUSES`).
        method: Solver method.
        optimality: First-order optimality residual checked at q (scaled, dimensionless;
            :func:`posture.solvers.optimality.measure`), NaN if not computed.
        goal_details: Per goal: kind, frame, hard, errors, tolerances, reached.
        lower: Lower joint limits, (nq,), for :meth:`limits_held`.
        upper: Upper joint limits, (nq,).
        info: Solver-specific extras (starts tried, messages).
    """

    q: np.ndarray
    joint_names: tuple[str, ...]
    reached: bool
    goal_errors: tuple[float, ...]
    cost: float
    objective: float
    terms: dict[str, float]
    iterations: int
    time_s: float
    status: str
    method: str
    optimality: float = math.nan
    goal_details: tuple[dict[str, Any], ...] = ()
    lower: np.ndarray | None = field(default=None, repr=False)
    upper: np.ndarray | None = field(default=None, repr=False)
    info: dict[str, Any] = field(default_factory=dict, repr=False)

    @classmethod
    def from_evaluation(
        cls,
        ev: Any,
        human: Any,
        *,
        iterations: int,
        time_s: float,
        status: str,
        method: str,
        info: dict[str, Any],
        optimality: float = math.nan,
    ) -> Result:
        """The result of a solver whose posture was scored by ``Task.evaluate``.

        Args:
            ev: The :class:`posture.task.Evaluation` of the final posture.
            human: The task's :class:`posture.humans.Human` (joint names and limits).
            iterations: Solver iterations (all phases and starts).
            time_s: Wall time of the solve [s].
            status: A key of :data:`STATUSES`.
            method: Solver method.
            info: Solver-specific extras.
            optimality: The first-order optimality residual at the posture.
        """
        return cls(
            q=ev.q,
            joint_names=human.joint_names,
            reached=ev.reached,
            goal_errors=ev.goal_errors,
            cost=ev.cost,
            objective=ev.objective,
            terms=ev.terms,
            iterations=iterations,
            time_s=time_s,
            status=status,
            method=method,
            optimality=float(optimality),
            goal_details=ev.goal_details,
            lower=human.lower,
            upper=human.upper,
            info=info,
        )

    def limits_held(self, tol: float = 1e-9) -> bool:
        """Whether every joint is within its limits (to ``tol``)."""
        if self.lower is None or self.upper is None:
            return True
        return bool(np.all(self.q >= self.lower - tol) and np.all(self.q <= self.upper + tol))

    def hard_goals_reached(self) -> bool:
        """Whether every hard goal is within its tolerance."""
        return all(d["reached"] for d in self.goal_details if d["hard"])

    def max_goal_error(self) -> float:
        """Largest headline goal error ([m] or [rad]); 0 without goals."""
        return max(self.goal_errors, default=0.0)

    def angles_deg(self) -> dict[str, float]:
        """Joint values by name, revolute joints in degrees."""
        return {n: float(np.degrees(v)) for n, v in zip(self.joint_names, self.q, strict=True)}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping (keys of ``posture solve --json``)."""
        return {
            "joint_names": list(self.joint_names),
            "q": [float(v) for v in self.q],
            "reached": bool(self.reached),
            "goal_errors": [float(e) for e in self.goal_errors],
            "cost": float(self.cost),
            "objective": float(self.objective),
            "terms": {k: float(v) for k, v in self.terms.items()},
            "iterations": int(self.iterations),
            "time_s": float(self.time_s),
            "status": self.status,
            "method": self.method,
            "optimality": float(self.optimality) if math.isfinite(self.optimality) else None,
            "limits_held": self.limits_held(),
            "goals": [_jsonable(d) for d in self.goal_details],
            "clear": bool(self.info.get("clear", True)),
            "clearances": _jsonable(self.info.get("clearances", {})),
        }


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.bool_):
        return bool(value)
    return value
