"""Temporary bridge while the IPOPT package moves to its new imports; removed at its merge."""

from posture.obstacles.symbolic import (  # noqa: F401
    CURVATURE_CAP,
    CURVATURE_RANGE,
    FLOOR_FRACTION,
    ClearanceRows,
    FirasPotential,
    capsule_ends,
    clearance_layout,
    clearance_structure,
)
from posture.terms.symbolic import (  # noqa: F401
    ParameterSet,
    constants,
    cost_parameters,
    cost_structure,
    cost_value,
    goal_blocks,
    goal_constraints,
    goal_parameters,
    goal_residual,
    goal_structure,
    is_obstacle_potential,
)
