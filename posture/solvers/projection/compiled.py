"""The compiled back-end of the projection method: a fused task packed for the kernels.

A task runs on the fused path (:mod:`~posture.solvers.projection.kernels`, one call per
solve) when every goal and cost term has a compiled form (:mod:`posture.terms.compiled`):
frame point targets (:class:`~posture.terms.FramePoint`), joint quadratic costs
(:class:`~posture.terms.JointQuadratic`), and hard obstacles whose clearances have one
(:class:`~posture.terms.SegmentClearances`: capsules against points, spheres, planes,
half-spaces and boxes). :func:`compile_task` packs it (:class:`CompiledTask`); the kernels'
``_merit`` is the function of :class:`~posture.solvers.projection.merit.NewtonMerit`.
"""

from __future__ import annotations

import copy

import numpy as np

from posture.goals import Goal
from posture.solvers.projection import kernels
from posture.solvers.projection.merit import EXACT_WITHIN
from posture.solvers.state import STRUCTURES, thread_buffers
from posture.task import Task
from posture.terms import FramePoint, JointQuadratic, SegmentClearances


def _fused_goal(goal: Goal) -> tuple[str, np.ndarray] | None:
    """The goal's compiled form as (frame, target (3,) [m]), or None off the fused path."""
    form = goal.compiled_form()
    if form.__class__ is FramePoint or isinstance(form, FramePoint):
        return form.frame, form.target
    return None


def _fused_cost(term: object) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """A bound cost's compiled form, sum_i w_i(d_i) d_i^2 with d = q - centre.

    Returns ``(centre, below, above)``, each (nq,), the weights for d < 0 and d >= 0 without
    the term's own weight; None when the term has no such form (it leaves the fused path).
    """
    form = term.compiled_form()  # type: ignore[attr-defined]
    if not isinstance(form, JointQuadratic):
        return None
    return form.centre, form.below, form.above


