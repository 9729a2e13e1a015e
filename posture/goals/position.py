"""Position goal (Zhao and Badler 1989, section 3.1)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from posture.goals.goal import Goal, as_vector, example_frame
from posture.humans import Kinematics
from posture.terms import FramePoint, Handle


@dataclass(frozen=True, kw_only=True, eq=False)
class PositionGoal(Goal):
    """Bring the origin of ``frame`` to a point.

    Potential P = (p - r)^2 (eq. 8), gradient 2 (r - p) (eq. 9) mapped by the position
    Jacobian (eq. 5).

    Attributes:
        target: Goal point p in the world frame, shape (3,) [m].
    """

    kind = "position"
    target: np.ndarray

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "target", as_vector(self.target, 3, "target"))

    def residual(self, kin: Kinematics) -> np.ndarray:
        """R - p, (3,) [m]."""
        return kin.position(self.frame) - self.target

    def jacobian(self, kin: Kinematics) -> np.ndarray:
        """Position Jacobian of the frame, (3, nv)."""
        return kin.jacobian(self.frame)[:3]

    def errors(self, kin: Kinematics) -> dict[str, float]:
        """Distance from the frame origin to the target [m]."""
        return {"position": float(np.linalg.norm(self.residual(kin)))}

    def hessian_dot(self, kin: Kinematics, v: np.ndarray) -> np.ndarray:
        """sum_i v_i d2 p_i / dq dq of the frame origin, (nv, nv)."""
        return kin.point_hessian_dot(self.frame, v)

    def compiled_form(self) -> FramePoint:
        """The frame point of the fused kernels (residual R - p)."""
        return self._frame_point

    @cached_property
    def _frame_point(self) -> FramePoint:
        # Built once per goal: a sweep's solves ask for it several times each.
        return FramePoint(self.frame, self.target)

    def symbolic_parameters(self) -> dict[str, np.ndarray]:
        """The target p."""
        return {"target": self.target}

    def symbolic_structure(self) -> tuple:
        """No facts beyond the class and frame."""
        return ()

    def symbolic_residual(self, kin: Any, p: Mapping[str, Any]) -> Any:
        """R - p (eq. 8), (3, 1) SX."""
        return kin.position(self.frame) - p["target"]

    def handle(self, frame_position: np.ndarray) -> Handle:
        """Moved by its target."""
        return Handle(np.array(self.target, float), np.eye(3), True, False)

    def moved(self, position: np.ndarray | None, rotation: np.ndarray | None) -> PositionGoal:
        """The goal with the control's position as target."""
        return self if position is None else self.replace(target=position)

    def closest_point(self, position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        """The target."""
        return np.array(self.target, float)

    @classmethod
    def example(cls, human: Any) -> PositionGoal:
        """The right grip 45 cm forward, 20 cm right and 30 cm up."""
        return cls(frame=example_frame(human), target=[0.45, -0.2, 0.3])
