r"""Every goal and cost term of posture written in CasADi (for ``method = "ipopt"``).

The goals of :mod:`posture.goals` and the cost terms of :mod:`posture.costs` are NumPy
classes with analytic derivatives. This module is their symbolic counterpart: a registry
keyed by class, whose entries read the fields of the spec object (a goal, or a cost term
after :meth:`~posture.costs.cost.CostTerm.bind`) and return SX expressions of a
:class:`~posture.casadi_model.SymbolicKinematics`. Each entry writes the same formula as
the NumPy class (the equation numbers are the ones cited there), and
``tests/solvers/test_ipopt.py`` checks that value and gradient agree with the NumPy side,
so that IPOPT and the SciPy and projection solvers minimise the same function.

A spec is split in two:

* its *structure*: what shapes the expression graph (class, frame, hard or soft, the
  active axes of an orientation goal, a region's shape, exponents, joint sets, load
  frames). An NLP is built once per structure;
* its *parameters*: every number that may change between solves with the same structure
  (targets, points, normals, rotations, weights, tolerances, neutral and reference
  postures, load wrenches), passed to the NLP as parameter values.

Entries are looked up along the class's MRO, so a subclass of a goal inherits its
parent's symbolic form unless it registers its own with :func:`register_goal` or
:func:`register_cost`.

Hard obstacles (:class:`posture.obstacles.ClearanceConstraint`) are the exception to
"one symbolic formula": their links' capsule end points are symbolic
(:func:`capsule_ends`), the capsule-primitive distances are the obstacle code of the
other solvers called back from CasADi (:class:`ClearanceRows`): the compiled kernels of
:class:`posture.obstacles.links.LinkPairs` for points, spheres, half-spaces, planes and
boxes, the NumPy primitives for the others, including the root searches of the cylinder,
cone and envelopes.
The FIRAS potential of soft obstacles (:class:`posture.obstacles.ObstaclePotential`) is
the same kind of callback (:class:`FirasPotential`): its rows rho = d - margin are a
:class:`ClearanceRows`, and U(rho) with its slope and curvature are
:func:`posture.obstacles.potentials.firas` and ``firas_curvature`` themselves, so the
potential IPOPT minimises is the NumPy term's, rho_min continuation included. In a
:class:`~posture.solvers.ipopt.TaskNLP` the term's unweighted value is a placeholder
symbol of the SX graph (:func:`cost_value` refuses it), replaced by the callback when the
NLP is assembled in MX.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from posture.costs import (
    DexterityCost,
    DiscomfortCost,
    EffortCost,
    JointLimitBarrier,
    PotentialEnergyCost,
    TorqueCost,
)
from posture.costs.cost import CostTerm
from posture.exceptions import SolverError
from posture.goals import (
    DirectionGoal,
    LineGoal,
    OrientationGoal,
    PlaneGoal,
    PoseGoal,
    PositionGoal,
    RegionGoal,
)
from posture.goals.goal import Goal
from posture.jit import jit as _jit
from posture.obstacles.links import LinkPairs
from posture.obstacles.potentials import ObstaclePotential, firas, firas_curvature
from posture.solvers.ipopt.kinematics import SymbolicKinematics, require_casadi

if TYPE_CHECKING:  # pragma: no cover
    import casadi

__all__ = [
    "COSTS",
    "CURVATURE_CAP",
    "CURVATURE_RANGE",
    "FLOOR_FRACTION",
    "GOALS",
    "ClearanceRows",
    "FirasPotential",
    "ParameterSet",
    "SymbolicForm",
    "capsule_ends",
    "clearance_layout",
    "clearance_structure",
    "cost_structure",
    "cost_value",
    "goal_blocks",
    "goal_constraints",
    "goal_residual",
    "goal_structure",
    "is_obstacle_potential",
    "register_cost",
    "register_goal",
    "symbolic_cost",
    "symbolic_goal",
]

#: Parameters of one spec: name -> SX (or DM) of the field's shape.
Params = Mapping[str, Any]


@dataclass(frozen=True)
class SymbolicForm:
    """How one goal or cost class is written in CasADi.

    Attributes:
        structure: ``spec -> tuple`` of hashable facts that shape the expression graph.
        parameters: ``spec -> {name: array}``: the numbers the expression reads.
        expression: ``(spec, kin, params) -> SX``: a goal's residual r(q), (k, 1), or a
            cost term's unweighted value, (1, 1).
        blocks: For goals, ``(spec, kin, params) -> [(e_b, k_b), ...]``: the hard-goal
            constraints of :meth:`posture.goals.goal.Goal.constraints` as blocks
            g_b = k_b ||e_b(q)||^2 - 1 <= 0 (e_b a vector, k_b > 0 its scale); ``None``
            is the default single block (r, 1 / tolerance^2) of Mi et al. eq. 17. Solvers
            may lift a block as e_b sqrt(k_b) = s_b, ||s_b|| <= 1, which IPOPT handles
            far better than the squared, tolerance-scaled form.
    """

    structure: Callable[[Any], tuple]
    parameters: Callable[[Any], dict[str, np.ndarray]]
    expression: Callable[[Any, SymbolicKinematics, Params], Any]
    blocks: Callable[[Any, SymbolicKinematics, Params], list[tuple[Any, Any]]] | None = None


#: Symbolic forms of goal classes.
GOALS: dict[type, SymbolicForm] = {}
#: Symbolic forms of (bound) cost-term classes.
COSTS: dict[type, SymbolicForm] = {}


def register_goal(cls: type, form: SymbolicForm) -> None:
    """Register (or replace) the symbolic form of a goal class."""
    GOALS[cls] = form


def register_cost(cls: type, form: SymbolicForm) -> None:
    """Register (or replace) the symbolic form of a cost-term class."""
    COSTS[cls] = form


def _lookup(registry: dict[type, SymbolicForm], spec: Any, what: str) -> SymbolicForm:
    for cls in type(spec).__mro__:
        form = registry.get(cls)
        if form is not None:
            return form
    kinds = sorted(getattr(c, "kind", c.__name__) for c in registry)
    raise SolverError(
        f"{what} '{getattr(spec, 'kind', type(spec).__name__)}' ({type(spec).__name__}) has "
        f"no CasADi form, so method 'ipopt' cannot use it; {what}s with one: {', '.join(kinds)}"
    )


def symbolic_goal(goal: Goal) -> SymbolicForm:
    """The symbolic form of a goal.

    Raises:
        SolverError: If its class has none, listing the kinds that have one.
    """
    return _lookup(GOALS, goal, "goal")


def symbolic_cost(term: CostTerm) -> SymbolicForm:
    """The symbolic form of a cost term.

    Raises:
        SolverError: If its class has none, listing the kinds that have one.
    """
    return _lookup(COSTS, term, "cost")


# Parameters ------------------------------------------------------------------------------


class ParameterSet:
    """The NLP parameter vector: named blocks of symbols, filled from specs at solve time.

    ``add`` creates the symbols of one spec's parameters (a block per field, shaped like
    the field, column-major like CasADi); ``values`` flattens the same fields of another
    spec of the same structure into the matching slice of the numeric vector.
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


def goal_structure(goal: Goal) -> tuple:
    """Hashable structure of a goal (class, frame, hard, class-specific facts)."""
    form = symbolic_goal(goal)
    return (type(goal).__qualname__, goal.frame, bool(goal.hard), form.structure(goal))


def goal_parameters(goal: Goal) -> dict[str, np.ndarray]:
    """Numbers a goal's expressions read: ``weight``, ``tolerance`` and its own fields."""
    return {
        "weight": np.array(goal.weight),
        "tolerance": np.array(goal.tolerance),
        **symbolic_goal(goal).parameters(goal),
    }


