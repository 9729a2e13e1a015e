r"""IPOPT on CasADi: the four strategies of Mi et al. (2004) as options of ``method = "ipopt"``.

The task (goals, cost terms, linear joint constraints, joint limits) is written in CasADi
(:mod:`posture.casadi_model`, :mod:`posture.casadi_terms`) as a function of the active
joints x = q[active], and solved with IPOPT using exact first and second derivatives. Mi et
al.'s "Real-Time Algorithm" compares four ways to combine the cost with the reach goal; all
four are here, with IPOPT in the role of their DOT optimiser. With C(q) the weighted cost
terms plus the soft-goal potentials (Zhao and Badler eq. 2), r_h the residuals of the hard
goals, g_h(q) <= 0 their normalised tolerance constraints (Mi et al. eq. 17 squared) and
the joint limits of eq. 18:

``constrained`` (their DIS-CONS)
    min_x C(q)  s.t.  g_h(q) <= 0, linear constraints, q^L <= q <= q^U, from q0. The
    reach constraints are lifted (:class:`TaskNLP`): slacks s_b = e_b(q) sqrt(k_b) with
    ||s_b|| <= 1, the same feasible set in a form IPOPT converges on faster.
``weighted`` (their MOO)
    min_x C(q) + mu sum_h ||r_h(q)||^2  s.t. linear constraints and limits: no reach
    constraint; ``distance_weight`` mu [1/m^2] trades cost for distance. At a minimum the
    reach error is about |grad C| / (2 mu sigma) (sigma the smallest singular value of the
    reach Jacobian); with the default mu = 1e7 it stays below
    :data:`WEIGHTED_TOLERANCE` (0.1 mm) on reachable targets of the suites of
    ``benchmarks/mi2004_strategies.py`` (typically 1e-6 m), so ``reached`` is usually true;
    a goal with a tighter tolerance than the reach error gives ``reached = False`` with the
    posture close. Like the paper's MOO it trades a small reach error for speed.
``feasibility_first`` (their CONS-DOT)
    first min_x sum_h ||r_h||^2 within the limits (skipped when q0 already meets the hard
    goals), then ``constrained`` from that posture.
``nested`` (their DOT-DOT)
    an outer problem over a posture z minimises the cost C(y*(z)), where the inner
    problem y*(z) = argmin_y ||y - z||^2 s.t. e_b(y) = 0 keeps the end effector exactly on
    the target: the closest posture to z that reaches. The outer gradient and Hessian come
    from the parametric sensitivity of the inner solution (:class:`_Nested`); joint limits
    bound both z and y*(z) (and, if that smooth variant fails, the inner problem holds the
    limits itself). Because the inner problem reaches exactly (distance ~1e-15 m)
    where the others stop on the 0.1 mm tolerance, its cost is a few 1e-4 higher. Like the
    paper's DOT-DOT it is the slowest: one inner IPOPT solve per outer iteration.

Hard obstacles (Khatib 1986; ``[[obstacles]]`` with ``hard = true``): every (obstacle,
primitive, protected link) row of :class:`posture.obstacles.ClearanceConstraint` becomes
the inequality c = d(q) - margin >= 0 [m], with the very distances of the NumPy side: the
capsule end points m1(q), m2(q) are symbolic, the capsule-primitive distance is the NumPy
primitive itself behind a CasADi callback (:class:`posture.casadi_terms.ClearanceRows`)
with its analytic gradient (d rho / d m1 = (1 - lambda) n, d rho / d m2 = lambda n) and
its curvature. The Hessian of the Lagrangian stays exact for the kinematics (through the
symbolic end points) and for the distance wherever it is smooth: the curvature of the
point distance is a finite difference of the analytic normal, and the closest point's
motion along the link enters in closed form (:meth:`ClearanceRows.curvature`). Symbolic
distances were not used because the cylinder, cone and envelope cases need a root
search, and the box and cylinder cases a case analysis, that CasADi cannot write without
approximation; a limited-memory Hessian took hundreds of iterations more. The obstacles
make the problem nonconvex, so ``constrained`` and ``weighted`` first solve the
obstacle-free problem: if its posture keeps every margin it is the answer, otherwise the
full problem is solved from three starts (the clear posture nearest to it, q0, a seeded
blend of q0) and the best result is kept (see :func:`_solve_once`): the long runs with
obstacles amplify rounding, and with two starts the minimum found on reach_into_box and
look_past_panel depended on it; ``feasibility_first`` reaches without the obstacles, then
solves with them; ``nested`` holds the clearances of y*(z) in its outer problem with a
limited-memory Hessian (slow; it converges on reach_past_shelf_edge and reach_into_box,
not on reach_under_table and look_past_panel). Moving obstacles are placed at the
constraint's time, as in :meth:`posture.task.Task.evaluate`. ``Result.info`` holds
``clear``, ``clearances`` and each row's multiplier, d(objective)/d(margin).

Soft obstacles (``hard = false``, Khatib eqs. 17-18, 23-25): the FIRAS potential of
:class:`posture.obstacles.ObstaclePotential`, U = sum_r 1/2 eta (1/rho_r - 1/rho_0)^2
over the (obstacle, protected link, primitive) rows within rho_0, rho_r = d_r - margin,
is a term of the objective. In the SX graph its unweighted value is a placeholder
(:attr:`TaskNLP.u`); the MX graph of each solver puts in its place a callback of the
symbolic capsule end points (:class:`posture.casadi_terms.FirasPotential`) that evaluates
the rows with the NumPy primitives and U with the NumPy ``firas`` itself (its rho_min
continuation included), with the gradient sum U'(rho) grad rho and the Hessian sum
U''(rho) grad rho grad rho^T + U'(rho) hess rho (the distance curvature of
:meth:`~posture.casadi_terms.ClearanceRows.curvature`; the kinematic curvature through
the end points is CasADi's): IPOPT minimises the NumPy potential with exact derivatives
wherever it is smooth. The obstacle-free problem is solved first, as for hard obstacles:
if its posture leaves every protected link beyond rho_0 (and keeps the hard margins), the
potential is zero there, its least value, and that posture is the answer. If it puts a
link inside a soft obstacle's margin (rho < 0, where the barrier is finite only by its
rho_min continuation and a minimum found from there may stay inside), the soft obstacles
are first held as hard ones (rho >= rho_floor = max(rho_min, 1e-3 rho_0), where U is
finite, without the potential: the ``_hardened`` phase) and the full problem starts from
that posture; otherwise from the obstacle-free posture; and from q0 and a blend of it;
the best result wins. The potential of a link has a kink where two features of a
primitive are equally close to it (a forearm over a board, its wrist above the face and
its elbow by the front edge); a minimum there is no KKT point and IPOPT cycles around it,
so the runs with soft obstacles are watched (:class:`_IterateMonitor`): a run whose best
iterate (feasible first, then the objective) has not improved for
:data:`STALL_ITERATIONS` iterations is stopped and returns that iterate (``status =
"no_descent"``). ``Result.info["potential_clearances"]`` holds the smallest
protected-link distance to each soft obstacle.

Speed: the NLP of a task is built once per *task structure* (human, goal kinds and
frames, hard flags, cost kinds and their joint sets, active joints, constraint counts,
the protected links of hard and soft obstacles) and reused for every task with that
structure: targets, weights, tolerances, neutral and initial postures are NLP parameters
(:class:`TaskNLP`), obstacle geometry (and rho_0, eta, rho_min) is read at solve time.
IPOPT starts from a posture on the targets: the projection solver's compiled SQP
predictor where it applies (position goals, quadratic costs: a few SQP steps that reach the
targets near the constrained minimum, :func:`_predicted_start`), else the least-norm Newton
steps of :meth:`TaskNLP.guess`; its options are tuned for these small NLPs
(:data:`_SPEED_OPTIONS`; :data:`_FREE_OPTIONS` without obstacles; :data:`_NEAR_OPTIONS`
from such a start: bound multipliers on the central path from a small barrier parameter,
the ball's slacks boxed), so that a cold solve takes 7-9 iterations on the benchmark
suites; ``warm_start=<previous
result>`` reuses that solution's slacks and multipliers (a neighbouring target then takes
about three iterations). Solves of one model are serialised
(:mod:`posture.solvers.locking`): threads are safe but take turns.
``compile = True`` generates C code for the NLP functions and compiles it with the system
compiler, cached on disk by content (:func:`posture.casadi_model.compile_nlpsol`); with
obstacles only the obstacle-free phase is compiled (the callbacks stay in Python).
Measured in ``benchmarks/mi2004_strategies.py``.

The entry point is :func:`solve_ipopt`; ``posture.solve(task, method="ipopt", ...)``
dispatches to it.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import threading
import time
import weakref
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from posture import casadi_terms as terms
from posture.casadi_model import (
    SymbolicKinematics,
    compile_nlpsol,
    model_fingerprint,
    require_casadi,
)
from posture.exceptions import InvalidInput, SolverError
from posture.result import Result
from posture.solvers.locking import serialised
from posture.task import Evaluation, Task

__all__ = [
    "DEFAULT_OPTIONS",
    "GUESS_STEPS",
    "STRATEGIES",
    "WEIGHTED_TOLERANCE",
    "TaskNLP",
    "human_fingerprint",
    "solve_ipopt",
    "task_nlp",
    "task_structure",
]

#: Strategies of ``method = "ipopt"`` and the Mi et al. 2004 method each one is.
STRATEGIES: dict[str, str] = {
    "constrained": "DIS-CONS: minimise the cost subject to the reach constraints",
    "weighted": "MOO: minimise cost + distance_weight * squared distance, no constraint",
    "feasibility_first": "CONS-DOT: minimise the distance first, then constrained from there",
    "nested": "DOT-DOT: outer problem over the cost, inner problem keeps the goal reached",
}

#: Reach error [m] the ``weighted`` strategy stays within on reachable targets with the
#: default ``distance_weight`` (checked by the tests, measured by the benchmark); the
#: error scales as 1 / distance_weight.
WEIGHTED_TOLERANCE = 1e-4

#: Options of :func:`solve_ipopt` and their defaults.
DEFAULT_OPTIONS: dict[str, Any] = {
    "strategy": "constrained",
    "max_iterations": 500,
    "starts": 4,
    "seed": 0,
    "tolerance": 1e-9,
    "distance_weight": 1e7,
    "hessian": "exact",
    "compile": False,
    "linear_solver": "mumps",
    "initial_guess": True,
    "print_level": 0,
    "ipopt_options": {},
    "warm_start": None,
}

_HESSIANS = ("exact", "limited-memory")
#: Newton steps of :meth:`TaskNLP.guess`.
GUESS_STEPS = 8
# Hard constraints are held with this relative margin, so that IPOPT's final constraint
# violation (<= constr_viol_tol) never pushes a goal past its tolerance.
_MARGIN = 1e-7
_CONSTR_VIOL_TOL = 1e-9
# Clearance rows d - margin >= this [m] (see TaskNLP.with_clearance).
_CLEARANCE_GUARD = 1e-8


# The task as an NLP ------------------------------------------------------------------------


def _linear_structure(task: Task) -> tuple[int, int]:
    a_eq, _, a_in, _ = task.linear
    return a_eq.shape[0], a_in.shape[0]


def task_structure(task: Task) -> tuple:
    """Hashable structure of a task: what its NLP's expression graph depends on.

    Two tasks of the same human with the same structure share one :class:`TaskNLP`. Hard
    and soft obstacles enter by their protected links' end points and row layout
    (:func:`posture.casadi_terms.clearance_structure`); their geometry, poses, margins,
    rho_0, eta, rho_min and the time are read at solve time.

    Raises:
        SolverError: If a goal or cost term has no CasADi form.
    """
    clearance = task.clearance
    return (
        tuple(terms.goal_structure(g) for g in task.goals),
        tuple(terms.cost_structure(c) for c in task.bound_costs),
        tuple(int(i) for i in task.active),
        _linear_structure(task),
        None if clearance is None else terms.clearance_structure(clearance),
    )


class TaskNLP:
    """A task's objective parts and constraints as SX functions of the active joints.

    Built from one task; serves every task of the same human and structure
    (:func:`task_structure`), whose numbers enter as the parameter vector ``p``.

    Hard goals are available in two equivalent forms. ``hard`` is the squared, normalised
    form g_b = k_b ||e_b(q)||^2 - 1 <= 0 of :meth:`posture.goals.goal.Goal.constraints`.
    The *lifted* form adds slack variables s_b (one per entry of e_b) with
    ``e_b sqrt(k_b) - s_b = 0`` and ``||s_b||^2 <= 1``: the same feasible set, but the
    nonlinear constraint becomes a mild equality and the tolerance ball a convex quadratic
    in three variables, which IPOPT solves in about 30 % fewer iterations and without the
    stalls of the squared form near a 0.1 mm tolerance (measured on the reach suite).

    Attributes:
        x: Decision variables, the active joints, (n, 1) SX [rad or m].
        s: Slack variables of the lifted hard goals, (n_s, 1) SX.
        p: Task parameters, (np, 1) SX (``parameters(task, q0)`` gives their values).
        active: q indices of the active joints, (n,).
        cost: Weighted sum of the cost terms, SX scalar.
        soft: Weighted soft-goal potentials, SX scalar.
        objective: ``cost + soft`` (what every solver of posture minimises).
        distance: Sum of the squared hard-goal residuals (Mi et al.'s distance, squared).
        hard: Squared normalised hard-goal constraints g_b <= 0, (c, 1).
        lifted: ``e_b sqrt(k_b) - s_b`` (= 0), (n_s, 1).
        balls: ``||s_b||^2`` (<= 1), (c, 1).
        scaled_blocks: ``e_b sqrt(k_b)`` stacked, (n_s, 1).
        block_scales: sqrt(k_b) of each entry of ``scaled_blocks``, (n_s, 1) (of p only).
        linear_eq: A_eq q - b_eq (= 0), (m_eq, 1).
        linear_in: A_in q - b_in (<= 0), (m_in, 1).
        term_values: Unweighted value of each cost term, in task order (an obstacle
            potential's is its placeholder in ``u``).
        goal_residuals: Residual of each goal, in task order.
        q: The full posture as a function of x and p, (nq, 1).
        capsule_ends: End points of the links protected by hard obstacles, (6 L, 1) [m].
        clearance: Their clearance rows d - margin [m]
            (:class:`posture.casadi_terms.ClearanceRows`, bound to a task's constraint by
            :meth:`bind`), or ``None`` without hard obstacles.
        has_clearance: Whether the task has hard obstacles.
        u: Placeholders of the obstacle potentials' unweighted values U_k, (k, 1) SX, in
            ``cost``, ``objective`` and ``term_values``; :meth:`solver` and
            :meth:`function` put the potentials' callbacks of the capsule end points in
            their place (:class:`posture.casadi_terms.FirasPotential`, bound by
            :meth:`bind`).
        potentials: The :class:`~posture.casadi_terms.FirasPotential` of each obstacle
            potential (soft obstacles) among the cost terms.
        has_potential: Whether the task has soft obstacles.
        has_obstacles: Whether it has hard or soft obstacles (NumPy callbacks in the NLP).
    """

    def __init__(self, task: Task):
        ca = require_casadi()
        self._ca = ca
        self.human = task.human
        self.structure = task_structure(task)
        self.active = np.array(task.active, dtype=int)
        nq = task.human.nq
        kin = SymbolicKinematics.from_human(task.human)
        par = terms.ParameterSet()
        initial = par.add("q0", {"q": np.zeros(nq)})["q"]
        goal_params = [
            par.add(f"goal{i}", terms.goal_parameters(g)) for i, g in enumerate(task.goals)
        ]
        cost_params = [
            par.add(f"cost{i}", terms.cost_parameters(c)) for i, c in enumerate(task.bound_costs)
        ]
        m_eq, m_in = _linear_structure(task)
        lin = par.add(
            "linear",
            {
                "a_eq": np.zeros((m_eq, nq)),
                "b_eq": np.zeros(m_eq),
                "a_in": np.zeros((m_in, nq)),
                "b_in": np.zeros(m_in),
            },
        )
        self._nparams = par.size

        residuals, soft, distance, hard, scaled, reach = [], ca.SX(0), ca.SX(0), [], [], []
        scales = []
        for goal, gp in zip(task.goals, goal_params, strict=True):
            r = terms.goal_residual(goal, kin, gp)
            residuals.append(r)
            if goal.hard:
                distance += ca.dot(r, r)
                reach.append(r)
                for e, k in terms.goal_blocks(goal, kin, gp):
                    hard.append(k * ca.dot(e, e) - 1.0)
                    scaled.append(ca.sqrt(k) * e)
                    scales.append(ca.sqrt(k) * ca.SX.ones(e.numel()))
            else:
                soft += gp["weight"] * ca.dot(r, r)
        values, cost = [], ca.SX(0)
        # Soft obstacles: each potential's unweighted value is a placeholder symbol u_k,
        # replaced by its callback of the capsule end points when an NLP is assembled.
        placeholders, potential_layouts, potential_terms = [], [], []
        for i, (term, cp) in enumerate(zip(task.bound_costs, cost_params, strict=True)):
            if terms.is_obstacle_potential(term):
                v = ca.SX.sym(f"cost{i}.potential")
                placeholders.append(v)
                potential_layouts.append(terms.clearance_layout(term))
                potential_terms.append(i)
            else:
                v = terms.cost_value(term, kin, cp)
            values.append(v)
            cost += cp["weight"] * v
        q_sym = kin.q
        clearance = task.clearance
        layout = None if clearance is None else terms.clearance_layout(clearance)
        ends = ca.SX(0, 1) if layout is None else terms.capsule_ends(layout[0], kin)
        potential_ends = [terms.capsule_ends(links, kin) for links, _ in potential_layouts]
        lin_eq = lin["a_eq"] @ q_sym - lin["b_eq"] if m_eq else ca.SX(0, 1)
        lin_in = lin["a_in"] @ q_sym - lin["b_in"] if m_in else ca.SX(0, 1)

        # Substitute q = (x on the active joints, q0 elsewhere) in every expression.
        self.x = ca.SX.sym("x", self.active.size)
        position = {int(i): k for k, i in enumerate(self.active)}
        q_full = ca.vertcat(
            *(self.x[position[i]] if i in position else initial[i] for i in range(nq))
        )
        exprs = [
            cost,
            soft,
            distance,
            ca.vertcat(*hard) if hard else ca.SX(0, 1),
            ca.vertcat(*scaled) if scaled else ca.SX(0, 1),
            ca.vertcat(*reach) if reach else ca.SX(0, 1),
            lin_eq,
            lin_in,
            ends,
        ]
        exprs += values + residuals + potential_ends
        exprs = ca.substitute(exprs, [q_sym], [q_full])
        potential_ends = exprs[len(exprs) - len(potential_ends) :]
        exprs = exprs[: len(exprs) - len(potential_ends)]
        (
            self.cost,
            self.soft,
            self.distance,
            self.hard,
            self.scaled_blocks,
            self.reach,
            self.linear_eq,
            self.linear_in,
            self.capsule_ends,
        ) = exprs[:9]
        self.term_values = tuple(exprs[9 : 9 + len(values)])
        self.goal_residuals = tuple(exprs[9 + len(values) :])
        self.objective = self.cost + self.soft
        self.q = q_full
        self.p = par.symbol
        self.has_hard = bool(hard)
        sizes = [int(e.numel()) for e in scaled]
        self.s = ca.SX.sym("s", sum(sizes))
        self.lifted = self.scaled_blocks - self.s
        # sqrt(k_b) of each entry of the stacked blocks (a function of p only).
        self.block_scales = ca.vertcat(*scales) if scales else ca.SX(0, 1)
        cuts = np.cumsum([0, *sizes])
        self.balls = ca.vertcat(
            *(ca.dot(self.s[a:b], self.s[a:b]) for a, b in zip(cuts[:-1], cuts[1:], strict=True))
        )
        self._block_cuts = cuts
        self.t = ca.SX.sym("t", self.reach.numel())
        self._reach_fun = ca.Function("reach", [self.x, self.p], [self.reach])
        # Hard obstacles: c = d - margin >= 0 [m] per (obstacle, link, primitive), the
        # NumPy distances of the capsule end points (posture.casadi_terms.ClearanceRows).
        self.clearance = None if layout is None else terms.ClearanceRows(layout)
        self.has_clearance = self.clearance is not None
        self._ends_fun = ca.Function("capsule_ends", [self.x, self.p], [self.capsule_ends])
        # Kept alive here: CasADi calls back into this Python object.
        self._clearance_fn = None if self.clearance is None else self.clearance.function()
        # Soft obstacles: U_k of the FIRAS potentials (posture.casadi_terms.FirasPotential)
        # in place of the placeholders u_k of cost, objective and term_values.
        self.u = ca.vertcat(*placeholders) if placeholders else ca.SX(0, 1)
        self.potentials = tuple(terms.FirasPotential(lay) for lay in potential_layouts)
        self._potential_terms = tuple(potential_terms)
        self.has_potential = bool(self.potentials)
        self.has_obstacles = self.has_clearance or self.has_potential
        self._potential_ends_funs = tuple(
            ca.Function(f"potential_ends{k}", [self.x, self.p], [e])
            for k, e in enumerate(potential_ends)
        )
        self._potential_fns = tuple(
            pot.function(f"obstacle_potential{k}") for k, pot in enumerate(self.potentials)
        )
        self.monitor = _IterateMonitor(self)
        self._iteration_callbacks: list[Any] = []
        self._hardened_fns = tuple(
            pot.floor_rows.function(f"obstacle_rows{k}") for k, pot in enumerate(self.potentials)
        )
        self._solvers: dict[Any, Any] = {}
        self.lock = threading.RLock()  # one solve at a time (solve_ipopt)
        self._bounds: dict[tuple[str | None, bool], tuple[np.ndarray, np.ndarray]] = {}
        self._guess_functions: dict[bool, Any] = {}

    # Numbers -------------------------------------------------------------------------------

    def parameters(self, task: Task, q0: np.ndarray, check: bool = True) -> np.ndarray:
        """Parameter values of a task with this structure, started at q0, (np,).

        Args:
            task: A task of this NLP's structure and human model.
            q0: Start posture; its inactive joints are held, (nq,).
            check: Verify the structure (skip when the NLP came from :func:`task_nlp`).

        Raises:
            SolverError: If the task's structure differs from this NLP's.
        """
        if check and (
            task_structure(task) != self.structure
            or human_fingerprint(task.human) != human_fingerprint(self.human)
        ):
            raise SolverError("this NLP was built for another task structure or human")
        a_eq, b_eq, a_in, b_in = task.linear
        blocks = [{"q": np.asarray(q0, dtype=float)}]
        blocks += [terms.goal_parameters(g) for g in task.goals]
        blocks += [terms.cost_parameters(c) for c in task.bound_costs]
        blocks.append({"a_eq": a_eq, "b_eq": b_eq, "a_in": a_in, "b_in": b_in})
        values = terms.ParameterSet.flatten(blocks)
        if values.size != self._nparams:  # pragma: no cover - guarded by the structure
            raise SolverError("internal error: parameter vector size mismatch")
        return values

    def slacks(self, mode: str | None) -> Any:
        """Extra decision variables of a mode: s (``"ball"``), t (``"reach"``) or none."""
        if mode == "ball":
            return self.s
        if mode == "reach":
            return self.t
        return self._ca.SX(0, 1)

    def bounds(self, mode: str | None = None, boxed: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Joint limits of the active joints, then the slacks of ``mode``, (n + k,) each.

        The slacks are free, or with ``boxed`` (``"ball"`` mode) |s_i| <= :data:`SLACK_BOX`:
        redundant, since ||s_b||^2 <= 1 holds |s_i| <= 1, but it bounds their Newton steps
        while the ball's multiplier is still small; without it IPOPT spent several
        iterations halving slack excursions of tens of units back onto the ball (Mi et al.
        targets). Cached: the arrays are shared, do not modify them.
        """
        boxed = boxed and mode == "ball"
        cached = self._bounds.get((mode, boxed))
        if cached is None:
            lo, hi = self.human.lower[self.active], self.human.upper[self.active]
            k = int(self.slacks(mode).numel())
            box = SLACK_BOX if boxed else np.inf
            cached = self._bounds[(mode, boxed)] = (
                np.concatenate([lo, np.full(k, -box)]),
                np.concatenate([hi, np.full(k, box)]),
            )
        return cached

    def start(self, x0: np.ndarray, p: np.ndarray, mode: str | None) -> np.ndarray:
        """Initial point: x0, then the slacks of ``mode``.

        ``"ball"``: s_b = 0, the centre of the tolerance ball (the equality e_b sqrt(k_b) =
        s_b starts violated, the ball strictly feasible; starting s_b on the way to
        e_b(x0) sqrt(k_b) made no difference to IPOPT's iterations on the benchmark suites
        and cost a function call). ``"reach"``: t = r(x0), consistent.
        """
        x0 = np.asarray(x0, dtype=float)
        if mode == "ball" and self.s.numel():
            return np.concatenate([x0, np.zeros(int(self.s.numel()))])
        if mode == "reach" and self.t.numel():
            return np.concatenate([x0, np.array(self._reach_fun(x0, p)).reshape(-1)])
        return x0

    def guess(self, x0: np.ndarray, p: np.ndarray, compile: bool = False) -> np.ndarray:
        """A cheap start near the reach manifold: least-norm Newton steps, (n,).

        From x0, :data:`GUESS_STEPS` steps dx = -A^T (A A^T)^-1 e on the hard goals'
        blocks and the linear equalities e(x) = 0 (A = de/dx, over the joints not held),
        each step at most 0.5 rad and clipped to the joint limits; a joint that hits a limit
        is held there for the remaining steps. The smallest joint motion that reaches: from
        the neutral posture, a posture near the least uncomfortable one that reaches, so
        IPOPT starts next to the goal instead of with a reach error of tens of centimetres
        (about 25 % fewer iterations on the reach suite, 30 % on the Mi et al. targets, and
        fewer poor local optima: ``benchmarks/mi2004_strategies.py``). Weighting the steps
        by the objective's Hessian diagonal did no better: at the neutral posture the
        one-sided weights of a discomfort cost leave some joints without curvature, which
        then swing to their limits. One compiled or virtual-machine call (~0.05-0.1 ms);
        the result is finite and within the limits.
        """
        fn = self._guess_functions.get(compile)
        if fn is None:
            fn = self._guess_functions[compile] = self._guess_function(compile)
        x = np.array(fn(x0, p), dtype=float).reshape(-1)
        if not np.all(np.isfinite(x)):
            return np.asarray(x0, dtype=float)
        lo, hi = self.bounds()
        return np.clip(x, lo, hi)

    def _guess_function(self, compile: bool) -> Any:
        ca = self._ca
        x, p, n = self.x, self.p, int(self.x.numel())
        e = self.scaled_blocks / self.block_scales if self.has_hard else ca.SX(0, 1)
        e = ca.vertcat(e, self.linear_eq)
        if e.numel() == 0:
            return ca.Function("posture_guess", [x, p], [x])
        jac = ca.jacobian(e, x)
        lo, hi = (ca.DM(v) for v in self.bounds())
        free = ca.SX.sym("free", n)
        free_jac = jac @ ca.diag(free)
        normal = free_jac @ free_jac.T + 1e-12 * ca.SX.eye(e.numel())
        step = -free * (jac.T @ ca.solve(normal, e))
        step = step * ca.fmin(1.0, 0.5 / (ca.mmax(ca.fabs(step)) + 1e-12))
        trial = x + step
        moved = ca.fmin(ca.fmax(trial, lo), hi)
        held = ca.logic_or(trial < lo, trial > hi)
        one = ca.Function("guess_step", [x, free, p], [moved, free * (1 - held)])
        # The steps as calls of one small function (not expanded): a small graph to
        # evaluate and to compile.
        xs, ps = ca.MX.sym("x", n), ca.MX.sym("p", p.numel())
        out, mask = xs, ca.MX.ones(n)
        for _ in range(GUESS_STEPS):
            out, mask = one(out, mask, ps)
        fn = ca.Function("posture_guess", [xs, ps], [out])
        if compile:
            from posture.casadi_model import compile_function

            return compile_function(fn)
        return fn

    def constraints(self, mode: str | None = "ball") -> tuple[Any, np.ndarray, np.ndarray]:
        """Constraint expression and its bounds: [hard-goal part; linear eq; linear ineq].

        Args:
            mode: How the hard goals enter: ``"ball"`` (lifted, variables [x; s]: e_b
                sqrt(k_b) = s_b, ||s_b||^2 <= 1), ``"squared"`` (g_b <= 0, variables x),
                ``"reach"`` (no constraint on them; variables [x; t] with t = r_h(x), for
                penalties on t) or ``None`` (not at all).

        Returns:
            g (m, 1) SX, lbg (m,), ubg (m,).
        """
        ca = self._ca
        parts, lower, upper = [], [], []
        c = int(self.hard.numel())
        if mode == "ball" and c:
            ns = int(self.s.numel())
            parts += [self.lifted, self.balls]
            lower += [np.zeros(ns), np.full(c, -np.inf)]
            upper += [np.zeros(ns), np.full(c, 1.0 - _MARGIN)]
        elif mode == "reach" and c:
            nt = int(self.t.numel())
            parts.append(self.reach - self.t)
            lower.append(np.zeros(nt))
            upper.append(np.zeros(nt))
        elif mode == "squared" and c:
            parts.append(self.hard)
            lower.append(np.full(c, -np.inf))
            upper.append(np.full(c, -_MARGIN))
        if self.linear_eq.numel():
            parts.append(self.linear_eq)
            lower.append(np.zeros(self.linear_eq.numel()))
            upper.append(np.zeros(self.linear_eq.numel()))
        if self.linear_in.numel():
            parts.append(self.linear_in)
            lower.append(np.full(self.linear_in.numel(), -np.inf))
            upper.append(np.zeros(self.linear_in.numel()))
        if not parts:
            return ca.SX(0, 1), np.zeros(0), np.zeros(0)
        return ca.vertcat(*parts), np.concatenate(lower), np.concatenate(upper)

    def full(self, x: np.ndarray, q0: np.ndarray) -> np.ndarray:
        """The posture with the active joints at x[:n] and the others at q0, (nq,)."""
        q = np.array(q0, dtype=float)
        q[self.active] = np.asarray(x, dtype=float)[: self.active.size]
        return q

    # Solvers -------------------------------------------------------------------------------

    def solver(
        self,
        name: str,
        objective: Any,
        constraints: Any,
        *,
        mode: str | None = None,
        extra: Any = None,
        options: Mapping[str, Any] | None = None,
        compile: bool = False,
        clearance: bool = True,
        potential: bool = True,
        harden: bool = False,
    ) -> Any:
        """An IPOPT solver of min objective s.t. constraints, cached under ``name``.

        Args:
            name: Cache key of the formulation (with the options it is built with).
            objective: SX scalar in x (and s), p and ``extra``.
            constraints: SX column in the same symbols.
            mode: Hard-goal mode of :meth:`constraints` (its slacks follow x).
            extra: Extra parameters appended after p, (k, 1) SX, or ``None``.
            options: ``nlpsol`` options.
            compile: Compile the NLP functions to C (cached on disk); ignored with hard
                obstacles or obstacle potentials, whose distances are a Python callback.
            clearance: Append the clearance rows of the hard obstacles (if any) after
                ``constraints`` (bounds: :meth:`with_clearance`).
            potential: The obstacle potentials (soft obstacles, if any) in place of their
                placeholders ``u``; ``False`` sets them to zero: the problem without them.
            harden: Append the obstacle potentials' rows rho - rho_floor [m] (>= 0,
                bounds: :meth:`with_hardened`; ``FirasPotential.floor_rows``) after
                ``constraints``, before the clearance rows: the soft obstacles as hard
                ones (with ``potential=False``, a start for the soft problem with every
                link outside their margins, where the potential is finite).

        Returns:
            The CasADi ``nlpsol`` function; its ``p`` is ``[p; extra]``.
        """
        rows = clearance and self.has_clearance
        potentials = potential and self.has_potential
        hardened = harden and self.has_potential
        key = (
            name,
            mode,
            compile,
            rows,
            potentials,
            hardened,
            repr(sorted((options or {}).items())),
        )
        cached = self._solvers.get(key)
        if cached is not None:
            return cached
        ca = self._ca
        p = self.p if extra is None else ca.vertcat(self.p, extra)
        x = ca.vertcat(self.x, self.slacks(mode))
        opts = dict(options or {})
        if self.has_potential and not potentials:
            objective, constraints = self._without_potentials([objective, constraints])
        if rows or potentials or hardened:
            # The SX expressions become one function called in an MX graph, next to the
            # callbacks of the capsule end points (clearance rows, potentials).
            xs, ps, (f, g) = self._embed(f"{name}_base", x, p, [objective, constraints], potentials)
            n, m = self.active.size, self._nparams
            if hardened:
                # The potentials' own rows (with them, their callbacks share one pass).
                pairs = zip(self._hardened_fns, self._potential_ends_funs, strict=True)
                g = ca.vertcat(g, *(fn(ends(xs[:n], ps[:m])) for fn, ends in pairs))
            if rows:
                g = ca.vertcat(g, self._clearance_fn(self._ends_fun(xs[:n], ps[:m])))
            if potentials:
                # Soft obstacles: rank the iterates, stop a run stalled on a kink.
                callback = _iteration_callback_class()(
                    f"{name}_iterates", self.monitor, xs.numel(), g.numel(), ps.numel()
                )
                self._iteration_callbacks.append(callback)  # CasADi calls back into it
                opts["iteration_callback"] = callback
                # A pure barrier (rho_min = 0) is +inf inside a margin: IPOPT cuts such
                # steps back; no warning for each.
                opts["show_eval_warnings"] = False
            solver = ca.nlpsol(name, "ipopt", {"x": xs, "p": ps, "f": f, "g": g}, opts)
        elif compile:
            nlp = {"x": x, "p": p, "f": objective, "g": constraints}
            solver = compile_nlpsol(f"posture_{name}", nlp, opts)
        else:
            nlp = {"x": x, "p": p, "f": objective, "g": constraints}
            solver = ca.nlpsol(name, "ipopt", nlp, opts)
        self._solvers[key] = solver
        return solver

    def _without_potentials(self, exprs: Sequence[Any]) -> list[Any]:
        """SX expressions with every obstacle potential's placeholder set to zero."""
        ca = self._ca
        zeros = ca.SX.zeros(self.u.numel())
        return list(ca.substitute(list(exprs), [self.u], [zeros]))

    def _embed(
        self, name: str, x: Any, p: Any, exprs: Sequence[Any], potential: bool = True
    ) -> tuple[Any, Any, list]:
        """SX expressions of (x, p) and the placeholders ``u`` as MX of new symbols (xs, ps).

        ``x`` and ``p`` start with :attr:`x` and :attr:`p` (slacks and extra parameters
        may follow). Returns (xs, ps, the expressions with U_k(ends_k(xs, ps)) for u_k, or
        0 without ``potential``).
        """
        ca = self._ca
        base = ca.Function(name, [x, p, self.u], list(exprs))
        xs, ps = ca.MX.sym("x", x.numel()), ca.MX.sym("p", p.numel())
        n, m = self.active.size, self._nparams
        if potential and self.has_potential:
            pairs = zip(self._potential_fns, self._potential_ends_funs, strict=True)
            u = ca.vertcat(*(fn(ends(xs[:n], ps[:m])) for fn, ends in pairs))
        else:
            u = ca.MX.zeros(self.u.numel())
        return xs, ps, list(base.call([xs, ps, u]))

    def function(self, name: str, inputs: Sequence[Any], outputs: Sequence[Any]) -> Any:
        """``casadi.Function(name, inputs, outputs)`` of this NLP's SX expressions.

        With obstacle potentials the outputs may hold their placeholders ``u``: the
        function is then an MX graph that evaluates the potentials' callbacks (e.g. the
        values of ``term_values`` at a solution).

        Args:
            name: Function name.
            inputs: ``[x, p]``: the first starts with :attr:`x` (slacks may follow), the
                second with :attr:`p` (extra parameters may follow).
            outputs: SX expressions of the inputs (and ``u``).
        """
        ca = self._ca
        if not self.has_potential:
            return ca.Function(name, list(inputs), list(outputs))
        if len(inputs) != 2:
            raise SolverError("internal error: TaskNLP.function takes the inputs [x, p]")
        xs, ps, outs = self._embed(f"{name}_base", inputs[0], inputs[1], outputs)
        return ca.Function(name, [xs, ps], outs)

    def with_clearance(self, lbg: np.ndarray, ubg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Constraint bounds with the clearance rows appended: c = d - margin >= 1e-8 m.

        The guard keeps IPOPT's final constraint violation (<= 1e-9 m) on the safe side of
        the margin.
        """
        if not self.has_clearance:
            return lbg, ubg
        c = self.clearance.count  # type: ignore[union-attr]
        return (
            np.concatenate([lbg, np.full(c, _CLEARANCE_GUARD)]),
            np.concatenate([ubg, np.full(c, np.inf)]),
        )

    def with_hardened(self, lbg: np.ndarray, ubg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Constraint bounds with the potentials' rows appended: rho - rho_floor >= 0 [m]."""
        c = sum(potential.rows.count for potential in self.potentials)
        return np.concatenate([lbg, np.zeros(c)]), np.concatenate([ubg, np.full(c, np.inf)])

    def bind(self, task: Task) -> None:
        """Evaluate the clearance rows and obstacle potentials (if any) with ``task``'s."""
        if self.clearance is not None:
            self.clearance.bind(task.clearance)
        for potential, i in zip(self.potentials, self._potential_terms, strict=True):
            potential.bind(task.bound_costs[i])


_FINGERPRINTS: weakref.WeakKeyDictionary[Any, str] = weakref.WeakKeyDictionary()
_NLPS: dict[tuple, TaskNLP] = {}
_MAX_NLPS = 64


def human_fingerprint(human: Any) -> str:
    """:func:`posture.casadi_model.model_fingerprint` of a human's model, memoised."""
    fingerprint = _FINGERPRINTS.get(human)
    if fingerprint is None:
        fingerprint = _FINGERPRINTS[human] = model_fingerprint(human.model)
    return fingerprint


def task_nlp(task: Task) -> TaskNLP:
    """The :class:`TaskNLP` of a task, built on first use and cached.

    The cache is keyed by the human model's content (:func:`human_fingerprint`) and the
    task structure, so a model loaded again (a task file read twice) reuses the NLPs and
    their IPOPT solvers; the least recently built of more than 64 is dropped.

    Raises:
        SolverError: If a goal or cost term has no CasADi form.
    """
    key = (human_fingerprint(task.human), task_structure(task))
    nlp = _NLPS.get(key)
    if nlp is None:
        if len(_NLPS) >= _MAX_NLPS:
            _NLPS.pop(next(iter(_NLPS)))
        nlp = _NLPS[key] = TaskNLP(task)
    return nlp


# Running IPOPT -----------------------------------------------------------------------------


@dataclass(frozen=True)
class _Run:
    x: np.ndarray
    iterations: int
    status: str
    success: bool
    state: dict[str, Any] | None = None
    phase: str = ""


#: Bound of each slack of the lifted hard goals (``"ball"`` mode): twice the ball's radius.
SLACK_BOX = 2.0

#: IPOPT options for speed on these small, dense NLPs (benchmarks/mi2004_strategies.py,
#: cold starts at neutral): the adaptive barrier update with the LOQO formula instead of
#: the quality-function search (one linear solve per iteration instead of several), no
#: residual check of each linear solve, no second-order corrections. Together about 20 %
#: less time per solve on the reach suite at the same iterations, optima and accuracy.
_SPEED_OPTIONS = {
    "ipopt.mu_strategy": "adaptive",
    "ipopt.mu_oracle": "loqo",
    "ipopt.fast_step_computation": "yes",
    "ipopt.max_soc": 0,
}

#: Further options of the obstacle-free NLPs (all in C code, a few milliseconds each):
#: MUMPS with the AMD ordering and without its scaling passes, and no multipliers of the
#: parameters (``calc_lam_p``). Fixed costs of each solve: about 0.2 ms less at the same
#: iterations and optima on the reach suite.
#:
#: Not for NLPs with obstacles: their solves take 100-400 iterations, where these fixed
#: costs do not count, and which local minimum they end in is sensitive to any change of
#: IPOPT's path (``look_past_panel`` ended at 11.2 instead of 0.544 with these options).
_FREE_OPTIONS = {
    "calc_lam_p": False,
    "ipopt.mumps_pivot_order": 0,
    "ipopt.mumps_scaling": 0,
    "ipopt.mumps_permuting_scaling": 0,
}

#: Options of an obstacle-free run that starts near its solution (the SQP predictor's
#: posture or :meth:`TaskNLP.guess`, see :func:`_solve_once`): bound multipliers started on
#: the central path (z = mu / slack) from a small barrier parameter. With IPOPT's default
#: (z = 1, mu = 0.1) the first barrier parameter comes out near 0.6, which pulls every joint
#: towards the middle of its range before the run comes back. Together with the slack box
#: (:data:`SLACK_BOX`, on the same runs): median iterations 16 -> 9 on the Mi et al.
#: targets and 8 -> 7 on the reach suite (one of 100 reach targets ends in another local
#: minimum, 1 % higher). Also no gradient-based NLP scaling (the lifted rows are scaled by
#: construction; one Jacobian evaluation less, same iterations). From a far start
#: (``feasibility_first``'s distance phase from the neutral posture) these options more
#: than doubled the iterations, and without the NLP scaling its Mi et al. runs took 20 %
#: more, so they are for the near runs only.
_NEAR_OPTIONS = {
    "ipopt.mu_init": 1e-3,
    "ipopt.bound_mult_init_method": "mu-based",
    "ipopt.nlp_scaling_method": "none",
}


def _ipopt_options(
    settings: Mapping[str, Any],
    hessian: str | None = None,
    free: bool = False,
    near: bool = False,
) -> dict[str, Any]:
    """``nlpsol`` options of a call's settings.

    ``free``: with :data:`_FREE_OPTIONS`; ``near``: with :data:`_NEAR_OPTIONS`.

    The settings' raw ``ipopt_options`` come last, so they override every default here.
    """
    opts: dict[str, Any] = {
        "print_time": False,
        "error_on_fail": False,
        "ipopt.sb": "yes",
        "ipopt.print_level": int(settings["print_level"]),
        "ipopt.max_iter": int(settings["max_iterations"]),
        "ipopt.tol": float(settings["tolerance"]),
        "ipopt.constr_viol_tol": _CONSTR_VIOL_TOL,
        "ipopt.acceptable_tol": max(1e-6, float(settings["tolerance"])),
        "ipopt.linear_solver": str(settings["linear_solver"]),
        "ipopt.hessian_approximation": hessian or str(settings["hessian"]),
        **_SPEED_OPTIONS,
        **(_FREE_OPTIONS if free else {}),
        **(_NEAR_OPTIONS if near else {}),
    }
    for key, value in dict(settings["ipopt_options"]).items():
        opts[f"ipopt.{key}"] = value
    return opts


def _hard_reached(ev: Evaluation) -> bool:
    return bool(ev.feasible)


def _starts(
    x0: np.ndarray, lo: np.ndarray, hi: np.ndarray, count: int, seed: int
) -> Iterator[np.ndarray]:
    """The given start, then seeded blends towards random postures (as the SLSQP solver).

    A generator: the random starts are drawn only when the first start misses a goal.
    """
    yield x0
    if count > 1:
        rng = np.random.default_rng(seed)
        for k in range(1, count):
            rand = lo + rng.random(x0.size) * (hi - lo)
            blend = min(1.0, 0.25 * k)
            yield np.clip((1.0 - blend) * x0 + blend * rand, lo, hi)


def _status(ev: Evaluation, run: _Run, max_iterations: int) -> str:
    if not _hard_reached(ev):
        return "infeasible"
    if run.success or run.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
        return "converged"
    if run.status == "Maximum_Iterations_Exceeded" or run.iterations >= max_iterations:
        return "max_iterations"
    if run.status in ("Search_Direction_Becomes_Too_Small", "Restoration_Failed"):
        return "no_descent"
    if run.status == "User_Requested_Stop":  # stalled on a kink (_IterateMonitor)
        return "no_descent"
    return "failed"


def _result(
    task: Task,
    ev: Evaluation,
    iterations: int,
    time_s: float,
    status: str,
    info: dict[str, Any],
) -> Result:
    return Result.from_evaluation(
        ev,
        task.human,
        iterations=iterations,
        time_s=time_s,
        status=status,
        method="ipopt",
        info=info,
    )


class _Strategy:
    """One strategy's solvers for a TaskNLP and the settings of a call.

    Each phase exists with the obstacles (the task itself: clearance rows of hard
    obstacles, potentials of soft ones) and, for tasks that have them, without
    (``obstacles=False``, phase name ``<name>_free``): the obstacle-free problem, a
    starting point for the full one (see :func:`_solve_once`).
    """

    def __init__(self, nlp: TaskNLP, settings: Mapping[str, Any]):
        self.nlp = nlp
        self.settings = settings
        self.requested_compile = bool(settings["compile"])
        # The obstacles' distances are a Python callback: no C code for them.
        self.compile = self.requested_compile and not nlp.has_obstacles
        self.opts = _ipopt_options(settings)
        # The phases without obstacles (the compiled NLP) add _FREE_OPTIONS, their runs
        # from a near start also _NEAR_OPTIONS.
        self.free_opts = _ipopt_options(settings, free=True)
        self.near_opts = _ipopt_options(settings, free=True, near=True)

    def _phase(
        self, name: str, build: Any, obstacles: bool = True, hardened: bool = False
    ) -> _Phase:
        """The phase ``name``, built by ``build()`` on first use and cached in the NLP."""
        full = obstacles and self.nlp.has_obstacles
        hardened = hardened and self.nlp.has_potential
        compile = self.compile if full or hardened else self.requested_compile
        key = ("phase", name, full, hardened, compile, repr(sorted(self.opts.items())))
        phase = self.nlp._solvers.get(key)
        if phase is None:
            phase = self.nlp._solvers[key] = build()
        return phase

    def _build(
        self,
        name: str,
        f: Any,
        mode: str | None,
        extra: Any = None,
        obstacles: bool = True,
        hardened: bool = False,
        options: Mapping[str, Any] | None = None,
    ) -> _Phase:
        """A phase: with the obstacles, without them (``_free``), or soft ones as hard.

        ``hardened``: the soft obstacles' rows as constraints, no potential (``_hardened``);
        ``options``: IPOPT options of this phase over the call's.
        """
        nlp = self.nlp
        hardened = hardened and nlp.has_potential
        full = obstacles and nlp.has_obstacles and not hardened
        rows = (obstacles or hardened) and nlp.has_clearance
        mode = mode if nlp.has_hard else None
        g, lbg, ubg = nlp.constraints(mode)
        if hardened:
            lbg, ubg = nlp.with_hardened(lbg, ubg)
        if rows:
            lbg, ubg = nlp.with_clearance(lbg, ubg)
        label = name if full or not nlp.has_obstacles else f"{name}_free"
        if hardened:
            label = f"{name}_hardened"
        compile = self.compile if full or hardened else self.requested_compile
        kwargs = {
            "mode": mode,
            "extra": extra,
            "compile": compile,
            "clearance": rows,
            "potential": full,
            "harden": hardened,
        }
        # The obstacle-free phases: _FREE_OPTIONS; from a near start also _NEAR_OPTIONS
        # and the slack box (each measured there, see _FREE_OPTIONS).
        free = not (full or hardened or rows)
        base = {**(self.free_opts if free else self.opts), **(options or {})}
        solver = nlp.solver(label, f, g, options=base, **kwargs)

        def warm() -> Any:
            opts = {**base, **_WARM_START_OPTIONS}
            return nlp.solver(f"{label}_warm", f, g, options=opts, **kwargs)

        @functools.cache
        def near() -> Any:
            return nlp.solver(f"{label}_near", f, g, options=self.near_opts, **kwargs)

        lbx, ubx = nlp.bounds(mode)
        monitored = full and nlp.has_potential
        near_phase = (near, *nlp.bounds(mode, boxed=True)) if free else None
        return _Phase(label, solver, mode, lbx, ubx, lbg, ubg, warm, monitored, near_phase)

    def constrained(self, obstacles: bool = True, hardened: bool = False) -> _Phase:
        """DIS-CONS: the objective subject to the (lifted) hard goals.

        ``obstacles=False``: without the obstacles; ``hardened``: the soft obstacles as
        hard ones (see :meth:`_build`).
        """
        nlp = self.nlp
        return self._phase(
            "constrained",
            lambda: self._build("constrained", nlp.objective, "ball", None, obstacles, hardened),
            obstacles,
            hardened,
        )

    def clearing(self) -> _Phase:
        """The clear posture nearest a given one: min ||x - z||^2 s.t. goals and clearance.

        z (the active joints of the obstacle-free optimum) is a parameter after p.
        """
        nlp = self.nlp

        def build() -> _Phase:
            z = nlp._ca.SX.sym("z", nlp.active.size)
            f = nlp._ca.sumsqr(nlp.x - z)
            # Only a start for the full problem: a capped run (a posture that clears after
            # the cap still serves; one that does not is not used).
            options = {
                "ipopt.max_iter": min(CLEARING_ITERATIONS, int(self.settings["max_iterations"]))
            }
            return self._build("clearing", f, "ball", z, True, False, options)

        return self._phase("clearing", build)

    def distance(self, obstacles: bool = True) -> _Phase:
        """Phase 1 of CONS-DOT: the squared hard-goal distance alone."""
        return self._phase(
            "distance",
            lambda: self._build("distance", self.nlp.distance, None, obstacles=obstacles),
            obstacles,
        )

    def weighted(self, obstacles: bool = True, hardened: bool = False) -> _Phase:
        """MOO: objective + mu * ||t||^2 with t = r_h(x), mu a parameter after p.

        The same function as objective + mu * distance; writing the residuals as
        variables t (t = r_h(x) is a definition, not a reach constraint) gives IPOPT the
        curvature mu t^T grad^2 r_h as a Lagrangian term instead of an indefinite part
        of the objective's Hessian, which cuts its iterations about six-fold.
        """
        nlp = self.nlp

        def build() -> _Phase:
            mu = nlp._ca.SX.sym("distance_weight")
            if not nlp.has_hard:
                return self._build("weighted", nlp.objective, None, mu, obstacles, hardened)
            f = nlp.objective + mu * nlp._ca.dot(nlp.t, nlp.t)
            return self._build("weighted", f, "reach", mu, obstacles, hardened)

        return self._phase("weighted", build, obstacles, hardened)

    def nested(self, bounded: bool = False) -> _Nested:
        """DOT-DOT: the inner projection and the outer IPOPT, cached per TaskNLP."""
        key = ("nested", bounded, self.compile, repr(sorted(self.opts.items())))
        cached = self.nlp._solvers.get(key)
        if cached is None:
            cached = self.nlp._solvers[key] = _Nested(self, bounded)
        return cached


#: IPOPT options of a warm start from a previous primal-dual solution: start close to the
#: given point and multipliers, with a small barrier parameter.
_WARM_START_OPTIONS = {
    "ipopt.warm_start_init_point": "yes",
    "ipopt.mu_init": 1e-6,
    "ipopt.warm_start_bound_push": 1e-9,
    "ipopt.warm_start_bound_frac": 1e-9,
    "ipopt.warm_start_slack_bound_push": 1e-9,
    "ipopt.warm_start_slack_bound_frac": 1e-9,
    "ipopt.warm_start_mult_bound_push": 1e-9,
}


@dataclass(frozen=True)
class _Phase:
    name: str
    solver: Any
    mode: str | None
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    warm_solver: Any = None  # () -> the solver with warm-start options (built on demand)
    monitored: bool = False  # iterates ranked by TaskNLP.monitor (soft obstacles)
    # Obstacle-free phases: (() -> the solver with _NEAR_OPTIONS, its lbx, its ubx).
    near: tuple[Any, np.ndarray, np.ndarray] | None = None

    def run(
        self,
        nlp: TaskNLP,
        x0: np.ndarray,
        p: np.ndarray,
        extra: Any = (),
        state: Mapping[str, Any] | None = None,
        near: bool = False,
    ) -> _Run:
        """Solve from x0; a matching primal-dual ``state`` of a previous run warm-starts.

        ``near``: x0 is near the solution (:data:`_NEAR_OPTIONS`; obstacle-free phases).
        """
        start = nlp.start(x0, p, self.mode)
        pp = np.concatenate([p, np.atleast_1d(np.asarray(extra, dtype=float))])
        args: dict[str, Any] = {}
        solver = self.solver
        phase = self
        if near and self.near is not None and state is None:
            build, lbx, ubx = self.near
            solver, phase = build(), dataclasses.replace(self, lbx=lbx, ubx=ubx)
        if (
            state is not None
            and state.get("phase") == self.name
            and np.size(state["x"]) == start.size
            and np.size(state["lam_g"]) == self.lbg.size
        ):
            # The joints from x0 (the caller's start), the slacks and multipliers from state.
            n = nlp.active.size
            start = np.concatenate([start[:n], np.asarray(state["x"], dtype=float)[n:]])
            args = {"lam_x0": state["lam_x"], "lam_g0": state["lam_g"]}
            solver = self.warm_solver()
        return _run(phase, solver, start, pp, nlp, args)


def _run(
    phase: _Phase, solver: Any, x0: np.ndarray, p: np.ndarray, nlp: TaskNLP, args: dict
) -> _Run:
    # Positional inputs of nlpsol: x0, p, lbx, ubx, lbg, ubg, lam_x0, lam_g0; the
    # outputs: x, f, g, lam_x, lam_g, lam_p (cheaper than keyword dictionaries).
    lam_x0, lam_g0 = args.get("lam_x0", []), args.get("lam_g0", [])
    monitor = nlp.monitor if phase.monitored else None
    if monitor is not None:
        monitor.start()
    try:
        out = solver.call([x0, p, phase.lbx, phase.ubx, phase.lbg, phase.ubg, lam_x0, lam_g0])
    finally:
        best = None if monitor is None else monitor.finish()
    stats = solver.stats()
    n = nlp.active.size
    x_all = out[0].full().reshape(-1)
    lo, hi = nlp.bounds()
    success = bool(stats.get("success", False))
    if not success and best is not None and monitor.better(best, x_all):  # type: ignore[union-attr]
        # A run that did not converge (a kink of the potential): its best iterate.
        x_all = best
    state = {
        "phase": phase.name,
        "x": x_all,
        "lam_x": out[3].full().reshape(-1),
        "lam_g": out[4].full().reshape(-1),
    }
    return _Run(
        x=np.clip(x_all[:n], lo, hi),
        iterations=int(stats.get("iter_count", 0)),
        status=str(stats.get("return_status", "unknown")),
        success=success,
        state=state,
        phase=phase.name,
    )


#: Most IPOPT iterations of the clearing phase (:meth:`_Strategy.clearing`), a start only.
CLEARING_ITERATIONS = 100

#: Iterations without a better iterate after which :class:`_IterateMonitor` stops a run.
STALL_ITERATIONS = 40


class _IterateMonitor:
    """The best iterate of an IPOPT run with soft obstacles, by the solver's own ranking.

    The FIRAS potential of a link is a function of the link's distance to each primitive,
    which has a kink where two features of the primitive are equally close (a forearm over
    a board, its wrist above the face and its elbow by the front edge). A minimum on such
    a kink is no KKT point for IPOPT: it cycles between the two sides until
    ``max_iterations``, and its last iterate may be infeasible. An IPOPT iteration callback
    ranks every iterate as the results are ranked (:func:`_rank`: feasible first, then the
    objective, else the violation) and stops the run (``User_Requested_Stop``) once its
    best iterate has not been bettered for :data:`STALL_ITERATIONS` iterations; a run that
    did not converge returns its best iterate. Active only within :func:`_run` of a
    monitored phase, for the task bound by :meth:`bind` (multi-objective solves are not
    monitored).
    """

    def __init__(self, nlp: TaskNLP):
        self._nlp = weakref.ref(nlp)
        self.task: Task | None = None
        self.q0: np.ndarray | None = None
        self.active = False
        self._best: np.ndarray | None = None
        self._key: tuple[bool, float] | None = None
        self._since = 0

    def bind(self, task: Task, q0: np.ndarray) -> None:
        """Rank the iterates of the coming runs for ``task`` started at ``q0``."""
        self.task, self.q0 = task, np.asarray(q0, dtype=float)

    def start(self) -> None:
        """A run begins."""
        self.active = self.task is not None
        self._best, self._key, self._since = None, None, 0

    def finish(self) -> np.ndarray | None:
        """A run ended: its best iterate (all variables), or None."""
        self.active = False
        return self._best

    def _key_of(self, x_all: np.ndarray) -> tuple[bool, float]:
        nlp = self._nlp()
        assert nlp is not None and self.task is not None and self.q0 is not None
        lo, hi = nlp.bounds()
        x = np.clip(x_all[: nlp.active.size], lo, hi)
        return _rank(self.task, nlp.full(x, self.q0))

    def better(self, x_all: np.ndarray, than: np.ndarray) -> bool:
        """Whether iterate ``x_all`` ranks before ``than``."""
        return self._key_of(x_all) < self._key_of(than)

    def observe(self, x_all: np.ndarray) -> bool:
        """Record an iterate; True asks IPOPT to stop (a stalled run)."""
        if not self.active:
            return False
        key = self._key_of(x_all)
        best = self._key
        if (
            best is None
            or key[0] < best[0]
            or (key[0] == best[0] and key[1] < best[1] - 1e-9 * abs(best[1]))
        ):
            self._best, self._key, self._since = np.array(x_all, dtype=float), key, 0
            return False
        self._since += 1
        return self._since >= STALL_ITERATIONS


@functools.cache
def _iteration_callback_class() -> type:
    """The CasADi iteration callback class of :class:`_IterateMonitor`."""
    ca = require_casadi()

    class IterationCallback(ca.Callback):  # type: ignore[misc]
        """Inputs: the nlpsol outputs (x, f, g, lam_x, lam_g, lam_p); output: 1 stops."""

        def __init__(self, name: str, monitor: _IterateMonitor, nx: int, ng: int, np_: int):
            ca.Callback.__init__(self)
            self.monitor, self.sizes = monitor, (nx, 1, ng, nx, ng, np_)
            self.construct(name, {})

        def get_n_in(self) -> int:
            return ca.nlpsol_n_out()

        def get_n_out(self) -> int:
            return 1

        def get_name_in(self, i: int) -> str:
            return ca.nlpsol_out(i)

        def get_name_out(self, i: int) -> str:
            return "stop"

        def get_sparsity_in(self, i: int) -> Any:
            return ca.Sparsity.dense(self.sizes[i], 1)

        def eval(self, arg: Sequence[Any]) -> list[Any]:
            stop = self.monitor.observe(np.array(arg[0], dtype=float).reshape(-1))
            return [ca.DM(1.0 if stop else 0.0)]

    return IterationCallback


class _Nested:
    r"""Mi et al.'s DOT-DOT: an outer problem over the cost, an inner one that reaches.

    The inner problem projects a posture z onto the reach manifold,

    .. math::

        y^*(z) = \arg\min_y \|y - z\|^2 \quad \text{s.t.} \quad e_b(y) = 0,
        \ \text{linear constraints},

    (the hard goals held exactly, joint limits left to the outer problem), which keeps
    y*(z) smooth. With ``bounded`` the inner problem also holds the joint limits (joints
    held at a limit do not move with z): y*(z) is then only piecewise smooth, which the
    outer IPOPT handles less well, but it is the fallback when the unlimited projection
    lands far outside the limits. Its sensitivity follows from the KKT conditions at y*,

    .. math::

        \begin{bmatrix} H & N \\ N^T & 0 \end{bmatrix}
        \begin{bmatrix} dy \\ d\lambda \end{bmatrix} =
        \begin{bmatrix} 2 I \\ 0 \end{bmatrix} dz, \qquad
        H = 2 I + \sum_k \lambda_k \nabla^2 e_k,

    N the gradients of the equalities (and of the tight linear inequalities). The outer
    IPOPT minimises F(z) = f(y*(z)) + rho/2 ||z - y*(z)||^2 subject to the joint limits on
    z and (without ``bounded``) on y*(z); the proximity term vanishes at the optimum
    (z = y*) and removes the flat directions of f(y*(z)) across the manifold. Its Hessian
    is the reduced Hessian of the Lagrangian,
    P^T (grad^2 f + sum_k mu_k grad^2 e_k) P + rho (I - P)^T (I - P), with P = dy*/dz and
    mu the least-squares multipliers of grad f; the curvature of the limit constraints on
    y*(z) is neglected. Mi et al.'s "big penalty" for an inner problem that misses the
    target is 1e3 sum max(0, g_b)^2 in f. Each outer iteration costs an inner IPOPT solve
    (warm-started from the previous y*): like the paper's DOT-DOT it is the slowest
    strategy.
    """

    def __init__(self, strategy: _Strategy, bounded: bool = False):
        nlp = strategy.nlp
        ca = nlp._ca
        self.nlp = nlp
        self.bounded = bounded
        n = nlp.active.size
        z = ca.SX.sym("z", n)
        blocks = nlp.scaled_blocks
        lin = ca.vertcat(nlp.linear_eq, nlp.linear_in)
        self.n_blocks, self.n_eq = int(blocks.numel()), int(nlp.linear_eq.numel())
        n_in = int(nlp.linear_in.numel())
        g = ca.vertcat(blocks, lin)
        self.lbg = np.concatenate([np.zeros(self.n_blocks + self.n_eq), np.full(n_in, -np.inf)])
        self.ubg = np.zeros(self.n_blocks + self.n_eq + n_in)
        self.inner = nlp.solver(
            "nested_inner_bounded" if bounded else "nested_inner",
            ca.dot(nlp.x - z, nlp.x - z),
            g,
            extra=z,
            options=strategy.opts,
            compile=strategy.requested_compile,
            clearance=False,
            potential=False,
        )
        penalty = 1e3 * ca.sumsqr(ca.fmax(nlp.hard, 0.0))
        f = nlp.objective + penalty
        if nlp.has_potential:
            # Soft obstacles: the potentials' callbacks in an MX graph, differentiated
            # through their analytic gradients and Hessians.
            xs, ps, (fm,) = nlp._embed("nested_f", nlp.x, nlp.p, [f])
            self._f = ca.Function("f", [xs, ps], [fm, ca.gradient(fm, xs), ca.hessian(fm, xs)[0]])
        else:
            self._f = ca.Function(
                "f", [nlp.x, nlp.p], [f, ca.gradient(f, nlp.x), ca.hessian(f, nlp.x)[0]]
            )
        lam = ca.SX.sym("lam", self.n_blocks)
        self._g = ca.Function(
            "g",
            [nlp.x, nlp.p, lam],
            [
                ca.jacobian(blocks, nlp.x),
                ca.hessian(ca.dot(lam, blocks), nlp.x)[0],
                lin,
                ca.jacobian(lin, nlp.x),
            ],
        )
        self.proximity = 1.0
        self.p: np.ndarray | None = None
        self.calls = 0
        self._last: tuple[Any, ...] | None = None
        self._previous: np.ndarray | None = None
        self._objective = _OuterObjective(self, n)
        self._posture = _OuterPosture(self, n)
        zo = ca.MX.sym("z", n)
        outer_opts = dict(strategy.opts)
        outer_opts["ipopt.hessian_approximation"] = str(strategy.settings["hessian"])
        if nlp.has_clearance:
            # The clearance rows of y*(z) have no second derivatives through the inner
            # solve's callbacks; with the exact Hessian of the objective alone the outer
            # IPOPT ran into its iteration limit on the catalogue obstacle tasks
            # (reach_into_box: 600 iterations and 4.3 s; limited-memory: 34 and 0.24 s).
            outer_opts["ipopt.hessian_approximation"] = "limited-memory"
        outer_opts["ipopt.limited_memory_max_history"] = max(30, 2 * n)
        outer_opts["ipopt.tol"] = max(1e-8, float(strategy.settings["tolerance"]))
        if not bounded:
            # The smooth variant converges in tens of outer iterations or not at all; the
            # bounded variant takes over when it does not.
            outer_opts["ipopt.max_iter"] = min(100, int(strategy.settings["max_iterations"]))
        rows = []
        if not bounded:
            rows.append(self._posture(zo))
        po = ca.MX.sym("p", nlp.p.numel())
        if nlp.has_clearance:
            # Hard obstacles: their clearance rows at the reaching posture y*(z).
            rows.append(nlp._clearance_fn(nlp._ends_fun(self._posture(zo), po)))
        self.n_clearance = nlp.clearance.count if nlp.clearance is not None else 0
        problem = {"x": zo, "p": po, "f": self._objective(zo)}
        if rows:
            problem["g"] = ca.vertcat(*rows)
        self.outer = ca.nlpsol(
            "nested_outer_bounded" if bounded else "nested_outer", "ipopt", problem, outer_opts
        )

    def reset(self, p: np.ndarray) -> None:
        """Start a new outer solve with task parameters ``p``."""
        self.p, self.calls, self._last, self._previous = p, 0, None, None

    def evaluate(self, z: np.ndarray) -> tuple[np.ndarray, float, np.ndarray, np.ndarray, Any]:
        """y*(z), F, dF/dz, the outer Hessian estimate and dy*/dz; cached for the last z."""
        if self.p is None:  # pragma: no cover - set by reset
            raise SolverError("internal error: nested problem without parameters")
        key = z.tobytes()
        if self._last is not None and self._last[0] == key:
            return self._last[1:]
        self.calls += 1
        p, n = self.p, z.size
        pz = np.concatenate([p, z])
        lo, hi = self.nlp.bounds()
        if self.bounded:
            args = {"lbx": lo, "ubx": hi, "lbg": self.lbg, "ubg": self.ubg}
        else:
            args = {"lbx": -np.inf, "ubx": np.inf, "lbg": self.lbg, "ubg": self.ubg}
        # From the previous projection (a few iterations), else from z itself.
        starts = [z] if self._previous is None else [self._previous, z]
        for start in starts:
            out = self.inner(x0=start, p=pz, **args)
            if bool(self.inner.stats().get("success", False)):
                self._previous = np.array(out["x"], dtype=float).reshape(-1)
                break
        y = np.array(out["x"], dtype=float).reshape(-1)
        lam = np.array(out["lam_g"], dtype=float).reshape(-1)[: self.n_blocks]
        lam_x = np.array(out["lam_x"], dtype=float).reshape(-1)
        value, grad, f_hess = (np.array(v, dtype=float) for v in self._f(y, p))
        value, grad, f_hess = float(value.reshape(-1)[0]), grad.reshape(-1), f_hess.reshape(n, n)
        jac, hess, lin, lin_jac = (np.array(v, dtype=float) for v in self._g(y, p, lam))
        lin = lin.reshape(-1)
        lin_jac = lin_jac.reshape(lin.size, n)
        rows = [jac.reshape(self.n_blocks, n)]
        rows += [lin_jac[i : i + 1] for i in range(lin.size) if i < self.n_eq or lin[i] > -1e-8]
        normals = np.vstack(rows).T  # (n, m)
        m = normals.shape[1]
        # Joints the inner problem holds at a limit do not move with z.
        held = ((y - lo < 1e-8) | (hi - y < 1e-8)) & (np.abs(lam_x) > 1e-10)
        if not self.bounded:
            held[:] = False
        free = np.flatnonzero(~held)
        k = free.size
        h = (2.0 * np.eye(n) + hess.reshape(n, n))[np.ix_(free, free)]
        nf = normals[free]
        kkt = np.block([[h, nf], [nf.T, np.zeros((m, m))]])
        rhs = np.vstack([2.0 * np.eye(n)[free], np.zeros((m, n))])
        dydz = np.zeros((n, n))
        dydz[free] = np.linalg.lstsq(kkt, rhs, rcond=None)[0][:k]
        rho = self.proximity
        gap = z - y
        across = np.eye(n) - dydz
        total = value + 0.5 * rho * float(gap @ gap)
        gradient = dydz.T @ grad + rho * across.T @ gap
        mu = np.linalg.lstsq(normals[free], -grad[free], rcond=None)[0][: self.n_blocks]
        curvature = f_hess + np.array(self._g(y, p, mu)[1], dtype=float).reshape(n, n)
        hessian = dydz.T @ curvature @ dydz + rho * across.T @ across
        hessian = 0.5 * (hessian + hessian.T)
        self._last = (key, y, total, gradient, hessian, dydz)
        return y, total, gradient, hessian, dydz


@functools.cache
def _callback_class() -> type:
    """The CasADi callback class of the nested strategy (defined once CasADi is imported)."""

    class NestedCallback(require_casadi().Callback):  # type: ignore[misc]
        """A function of the outer variable z (n,) evaluated by :meth:`_Nested.evaluate`.

        ``outputs`` picks what it returns: ``"F"`` (1, 1), ``"dF"`` (1, n), ``"d2F"`` (n, n),
        ``"y"`` (n, 1), ``"dy"`` (n, n), ``"d2y"`` (n, n) (the neglected curvature, 0). Extra
        inputs (nominal outputs of the function differentiated) are ignored.
        """

        _SHAPES = {"F": (1, 1), "dF": (1, 0), "d2F": (0, 0), "y": (0, 1), "dy": (0, 0)}
        _NEXT = {"F": "dF", "dF": "d2F", "y": "dy", "dy": "d2y"}

        def __init__(self, name: str, nested: _Nested, n: int, output: str, n_in: int = 1):
            ca = require_casadi()
            ca.Callback.__init__(self)
            self.nested, self.n, self.output, self.inputs = nested, n, output, n_in
            self._derivative: Any = None
            self.construct(name, {"enable_fd": False})

        def _shape(self, key: str) -> tuple[int, int]:
            rows, cols = self._SHAPES.get(key, (0, 0))
            return (rows or self.n, cols or self.n)

        def get_n_in(self) -> int:
            return self.inputs

        def get_n_out(self) -> int:
            # A Jacobian callback has one output per input of the function it differentiates
            # (z, then that function's nominal outputs, whose blocks are zero).
            return max(1, self.inputs - 1)

        def get_sparsity_in(self, i: int) -> Any:
            ca = require_casadi()
            if i == 0:
                return ca.Sparsity.dense(self.n, 1)
            return self._nominal_sparsity(i)

        def _nominal_sparsity(self, i: int) -> Any:
            ca = require_casadi()
            chain = {"dF": ["F"], "d2F": ["F", "dF"], "dy": ["y"], "d2y": ["y", "dy"]}
            return ca.Sparsity.dense(*self._shape(chain[self.output][i - 1]))

        def get_sparsity_out(self, i: int) -> Any:
            ca = require_casadi()
            if self.output == "d2y":
                return (
                    ca.Sparsity(self.n * self.n, self.n)
                    if i == 0
                    else ca.Sparsity(self.n * self.n, self.n)
                )
            if self.output == "d2F":
                return ca.Sparsity.dense(self.n, self.n) if i == 0 else ca.Sparsity(self.n, 1)
            return ca.Sparsity.dense(*self._shape(self.output))

        def eval(self, arg: Sequence[Any]) -> list[Any]:
            ca = require_casadi()
            z = np.array(arg[0], dtype=float).reshape(-1)
            if self.output == "d2y":
                return [ca.DM(ca.Sparsity(self.n * self.n, self.n))] * 2
            y, total, gradient, hessian, dydz = self.nested.evaluate(z)
            value = {"F": total, "dF": gradient.reshape(1, -1), "y": y, "dy": dydz}.get(self.output)
            if self.output == "d2F":
                return [hessian, ca.DM(ca.Sparsity(self.n, 1))]
            return [value]

        def has_jacobian(self) -> bool:
            return self.output in self._NEXT

        def get_jacobian(self, name: str, inames: Any, onames: Any, opts: Any) -> Any:
            nxt = self._NEXT[self.output]
            self._derivative = type(self)(name, self.nested, self.n, nxt, self.inputs + 1)
            return self._derivative

    return NestedCallback


def _OuterObjective(nested: _Nested, n: int) -> Any:  # noqa: N802 - a callback factory
    return _callback_class()("nested_objective", nested, n, "F")


def _OuterPosture(nested: _Nested, n: int) -> Any:  # noqa: N802 - a callback factory
    return _callback_class()("nested_posture", nested, n, "y")


def _validate(options: Mapping[str, Any]) -> dict[str, Any]:
    unknown = sorted(set(options) - set(DEFAULT_OPTIONS))
    if unknown:
        raise InvalidInput(
            f"options: unknown {', '.join(unknown)} for method 'ipopt'; valid: "
            + ", ".join(sorted(DEFAULT_OPTIONS))
        )
    settings = {**DEFAULT_OPTIONS, **options}
    if settings["strategy"] not in STRATEGIES:
        raise InvalidInput(
            f"strategy: '{settings['strategy']}' is not one of {', '.join(STRATEGIES)}"
        )
    if settings["hessian"] not in _HESSIANS:
        raise InvalidInput(f"hessian: '{settings['hessian']}' is not one of {', '.join(_HESSIANS)}")
    for key in ("max_iterations", "starts"):
        value = settings[key]
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
            raise InvalidInput(f"{key}: expected an integer >= 1, got {value!r}")
    for key in ("tolerance", "distance_weight"):
        value = settings[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
            raise InvalidInput(f"{key}: expected a number > 0, got {value!r}")
    if not isinstance(settings["initial_guess"], (bool, np.bool_)):
        raise InvalidInput(
            f"initial_guess: expected true or false, got {settings['initial_guess']!r}"
        )
    if not isinstance(settings["ipopt_options"], Mapping):
        raise InvalidInput(
            "ipopt_options: expected a table of IPOPT options (name -> value), got "
            f"{settings['ipopt_options']!r}"
        )
    if settings["compile"] not in (True, False, "auto"):
        raise InvalidInput(f"compile: expected true, false or 'auto', got {settings['compile']!r}")
    if settings["compile"] == "auto":
        from posture.casadi_model import compiler_available

        settings["compile"] = compiler_available() is not None
    return settings


def _predicted_start(task: Task, q0: np.ndarray, x0: np.ndarray) -> np.ndarray | None:
    """The projection solver's compiled SQP predictor as IPOPT's start, when it applies.

    For position goals with quadratic costs (:func:`posture.solvers.compiled.compile_task`)
    the predictor reaches the targets near the constrained minimum in about 0.08 ms, and
    IPOPT then needs 8 iterations instead of 15 from :meth:`TaskNLP.guess` (measured on the
    reach suite: median 2.1 ms instead of 2.6 ms, the same optima). None otherwise.
    """
    from posture.solvers.projection.merit import compile_task

    merit = compile_task(task, np.asarray(q0, dtype=float))
    if merit is None:
        return None
    return merit.predict(x0)


@serialised
def solve_ipopt(
    task: Task,
    q0: np.ndarray,
    *,
    strategy: str = "constrained",
    max_iterations: int = 500,
    **options: Any,
) -> Result:
    """Solve a task with IPOPT on CasADi, with one of Mi et al.'s four strategies.

    Args:
        task: The task (every goal and cost kind of posture has a CasADi form; hard
            obstacles become clearance constraints, soft obstacles their FIRAS potential
            in the objective).
        q0: Start posture within limits, (nq,) [rad or m]; joints outside the task's
            active set keep these values. IPOPT is warm-started from it.
        strategy: ``"constrained"`` (DIS-CONS), ``"weighted"`` (MOO),
            ``"feasibility_first"`` (CONS-DOT) or ``"nested"`` (DOT-DOT); see
            :data:`STRATEGIES` and the module docstring.
        max_iterations: IPOPT iterations per solve (per phase, per start).
        **options: ``starts`` (4: extra seeded starts, used only when the hard goals are
            not reached from q0), ``seed`` (0), ``tolerance`` (1e-9, IPOPT's ``tol``),
            ``distance_weight`` (1e7 [1/m^2], ``weighted`` only), ``hessian``
            (``"exact"`` or ``"limited-memory"``), ``compile`` (false, true or
            ``"auto"``: compile the NLP to C with the system compiler; with obstacles
            only the obstacle-free phase), ``linear_solver`` (``"mumps"``),
            ``initial_guess`` (true: start ``constrained`` and ``weighted`` from
            :meth:`TaskNLP.guess`, unless ``warm_start`` is given),
            ``print_level`` (0..12, IPOPT's output), ``ipopt_options``
            (a table of raw IPOPT options, e.g. ``{"mu_strategy": "monotone"}``),
            ``warm_start`` (a previous ``Result`` of this method for a task of the same
            structure, e.g. the neighbouring target of a sweep: its slacks and multipliers
            warm-start IPOPT, which then needs a few iterations; the joints still start
            from ``q0``, which is typically that result's ``q``).

    Returns:
        The best :class:`~posture.result.Result` over the starts tried; ``method`` is
        ``"ipopt"``, ``info`` holds the strategy, IPOPT's return status of each phase and
        the start that won; with hard obstacles also ``clear``, ``clearances`` (smallest
        distance per obstacle [m]) and ``clearance_multipliers`` (per constraint row,
        d(objective)/d(margin), 0 for rows that are clear); with soft obstacles
        ``potential_clearances`` (smallest protected-link distance to each soft obstacle
        [m]). An unreachable hard goal (or an obstacle that cannot be cleared) gives
        ``status = "infeasible"`` and the best compromise, never an exception.

    Raises:
        InvalidInput: Unknown strategy or option, or a bad option value.
        SolverNotAvailable: If CasADi is not installed (``pip install 'posture[ipopt]'``).
        SolverError: If a goal or cost term has no CasADi form.
    """
    t0 = time.perf_counter()
    settings = _validate({**options, "strategy": strategy, "max_iterations": max_iterations})
    q0 = np.asarray(q0, dtype=float)
    if q0.shape != (task.human.nq,):
        raise InvalidInput(f"q0: expected {task.human.nq} values, got shape {q0.shape}")
    nlp = task_nlp(task)
    # The NLP serves every human of this model: its bound obstacles, iterate monitor and
    # IPOPT memory are one solve's at a time (the human's own lock is already held).
    with nlp.lock:
        return _solve_with(nlp, task, q0, strategy, settings, t0)


def _solve_with(
    nlp: TaskNLP,
    task: Task,
    q0: np.ndarray,
    strategy: str,
    settings: dict[str, Any],
    t0: float,
) -> Result:
    """:func:`solve_ipopt` with the task's NLP (its lock held)."""
    nlp.bind(task)
    nlp.monitor.bind(task, q0)
    warm = _warm_state(settings.pop("warm_start"), nlp)
    run_strategy = _Strategy(nlp, settings)
    p = nlp.parameters(task, q0, check=False)
    lbx, ubx = nlp.bounds()
    x_start = np.clip(q0[nlp.active], lbx, ubx)
    count = int(settings["starts"]) if nlp.has_hard or nlp.has_obstacles else 1
    best: tuple | None = None
    total = 0
    phases: list[dict[str, Any]] = []
    for k, start in enumerate(_starts(x_start, lbx, ubx, count, int(settings["seed"]))):
        # A previous solution's primal-dual state warm-starts the first start only.
        state = warm if k == 0 else None
        run, iterations, log = _solve_once(run_strategy, strategy, start, p, q0, task, state)
        total += iterations
        phases.append({"start": k, "phases": log})
        ev = task.evaluate(nlp.full(run.x, q0))
        key = _rank(task, ev)
        if best is None or key < best[0]:
            best = (key, ev, run, k)
        if not key[0]:
            break
    if best is None:  # pragma: no cover - at least one start always runs
        raise SolverError("internal error: no IPOPT start ran")
    _, ev, run, k = best
    status = _status(ev, run, int(settings["max_iterations"]))
    info = {
        "strategy": strategy,
        "start": k,
        "ipopt_status": run.status,
        "runs": phases,
        "compiled": run_strategy.compile,
        "warm_started": warm is not None,
        # Primal-dual state for warm_start=<this result> (same task structure).
        "ipopt_state": None if run.state is None else {**run.state, "structure": nlp.structure},
    }
    if nlp.has_clearance:
        info.update(_clearance_info(task, ev, run))
    if nlp.has_potential:
        info["potential_clearances"] = _potential_clearances(task, ev.q)
    return _result(task, ev, total, time.perf_counter() - t0, status, info)


def _potentials(task: Task) -> list[Any]:
    """The task's obstacle potentials (soft obstacles) among its bound cost terms."""
    return [term for term in task.bound_costs if terms.is_obstacle_potential(term)]


def _potential_value(task: Task, q: np.ndarray) -> float:
    """Unweighted sum of the task's obstacle potentials at q (0: every link beyond rho_0)."""
    kin = task.kinematics(q)
    return float(sum(term.value(kin) for term in _potentials(task)))


def _inside_soft_margin(task: Task, q: np.ndarray) -> bool:
    """Whether a protected link is inside the margin of a soft obstacle at q (rho < 0)."""
    kin = task.kinematics(q)
    for term in _potentials(task):
        clearances = term.clearances(kin)
        if any(clearances[o.name] < o.margin for o in term.obstacles):
            return True
    return False


def _potential_clearances(task: Task, q: np.ndarray) -> dict[str, float]:
    """Smallest protected-link distance to each soft obstacle at q [m], by name."""
    kin = task.kinematics(q)
    out: dict[str, float] = {}
    for term in _potentials(task):
        for name, distance in term.clearances(kin).items():
            out[name] = min(out.get(name, np.inf), float(distance))
    return out


def _clearance_info(task: Task, ev: Evaluation, run: _Run) -> dict[str, Any]:
    """``clear``, ``clearances`` and each clearance row's multiplier, for ``Result.info``.

    The multiplier of a row is d(objective)/d(margin) [objective units / m]: > 0 when the
    row is active (the link rests on its margin), 0 when it is clear.
    """
    constraint = task.clearance
    out: dict[str, Any] = {"clear": ev.clear, "clearances": dict(ev.clearances)}
    if run.state is None:  # the nested strategy's outer problem keeps no row multipliers
        out["clearance_multipliers"] = None
        return out
    lam = np.asarray(run.state["lam_g"], dtype=float)[-constraint.count :]
    # IPOPT's multiplier of a lower bound is <= 0; d(objective)/d(margin) is its negative.
    out["clearance_multipliers"] = {
        label: float(-lam[i]) for i, label in enumerate(constraint.labels)
    }
    return out


def _warm_state(warm_start: Any, nlp: TaskNLP) -> Mapping[str, Any] | None:
    """The IPOPT primal-dual state of a ``warm_start`` result, if it fits this NLP."""
    if warm_start is None:
        return None
    if isinstance(warm_start, Result):
        state = warm_start.info.get("ipopt_state")
        if state is None:
            return None  # a result without a primal-dual state (nested, another method)
    else:
        state = warm_start
    if not isinstance(state, Mapping) or not {"phase", "x", "lam_x", "lam_g"} <= set(state):
        raise InvalidInput(
            "warm_start: expected a Result of method 'ipopt' (or its info['ipopt_state'])"
        )
    if state.get("structure", nlp.structure) != nlp.structure:
        return None  # another task structure: a cold start from q0
    return state


def _solve_once(
    st: _Strategy,
    strategy: str,
    x0: np.ndarray,
    p: np.ndarray,
    q0: np.ndarray,
    task: Task,
    state: Mapping[str, Any] | None = None,
) -> tuple[_Run, int, list[dict[str, Any]]]:
    """One start of a strategy: the final run, total iterations, and a log per phase.

    With obstacles, ``constrained`` and ``weighted`` first solve the obstacle-free
    problem (compiled if asked, a few milliseconds). If its posture keeps every margin of
    the hard obstacles and leaves every protected link beyond rho_0 of the soft ones, it
    is a solution of the full problem (the clearance rows are inactive there, with zero
    multipliers, and the potentials are zero, the least they can be, so a local minimum
    without them is one with them). Otherwise the full problem is solved from three
    starts and the best feasible result wins: the obstacle-free posture, or the clear
    posture nearest to it when a link is inside a hard obstacle's margin (the clearing
    phase), or the soft obstacles held hard (the end effector next to the goal: the start
    the projection method also tries); x0 (the links on the side of the obstacles they
    start on); and a seeded blend of x0 towards a random posture. ``feasibility_first``
    minimises the distance without the obstacles, then solves the full ``constrained``
    problem from there.
    """
    nlp = st.nlp
    log: list[dict[str, Any]] = []

    def record(run: _Run) -> _Run:
        log.append({"phase": run.phase, "status": run.status, "iterations": run.iterations})
        return run

    # The cheap reaching start of TaskNLP.guess, unless a previous solution warm-starts.
    guessed = x0
    if strategy in ("constrained", "weighted") and st.settings["initial_guess"] and not state:
        predicted = _predicted_start(task, q0, x0)
        guessed = nlp.guess(x0, p, st.requested_compile) if predicted is None else predicted
    near = guessed is not x0  # a start near the solution: _NEAR_OPTIONS
    if strategy in ("constrained", "weighted") and nlp.has_obstacles:
        extra = float(st.settings["distance_weight"]) if strategy == "weighted" else ()
        phase = getattr(st, strategy)
        full = phase()
        runs: list[_Run] = []
        if state:
            # A previous solution (a sweep, a dragged target): continue from it alone.
            runs.append(record(full.run(nlp, x0, p, extra, state=state)))
            if not _rank(task, nlp.full(runs[0].x, q0))[0]:
                return runs[0], runs[0].iterations, log
        free = record(phase(obstacles=False).run(nlp, guessed, p, extra, near=near))
        q_free = nlp.full(free.x, q0)
        ev_free = task.evaluate(q_free)
        if _hard_reached(ev_free) and _potential_value(task, q_free) == 0.0:
            return _with_zero_clearance(free, full.name, nlp), _iterations(log), log
        start = free.x
        if nlp.has_potential and _inside_soft_margin(task, q_free):
            # A link of the obstacle-free posture is inside a soft obstacle's margin, where
            # the FIRAS barrier is finite only by its rho_min continuation and a minimum
            # found from there may stay inside: start from the soft obstacles held as
            # hard ones instead, every link outside their margins.
            start = record(phase(hardened=True).run(nlp, free.x, p, extra)).x
        elif nlp.has_clearance and not ev_free.clear:
            # A link of the obstacle-free posture is inside a hard obstacle's margin: start
            # from the clear posture nearest to it instead. From inside, IPOPT crept out
            # with steps of 0.4 % for 130 iterations (reach_into_box) and ended in either
            # of two minima 2 % apart, as rounding decided.
            clearing = record(st.clearing().run(nlp, free.x, p, free.x))
            if not _rank(task, nlp.full(clearing.x, q0))[0]:
                start = clearing.x
        runs.append(record(full.run(nlp, start, p, extra)))
        if not state:
            # x0 keeps the links on the side of the obstacles they start on; a blend of x0
            # towards a seeded random posture is a third basin. Each of the three starts
            # is the only one that finds the best minimum of some catalogue or benchmark
            # task (look_past_panel: 0.544 from the blend, 11.15 from the other two).
            runs.append(record(full.run(nlp, x0, p, extra)))
            lo, hi = nlp.bounds()
            blend = next(itertools.islice(_starts(x0, lo, hi, 2, int(st.settings["seed"])), 1, 2))
            runs.append(record(full.run(nlp, blend, p, extra)))
        best = min(runs, key=lambda r: _rank(task, nlp.full(r.x, q0)))
        return best, _iterations(log), log
    if strategy == "weighted":
        mu = float(st.settings["distance_weight"])
        run = record(st.weighted().run(nlp, guessed, p, mu, state=state, near=near))
        return run, run.iterations, log
    if strategy == "nested" and nlp.has_hard:
        # The smooth variant first (inner problem without joint limits, the limits on
        # y*(z) in the outer problem); if it fails, the inner problem holds the limits
        # itself, robust when the unlimited projection lands far outside them.
        run, total = None, 0
        if nlp.has_obstacles:
            # From the obstacle-free optimum: the outer problem then starts next to the
            # goal, as the other strategies' first run.
            free = record(st.constrained(obstacles=False).run(nlp, x0, p))
            total, x0 = free.iterations, free.x
        for bounded in (False, True):
            nested = st.nested(bounded)
            nested.reset(p)
            lbx, ubx = nlp.bounds()
            lbg, ubg = (np.zeros(0), np.zeros(0)) if nested.bounded else (lbx, ubx)
            lbg, ubg = nlp.with_clearance(lbg, ubg)
            out = nested.outer(x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
            stats = nested.outer.stats()
            z = np.array(out["x"], dtype=float).reshape(-1)
            y = nested.evaluate(z)[0]
            inside = bool(np.all(y >= lbx - 1e-9) and np.all(y <= ubx + 1e-9))
            run = _Run(
                np.clip(y, lbx, ubx),
                int(stats.get("iter_count", 0)),
                str(stats.get("return_status", "unknown")),
                bool(stats.get("success", False)) and inside,
                phase="nested_bounded" if bounded else "nested",
            )
            total += run.iterations
            log.append(
                {
                    "phase": "nested_bounded" if bounded else "nested",
                    "status": run.status,
                    "iterations": run.iterations,
                    "inner_solves": nested.calls,
                }
            )
            ev = task.evaluate(nlp.full(run.x, q0))
            if run.success and _hard_reached(ev):
                break
        return run, total, log
    total = 0
    x = x0
    if strategy == "feasibility_first" and nlp.has_hard:
        if np.any(task.hard_constraints(nlp.full(x, q0))[0] > 0.0):
            # The distance alone, without the obstacles (as the projection method's
            # feasibility phase); the constrained phase then holds every constraint.
            first = record(st.distance(obstacles=False).run(nlp, x, p))
            total += first.iterations
            x = first.x
            if nlp.has_potential and _inside_soft_margin(task, nlp.full(x, q0)):
                # As for constrained: not from inside a soft obstacle's margin.
                hardened = record(st.constrained(hardened=True).run(nlp, x, p))
                total += hardened.iterations
                x = hardened.x
    if strategy == "constrained":
        x = guessed
    start_near = near and strategy == "constrained"
    run = record(st.constrained().run(nlp, x, p, state=state, near=start_near))
    total += run.iterations
    return run, total, log


def _iterations(log: Sequence[Mapping[str, Any]]) -> int:
    """IPOPT iterations of every phase of a log."""
    return sum(int(entry["iterations"]) for entry in log)


def _rank(task: Task, q: np.ndarray | Evaluation) -> tuple[bool, float]:
    """Sort key of results: feasible first, then the objective, else the violation."""
    ev = q if isinstance(q, Evaluation) else task.evaluate(q)
    ok = _hard_reached(ev)
    return (not ok, ev.objective if ok else _violation(task, ev))


def _violation(task: Task, ev: Evaluation) -> float:
    """Largest hard-goal or clearance violation relative to its tolerance (<= 1 holds)."""
    worst = ev.hard_violation()
    if task.clearance is not None and not ev.clear:
        for obstacle in task.clearance.obstacles:
            gap = obstacle.margin - ev.clearances.get(obstacle.name, np.inf)
            worst = max(worst, 1.0 + gap / obstacle.tolerance)
    return worst


def _with_zero_clearance(run: _Run, name: str, nlp: TaskNLP) -> _Run:
    """A run of an obstacle-free phase as a run of the full phase ``name``.

    Its clearance rows are inactive, so their multipliers are zero; the state then
    warm-starts the full phase of a later solve.
    """
    state = None
    if run.state is not None:
        c = 0 if nlp.clearance is None else nlp.clearance.count
        lam_g = np.concatenate([run.state["lam_g"], np.zeros(c)])
        state = {**run.state, "phase": name, "lam_g": lam_g}
    return dataclasses.replace(run, state=state, phase=name)
