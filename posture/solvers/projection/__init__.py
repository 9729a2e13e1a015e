"""``method = "projection"``: Zhao and Badler's projection method with Mi et al.'s hard goals.

The layers, top down: :mod:`.strategies` (starts, local solves, ranking),
:mod:`.multipliers` (the method of multipliers), the inner minimisers :mod:`.newton`
(projected Newton) and :mod:`.bfgs` (the paper's BFGS/DFP method as written), the merit
functions :mod:`.merit` (NumPy and compiled back-ends), and below them :mod:`.qp`,
:mod:`.linesearch`, :mod:`.constraints` and the numba :mod:`.kernels`.
"""

from posture.solvers.projection.options import METRICS, ProjectionOptions
from posture.solvers.projection.strategies import solve_projection

__all__ = ["METRICS", "ProjectionOptions", "solve_projection"]
