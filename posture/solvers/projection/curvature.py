"""Curvature of the hard goals' normalised inequality rows in the Newton metric.

:class:`~posture.solvers.projection.merit.NewtonMerit` adds sum_i t_i (a Hessian of g_i) for
the rows g_i <= 0 of its angular hard goals, t = max(0, lambda + mu g). Each row is a squared
form g = scale |d|^2 - 1 of a difference d(q) (a direction goal's residual, an orientation
goal's axis difference a_e - a_g, a pose goal's position difference); its Gauss-Newton Hessian
is 2 scale J_d^T J_d with J_d the Jacobian of d. Goals whose d is not known here get
dg dg^T / (2 (g + 1)) = 2 scale J_d^T u u^T J_d (u = d / |d|), the part along d only.
"""

from __future__ import annotations

import numpy as np

from posture.goals import Goal, OrientationGoal, PoseGoal
from posture.goals.goal import axis_jacobian, chord


def squared_row_blocks(goal: Goal, kin, idx: np.ndarray) -> list | None:  # noqa: ANN001
    """(scale, J_d (3, n)) per constraint row of an orientation or pose goal, else None.

    With the rank-one form alone the model sees no curvature across d: its steps slide
    along the linearised boundary off the curved one and the line search cuts them (issue
    15's random suite: hundreds of inner iterations of four evaluations each with a hard
    orientation goal held at its tolerance; ``docs/design/projection.md``).
    """
    kind = type(goal)
    if kind is not OrientationGoal and kind is not PoseGoal:
        return None
    rot, jac = kin.rotation(goal.frame), kin.jacobian(goal.frame)
    blocks = []
    if kind is PoseGoal:
        blocks.append((1.0 / goal.tolerance**2, jac[:3][:, idx]))
        tolerance = goal.angle_tolerance
    else:
        tolerance = goal.tolerance
    scale = 1.0 / chord(tolerance) ** 2
    for k, _ in goal._axes():
        blocks.append((scale, axis_jacobian(rot[:, k], jac)[:, idx]))
    return blocks


def add_row_curvature(
    goal: Goal,
    direction: bool,
    kin,  # noqa: ANN001
    idx: np.ndarray,
    g: np.ndarray,
    dg: np.ndarray,
    t: np.ndarray,
    h: np.ndarray,
) -> None:
    """Add sum_i t_i H_i of one goal's rows to h (values g (c,), Jacobians dg (c, n), t (c,)).

    ``direction``: a direction goal (one row, d its residual, scale = (g + 1) / |d|^2).
    """
    if not np.any(t > 0.0):
        return
    blocks = None if direction else squared_row_blocks(goal, kin, idx)
    for i in np.flatnonzero(t > 0.0):
        if direction:
            r = goal.residual(kin)
            jac = goal.jacobian(kin)[:, idx]
            scale = (g[i] + 1.0) / max(float(r @ r), 1e-300)
            h += t[i] * 2.0 * scale * (jac.T @ jac)
        elif blocks is not None:
            scale, jac = blocks[i]
            h += t[i] * 2.0 * scale * (jac.T @ jac)
        else:
            h += t[i] * np.outer(dg[i], dg[i]) / (2.0 * max(g[i] + 1.0, 1e-12))


__all__ = ["add_row_curvature", "squared_row_blocks"]