def is_obstacle_potential(term: Any) -> bool:
    """Whether a cost term is the FIRAS potential of soft obstacles.

    Such a term is a :class:`FirasPotential` callback in CasADi, not a symbolic form.
    """
    return isinstance(term, ObstaclePotential)


def cost_structure(term: CostTerm) -> tuple:
    """Hashable structure of a bound cost term.

    For an obstacle potential: its links' end points and its row layout
    (:func:`clearance_structure`); the obstacles' geometry, margins, rho_0, eta, rho_min
    and time are read when it is evaluated.
    """
    if is_obstacle_potential(term):
        return (type(term).__qualname__, clearance_structure(term))
    return (type(term).__qualname__, symbolic_cost(term).structure(term))


def cost_parameters(term: CostTerm) -> dict[str, np.ndarray]:
    """Numbers a bound cost term's value reads: ``weight`` and its own fields.

    An obstacle potential has only its weight here (its callback reads the rest).
    """
    if is_obstacle_potential(term):
        return {"weight": np.array(term.weight)}
    return {"weight": np.array(term.weight), **symbolic_cost(term).parameters(term)}


def goal_residual(goal: Goal, kin: SymbolicKinematics, params: Params | None = None) -> Any:
    """Residual r(q) of a goal, (k, 1) SX; potential ||r||^2 (Zhao and Badler eq. 1).

    Args:
        goal: The goal.
        kin: Symbolic kinematics of the goal's human.
        params: Parameter symbols from :meth:`ParameterSet.add`; ``None`` uses the goal's
            own numbers as constants.
    """
    p = constants(goal_parameters(goal)) if params is None else params
    return symbolic_goal(goal).expression(goal, kin, p)


def goal_blocks(
    goal: Goal, kin: SymbolicKinematics, params: Params | None = None
) -> list[tuple[Any, Any]]:
    """Hard-goal constraint blocks [(e_b, k_b), ...]: g_b = k_b ||e_b||^2 - 1 <= 0.

    See :attr:`SymbolicForm.blocks`.
    """
    p = constants(goal_parameters(goal)) if params is None else params
    form = symbolic_goal(goal)
    if form.blocks is None:
        # Mi et al. eq. 17 squared and normalised: ||r||^2 / tol^2 - 1 <= 0.
        return [(form.expression(goal, kin, p), 1.0 / p["tolerance"] ** 2)]
    return form.blocks(goal, kin, p)


def goal_constraints(goal: Goal, kin: SymbolicKinematics, params: Params | None = None) -> Any:
    """Hard-goal constraints g(q) <= 0 of a goal, (c, 1) SX (Mi et al. eq. 17).

    The same values as :meth:`posture.goals.goal.Goal.constraints`.
    """
    ca = require_casadi()
    return ca.vertcat(*(k * ca.dot(e, e) - 1.0 for e, k in goal_blocks(goal, kin, params)))


def cost_value(term: CostTerm, kin: SymbolicKinematics, params: Params | None = None) -> Any:
    """Unweighted value of a bound cost term, (1, 1) SX.

    Raises:
        SolverError: If the term is not bound (call ``term.bind(human, initial)``), or is
            an obstacle potential, which has no SX form (see :class:`FirasPotential`).
    """
    if getattr(term, "_human", "unbound") is None:
        raise SolverError(
            f"this {term.kind} cost is not bound to a human: call term.bind(human, initial) "
            "and use the returned term"
        )
    if is_obstacle_potential(term):
        raise SolverError(
            "the obstacle potential has no SX form: its distances are a NumPy callback of "
            "the capsule end points (posture.casadi_terms.FirasPotential, in an MX graph)"
        )
    p = constants(cost_parameters(term)) if params is None else params
    return symbolic_cost(term).expression(term, kin, p)


# Shared formulas ---------------------------------------------------------------------------


def _angle_scale(degrees_per_metre: Any) -> Any:
    """c_d of Zhao and Badler eq. 10: 360 / (2 pi d)."""
    return 360.0 / (2.0 * math.pi * degrees_per_metre)


def _chord(ca: Any, angle: Any) -> Any:
    """Distance between unit vectors at ``angle``: 2 sin(min(angle, pi) / 2)."""
    return 2.0 * ca.sin(0.5 * ca.fmin(angle, math.pi))


def _power_sum(ca: Any, x: Any, w: Any, exponent: float) -> Any:
    """sum_i w_i |x_i|^p (posture.costs.discomfort.power_sum)."""
    if exponent == 2.0:
        return ca.dot(w, x * x)
    if exponent == 1.0:
        return ca.dot(w, ca.fabs(x))
    return ca.dot(w, ca.fabs(x) ** exponent)


# Goals --------------------------------------------------------------------------------------


def _position_residual(goal: PositionGoal, kin: SymbolicKinematics, p: Params) -> Any:
    # Zhao and Badler eq. 8: r - p.
    return kin.position(goal.frame) - p["target"]


register_goal(
    PositionGoal,
    SymbolicForm(
        structure=lambda g: (),
        parameters=lambda g: {"target": g.target},
        expression=_position_residual,
    ),
)


def _orientation_axes(goal: OrientationGoal | PoseGoal) -> tuple[int, ...]:
    return tuple(k for k, _ in goal._axes())


def _orientation_scales(p: Params, extra: Any = 1.0) -> tuple[Any, Any]:
    c = _angle_scale(p["degrees_per_metre"]) * extra
    return c * p["weight_x"], c * p["weight_y"]


def _orientation_residual(goal: OrientationGoal, kin: SymbolicKinematics, p: Params) -> Any:
    # Zhao and Badler eq. 11: c_dx (x_e - x_g), c_dy (y_e - y_g) over the active axes.
    ca = require_casadi()
    rot = kin.rotation(goal.frame)
    scales = _orientation_scales(p)
    return ca.vertcat(
        *(scales[k] * (rot[:, k] - p["target"][:, k]) for k in _orientation_axes(goal))
    )


def _axis_blocks(
    goal: OrientationGoal | PoseGoal, kin: SymbolicKinematics, target: Any, tolerance: Any
) -> list[tuple[Any, Any]]:
    # Per axis |a_e - a_g|^2 / chord(tol)^2 - 1 <= 0, i.e. angle <= tolerance.
    ca = require_casadi()
    rot = kin.rotation(goal.frame)
    scale = 1.0 / _chord(ca, tolerance) ** 2
    return [(rot[:, k] - target[:, k], scale) for k in _orientation_axes(goal)]


_ORIENTATION_FIELDS = ("degrees_per_metre", "weight_x", "weight_y")


register_goal(
    OrientationGoal,
    SymbolicForm(
        structure=lambda g: (_orientation_axes(g),),
        parameters=lambda g: {
            "target": g.target,
            **{f: np.array(float(getattr(g, f))) for f in _ORIENTATION_FIELDS},
        },
        expression=_orientation_residual,
        blocks=lambda g, kin, p: _axis_blocks(g, kin, p["target"], p["tolerance"]),
    ),
)


def _pose_residual(goal: PoseGoal, kin: SymbolicKinematics, p: Params) -> Any:
    # Zhao and Badler eq. 14: [sqrt(w_p)(r - p); sqrt(w_o) c_d (axes_e - axes_g)].
    ca = require_casadi()
    rot = kin.rotation(goal.frame)
    wp = p["position_weight"]
    scales = _orientation_scales(p, ca.sqrt(1.0 - wp))
    parts = [ca.sqrt(wp) * (kin.position(goal.frame) - p["target"])]
    parts += [scales[k] * (rot[:, k] - p["rotation"][:, k]) for k in _orientation_axes(goal)]
    return ca.vertcat(*parts)


def _pose_blocks(goal: PoseGoal, kin: SymbolicKinematics, p: Params) -> list[tuple[Any, Any]]:
    # Position within tolerance (eq. 17 squared) and each axis within its angle.
    diff = kin.position(goal.frame) - p["target"]
    blocks = [(diff, 1.0 / p["tolerance"] ** 2)]
    return blocks + _axis_blocks(goal, kin, p["rotation"], p["angle_tolerance"])