class CompiledTask:
    """A task of position goals, quadratic joint costs and clearances, packed for the kernels.

    Built by :func:`compile_task`. The chains and target-independent arrays are shared by
    the copies of one structure (:meth:`retarget`); the work buffers are per thread.

    Attributes:
        idx: q indices of the variables, (n,).
        q: The full posture whose other joints stay fixed, (nq,).
        lower: Lower bounds of the variables, (n,).
        upper: Upper bounds of the variables, (n,).
        quad: Quadratic costs, (centre, below, above) over the variables, weighted.
        soft: Soft goals, (frame id, target (3,) [m], weight).
        hard: Hard goals, (frame id, target (3,) [m]).
        radius: Ball radius of each hard goal, ``shrink`` x tolerance [m].
        tolerance: Tolerance of each hard goal [m].
        exact_within: Exact ball Hessian within this distance of each hard target [m].
        clearances: The hard obstacles' rows, or None.
        evaluations: Merit evaluations of the solves of this copy.
    """

    def __init__(
        self,
        task: Task,
        q_fixed: np.ndarray,
        chains: kernels.Chains,
        shrink: float = 0.9,
        clearances: SegmentClearances | None = None,
    ):
        human = task.human
        self.idx = task.active
        self.q = q_fixed.copy()
        self.lower = human.lower[self.idx].copy()
        self.upper = human.upper[self.idx].copy()
        idx = self.idx
        # Quadratic joint costs: f = sum_i w_i(d_i) d_i^2 with d = x - c.
        self.quad: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        for term in task.bound_costs:
            if not term.weight:
                continue
            centre, below, above = _fused_cost(term)  # compile_task checked every term
            self.quad.append((centre[idx], term.weight * below[idx], term.weight * above[idx]))
        self.soft = [
            (human.frame_id(_fused_goal(g)[0]), _fused_goal(g)[1].copy(), g.weight)
            for g in task.goals
            if not g.hard and g.weight
        ]
        self.hard = [
            (human.frame_id(_fused_goal(g)[0]), _fused_goal(g)[1].copy()) for g in task.hard_goals
        ]
        self.radius = [shrink * g.tolerance for g in task.hard_goals]
        self.tolerance = [g.tolerance for g in task.hard_goals]
        self.exact_within = [EXACT_WITHIN * g.tolerance for g in task.hard_goals]
        self.clearances = clearances
        self.evaluations = 0
        self._chains = chains
        where = {int(qi): i for i, qi in enumerate(chains.q_index)}
        self._var = np.array([where.get(int(qi), -1) for qi in self.idx], dtype=np.int64)
        self._static_arrays = self._static()

    def retarget(self, task: Task, q_fixed: np.ndarray) -> CompiledTask:
        """A copy for another task of the same structure, with its targets and fixed joints.

        The same structure: goal frames, kinds, weights and tolerances, bound costs and
        active joints (:func:`compile_task` checks them).
        """
        twin = copy.copy(self)
        twin.q = q_fixed.copy()
        twin.soft = [
            (fid, _fused_goal(g)[1].copy(), w)
            for (fid, _, w), g in zip(
                self.soft, [g for g in task.goals if not g.hard and g.weight], strict=True
            )
        ]
        twin.hard = [
            (fid, _fused_goal(g)[1].copy())
            for (fid, _), g in zip(self.hard, task.hard_goals, strict=True)
        ]
        twin.evaluations = 0
        return twin

    def native_problem(self) -> tuple:
        """The task as the arrays of :func:`posture.solvers.projection.kernels.solve`.

        Returns:
            (model, goals, rows, quad, tolerance, work): the chain arrays with this copy's
            fixed joint values, the goal table (targets (k, 3), weights, hard flags, radii,
            exact distances), the clearance rows (their arrays, multipliers, penalty and
            this thread's buffers; empty without obstacles), the cost arrays, the
            tolerances and this thread's work buffers.
        """
        chains = self._chains
        m, n, k = chains.parent.size, self.idx.size, len(self.soft) + len(self.hard)
        work = thread_buffers(("fused", m, n, k), lambda: kernels.work_buffers(m, n, k))
        model = (
            chains.parent,
            chains.kind,
            chains.axis,
            chains.rotation,
            chains.translation,
            self._var,
            self.q[chains.q_index].copy(),
            chains.frame_joint,
            chains.frame_offset,
            chains.ancestor,
        )
        target = np.array([t for _, t, _ in self.soft] + [t for _, t in self.hard])
        weight, hard, radius, exact, tolerance, quad, rows = self._static_arrays
        points, count = rows[0].size, rows[1].size
        buffers = thread_buffers(
            ("fused rows", points, count, n), lambda: kernels.row_buffers(points, count, n)
        )
        # The multipliers and the penalty of the rows are a solve's own.
        rows = (*rows, np.zeros(count), np.array([kernels.ROW_PENALTY]), *buffers)
        goals = (target.reshape(-1, 3), weight, hard, radius, exact)
        return model, goals, rows, quad, tolerance, work

    def _static(self) -> tuple:
        """The target-independent arrays of :meth:`native_problem` (shared by copies)."""
        k_soft, k = len(self.soft), len(self.soft) + len(self.hard)
        weight = np.array([w for _, _, w in self.soft] + [0.0] * len(self.hard))
        hard = np.arange(k) >= k_soft
        radius = np.zeros(k)
        radius[k_soft:] = self.radius
        exact = np.zeros(k)
        exact[k_soft:] = self.exact_within
        tolerance = np.ones(k)
        tolerance[k_soft:] = self.tolerance
        n = self.idx.size
        if self.quad:
            quad = tuple(np.array([t[i] for t in self.quad]).reshape(-1, n) for i in range(3))
        else:
            quad = (np.zeros((0, n)), np.zeros((0, n)), np.zeros((0, n)))
        return weight, hard, radius, exact, tolerance, quad, self._rows()

    def _rows(self) -> tuple:
        """The clearance rows' arrays, ``rows[:10]`` of the kernels (empty without them)."""
        form = self.clearances
        k = len(self.soft) + len(self.hard)
        if form is None:
            empty = np.zeros(0, dtype=np.int64)
            return (
                empty, empty, empty, empty, np.zeros((0, 3)), np.zeros((0, 3, 3)),
                np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros(0),
            )  # fmt: skip
        # The end points follow the goal frames in the chains (compile_task); the
        # primitives three times over, for the rows of the links' end points too.
        points = np.arange(k, k + len(form.frames), dtype=np.int64)

        def three(a: np.ndarray) -> np.ndarray:
            return np.ascontiguousarray(np.concatenate([a, a, a]))

        return (
            points, form.start, form.end, three(form.code), three(form.parameters),
            three(form.rotation), three(form.origin), form.radius, form.margin,
            1.0 / form.tolerance,
        )  # fmt: skip

    def predict(self, x0: np.ndarray) -> np.ndarray | None:
        """The SQP predictor's posture on the hard goals' targets, or None.

        A posture near the constrained minimum that meets every hard goal to within 10
        tolerances (:func:`posture.solvers.projection.kernels.predict`); None without hard
        goals or if the predictor did not converge.
        """
        if not self.hard:
            return None
        model, goals, _, quad, _, work = self.native_problem()
        counter = np.zeros(1, dtype=np.int64)
        x, ok, _ = kernels.predict(
            np.clip(np.asarray(x0, dtype=float), self.lower, self.upper),
            self.lower,
            self.upper,
            model,
            goals,
            quad,
            work,
            60,
            10.0 * min(self.tolerance),
            5e-2,
            counter,
        )
        return x if ok else None


