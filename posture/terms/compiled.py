"""Compiled forms: the shapes of term the projection method's fused kernels evaluate.

A term that can be written as one of these returns it from ``compiled_form()``; a task whose
goals and cost terms all have one (and no obstacles or linear constraints) runs on the fused,
compiled path of the projection method. The kernels read only these arrays, never a term's
private fields.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FramePoint:
    """A goal that brings the origin of a frame to a point: residual p_frame(q) - target.

    Attributes:
        frame: Frame name of the human.
        target: Target point in the world frame, (3,) [m].
    """

    frame: str
    target: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "target", np.asarray(self.target, dtype=float).reshape(3))


@dataclass(frozen=True)
class JointQuadratic:
    """A cost sum_i w_i(d_i) d_i^2 with d = q - centre, w_i = below_i if d_i < 0 else above_i.

    Unweighted (the solver multiplies by the term's weight); arrays over all joints of the
    human, (nq,), in joint order.

    Attributes:
        centre: Reference posture, (nq,) [rad or m].
        below: Weights of joints below the centre, (nq,), >= 0.
        above: Weights of joints above the centre, (nq,), >= 0.
    """

    centre: np.ndarray
    below: np.ndarray
    above: np.ndarray

    def __post_init__(self) -> None:
        for name in ("centre", "below", "above"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=float))