register_goal(
    PoseGoal,
    SymbolicForm(
        structure=lambda g: (_orientation_axes(g),),
        parameters=lambda g: {
            "target": g.target,
            "rotation": g.rotation,
            "position_weight": np.array(g.position_weight),
            "angle_tolerance": np.array(g.angle_tolerance),
            **{f: np.array(float(getattr(g, f))) for f in _ORIENTATION_FIELDS},
        },
        expression=_pose_residual,
        blocks=_pose_blocks,
    ),
)


def _direction_parts(goal: DirectionGoal, kin: SymbolicKinematics, p: Params) -> tuple[Any, Any]:
    ca = require_casadi()
    v = kin.rotation(goal.frame) @ p["axis"]
    to_target = p["target"] - kin.position(goal.frame)
    dist = ca.norm_2(to_target)
    # At the target itself every direction is as good: u = v keeps the potential finite.
    u = ca.if_else(dist > 1e-9, to_target / ca.fmax(dist, 1e-9), v)
    return u, v


def _direction_residual(goal: DirectionGoal, kin: SymbolicKinematics, p: Params) -> Any:
    # Zhao and Badler eq. 15: c_d (u - v).
    u, v = _direction_parts(goal, kin, p)
    return _angle_scale(p["degrees_per_metre"]) * (u - v)


def _direction_blocks(
    goal: DirectionGoal, kin: SymbolicKinematics, p: Params
) -> list[tuple[Any, Any]]:
    # |u - v|^2 / chord(tol)^2 - 1 <= 0, i.e. angle <= tolerance.
    ca = require_casadi()
    u, v = _direction_parts(goal, kin, p)
    return [(u - v, 1.0 / _chord(ca, p["tolerance"]) ** 2)]


register_goal(
    DirectionGoal,
    SymbolicForm(
        structure=lambda g: (),
        parameters=lambda g: {
            "target": g.target,
            "axis": g.axis,
            "degrees_per_metre": np.array(float(g.degrees_per_metre)),
        },
        expression=_direction_residual,
        blocks=_direction_blocks,
    ),
)


def _line_residual(goal: LineGoal, kin: SymbolicKinematics, p: Params) -> Any:
    # Zhao and Badler eq. 18: (I - nu nu^T)(r - p).
    ca = require_casadi()
    d = kin.position(goal.frame) - p["point"]
    nu = p["direction"]
    return d - nu * ca.dot(nu, d)


register_goal(
    LineGoal,
    SymbolicForm(
        structure=lambda g: (),
        parameters=lambda g: {"point": g.point, "direction": g.direction},
        expression=_line_residual,
    ),
)


def _plane_residual(goal: PlaneGoal, kin: SymbolicKinematics, p: Params) -> Any:
    # Zhao and Badler eq. 20: nu . (r - p).
    ca = require_casadi()
    return ca.reshape(ca.dot(p["normal"], kin.position(goal.frame) - p["point"]), 1, 1)


register_goal(
    PlaneGoal,
    SymbolicForm(
        structure=lambda g: (),
        parameters=lambda g: {"point": g.point, "normal": g.normal},
        expression=_plane_residual,
    ),
)


def _region_residual(goal: RegionGoal, kin: SymbolicKinematics, p: Params) -> Any:
    # r - proj(r): the squared distance to the region is C1.
    ca = require_casadi()
    d = kin.position(goal.frame) - p["center"]
    if goal.shape == "box":
        half = p["half_extents"]
        return d - ca.fmin(ca.fmax(d, -half), half)
    dist = ca.norm_2(d)
    return d * ca.fmax(0.0, 1.0 - p["radius"] / ca.fmax(dist, 1e-12))


register_goal(
    RegionGoal,
    SymbolicForm(
        structure=lambda g: (g.shape,),
        parameters=lambda g: (
            {"center": g.center, "half_extents": g.half_extents}
            if g.shape == "box"
            else {"center": g.center, "radius": np.array(g.radius)}
        ),
        expression=_region_residual,
    ),
)


# Cost terms ---------------------------------------------------------------------------------


def _discomfort_value(term: DiscomfortCost, kin: SymbolicKinematics, p: Params) -> Any:
    # Mi et al. eq. 1 with exponent p: sum_i w_i(d_i) |d_i|^p, d = q - q^N.
    ca = require_casadi()
    d = kin.q - p["neutral"]
    w = ca.if_else(d < 0.0, p["below"], p["above"])
    return _power_sum(ca, d, w, term.exponent)


register_cost(
    DiscomfortCost,
    SymbolicForm(
        structure=lambda t: (float(t.exponent),),
        parameters=lambda t: {"neutral": t._neutral, "below": t._below, "above": t._above},
        expression=_discomfort_value,
    ),
)


def _effort_value(term: EffortCost, kin: SymbolicKinematics, p: Params) -> Any:
    # Mi et al. eq. 2 with exponent p: sum_i w_i |q_i - q_i^0|^p.
    ca = require_casadi()
    return _power_sum(ca, kin.q - p["reference"], p["weights"], term.exponent)


register_cost(
    EffortCost,
    SymbolicForm(
        structure=lambda t: (float(t.exponent),),
        parameters=lambda t: {"reference": t._reference, "weights": t._weights},
        expression=_effort_value,
    ),
)


register_cost(
    PotentialEnergyCost,
    SymbolicForm(
        structure=lambda t: (),
        parameters=lambda t: {"energy0": np.array(t._energy0)},
        # Mi et al. eq. 3 relative to the reference posture: V(q) - V(q_0).
        expression=lambda t, kin, p: kin.potential_energy() - p["energy0"],
    ),
)


def _torque_value(term: TorqueCost, kin: SymbolicKinematics, p: Params) -> Any:
    # Mi et al. eqs. 15-16: tau = g(q) - sum_k J_k^T F_k, sum_i w_i |tau_i / s_i|^p.
    ca = require_casadi()
    loads = [(jid, p[f"point{k}"], p[f"wrench{k}"]) for k, (jid, _, _) in enumerate(term._resolved)]
    tau = kin.static_torque(loads)
    idx = [int(i) for i in term._idx]
    return _power_sum(ca, tau[idx] / p["scale"], p["weights"], term.exponent)


def _torque_parameters(term: TorqueCost) -> dict[str, np.ndarray]:
    out = {"weights": term._scaled_weights, "scale": term._scale}
    for k, (_, placement, wrench) in enumerate(term._resolved):
        out[f"point{k}"] = np.array(placement.translation, dtype=float)
        out[f"wrench{k}"] = np.asarray(wrench, dtype=float)
    return out


register_cost(
    TorqueCost,
    SymbolicForm(
        structure=lambda t: (
            float(t.exponent),
            tuple(int(i) for i in t._idx),
            tuple(int(jid) for jid, _, _ in t._resolved),
        ),
        parameters=_torque_parameters,
        expression=_torque_value,
    ),
)


def _dexterity_value(term: DexterityCost, kin: SymbolicKinematics, p: Params) -> Any:
    # Mi et al. eq. 4 with the position Jacobian: m = sqrt(det(J J^T)).
    ca = require_casadi()
    idx = [int(i) for i in term._idx]
    jac = kin.jacobian(term._fid)[:3, idx]
    m = ca.sqrt(ca.fmax(ca.det(jac @ jac.T), 0.0))
    return -m if term.form == "negative" else 1.0 / (m + p["epsilon"])


register_cost(
    DexterityCost,
    SymbolicForm(
        structure=lambda t: (int(t._fid), tuple(int(i) for i in t._idx), t.form),
        parameters=lambda t: {"epsilon": np.array(t.epsilon)},
        expression=_dexterity_value,
    ),
)


