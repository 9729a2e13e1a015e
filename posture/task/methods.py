"""The solver methods and their strategies: the one definition of their names."""

from __future__ import annotations

#: Solver methods, the default first.
METHODS = ("projection", "ipopt", "slsqp", "lbfgsb")

#: Strategies of each method that has them.
STRATEGIES = {
    "projection": ("local", "multistart", "sections"),
    "ipopt": ("constrained", "weighted", "feasibility_first", "nested"),
}
