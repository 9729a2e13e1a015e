"""Options of ``method = "ipopt"``: the typed :class:`IpoptOptions` and IPOPT's option sets.

:class:`IpoptOptions` is what a caller sets (``posture.solve(task, method="ipopt",
tolerance=1e-8)`` or a task file's ``[solver]`` table); :func:`nlpsol_options` turns it
into the ``casadi.nlpsol`` options of one phase, from the option sets below (IPOPT's own
option names, see https://coin-or.github.io/Ipopt/OPTIONS.html). Why each set holds what
it holds is in ``docs/design/ipopt.md``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Literal

import numpy as np

from posture.exceptions import InvalidInput
from posture.result import Result
from posture.solvers.ipopt.compilation import compiler_available
from posture.solvers.options import PEER_TIME_LIMIT
from posture.task import STRATEGIES as _METHOD_STRATEGIES

__all__ = [
    "DEFAULT_OPTIONS",
    "FREE_OPTIONS",
    "HESSIANS",
    "NEAR_OPTIONS",
    "PLANE_ITERATIONS",
    "PLANE_OPTIONS",
    "SPEED_OPTIONS",
    "STRATEGIES",
    "WARM_START_OPTIONS",
    "IpoptOptions",
    "nlpsol_options",
]

#: Strategies of ``method = "ipopt"`` (Mi et al. 2004): ``constrained`` (DIS-CONS),
#: ``weighted`` (MOO), ``feasibility_first`` (CONS-DOT), ``nested`` (DOT-DOT).
STRATEGIES: tuple[str, ...] = tuple(_METHOD_STRATEGIES["ipopt"])

#: IPOPT's ``hessian_approximation`` values.
HESSIANS = ("exact", "limited-memory")

#: IPOPT's ``constr_viol_tol``: the final constraint violation [constraint units].
CONSTR_VIOL_TOL = 1e-9

#: IPOPT options for speed on these small, dense NLPs: the adaptive barrier update with
#: the LOQO formula (one linear solve per iteration), no residual check of each linear
#: solve, no second-order corrections.
SPEED_OPTIONS = MappingProxyType(
    {
        "ipopt.mu_strategy": "adaptive",
        "ipopt.mu_oracle": "loqo",
        "ipopt.fast_step_computation": "yes",
        "ipopt.max_soc": 0,
    }
)

#: Further options of the obstacle-free NLPs (short runs, where fixed costs count): MUMPS
#: with the AMD ordering and without its scaling passes, no multipliers of the parameters.
#: Not for NLPs with obstacles, whose local minimum is sensitive to IPOPT's path.
FREE_OPTIONS = MappingProxyType(
    {
        "calc_lam_p": False,
        "ipopt.mumps_pivot_order": 0,
        "ipopt.mumps_scaling": 0,
        "ipopt.mumps_permuting_scaling": 0,
    }
)

#: Options of an obstacle-free run that starts near its solution: bound multipliers on the
#: central path (z = mu / slack) from a small barrier parameter, no gradient-based NLP
#: scaling (the lifted rows are scaled by construction). For near starts only.
NEAR_OPTIONS = MappingProxyType(
    {
        "ipopt.mu_init": 1e-3,
        "ipopt.bound_mult_init_method": "mu-based",
        "ipopt.nlp_scaling_method": "none",
    }
)

#: Options of the NLPs with separating-plane rows (hard obstacles,
#: :mod:`posture.solvers.ipopt.separation`): the watchdog after 3 shortened steps instead
#: of 10. Its bilinear rows cut many steps short (the Maratos effect); with it the full
#: phase of the catalogue's obstacle tasks took 17-61 iterations instead of 17-72, and
#: the same optima (docs/design/ipopt.md).
PLANE_OPTIONS = MappingProxyType({"ipopt.watchdog_shortened_iter_trigger": 3})

#: Most IPOPT iterations of a run with separating-plane rows (fewer if ``max_iterations``
#: is): the catalogue's take at most 61; a run that has not converged by then is a start
#: that failed (an unreachable target), and the next start runs.
PLANE_ITERATIONS = 150

#: Options of a warm start from a previous primal-dual solution: start close to the
#: given point and multipliers, with a small barrier parameter.
WARM_START_OPTIONS = MappingProxyType(
    {
        "ipopt.warm_start_init_point": "yes",
        "ipopt.mu_init": 1e-6,
        "ipopt.warm_start_bound_push": 1e-9,
        "ipopt.warm_start_bound_frac": 1e-9,
        "ipopt.warm_start_slack_bound_push": 1e-9,
        "ipopt.warm_start_slack_bound_frac": 1e-9,
        "ipopt.warm_start_mult_bound_push": 1e-9,
    }
)

_STATE_KEYS = frozenset({"phase", "x", "lam_x", "lam_g"})
_NO_IPOPT_OPTIONS: Mapping[str, Any] = MappingProxyType({})


def _integer(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _number(value: Any) -> bool:
    return (_integer(value) or isinstance(value, (float, np.floating))) and not isinstance(
        value, (bool, np.bool_)
    )


@dataclass(frozen=True)
class IpoptOptions:
    """Options of :func:`posture.solvers.ipopt.solve_ipopt`, checked when made.

    Attributes:
        strategy: One of :data:`STRATEGIES` (Mi et al. 2004): ``"constrained"`` (DIS-CONS,
            the cost subject to the reach constraints), ``"weighted"`` (MOO, cost plus
            ``distance_weight`` times the squared distance), ``"feasibility_first"``
            (CONS-DOT, the distance first, then constrained), ``"nested"`` (DOT-DOT, an
            outer problem over the cost, an inner one that keeps the goal reached).
        max_iterations: IPOPT iterations per run (``max_iter``; per phase, per start), >= 1.
        starts: Most starts; the extra, seeded ones run only while the hard goals are
            missed, >= 1.
        seed: Seed of the extra starts, >= 0.
        tolerance: IPOPT's ``tol`` (scaled KKT error), > 0; ``acceptable_tol`` is
            ``max(1e-6, tolerance)``.
        distance_weight: mu of ``weighted`` [1/m^2], > 0: the reach error at its minimum is
            about |grad C| / (2 mu sigma_min(reach Jacobian)).
        hessian: IPOPT's ``hessian_approximation``: ``"exact"`` (CasADi's exact Hessian of
            the Lagrangian) or ``"limited-memory"`` (L-BFGS).
        compile: Generate C for the NLP functions and compile it with the system compiler
            (cached on disk); with obstacles only the obstacle-free phase. ``"auto"``
            compiles when a compiler is found; stored resolved, as a bool.
        linear_solver: IPOPT's ``linear_solver`` (``"mumps"``, ``"ma27"``, ...).
        initial_guess: Start ``constrained`` and ``weighted`` from a reaching posture (the
            compiled SQP predictor, else :meth:`TaskNLP.guess`), unless ``warm_start``.
        print_level: IPOPT's ``print_level``, 0 (silent) to 12.
        ipopt_options: Raw IPOPT options (name without ``ipopt.`` -> value), applied last,
            e.g. ``{"mu_strategy": "monotone"}``.
        warm_start: A previous :class:`~posture.result.Result` of this method (or its
            ``info["ipopt_state"]``) for a task of the same structure: its slacks and
            multipliers warm-start IPOPT; the joints still start from ``q0``.
        time_limit: CPU-time budget of the solve [s] (:mod:`posture.solvers.budget`), > 0:
            each IPOPT run stops at it (``max_cpu_time``) and no further run or start
            begins once it has passed; the best posture so far is returned (status
            ``time_limit`` unless verified optimal).
    """

    strategy: str = "constrained"
    max_iterations: int = 500
    starts: int = 4
    seed: int = 0
    tolerance: float = 1e-9
    distance_weight: float = 1e7
    hessian: Literal["exact", "limited-memory"] = "exact"
    compile: bool | Literal["auto"] = False
    linear_solver: str = "mumps"
    initial_guess: bool = True
    print_level: int = 0
    ipopt_options: Mapping[str, Any] = field(default_factory=lambda: _NO_IPOPT_OPTIONS)
    warm_start: Result | Mapping[str, Any] | None = None
    time_limit: float = PEER_TIME_LIMIT

    def __post_init__(self) -> None:
        for name, check in _CHECKS.items():
            value = getattr(self, name)
            if value is not _DEFAULTS.get(name, self):  # the defaults are valid
                object.__setattr__(self, name, check(value, f"options.{name}"))

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], field: str = "options") -> IpoptOptions:
        """Options from a table of option name -> value (missing names take the defaults).

        Args:
            values: Option values, e.g. ``{"strategy": "weighted", "tolerance": 1e-8}``.
            field: Path of the table in messages (``options.tolerance: ...``).

        Raises:
            InvalidInput: An unknown name or a bad value, naming ``<field>.<name>``, the
                value and what is valid.
        """
        if not isinstance(values, Mapping):
            raise InvalidInput(f"{field}: expected a table of options, got {values!r}")
        checked = {}
        for name, value in values.items():
            check = _CHECKS.get(name)
            if check is None:
                raise InvalidInput(
                    f"{field}.{name}: unknown option for method 'ipopt'; valid: "
                    + ", ".join(sorted(_CHECKS))
                )
            checked[name] = check(value, f"{field}.{name}")
        return cls(**checked)

    def replace(self, **values: Any) -> IpoptOptions:
        """A copy with some options changed, checked as :meth:`from_mapping` does."""
        current = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        return type(self).from_mapping({**current, **values})


def _choice(choices: tuple[str, ...]) -> Any:
    def check(value: Any, path: str) -> str:
        if not isinstance(value, str) or value not in choices:
            raise InvalidInput(f"{path}: {value!r} is not one of {', '.join(choices)}")
        return value

    return check


def _integer_at_least(low: int) -> Any:
    def check(value: Any, path: str) -> int:
        if not _integer(value) or value < low:
            raise InvalidInput(f"{path}: expected an integer >= {low}, got {value!r}")
        return int(value)

    return check


def _print_level(value: Any, path: str) -> int:
    if not _integer(value) or not 0 <= value <= 12:
        raise InvalidInput(f"{path}: expected an integer from 0 to 12, got {value!r}")
    return int(value)


def _positive(value: Any, path: str) -> float:
    if not _number(value) or not (value > 0 and math.isfinite(value)):
        raise InvalidInput(f"{path}: expected a finite number > 0, got {value!r}")
    return float(value)


def _flag(value: Any, path: str) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise InvalidInput(f"{path}: expected true or false, got {value!r}")
    return bool(value)


def _compile(value: Any, path: str) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, str) and value == "auto":
        return compiler_available() is not None
    raise InvalidInput(f"{path}: expected true, false or 'auto', got {value!r}")


def _name(value: Any, path: str) -> str:
    if not isinstance(value, str) or not value:
        raise InvalidInput(f"{path}: expected the name of a linear solver, got {value!r}")
    return value


def _table(value: Any, path: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
        raise InvalidInput(
            f"{path}: expected a table of IPOPT options (name -> value), got {value!r}"
        )
    return value if isinstance(value, MappingProxyType) else MappingProxyType(dict(value))


def _warm_start(value: Any, path: str) -> Any:
    if value is None or isinstance(value, Result):
        return value
    if not isinstance(value, Mapping) or not _STATE_KEYS <= set(value):
        raise InvalidInput(
            f"{path}: expected a Result of method 'ipopt' (or its info['ipopt_state']), "
            f"got {type(value).__name__}"
        )
    return value


# Each option's check: (value, field path) -> the value, normalised; InvalidInput if bad.
_CHECKS: dict[str, Any] = {
    "strategy": _choice(STRATEGIES),
    "max_iterations": _integer_at_least(1),
    "starts": _integer_at_least(1),
    "seed": _integer_at_least(0),
    "tolerance": _positive,
    "distance_weight": _positive,
    "hessian": _choice(HESSIANS),
    "compile": _compile,
    "linear_solver": _name,
    "initial_guess": _flag,
    "print_level": _print_level,
    "ipopt_options": _table,
    "warm_start": _warm_start,
    "time_limit": _positive,
}


# The default of each option (valid: not checked again).
_DEFAULTS: dict[str, Any] = {
    **{f.name: f.default for f in dataclasses.fields(IpoptOptions)},
    "ipopt_options": _NO_IPOPT_OPTIONS,
}
if set(_CHECKS) != {f.name for f in dataclasses.fields(IpoptOptions)}:  # pragma: no cover
    raise AssertionError("every field of IpoptOptions needs its check")

#: The defaults of :class:`IpoptOptions`, by option name.
DEFAULT_OPTIONS: Mapping[str, Any] = MappingProxyType(
    {f.name: getattr(IpoptOptions(), f.name) for f in dataclasses.fields(IpoptOptions)}
)


def nlpsol_options(
    options: IpoptOptions,
    hessian: str | None = None,
    free: bool = False,
    near: bool = False,
    planes: bool = False,
) -> dict[str, Any]:
    """``casadi.nlpsol`` options of a phase: the call's options and the option sets.

    Args:
        options: The call's options.
        hessian: IPOPT's ``hessian_approximation`` if not ``options.hessian``.
        free: Add :data:`FREE_OPTIONS` (obstacle-free phases).
        near: Add :data:`NEAR_OPTIONS` (runs that start near their solution).
        planes: Add :data:`PLANE_OPTIONS` (NLPs with separating-plane rows).

    Returns:
        The options; ``options.ipopt_options`` come last and override every set here.
    """
    opts: dict[str, Any] = {
        "print_time": False,
        "error_on_fail": False,
        "ipopt.sb": "yes",
        "ipopt.print_level": options.print_level,
        "ipopt.max_iter": options.max_iterations,
        "ipopt.tol": options.tolerance,
        "ipopt.constr_viol_tol": CONSTR_VIOL_TOL,
        "ipopt.acceptable_tol": max(1e-6, options.tolerance),
        "ipopt.linear_solver": options.linear_solver,
        "ipopt.hessian_approximation": hessian or options.hessian,
        "ipopt.max_cpu_time": options.time_limit,
        **SPEED_OPTIONS,
        **(FREE_OPTIONS if free else {}),
        **(NEAR_OPTIONS if near else {}),
        **(PLANE_OPTIONS if planes else {}),
    }
    if planes:
        opts["ipopt.max_iter"] = min(options.max_iterations, PLANE_ITERATIONS)
    for key, value in options.ipopt_options.items():
        opts[f"ipopt.{key}"] = value
    return opts