def _barrier_side(ca: Any, rho: Any, rho0: Any, eta: Any, rmin: float, p_rmin: Any) -> Any:
    """Khatib eqs. 27-29 for one side: 0.5 eta (1/rho - 1/rho0)^2 inside rho0."""
    if rmin == 0.0:
        safe = ca.fmax(rho, 1e-300)
        barrier = 0.5 * eta * (1.0 / safe - 1.0 / rho0) ** 2
        return ca.if_else(rho >= rho0, 0.0, ca.if_else(rho <= 0.0, ca.inf, barrier))
    safe = ca.fmax(rho, p_rmin)
    barrier = 0.5 * eta * (1.0 / safe - 1.0 / rho0) ** 2
    # Second-order continuation at rho_min (posture.costs.joint_limit_barrier).
    gap0 = 1.0 / p_rmin - 1.0 / rho0
    u0 = 0.5 * eta * gap0**2
    u1 = -eta * gap0 / p_rmin**2
    u2 = eta * (1.0 / p_rmin**4 + 2.0 * gap0 / p_rmin**3)
    t = rho - p_rmin
    near = u0 + u1 * t + 0.5 * u2 * t * t
    return ca.if_else(rho >= rho0, 0.0, ca.if_else(rho < p_rmin, near, barrier))


def _barrier_value(term: JointLimitBarrier, kin: SymbolicKinematics, p: Params) -> Any:
    ca = require_casadi()
    total = ca.SX(0)
    lo_ok, hi_ok = _barrier_sides(term)
    for a, i in enumerate(int(i) for i in term._idx):
        q = kin.q[i]
        if lo_ok[a]:
            total += _barrier_side(
                ca, q - p["lower"][a], p["rho0"][a], p["eta"], term.rho_min, p["rho_min"]
            )
        if hi_ok[a]:
            total += _barrier_side(
                ca, p["upper"][a] - q, p["rho0"][a], p["eta"], term.rho_min, p["rho_min"]
            )
    return total


def _barrier_sides(term: JointLimitBarrier) -> tuple[tuple[bool, ...], tuple[bool, ...]]:
    # A side with an infinite limit contributes nothing, whatever the posture.
    return (
        tuple(bool(np.isfinite(v)) for v in term._lower),
        tuple(bool(np.isfinite(v)) for v in term._upper),
    )


register_cost(
    JointLimitBarrier,
    SymbolicForm(
        structure=lambda t: (
            tuple(int(i) for i in t._idx),
            _barrier_sides(t),
            t.rho_min == 0.0,
        ),
        parameters=lambda t: {
            "lower": np.where(np.isfinite(t._lower), t._lower, 0.0),
            "upper": np.where(np.isfinite(t._upper), t._upper, 0.0),
            "rho0": t._rho0,
            "eta": np.array(t.eta),
            "rho_min": np.array(t.rho_min),
        },
        expression=_barrier_value,
    ),
)


# Hard clearance constraints (obstacles) ------------------------------------------------------
#
# The signed capsule-primitive distances of posture.obstacles (Khatib 1986, Appendices
# I-III) find the closest point of a link by case analysis and, for cylinders, cones and
# the n-ellipsoid envelopes, by a root search: they have no closed form in CasADi. The
# IPOPT formulation therefore writes the *kinematics* of each protected link symbolically
# (its capsule end points m1(q), m2(q), exact to every derivative) and evaluates the
# *geometry* with the obstacle code of the other solvers (LinkPairs: compiled kernels
# where they exist, the NumPy primitives otherwise), as a CasADi callback of the end points
# with the analytic gradients d rho / d m1 = (1 - lambda) n, d rho / d m2 = lambda n of
# posture.obstacles.primitives. All solvers thus hold the same distances.


def clearance_layout(constraint: Any) -> tuple[tuple[Any, ...], tuple[tuple[int, int, int], ...]]:
    """The links and rows of a bound clearance constraint or obstacle potential.

    Args:
        constraint: A bound :class:`~posture.obstacles.ClearanceConstraint` or
            :class:`~posture.obstacles.ObstaclePotential` (both pair each obstacle with
            the links it protects).

    Returns:
        ``(links, rows)``: the protected :class:`~posture.obstacles.Link` objects in order
        of first use, and one ``(obstacle index, link position in links, primitive index)``
        per row, in the row order of ``ClearanceConstraint.constraints`` and of the
        potential's pairs (obstacle, then protected link, then primitive).

    Raises:
        SolverError: If it is not bound to a human.
    """
    link_set = getattr(constraint, "_links", None)
    protected = getattr(constraint, "_protected", ())
    if link_set is None:
        what = "obstacle potential" if is_obstacle_potential(constraint) else "clearance constraint"
        raise SolverError(f"the {what} is not bound to a human: call .bind(human, ...)")
    order: dict[int, int] = {}
    rows = []
    for o, (obstacle, indices) in enumerate(zip(constraint.obstacles, protected, strict=True)):
        for i in indices:
            position = order.setdefault(int(i), len(order))
            rows += [(o, position, k) for k in range(len(obstacle.primitives))]
    links = tuple(link_set.links[i] for i in order)
    return links, tuple(rows)


def clearance_structure(constraint: Any) -> tuple:
    """Hashable structure of a bound clearance constraint: what its NLP rows depend on.

    The end points of each protected link (frames and offsets) and the row layout; the
    obstacles' geometry, poses, margins, tolerances, the link radii and the time are read
    when the constraint is evaluated, so tasks that differ only in those share one NLP.
    """
    links, rows = clearance_layout(constraint)
    ends = tuple(
        (link.start, tuple(link.start_offset.tolist()), link.end, tuple(link.end_offset.tolist()))
        for link in links
    )
    return ends, rows


def capsule_ends(links: Sequence[Any], kin: SymbolicKinematics) -> Any:
    """End points [m1; m2] of each link, world, stacked, (6 L, 1) SX [m].

    A point p fixed in a frame f is oMf.translation + oMf.rotation p, as
    :class:`posture.obstacles.LinkSet` computes it with Pinocchio.
    """
    ca = require_casadi()
    out = []
    for link in links:
        for frame, offset in ((link.start, link.start_offset), (link.end, link.end_offset)):
            rot, pos = kin.frame_placement(frame)
            out.append(pos + rot @ ca.DM(offset) if np.any(offset) else pos)
    return ca.vertcat(*out) if out else ca.SX(0, 1)


#: Rows farther than this from their margin [m] get no distance curvature
#: (:meth:`ClearanceRows.curvature`).
CURVATURE_RANGE = float("inf")
#: Step of the forward differences of the normal in :meth:`ClearanceRows.curvature` [m].
_NORMAL_STEP = 1e-6
#: A link axis this close to a solid touches it [m] (no curvature): a plane crossed by the
#: link has distance 0 to rounding, within 1e-15 m (``Plane.segment_distance``'s test).
_TOUCHING = 1e-15


@dataclass(frozen=True, eq=False)
class _RowGeometry:
    """The closest points of every row at one set of end points (c rows, world).

    Attributes:
        distance: Signed capsule clearance d [m], (c,).
        lam: Lambda of the link's closest point, (c,).
        point: The link's closest point m, (c, 3) [m].
        normal: d d / d m, the outward unit normal, (c, 3).
    """

    distance: np.ndarray
    lam: np.ndarray
    point: np.ndarray
    normal: np.ndarray


def _link_pairs(constraint: Any) -> LinkPairs:
    """The :class:`LinkPairs` of a bound constraint or potential (built if it has none).

    A bound :class:`~posture.obstacles.ClearanceConstraint` keeps one in ``_pairs``, a bound
    :class:`~posture.obstacles.ObstaclePotential` in ``_table``: reusing it shares its
    cached primitive placements with the projection solver's evaluations.
    """
    for name in ("_pairs", "_table"):
        pairs = getattr(constraint, name, None)
        if isinstance(pairs, LinkPairs) and pairs.obstacles == tuple(constraint.obstacles):
            return pairs
    return LinkPairs(constraint._links, constraint.obstacles, constraint._protected)