def compile_task(task: Task, q_fixed: np.ndarray) -> CompiledTask | None:
    """A :class:`CompiledTask` if the task has only the terms it fuses, else None.

    Fused: goals with a frame point target (:func:`_fused_goal`), costs with a joint
    quadratic form (:func:`_fused_cost`), joint limits, hard obstacles whose clearance has
    a compiled form (``ClearanceConstraint.compiled_form``); no linear joint constraints,
    no soft obstacles (their potential is a cost without one). The structure is built once
    per (bound costs, clearance, goal kinds, variables) and kept in
    :data:`posture.solvers.state.STRUCTURES`; a sweep or a viewer solves copies of one task
    that differ in their targets only (``Task.with_goal_target`` shares the costs).
    """
    if task.constraints:
        return None
    if not all(_fused_goal(g) is not None for g in task.goals):
        return None
    bound, clearance = task.bound_costs, task.clearance
    key = (
        "fused",
        id(bound),
        id(clearance),
        tuple((g.frame, g.hard, g.weight, g.tolerance) for g in task.goals),
        task.active.tobytes(),
    )
    human = task.human
    entry = STRUCTURES.get(human, key)
    if entry is not None and entry[0] is bound and entry[1] is clearance:
        return entry[2].retarget(task, q_fixed)
    for term in bound:
        if _fused_cost(term) is None:
            return None
    form = None
    if clearance is not None:
        form = clearance.compiled_form()
        if form is None:
            return None
    frames = [_fused_goal(g)[0] for g in task.goals if not g.hard and g.weight]
    frames += [_fused_goal(g)[0] for g in task.hard_goals]
    fids = tuple(human.frame_id(frame) for frame in frames)
    points: tuple = ()
    if form is not None:
        points = tuple(
            (human.frame_id(f), o) for f, o in zip(form.frames, form.offsets, strict=True)
        )
    chain_key = ("chains", fids, tuple((f, tuple(o)) for f, o in points))
    chains = STRUCTURES.get(human, chain_key)
    if chains is None:
        chains = kernels.native_chains(human.model, list(fids), points)
        if chains is None:
            return None
        STRUCTURES.put(human, chain_key, chains)
    merit = CompiledTask(task, q_fixed, chains, clearances=form)
    STRUCTURES.put(human, key, (bound, clearance, merit.retarget(task, q_fixed)))
    return merit


__all__ = ["CompiledTask", "compile_task"]
