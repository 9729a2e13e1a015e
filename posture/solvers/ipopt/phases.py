"""The phases of the IPOPT strategies: one ``nlpsol`` per formulation, and one run of it.

:class:`Phases` builds the formulations of Mi et al.'s (2004) strategies on a
:class:`~posture.solvers.ipopt.nlp.TaskNLP`, each with and without the obstacles and,
with soft obstacles, with them held as hard ones; :meth:`Phase.run` solves one from a
start (cold, near its solution, or warm from a previous primal-dual state) and returns a
:class:`Run`. Phases are cached in the NLP (one per thread), so a solve builds nothing
once its structure has been solved.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from posture.solvers.ipopt.nlp import TaskNLP
from posture.solvers.ipopt.options import WARM_START_OPTIONS, IpoptOptions, nlpsol_options

__all__ = ["CLEARING_ITERATIONS", "Phase", "Phases", "Run"]

#: Most IPOPT iterations of the clearing phase (:meth:`Phases.clearing`), a start only.
CLEARING_ITERATIONS = 100


@dataclass(frozen=True)
class Run:
    """The outcome of one IPOPT run.

    Attributes:
        x: Active joints, clipped to the limits, (n,) [rad or m].
        iterations: IPOPT iterations.
        status: IPOPT's return status (``"Solve_Succeeded"``, ...).
        success: Whether IPOPT reports success.
        state: Primal-dual state (``phase``, ``x`` with the slacks, ``lam_x``, ``lam_g``)
            for a warm start, or ``None``.
        phase: Name of the phase that ran.
    """

    x: np.ndarray
    iterations: int
    status: str
    success: bool
    state: dict[str, Any] | None = None
    phase: str = ""


@dataclass(frozen=True)
class Phase:
    """One formulation as an IPOPT solver with its variable and constraint bounds.

    Attributes:
        name: Phase name (``constrained``, ``constrained_free``, ``weighted_hardened``, ...).
        solver: The ``nlpsol`` function.
        mode: Hard-goal mode of :meth:`TaskNLP.constraints` (its slacks follow x).
        lbx: Lower bounds of [x; slacks].
        ubx: Upper bounds of [x; slacks].
        lbg: Lower bounds of the constraints.
        ubg: Upper bounds of the constraints.
        warm_solver: () -> the solver with :data:`WARM_START_OPTIONS` (built on demand).
        monitored: Iterates ranked by ``TaskNLP.monitor`` (soft obstacles).
        near: Obstacle-free phases: (() -> the solver with ``NEAR_OPTIONS``, its lbx, its
            ubx, with the slack box), else ``None``.
        planes: The separating-plane variables of the hard obstacles follow the slacks.
    """

    name: str
    solver: Any
    mode: str | None
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    warm_solver: Any = None
    monitored: bool = False
    near: tuple[Any, np.ndarray, np.ndarray] | None = None
    planes: bool = False

    def run(
        self,
        nlp: TaskNLP,
        x0: np.ndarray,
        p: np.ndarray,
        extra: Any = (),
        state: Mapping[str, Any] | None = None,
        near: bool = False,
    ) -> Run:
        """Solve from x0; a matching primal-dual ``state`` of a previous run warm-starts.

        ``near``: x0 is near the solution (``NEAR_OPTIONS``; obstacle-free phases).
        """
        start = nlp.start(x0, p, self.mode, self.planes)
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


def _run(phase: Phase, solver: Any, x0: np.ndarray, p: np.ndarray, nlp: TaskNLP, args: dict) -> Run:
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
    return Run(
        x=np.clip(x_all[:n], lo, hi),
        iterations=int(stats.get("iter_count", 0)),
        status=str(stats.get("return_status", "unknown")),
        success=success,
        state=state,
        phase=phase.name,
    )


class Phases:
    """The phases of the strategies for a TaskNLP and the options of a call.

    Each phase exists with the obstacles (the task itself: clearance rows of hard
    obstacles, potentials of soft ones) and, for tasks that have them, without
    (``obstacles=False``, phase name ``<name>_free``): the obstacle-free problem, a
    starting point for the full one (see :func:`posture.solvers.ipopt.strategies.solve_once`).

    Attributes:
        nlp: The task's NLP.
        options: The call's options.
        requested_compile: Whether C code was asked for (``options.compile``).
        compile: Whether the phases with obstacles are compiled (as asked, unless their
            distances are a Python callback: soft obstacles, or hard ones without
            separating planes).
        opts: ``nlpsol`` options of the phases with obstacles.
        free_opts: Those of the obstacle-free phases (with ``FREE_OPTIONS``).
        near_opts: Those of their runs from a near start (also ``NEAR_OPTIONS``).
    """

    def __init__(self, nlp: TaskNLP, options: IpoptOptions):
        self.nlp = nlp
        self.options = options
        self.requested_compile = bool(options.compile)
        self.compile = self.requested_compile and not nlp.has_callbacks
        self.opts = nlpsol_options(options, planes=nlp.smooth_clearance)
        self.free_opts = nlpsol_options(options, free=True)
        self.near_opts = nlpsol_options(options, free=True, near=True)

    def _phase(
        self, name: str, build: Any, obstacles: bool = True, hardened: bool = False
    ) -> Phase:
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
    ) -> Phase:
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
            lbg, ubg = nlp.with_clearance(lbg, ubg, planes=True)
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
            "planes": True,
        }
        # The obstacle-free phases: FREE_OPTIONS; from a near start also NEAR_OPTIONS
        # and the slack box (docs/design/ipopt.md).
        free = not (full or hardened or rows)
        base = {**(self.free_opts if free else self.opts), **(options or {})}
        solver = nlp.solver(label, f, g, options=base, **kwargs)

        def warm() -> Any:
            opts = {**base, **WARM_START_OPTIONS}
            return nlp.solver(f"{label}_warm", f, g, options=opts, **kwargs)

        @functools.cache
        def near() -> Any:
            return nlp.solver(f"{label}_near", f, g, options=self.near_opts, **kwargs)

        lbx, ubx = nlp.bounds(mode, planes=rows)
        monitored = full and nlp.has_potential
        near_phase = (near, *nlp.bounds(mode, boxed=True)) if free else None
        planes = rows and nlp.smooth_clearance
        return Phase(label, solver, mode, lbx, ubx, lbg, ubg, warm, monitored, near_phase, planes)

    def constrained(self, obstacles: bool = True, hardened: bool = False) -> Phase:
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

    def clearing(self) -> Phase:
        """The clear posture nearest a given one: min ||x - z||^2 s.t. goals and clearance.

        z (the active joints of the obstacle-free optimum) is a parameter after p.
        """
        nlp = self.nlp

        def build() -> Phase:
            z = nlp._ca.SX.sym("z", nlp.active.size)
            f = nlp._ca.sumsqr(nlp.x - z)
            # Only a start for the full problem: a capped run (a posture that clears after
            # the cap still serves; one that does not is not used).
            options = {"ipopt.max_iter": min(CLEARING_ITERATIONS, self.options.max_iterations)}
            return self._build("clearing", f, "ball", z, True, False, options)

        return self._phase("clearing", build)

    def distance(self, obstacles: bool = True) -> Phase:
        """Phase 1 of CONS-DOT: the squared hard-goal distance alone."""
        return self._phase(
            "distance",
            lambda: self._build("distance", self.nlp.distance, None, obstacles=obstacles),
            obstacles,
        )

    def weighted(self, obstacles: bool = True, hardened: bool = False) -> Phase:
        """MOO: objective + mu * ||t||^2 with t = r_h(x), mu a parameter after p.

        The same function as objective + mu * distance; writing the residuals as
        variables t (t = r_h(x) is a definition, not a reach constraint) gives IPOPT the
        curvature mu t^T grad^2 r_h as a Lagrangian term instead of an indefinite part
        of the objective's Hessian, on which it converges in far fewer iterations.
        """
        nlp = self.nlp

        def build() -> Phase:
            mu = nlp._ca.SX.sym("distance_weight")
            if not nlp.has_hard:
                return self._build("weighted", nlp.objective, None, mu, obstacles, hardened)
            f = nlp.objective + mu * nlp._ca.dot(nlp.t, nlp.t)
            return self._build("weighted", f, "reach", mu, obstacles, hardened)

        return self._phase("weighted", build, obstacles, hardened)
