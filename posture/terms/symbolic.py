r"""CasADi forms of terms: the dispatch IPOPT uses, the parameter vector, shared formulas.

Every goal and cost class writes its own CasADi form next to its NumPy reference (methods
``symbolic_residual`` / ``symbolic_value``, ``symbolic_parameters``, ``symbolic_structure``);
this module reads them. A spec is split in two:

* its *structure*: what shapes the expression graph (class, frame, hard or soft, exponents,
  joint sets). An NLP is built once per structure;
* its *parameters*: every number that may change between solves with the same structure
  (targets, weights, tolerances, reference postures), passed to the NLP as values.

The obstacle potential is the exception: its CasADi form is a callback the solver assembles
(``symbolic_callback``), see :mod:`posture.obstacles`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from posture.exceptions import SolverError, SolverNotAvailable
from posture.terms.base import no_symbolic_form

if TYPE_CHECKING:  # pragma: no cover
    import casadi

__all__ = [
    "ParameterSet",
    "angle_scale",
    "chord",
    "constants",
    "cost_parameters",
    "cost_structure",
    "cost_value",
    "goal_blocks",
    "goal_constraints",
    "goal_parameters",
    "goal_residual",
    "goal_structure",
    "is_obstacle_potential",
    "power_sum",
    "require_casadi",
]

#: Parameters of one spec: name -> SX (or DM) of the field's shape.
Params = Mapping[str, Any]


def require_casadi() -> Any:
    """The ``casadi`` module, imported on first use.

    Raises:
        SolverNotAvailable: If CasADi is not installed, naming the extra to install.
    """
    try:
        import casadi
    except ImportError as exc:  # pragma: no cover - casadi is installed in the dev venv
        raise SolverNotAvailable(
            "method 'ipopt' needs CasADi (with its IPOPT plugin), which is not installed; "
            "install it with: pip install 'posture[ipopt]'"
        ) from exc
    return casadi


# Shared formulas ---------------------------------------------------------------------------


def angle_scale(degrees_per_metre: Any) -> Any:
    """c_d of Zhao and Badler eq. 10: 360 / (2 pi d)."""
    return 360.0 / (2.0 * math.pi * degrees_per_metre)


def chord(ca: Any, angle: Any) -> Any:
    """Distance between unit vectors at ``angle``: 2 sin(min(angle, pi) / 2)."""
    return 2.0 * ca.sin(0.5 * ca.fmin(angle, math.pi))


def power_sum(ca: Any, x: Any, w: Any, exponent: float) -> Any:
    """sum_i w_i |x_i|^p (the CasADi twin of :func:`posture.costs.discomfort.power_sum`)."""
    if exponent == 2.0:
        return ca.dot(w, x * x)
    if exponent == 1.0:
        return ca.dot(w, ca.fabs(x))
    return ca.dot(w, ca.fabs(x) ** exponent)


# Parameters ------------------------------------------------------------------------------


class ParameterSet:
    """The NLP parameter vector: named blocks of symbols, filled from specs at solve time.

    ``add`` creates the symbols of one spec's parameters (a block per field, shaped like
    the field, column-major like CasADi); ``flatten`` turns the same fields of another spec
    of the same structure into the matching slice of the numeric vector.
    """

    def __init__(self) -> None:
        self._ca = require_casadi()
        self._blocks: list[tuple[str, tuple[int, ...], int]] = []
        self._symbols: list[Any] = []
        self.size = 0

    def add(self, prefix: str, values: Mapping[str, np.ndarray]) -> dict[str, Any]:
        """Symbols for one spec's parameters, by field name (SX shaped like each field)."""
        out = {}
        for name, value in values.items():
            arr = np.asarray(value, dtype=float)
            shape = arr.shape if arr.ndim else ()
            n = int(arr.size)
            sym = self._ca.SX.sym(f"{prefix}.{name}", n)
            self._symbols.append(sym)
            self._blocks.append((f"{prefix}.{name}", shape, n))
            self.size += n
            if arr.ndim == 2:
                out[name] = self._ca.reshape(sym, *shape)
            elif arr.ndim == 0:
                out[name] = sym[0]
            else:
                out[name] = sym
        return out

    @property
    def symbol(self) -> casadi.SX:
        """All parameters, (size, 1) SX."""
        return self._ca.vertcat(*self._symbols) if self._symbols else self._ca.SX(0, 1)

    @property
    def names(self) -> tuple[str, ...]:
        """Block names (``goal0.target``, ...), in vector order."""
        return tuple(b[0] for b in self._blocks)

    @staticmethod
    def flatten(values: Sequence[Mapping[str, np.ndarray]]) -> np.ndarray:
        """The numeric vector of parameter dictionaries, in the order they were added."""
        parts = [
            np.asarray(v, dtype=float).reshape(-1, order="F") for d in values for v in d.values()
        ]
        return np.concatenate(parts) if parts else np.zeros(0)


