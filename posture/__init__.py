"""posture: predict the postures people adopt for a task.

Load a human (:func:`load_human`), state goals and cost terms in a :class:`Task` (in code or
from a TOML file), and :func:`solve` it.
"""

__version__ = "0.1.0"

from posture import costs, goals, terms
from posture.costs import (
    CostTerm,
    DexterityCost,
    DiscomfortCost,
    EffortCost,
    JointLimitBarrier,
    Load,
    PotentialEnergyCost,
    TorqueCost,
)
from posture.exceptions import (
    FrameNotFound,
    HumanModelError,
    InvalidInput,
    JointNotFound,
    PostureError,
    SolverError,
    TaskFileError,
    TermDefinitionError,
    UnknownHuman,
)
from posture.goals import (
    DirectionGoal,
    Goal,
    LineGoal,
    OrientationGoal,
    PlaneGoal,
    PoseGoal,
    PositionGoal,
    RegionGoal,
)
from posture.humans import Human, Kinematics, load_human
from posture.result import Result
from posture.solvers import projection as _projection  # noqa: F401 - see below
from posture.solvers import solve
from posture.task import LinearConstraint, Task

# posture.solvers.projection, the default method's solver, is imported above so that the
# first solve does not import it; its kernels load at their first call, from the AOT
# extension (docs/design/start.md).

__all__ = [
    "CostTerm",
    "DexterityCost",
    "DirectionGoal",
    "DiscomfortCost",
    "EffortCost",
    "FrameNotFound",
    "Goal",
    "Human",
    "HumanModelError",
    "InvalidInput",
    "JointLimitBarrier",
    "JointNotFound",
    "Kinematics",
    "LineGoal",
    "LinearConstraint",
    "Load",
    "OrientationGoal",
    "PlaneGoal",
    "PoseGoal",
    "PositionGoal",
    "PostureError",
    "PotentialEnergyCost",
    "RegionGoal",
    "Result",
    "SolverError",
    "Task",
    "TaskFileError",
    "TermDefinitionError",
    "TorqueCost",
    "UnknownHuman",
    "costs",
    "goals",
    "load_human",
    "obstacles",
    "solve",
    "terms",
    "__version__",
]


def __getattr__(name: str):  # noqa: ANN202 - PEP 562: heavy subpackages load on first use
    if name == "obstacles":
        import posture.obstacles

        return posture.obstacles
    raise AttributeError(f"module 'posture' has no attribute {name!r}")
