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

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from posture.casadi_model import SymbolicKinematics, require_casadi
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
from posture.obstacles.potentials import ObstaclePotential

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


# moved to posture.obstacles.symbolic; the lead removes this at merge ------------------------
from posture.obstacles.symbolic import (  # noqa: E402
    CURVATURE_CAP,
    CURVATURE_RANGE,
    FLOOR_FRACTION,
    ClearanceRows,
    FirasPotential,
    capsule_ends,
    clearance_layout,
    clearance_structure,
)