class ClearanceRows:
    """Clearances c = d - margin [m] of the rows of a clearance constraint.

    A function of the stacked capsule end points (:func:`capsule_ends`), evaluated with
    the NumPy primitives of the constraint currently bound (:meth:`bind`): c >= 0 is the
    hard constraint distance >= margin (``ClearanceConstraint.constraints`` is
    -c / tolerance). The rows stay in metres: with the joints in radians their gradients
    are lever arms below a metre, which IPOPT handles best unscaled (on the catalogue and
    test obstacle tasks, rows divided by the 1 mm tolerance took two to four times more
    iterations and failed more often). The last evaluation is cached (IPOPT asks for the
    values and the Jacobian at the same point).

    Rows whose primitive has a compiled kernel (points, spheres, half-spaces, planes,
    boxes: :func:`~posture.obstacles.primitives.kernel_code`) are answered in one
    :func:`~posture.obstacles.primitives.segment_distance_rows` call per evaluation by
    the constraint's own :class:`~posture.obstacles.links.LinkPairs`
    (:meth:`~posture.obstacles.links.LinkPairs.segment_rows`, its placements cached per
    time), the others (cylinders, cones, envelopes) by their Python methods; the results
    equal the Python path's (``compiled=False``) to rounding.

    Args:
        layout: :func:`clearance_layout` of a constraint of this structure.
        compiled: Use the compiled kernels where they exist; ``False`` evaluates every
            row pair by pair in Python (the reference the tests compare against).
    """

    def __init__(
        self,
        layout: tuple[tuple[Any, ...], tuple[tuple[int, int, int], ...]],
        compiled: bool = True,
    ):
        self.links, self.rows = layout
        self.count = len(self.rows)
        self.width = 6 * len(self.links)
        self.compiled = bool(compiled)
        self.constraint: Any = None
        self.evaluations = 0
        self._offsets = np.zeros(self.count)
        self._radii: tuple[float, ...] = ()
        self._margins = np.zeros(self.count)
        self._row_radii = np.zeros(self.count)
        self._row_link = np.array([link for _, link, _ in self.rows], dtype=np.int64)
        # Columns of each row's six end-point coordinates in the Jacobian, (c, 6).
        self._columns = 6 * self._row_link[:, None] + np.arange(6)
        self._pairs: LinkPairs | None = None
        self._order = np.zeros(0, dtype=np.int64)
        self._kernel_rows = np.zeros(self.count, dtype=bool)
        self._axes: tuple[float, np.ndarray] | None = None
        self._last: tuple[bytes, np.ndarray, np.ndarray, _RowGeometry] | None = None
        self._found: tuple[bytes, dict[tuple[int, int], Any]] | None = None
        self._sparsity: Any = None
        self._curvature_sparsity: Any = None
        self._functions: dict[str, Any] = {}
        self._curvature_index: tuple[np.ndarray, ...] = ()
        self._nonzeros: tuple[np.ndarray, np.ndarray] = (np.zeros(0, int), np.zeros(0, int))

    def bind(self, constraint: Any, offsets: np.ndarray | None = None) -> None:
        """Evaluate with ``constraint`` from now on (of the same structure).

        Args:
            constraint: A bound clearance constraint or obstacle potential; its
                ``obstacles`` and ``time`` are read at every evaluation.
            offsets: Subtracted from each row, (c,) [m]: rows d - margin - offset
                (default 0).
        """
        links, rows = clearance_layout(constraint)
        if rows != self.rows or len(links) != len(self.links):
            raise SolverError("internal error: clearance constraint of another structure")
        self._offsets = np.zeros(self.count) if offsets is None else np.asarray(offsets, float)
        self.constraint = constraint
        self._radii = tuple(link.radius for link in links)
        self._row_radii = np.array([self._radii[link] for link in self._row_link], dtype=float)
        obstacles = constraint.obstacles
        self._margins = np.array([obstacles[o].margin for o, _, _ in self.rows], dtype=float)
        self._pairs = None
        if self.compiled and self.count:
            pairs = _link_pairs(constraint)
            # LinkPairs orders its rows as clearance_layout does (obstacle, protected link,
            # primitive) and its links by index in the link set; ours by first use.
            position = {id(link): k for k, link in enumerate(links)}
            self._order = np.array(
                [position[id(pairs.link_set.links[i])] for i in pairs.links], dtype=np.int64
            )
            same = len(pairs) == self.count and all(
                (o, k) == (po, pk)
                for (o, _, k), (po, _, pk) in zip(self.rows, pairs.rows, strict=True)
            )
            if not same or np.any(self._order[pairs.link_row] != self._row_link):
                raise SolverError("internal error: link pairs in another order than the rows")
            self._pairs = pairs
            self._kernel_rows = pairs.codes >= 0
        self._axes = None
        self._last = None
        self._found = None

    def evaluate(self, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Values (c,) and Jacobian (c, 6 L) at the stacked end points ``ends`` (6 L,)."""
        last = self._evaluated(ends)
        return last[1], last[2]

    def _evaluated(self, ends: np.ndarray) -> tuple[bytes, np.ndarray, np.ndarray, _RowGeometry]:
        """(key, values, Jacobian, geometry) at ``ends``, cached."""
        if self.constraint is None:
            raise SolverError("internal error: clearance rows evaluated before bind()")
        ends = np.asarray(ends, dtype=float).reshape(-1)
        key = ends.tobytes()
        if self._last is not None and self._last[0] == key:
            return self._last
        self.evaluations += 1
        if self._pairs is None:
            geometry, grad_a, grad_b = self._python_rows(ends)
        else:
            geometry, grad_a, grad_b = self._compiled_rows(ends)
        values = geometry.distance - self._margins - self._offsets
        jac = np.zeros((self.count, self.width))
        jac[np.arange(self.count)[:, None], self._columns] = np.hstack([grad_a, grad_b])
        self._last = (key, values, jac, geometry)
        return self._last

    def _compiled_rows(self, ends: np.ndarray) -> tuple[_RowGeometry, np.ndarray, np.ndarray]:
        """Every row by :meth:`LinkPairs.segment_rows` (one compiled call), gradients too."""
        pairs = self._pairs
        assert pairs is not None  # internal invariant: compiled and bound
        u = ends.reshape(-1, 2, 3)
        m1, m2 = u[:, 0], u[:, 1]
        t = float(self.constraint.time)
        distance, lam, normal, grad_a, grad_b, _ = pairs.segment_rows(
            m1[self._order], m2[self._order], t
        )
        a, b = m1[self._row_link], m2[self._row_link]
        point = a + lam[:, None] * (b - a)
        return _RowGeometry(distance, lam, point, normal), grad_a, grad_b

    def _python_rows(self, ends: np.ndarray) -> tuple[_RowGeometry, np.ndarray, np.ndarray]:
        """Every row by :meth:`Obstacle.segment_distances`, pair by pair, gradients too."""
        found = self._distances(ends)
        rows = [found[(o, link)][k] for o, link, k in self.rows]
        geometry = _RowGeometry(
            np.array([d.distance for d in rows], dtype=float),
            np.array([d.lam for d in rows], dtype=float),
            np.array([d.point for d in rows], dtype=float).reshape(-1, 3),
            np.array([d.normal for d in rows], dtype=float).reshape(-1, 3),
        )
        grad_a = np.array([d.grad_start for d in rows], dtype=float).reshape(-1, 3)
        grad_b = np.array([d.grad_end for d in rows], dtype=float).reshape(-1, 3)
        return geometry, grad_a, grad_b

    def _distances(self, ends: np.ndarray) -> dict[tuple[int, int], Any]:
        """The Python segment distances of every (obstacle, link) pair at ``ends``, cached.

        The reference path (``compiled=False``), and the full
        :class:`~posture.obstacles.primitives.SegmentDistance` of each pair (closest
        points, features) for diagnostics.
        """
        if self.constraint is None:
            raise SolverError("internal error: clearance rows evaluated before bind()")
        ends = np.asarray(ends, dtype=float).reshape(-1)
        key = ends.tobytes()
        if self._found is not None and self._found[0] == key:
            return self._found[1]
        obstacles = self.constraint.obstacles
        t = float(self.constraint.time)
        found: dict[tuple[int, int], Any] = {}
        for o, link, _ in self.rows:
            if (o, link) not in found:
                a, b = ends[6 * link : 6 * link + 3], ends[6 * link + 3 : 6 * link + 6]
                found[(o, link)] = obstacles[o].segment_distances(a, b, self._radii[link], t)
        self._found = (key, found)
        return found

    def _obstacle_axes(self, t: float) -> np.ndarray:
        """Each row's obstacle-frame axes at time ``t``, world, (c, 3, 3); cached per time."""
        if self._axes is None or self._axes[0] != t:
            obstacles = self.constraint.obstacles  # type: ignore[union-attr]
            frames = [obstacle.pose.at(t).rotation for obstacle in obstacles]
            axes = np.array([frames[o] for o, _, _ in self.rows], dtype=float).reshape(-1, 3, 3)
            self._axes = (t, axes)
        return self._axes[1]

    def curvature(self, ends: np.ndarray, rows: Sequence[int] | None = None) -> np.ndarray:
        r"""Hessian of each row with respect to its link's end points u = (m1, m2), (c, 6, 6).

        With m = (1 - lambda) m1 + lambda m2 = B u the link's closest point, n and G the
        gradient and Hessian of the primitive's point distance at m, and delta = m2 - m1,

        .. math::

            \nabla^2 d = B^T G B - \frac{g g^T}{\delta^T G \delta}, \qquad
            g = \begin{bmatrix} -n \\ n \end{bmatrix} + B^T G \delta,

        the second term only when lambda is strictly inside (0, 1) (the closest point
        moves along the link; at an end it stays there) and delta^T G delta > 0 (a link
        parallel to a face has a kink, not a curvature). G is the forward difference of
        the analytic normal n along the obstacle frame's axes (3 point queries per row,
        h = 1e-6 m: for the compiled primitives all rows' queries in one kernel call, as
        zero-length segments; for the others their Python ``point_distance``). It is zero
        inside a solid, where the normal jumps between faces, and for rows farther than
        :data:`CURVATURE_RANGE` from their margin, whose multipliers are negligible (the
        Hessian of the Lagrangian weighs each row's curvature by its multiplier). The
        difference quotient amplifies the rounding of n by 1 / h: G, and so this Hessian,
        agree between the compiled and the Python path to about 1e-10 |G|, not 1e-16. A
        link whose axis touches the solid (within 1e-15 m: a plane it crosses, whose
        distance is 0 to rounding) gets no curvature either.

        Args:
            ends: Stacked end points, (6 L,) [m].
            rows: Only these rows (the others are zero); default all.
        """
        ends = np.asarray(ends, dtype=float).reshape(-1)
        geometry = self._evaluated(ends)[3]
        t = float(self.constraint.time)  # type: ignore[union-attr]
        out = np.zeros((self.count, 6, 6))
        picked = np.arange(self.count) if rows is None else np.asarray(rows, dtype=np.int64)
        picked = picked.reshape(-1)
        keep = (geometry.distance[picked] + self._row_radii[picked] > _TOUCHING) & (
            geometry.distance[picked] - self._margins[picked] <= CURVATURE_RANGE
        )
        picked = picked[keep]
        if not picked.size:
            return out
        axes = self._obstacle_axes(t)
        g = np.empty((picked.size, 3, 3))
        if self._pairs is None:
            kernel = np.zeros(picked.size, dtype=bool)
        else:
            kernel = self._kernel_rows[picked]
        if np.any(kernel):
            g[kernel] = self._compiled_normal_jacobians(geometry, axes, picked[kernel], t)
        for s in np.flatnonzero(~kernel).tolist():
            r = int(picked[s])
            g[s] = self._python_normal_jacobian(geometry, axes[r], r, t)
        u = ends.reshape(-1, 2, 3)
        link = self._row_link[picked]
        delta = np.ascontiguousarray(u[link, 1] - u[link, 0])
        _distance_curvature(
            picked, g, np.ascontiguousarray(axes[picked]), geometry.lam, geometry.normal, delta, out
        )
        return out

    def _compiled_normal_jacobians(
        self, geometry: _RowGeometry, axes: np.ndarray, rows: np.ndarray, t: float
    ) -> np.ndarray:
        """Forward differences dn/dm in the obstacle frames of compiled rows, (k, 3, 3).

        Column j of row r: (R^T n(m + h R e_j) - R^T n(m)) / h, R the obstacle's axes:
        all 3 k normals in one kernel call, each point a zero-length segment.
        """
        pairs = self._pairs
        assert pairs is not None  # internal invariant: compiled rows
        h = _NORMAL_STEP
        rot = axes[rows]
        # points[r, j] = m_r + h R_r e_j (the obstacle axes are the columns of R).
        points = (geometry.point[rows][:, None, :] + h * rot.transpose(0, 2, 1)).reshape(-1, 3)
        found = pairs.point_rows(np.repeat(rows, 3), points, t)
        normals = found.normal.reshape(-1, 3, 3)  # [r, j]: n at m + h R e_j, world
        local = np.einsum("rai,rja->rij", rot, normals)  # [r, :, j] = R^T n_j
        n0 = np.einsum("rai,ra->ri", rot, geometry.normal[rows])
        return (local - n0[:, :, None]) / h

    def _python_normal_jacobian(
        self, geometry: _RowGeometry, rot: np.ndarray, r: int, t: float
    ) -> np.ndarray:
        """Forward differences dn/dm of row ``r`` in its obstacle's frame, (3, 3), by Python."""
        o, _, k = self.rows[r]
        obstacle = self.constraint.obstacles[o]  # type: ignore[union-attr]
        origin = obstacle.pose.at(t).translation
        prim = obstacle.primitives[k]
        h = _NORMAL_STEP
        m = rot.T @ (geometry.point[r] - origin)
        n0 = rot.T @ geometry.normal[r]
        g = np.empty((3, 3))
        eye = np.eye(3)
        for j in range(3):
            g[:, j] = (prim.point_distance(m + h * eye[j], t).gradient - n0) / h
        return g

    def sparsity(self) -> Any:
        """Sparsity of the Jacobian, (c, 6 L): row r depends on its link's six coordinates."""
        if self._sparsity is None:
            ca = require_casadi()
            rows, cols = [], []
            for r, (_, link, _) in enumerate(self.rows):
                rows += [r] * 6
                cols += list(range(6 * link, 6 * link + 6))
            sp = ca.Sparsity.triplet(self.count, self.width, rows, cols)
            self._sparsity = sp
            self._nonzeros = tuple(np.array(v, dtype=int) for v in sp.get_triplet())
        return self._sparsity

    def curvature_sparsity(self) -> Any:
        """Sparsity of d vec(J) / d ends, (c 6 L, 6 L): row r's 6 x 6 block of its link."""
        if self._curvature_sparsity is None:
            ca = require_casadi()
            c = self.count
            rows, cols, index = [], [], []
            for r, (_, link, _) in enumerate(self.rows):
                for j in range(6):
                    for k in range(6):
                        rows.append(r + c * (6 * link + j))
                        cols.append(6 * link + k)
                        index.append((r, j, k))
            sp = ca.Sparsity.triplet(c * self.width, self.width, rows, cols)
            # Nonzero order of the sparsity -> (row, j, k) of the curvature blocks.
            lookup = {(a, b): i for a, b, i in zip(rows, cols, index, strict=True)}
            nz_rows, nz_cols = sp.get_triplet()
            picks = [lookup[(a, b)] for a, b in zip(nz_rows, nz_cols, strict=True)]
            self._curvature_sparsity = sp
            self._curvature_index = tuple(np.array(v, dtype=int) for v in zip(*picks, strict=True))
        return self._curvature_sparsity

    def curvature_dm(self, hess: np.ndarray) -> Any:
        """Curvature blocks (c, 6, 6) as a DM of :meth:`curvature_sparsity`."""
        ca = require_casadi()
        sp = self.curvature_sparsity()
        r, j, k = self._curvature_index
        return ca.DM(sp, hess[r, j, k])

    def sparse(self, jac: np.ndarray) -> Any:
        """A dense Jacobian (c, 6 L) as a DM of :meth:`sparsity`."""
        ca = require_casadi()
        sp = self.sparsity()
        rows, cols = self._nonzeros
        return ca.DM(sp, jac[rows, cols])

    def function(self, name: str = "clearance") -> Any:
        """A CasADi function ``ends (6 L, 1) -> c (c, 1)`` with an analytic Jacobian.

        Its second derivative is :meth:`curvature` (the distance's own curvature with
        respect to the end points: zero on the faces of a box or a half-space, ~1/rho at
        edges, vertices and curved surfaces); through the symbolic end points, the Hessian
        of the Lagrangian also holds the kinematic curvature sum_r mu_r grad(rho_r) .
        d^2 m / dq^2 exactly.
        """
        # CasADi calls back into the Python object: it must live as long as these rows.
        fn = self._functions.get(name)
        if fn is None:
            fn = self._functions[name] = _clearance_callback_class()(name, self, 0)
        return fn


@_jit
def _distance_curvature(rows, g, rot, lam, normal, delta, out):  # noqa: ANN001, ANN202
    """The distance Hessians of :meth:`ClearanceRows.curvature` from dn/dm, compiled.

    Row ``rows[k]`` of ``out`` (c, 6, 6) from ``g[k]``, the forward differences of the
    normal in the obstacle frame ``rot[k]`` (3, 3), and ``delta[k]`` = m2 - m1; ``lam``
    and ``normal`` are indexed by row: G = R sym(g) R^T, then B^T G B and, when the
    closest point moves along the link, the rank-one correction.
    """
    big = np.empty((3, 3))
    sym = np.empty((3, 3))
    gd = np.empty(3)
    cross = np.empty(6)
    for k in range(rows.shape[0]):
        r = rows[k]
        for i in range(3):
            for j in range(3):
                sym[i, j] = 0.5 * (g[k, i, j] + g[k, j, i])
        for i in range(3):
            for j in range(3):
                s = 0.0
                for a in range(3):
                    acc = 0.0
                    for b in range(3):
                        acc += sym[a, b] * rot[k, j, b]
                    s += rot[k, i, a] * acc
                big[i, j] = s
        w, v = 1.0 - lam[r], lam[r]
        for i in range(3):
            for j in range(3):
                out[r, i, j] = w * w * big[i, j]
                out[r, i, j + 3] = w * v * big[i, j]
                out[r, i + 3, j] = v * w * big[i, j]
                out[r, i + 3, j + 3] = v * v * big[i, j]
        along, length = 0.0, 0.0
        for i in range(3):
            gd[i] = big[i, 0] * delta[k, 0] + big[i, 1] * delta[k, 1] + big[i, 2] * delta[k, 2]
            along += delta[k, i] * gd[i]
            length += delta[k, i] * delta[k, i]
        if 0.0 < v < 1.0 and along > 1e-12 * max(length, 1e-12):
            for i in range(3):
                cross[i] = -normal[r, i] + w * gd[i]
                cross[i + 3] = normal[r, i] + v * gd[i]
            for i in range(6):
                for j in range(6):
                    out[r, i, j] -= cross[i] * cross[j] / along


@functools.cache
def _clearance_callback_class() -> type:
    """The CasADi callback class of :class:`ClearanceRows` (defined once CasADi is imported)."""
    ca = require_casadi()

    class ClearanceCallback(ca.Callback):  # type: ignore[misc]
        """Level 0: ends -> c; level 1: (ends, c) -> dc/dends; level 2: structural zeros.

        A Jacobian callback has the inputs of the function it differentiates followed by
        that function's nominal outputs, and one output per (output, input) pair.
        """

        def __init__(self, name: str, rows: ClearanceRows, level: int):
            ca.Callback.__init__(self)
            self.rows, self.level = rows, level
            self._derivative: Any = None
            self._zeros = ca.DM(ca.Sparsity(rows.count * rows.width, rows.count))
            self.construct(name, {"enable_fd": False})

        def get_n_in(self) -> int:
            return (1, 2, 3)[self.level]

        def get_n_out(self) -> int:
            return (1, 1, 2)[self.level]

        def get_sparsity_in(self, i: int) -> Any:
            c, w = self.rows.count, self.rows.width
            shapes = [ca.Sparsity.dense(w, 1), ca.Sparsity.dense(c, 1), self.rows.sparsity()]
            return shapes[i]

        def get_sparsity_out(self, i: int) -> Any:
            c, w = self.rows.count, self.rows.width
            if self.level == 0:
                return ca.Sparsity.dense(c, 1)
            if self.level == 1:
                return self.rows.sparsity()
            return self.rows.curvature_sparsity() if i == 0 else ca.Sparsity(c * w, c)

        def eval(self, arg: Sequence[Any]) -> list[Any]:
            # The input is dense (get_sparsity_in): its nonzeros are the vector, and
            # reading them is several times faster than NumPy's conversion of a DM. Dense
            # outputs are returned as arrays, which CasADi converts faster than a DM.
            ends = np.array(arg[0].nonzeros(), dtype=float)
            if self.level == 2:
                hess = self.rows.curvature(ends)
                return [self.rows.curvature_dm(hess), self._zeros]
            values, jac = self.rows.evaluate(ends)
            if self.level == 0:
                return [values]
            return [self.rows.sparse(jac)]

        def has_jacobian(self) -> bool:
            return self.level < 2

        def get_jacobian(self, name: str, inames: Any, onames: Any, opts: Any) -> Any:
            self._derivative = type(self)(name, self.rows, self.level + 1)
            return self._derivative

    return ClearanceCallback


# Soft obstacles: the FIRAS potential ---------------------------------------------------------
#
# The potential of posture.obstacles.ObstaclePotential (Khatib 1986 eqs. 17, 23-25) over
# the same capsule end points: the rows rho = d - margin of a ClearanceRows (the NumPy
# distances), then U(rho) by the NumPy firas itself. Its derivatives with respect to the
# end points u follow by the chain rule; through the symbolic end points CasADi adds the
# kinematic part, so that IPOPT sees the exact gradient and Hessian of the NumPy potential.

#: Cap of U''(rho) in :meth:`FirasPotential.hessian` (as ``ObstaclePotential.hessian``):
#: finite where a pure barrier (rho_min = 0) is infinite.
CURVATURE_CAP = 1e12
#: rho_floor = max(rho_min, FLOOR_FRACTION rho_0) of :attr:`FirasPotential.floor_rows`.
FLOOR_FRACTION = 1e-3


class FirasPotential:
    r"""The FIRAS potential of a bound obstacle potential as a function of the end points.

    With rho_r = d_r(u) - margin_r the rows of :class:`ClearanceRows` (one per obstacle,
    protected link and primitive, u the stacked capsule end points of
    :func:`capsule_ends`),

    .. math::

        U(u) = \sum_r U_r(\rho_r), \qquad
        \nabla U = \sum_r U_r'(\rho_r) \nabla \rho_r, \qquad
        \nabla^2 U = \sum_r U_r''(\rho_r) \nabla \rho_r \nabla \rho_r^T
            + U_r'(\rho_r) \nabla^2 \rho_r,

    with U_r, U_r' from :func:`posture.obstacles.potentials.firas` (eq. 17 and the slope
    whose negative is the force magnitude of eq. 18) and U_r'' from ``firas_curvature``,
    each with the row's obstacle's rho_0 and eta and the term's rho_min: exactly the sum of
    ``ObstaclePotential.value``. The distance curvature nabla^2 rho_r is
    :meth:`ClearanceRows.curvature`, asked only for rows within rho_0 (beyond it U_r' = 0).
    Unweighted (the NLP multiplies by the term's weight). The last evaluation is cached.

    Attributes:
        rows: The rows rho = d - margin [m].
        floor_rows: The rows rho - rho_floor [m], rho_floor = max(rho_min, 1e-3 rho_0)
            (:data:`FLOOR_FRACTION`): >= 0 keeps every link where U is finite and
            smooth (the soft obstacles held as hard ones, a start for the soft problem).

    Args:
        layout: :func:`clearance_layout` of a potential of this structure.
        compiled: Distances by the compiled kernels where they exist (see
            :class:`ClearanceRows`); ``False``: every row in Python.
    """

    def __init__(
        self,
        layout: tuple[tuple[Any, ...], tuple[tuple[int, int, int], ...]],
        compiled: bool = True,
    ):
        self.rows = ClearanceRows(layout, compiled)
        self.floor_rows = ClearanceRows(layout, compiled)
        self.width = self.rows.width
        self.term: Any = None
        self._rho_0 = np.zeros(0)
        self._eta = np.zeros(0)
        self._rho_min = 0.0
        self._last: tuple[bytes, float, np.ndarray, np.ndarray, np.ndarray] | None = None
        self._functions: dict[str, Any] = {}

    def bind(self, term: Any) -> None:
        """Evaluate with the bound obstacle potential ``term`` from now on (same structure)."""
        if not is_obstacle_potential(term):
            raise SolverError(
                f"internal error: expected an ObstaclePotential, got {type(term).__name__}"
            )
        self.rows.bind(term)
        obstacles = term.obstacles
        self._rho_0 = np.array([obstacles[o].rho_0 for o, _, _ in self.rows.rows], dtype=float)
        self._eta = np.array([obstacles[o].eta for o, _, _ in self.rows.rows], dtype=float)
        self._rho_min = float(term.rho_min)
        self.floor_rows.bind(term, np.maximum(self._rho_min, FLOOR_FRACTION * self._rho_0))
        self.term = term
        self._last = None

    def _rows(self, ends: np.ndarray) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """U, then each row's rho, U' and the rows' Jacobian d rho / d u (c, 6 L); cached."""
        if self.term is None:
            raise SolverError("internal error: obstacle potential evaluated before bind()")
        ends = np.asarray(ends, dtype=float).reshape(-1)
        key = ends.tobytes()
        if self._last is not None and self._last[0] == key:
            return self._last[1:]
        rho, jac = self.rows.evaluate(ends)
        total, slopes = 0.0, np.zeros(rho.size)
        for r, value in enumerate(rho.tolist()):
            u, slopes[r] = firas(value, self._rho_0[r], self._eta[r], self._rho_min)
            total += u
        self._last = (key, total, rho, slopes, jac)
        return total, rho, slopes, jac

    def value(self, ends: np.ndarray) -> float:
        """U at the stacked end points ``ends`` (6 L,) [m] (dimensionless with eta in m^2)."""
        return self._rows(ends)[0]

    def gradient(self, ends: np.ndarray) -> np.ndarray:
        """dU/du = sum_r U'(rho_r) d rho_r / d u, (6 L,)."""
        _, _, slopes, jac = self._rows(ends)
        active = np.flatnonzero(slopes)
        if not active.size:
            return np.zeros(self.width)
        rows = jac[active]
        with np.errstate(invalid="ignore"):
            parts = slopes[active, None] * rows
        # A pure barrier's infinite slope times a structural zero is no nan.
        parts[rows == 0.0] = 0.0
        return parts.sum(axis=0)

    def hessian(self, ends: np.ndarray) -> np.ndarray:
        """d2U/du2, (6 L, 6 L): U'' grad rho grad rho^T + U' d2 rho over rows within rho_0.

        U'' is capped at :data:`CURVATURE_CAP` (a pure barrier is infinite at the margin).
        """
        _, rho, slopes, jac = self._rows(ends)
        active = np.flatnonzero(slopes)
        out = np.zeros((self.width, self.width))
        if not active.size:
            return out
        curvature = self.rows.curvature(ends, active)
        for r in active.tolist():
            link = self.rows.rows[r][1]
            second = firas_curvature(rho[r], self._rho_0[r], self._eta[r], self._rho_min)
            row = jac[r]
            out += min(second, CURVATURE_CAP) * np.outer(row, row)
            block = slice(6 * link, 6 * link + 6)
            out[block, block] += slopes[r] * curvature[r]
        return 0.5 * (out + out.T)

    def function(self, name: str = "obstacle_potential") -> Any:
        """A CasADi function ``ends (6 L, 1) -> U (1, 1)`` with analytic derivatives.

        Its first and second derivatives are :meth:`gradient` and :meth:`hessian`.
        """
        # CasADi calls back into the Python object: it must live as long as this term.
        fn = self._functions.get(name)
        if fn is None:
            fn = self._functions[name] = _potential_callback_class()(name, self, 0)
        return fn


@functools.cache
def _potential_callback_class() -> type:
    """The CasADi callback class of :class:`FirasPotential` (defined once CasADi is imported)."""
    ca = require_casadi()

    class PotentialCallback(ca.Callback):  # type: ignore[misc]
        """One derivative level of the potential (w = 6 L).

        Level 0: ends -> U; level 1: (ends, U) -> dU/dends (1, w); level 2: (ends, U,
        dU/dends) -> (d2U/dends2 (w, w), structural zeros (w, 1)).
        A Jacobian callback has the inputs of the function it differentiates followed by
        that function's nominal outputs, and one output per (output, input) pair.
        """

        def __init__(self, name: str, potential: FirasPotential, level: int):
            ca.Callback.__init__(self)
            self.potential, self.level = potential, level
            self._derivative: Any = None
            self._zeros = ca.DM(ca.Sparsity(potential.width, 1))
            self.construct(name, {"enable_fd": False})

        def get_n_in(self) -> int:
            return (1, 2, 3)[self.level]

        def get_n_out(self) -> int:
            return (1, 1, 2)[self.level]

        def get_sparsity_in(self, i: int) -> Any:
            w = self.potential.width
            shapes = [ca.Sparsity.dense(w, 1), ca.Sparsity.dense(1, 1), ca.Sparsity.dense(1, w)]
            return shapes[i]

        def get_sparsity_out(self, i: int) -> Any:
            w = self.potential.width
            if self.level == 0:
                return ca.Sparsity.dense(1, 1)
            if self.level == 1:
                return ca.Sparsity.dense(1, w)
            return ca.Sparsity.dense(w, w) if i == 0 else ca.Sparsity(w, 1)

        def eval(self, arg: Sequence[Any]) -> list[Any]:
            # Dense input and outputs: read the nonzeros, return arrays (faster than DMs).
            ends = np.array(arg[0].nonzeros(), dtype=float)
            if self.level == 0:
                return [self.potential.value(ends)]
            if self.level == 1:
                return [self.potential.gradient(ends).reshape(1, -1)]
            return [self.potential.hessian(ends), self._zeros]

        def has_jacobian(self) -> bool:
            return self.level < 2

        def get_jacobian(self, name: str, inames: Any, onames: Any, opts: Any) -> Any:
            self._derivative = type(self)(name, self.potential, self.level + 1)
            return self._derivative

    return PotentialCallback
