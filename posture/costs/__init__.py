"""Cost terms: human performance measures (Mi et al. 2004, "Cost Functions").

Every term derives from :class:`CostTerm`: it is bound to a human and the task's initial
posture with :meth:`CostTerm.bind`, and returns an unweighted value and its analytic
gradient over q. Each class registers its ``kind`` (:mod:`posture.terms`).
"""

from posture.costs.cost import CostTerm
from posture.costs.dexterity import DexterityCost
from posture.costs.discomfort import DiscomfortCost
from posture.costs.effort import EffortCost
from posture.costs.joint_limit_barrier import JointLimitBarrier
from posture.costs.potential_energy import PotentialEnergyCost
from posture.costs.torque import Load, TorqueCost
from posture.terms.registry import COSTS

#: Cost-term classes by ``kind`` (a live view of the registry).
COST_KINDS = COSTS

__all__ = [
    "COST_KINDS",
    "CostTerm",
    "DexterityCost",
    "DiscomfortCost",
    "EffortCost",
    "JointLimitBarrier",
    "Load",
    "PotentialEnergyCost",
    "TorqueCost",
]
