"""A task as a function of its active joints only (Zhao and Badler section 4).

Solvers optimise x = q[active]; joints outside the union of the goals' chains (and frozen
joints) keep the task's initial values, and move the right-hand sides of the linear joint
constraints accordingly.
"""

from __future__ import annotations

import numpy as np

from posture.task.task import Task


class ReducedProblem:
    """The task over its active joints.

    Attributes:
        task: The task.
        active: q indices of the variables, (n,).
        lower: Lower bounds of x, (n,).
        upper: Upper bounds of x, (n,).
        a_eq: Equality rows over x, (l, n); ``a_eq x = b_eq``.
        b_eq: (l,).
        a_in: Inequality rows over x, (m, n); ``a_in x <= b_in``.
        b_in: (m,).
    """

    def __init__(self, task: Task, q_fixed: np.ndarray):
        self.task = task
        self.active = task.active
        self._q = q_fixed.copy()
        a_eq, b_eq, a_in, b_in = task.linear
        self.lower = task.human.lower[self.active].copy()
        self.upper = task.human.upper[self.active].copy()
        if not a_eq.shape[0] and not a_in.shape[0]:  # the common case: limits only
            n = self.active.size
            self.a_eq, self.b_eq = np.zeros((0, n)), b_eq
            self.a_in, self.b_in = np.zeros((0, n)), b_in
            return
        fixed = np.ones(task.human.nq, dtype=bool)
        fixed[self.active] = False
        self.a_eq = a_eq[:, self.active]
        self.b_eq = b_eq - a_eq[:, fixed] @ q_fixed[fixed]
        self.a_in = a_in[:, self.active]
        self.b_in = b_in - a_in[:, fixed] @ q_fixed[fixed]

    @property
    def n(self) -> int:
        """Number of variables."""
        return int(self.active.size)

    def full(self, x: np.ndarray) -> np.ndarray:
        """The full posture (nq,) for variables x (n,)."""
        q = self._q.copy()
        q[self.active] = x
        return q

    def start(self, q: np.ndarray) -> np.ndarray:
        """The variables of a full posture, clipped to the bounds, (n,)."""
        return np.clip(q[self.active], self.lower, self.upper)

    def objective(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """Task objective (soft goals + weighted costs) and its gradient over x."""
        value, grad = self.task.objective(self.full(x))
        return value, grad[self.active]

    def feasibility(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """Sum of squared hard-goal residuals and its gradient over x."""
        kin = self.task.kinematics(self.full(x))
        value, grad = 0.0, np.zeros(self.n)
        for goal in self.task.hard_goals:
            r, jac = goal.residual(kin), goal.jacobian(kin)
            value += float(r @ r)
            grad += 2.0 * jac[:, self.active].T @ r
        return value, grad

    def hard(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hard-goal constraints g(x) <= 0 and their Jacobian over x."""
        g, jac = self.task.hard_constraints(self.full(x))
        return g, jac[:, self.active]