def constants(values: Mapping[str, np.ndarray]) -> dict[str, Any]:
    """Parameters as CasADi constants (DM), for expressions with the spec's own numbers."""
    ca = require_casadi()
    out = {}
    for name, value in values.items():
        arr = np.asarray(value, dtype=float)
        out[name] = float(arr) if arr.ndim == 0 else ca.DM(arr)
    return out


# Dispatch ---------------------------------------------------------------------------------


def _require_form(term: Any) -> None:
    if not type(term).has_symbolic_form():
        method = "symbolic_residual" if type(term).family == "goal" else "symbolic_value"
        raise no_symbolic_form(term, method)


def goal_structure(goal: Any) -> tuple:
    """Hashable structure of a goal (class, frame, hard, class-specific facts)."""
    _require_form(goal)
    return (
        f"{type(goal).__module__}.{type(goal).__qualname__}",
        goal.frame,
        bool(goal.hard),
        goal.symbolic_structure(),
    )


def goal_parameters(goal: Any) -> dict[str, np.ndarray]:
    """Numbers a goal's expressions read: ``weight``, ``tolerance`` and its own fields."""
    _require_form(goal)
    return {
        "weight": np.array(goal.weight),
        "tolerance": np.array(goal.tolerance),
        **goal.symbolic_parameters(),
    }


def is_obstacle_potential(term: Any) -> bool:
    """Whether a cost term's CasADi form is a solver-assembled callback (obstacles)."""
    return bool(getattr(type(term), "symbolic_callback", False))


def cost_structure(term: Any) -> tuple:
    """Hashable structure of a bound cost term.

    An obstacle potential gives its links' end points and row layout (the obstacles'
    geometry, margins and time are read by its callback when it is evaluated).
    """
    if not is_obstacle_potential(term):
        _require_form(term)
    return (f"{type(term).__module__}.{type(term).__qualname__}", term.symbolic_structure())


def cost_parameters(term: Any) -> dict[str, np.ndarray]:
    """Numbers a bound cost term's value reads: ``weight`` and its own fields.

    An obstacle potential has only its weight here (its callback reads the rest).
    """
    if is_obstacle_potential(term):
        return {"weight": np.array(term.weight)}
    _require_form(term)
    return {"weight": np.array(term.weight), **term.symbolic_parameters()}


def goal_residual(goal: Any, kin: Any, params: Params | None = None) -> Any:
    """Residual r(q) of a goal, (k, 1) SX; potential ||r||^2 (Zhao and Badler eq. 1).

    Args:
        goal: The goal.
        kin: Symbolic kinematics of the goal's human.
        params: Parameter symbols from :meth:`ParameterSet.add`; ``None`` uses the goal's
            own numbers as constants.
    """
    p = constants(goal_parameters(goal)) if params is None else params
    return goal.symbolic_residual(kin, p)


def goal_blocks(goal: Any, kin: Any, params: Params | None = None) -> list[tuple[Any, Any]]:
    """Hard-goal constraint blocks [(e_b, k_b), ...]: g_b = k_b ||e_b||^2 - 1 <= 0.

    The default is the single block (r, 1 / tolerance^2) of Mi et al. eq. 17; goals with
    angular parts give their own (``symbolic_blocks``). Solvers may lift a block as
    e_b sqrt(k_b) = s_b, ||s_b|| <= 1.
    """
    p = constants(goal_parameters(goal)) if params is None else params
    blocks = goal.symbolic_blocks(kin, p)
    if blocks is None:
        return [(goal.symbolic_residual(kin, p), 1.0 / p["tolerance"] ** 2)]
    return blocks


def goal_constraints(goal: Any, kin: Any, params: Params | None = None) -> Any:
    """Hard-goal constraints g(q) <= 0 of a goal, (c, 1) SX (Mi et al. eq. 17).

    The same values as :meth:`posture.goals.Goal.constraints`.
    """
    ca = require_casadi()
    return ca.vertcat(*(k * ca.dot(e, e) - 1.0 for e, k in goal_blocks(goal, kin, params)))


def cost_value(term: Any, kin: Any, params: Params | None = None) -> Any:
    """Unweighted value of a bound cost term, (1, 1) SX.

    Raises:
        SolverError: If the term is not bound (call ``term.bind(human, initial)``), is an
            obstacle potential (a callback, no SX form), or has no CasADi form.
    """
    if getattr(term, "_human", "unbound") is None:
        raise SolverError(
            f"this {term.kind} cost is not bound to a human: call term.bind(human, initial) "
            "and use the returned term"
        )
    if is_obstacle_potential(term):
        raise SolverError(
            "the obstacle potential has no SX form: its distances are a NumPy callback of "
            "the capsule end points (posture.obstacles.symbolic.FirasPotential, in an MX graph)"
        )
    p = constants(cost_parameters(term)) if params is None else params
    return term.symbolic_value(kin, p)
