"""Tasks: a human, an initial posture, goals, cost terms and constraints.

A :class:`Task` is what a solver works on. It assembles the weighted sum of soft-goal
potentials and cost terms (Zhao and Badler eq. 2; Mi et al. 2004 "Cost Functions"), its
gradient over the union of the goals' constraint chains (Zhao and Badler section 4), the
hard-goal constraints (Mi et al. eq. 17), and the linear joint constraints a^T q = b and
a^T q <= b (Zhao and Badler eq. 3). Tasks are built in code or read from TOML files whose
schema is validated with pydantic (see ``docs/task-files.md``).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
import pydantic

from posture.costs.cost import CostTerm
from posture.exceptions import InvalidInput, PostureError, TaskFileError
from posture.goals import Goal
from posture.humans import Human, Kinematics, data_dir, load_human
from posture.terms.registry import cost_class, goal_class

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

METHODS = ("projection", "ipopt", "slsqp", "lbfgsb")

#: Strategies of each method that has them.
STRATEGIES = {
    "projection": ("local", "multistart", "sections"),
    "ipopt": ("constrained", "weighted", "feasibility_first", "nested"),
}


@dataclass(frozen=True)
class LinearConstraint:
    """A linear joint constraint a^T q = b or a^T q <= b (Zhao and Badler eq. 3).

    Attributes:
        coefficients: Joint name -> coefficient of a.
        value: b [rad or m].
        equality: ``True`` for a^T q = b, ``False`` for a^T q <= b.
    """

    coefficients: Mapping[str, float]
    value: float = 0.0
    equality: bool = True


@dataclass(frozen=True)
class Evaluation:
    """Everything a task says about one posture.

    Attributes:
        q: The posture, (nq,).
        objective: Soft-goal potentials plus weighted cost terms (what is minimised).
        cost: Sum of the weighted cost terms.
        terms: Unweighted value of each cost term, by kind (``discomfort``, ...).
        goal_errors: Headline error of each goal ([m] or [rad]).
        goal_details: Per goal: kind, frame, hard, errors by name, tolerances, reached.
        reached: Whether every goal is within its tolerance.
        limits_held: Whether every joint is within its limits (1e-9).
        clearances: Smallest protected-link distance to each hard obstacle [m], by name.
        clear: Whether every hard obstacle keeps its margin.
    """

    q: np.ndarray
    objective: float
    cost: float
    terms: dict[str, float]
    goal_errors: tuple[float, ...]
    goal_details: tuple[dict[str, Any], ...]
    reached: bool
    limits_held: bool
    clearances: dict[str, float] = field(default_factory=dict)
    clear: bool = True

    @property
    def feasible(self) -> bool:
        """Every hard goal within tolerance and every hard obstacle clear."""
        return self.clear and all(d["reached"] for d in self.goal_details if d["hard"])

    def hard_violation(self) -> float:
        """Largest hard-goal error relative to its tolerance (<= 1 when they hold)."""
        worst = 0.0
        for d in self.goal_details:
            if d["hard"]:
                for key, err in d["errors"].items():
                    worst = max(worst, err / d["tolerances"][key])
        return worst


@dataclass(frozen=True, eq=False)
class Task:
    """A posture-prediction problem.

    Attributes:
        human: The human.
        goals: Goals on the human's frames (soft or hard).
        costs: Cost terms (unweighted specs; bound to the human on construction).
        initial: Initial posture, (nq,); joints outside the active set keep its values.
        constraints: Linear joint constraints.
        obstacles: Obstacles (Khatib 1986): soft ones add a FIRAS potential to the costs,
            hard ones a clearance constraint (distance >= margin) for every protected link.
        links: The protected-link capsules (``None``: the human's default links).
        active_joints: Names of the joints the solver may move; ``None`` takes the union of
            the goals' constraint chains (Zhao and Badler eq. 23).
        frozen_joints: Joints held at their initial value whatever the chains say.
        method: Default solver method.
        options: Solver options.
        name: Task name.
        description: One line for listings.
    """

    human: Human
    goals: tuple[Goal, ...] = ()
    costs: tuple[CostTerm, ...] = ()
    initial: np.ndarray | None = None
    constraints: tuple[LinearConstraint, ...] = ()
    obstacles: tuple[Any, ...] = ()
    links: tuple[Any, ...] | None = None
    active_joints: tuple[str, ...] | None = None
    frozen_joints: tuple[str, ...] = ()
    method: str = "projection"
    options: Mapping[str, Any] = field(default_factory=dict)
    name: str = ""
    description: str = ""

    def __post_init__(self) -> None:
        human = self.human
        object.__setattr__(self, "goals", tuple(self.goals))
        object.__setattr__(self, "costs", tuple(self.costs))
        initial = human.neutral if self.initial is None else self.initial
        q0 = human.posture(initial, "initial")
        if not human.within_limits(q0, tol=1e-9):
            bad = ", ".join(f"{j} by {v:.3g}" for j, v in human.limit_violations(q0).items())
            raise InvalidInput(f"initial: posture violates joint limits ({bad})")
        object.__setattr__(self, "initial", q0)
        for i, goal in enumerate(self.goals):
            if not isinstance(goal, Goal):
                raise InvalidInput(f"goals.{i}: expected a Goal, got {type(goal).__name__}")
            human.frame_id(goal.frame)
            if goal.root is not None:
                human.chain(goal.frame, goal.root)
        for name in self.frozen_joints:
            human.joint_index(name)
        if self.method not in METHODS:
            raise InvalidInput(f"method: '{self.method}' is not one of {', '.join(METHODS)}")
        bound = [c.bind(human, q0) for c in self.costs]
        clearance = None
        if self.obstacles:
            from posture.obstacles import obstacle_terms

            object.__setattr__(self, "obstacles", tuple(self.obstacles))
            potential, constraint = obstacle_terms(self.obstacles, self.links)
            if potential is not None:
                bound.append(potential.bind(human, q0))
            if constraint is not None:
                clearance = constraint.bind(human)
        object.__setattr__(self, "_bound", tuple(bound))
        object.__setattr__(self, "_clearance", clearance)
        object.__setattr__(self, "_active", self._compute_active())
        object.__setattr__(self, "_linear", self._compute_linear())

    # Structure ---------------------------------------------------------------------------

    def _compute_active(self) -> np.ndarray:
        human = self.human
        if self.active_joints is not None:
            idx = {human.joint_index(n) for n in self.active_joints}
        elif self.goals:
            idx = set()
            for goal in self.goals:
                idx.update(human.chain(goal.frame, goal.root))
        else:
            idx = set(range(human.nq))
        idx -= {human.joint_index(n) for n in self.frozen_joints}
        # Joints with no range cannot move.
        idx = {i for i in idx if human.upper[i] > human.lower[i]}
        return np.array(sorted(idx), dtype=int)

    def _compute_linear(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        n = self.human.nq
        eq_rows, eq_b, in_rows, in_b = [], [], [], []
        for i, con in enumerate(self.constraints):
            row = np.zeros(n)
            for joint, coef in con.coefficients.items():
                row[self.human.joint_index(joint)] = float(coef)
            if not np.any(row):
                raise InvalidInput(f"constraints.{i}.coefficients: all coefficients are zero")
            (eq_rows if con.equality else in_rows).append(row)
            (eq_b if con.equality else in_b).append(float(con.value))
        return (
            np.array(eq_rows).reshape(-1, n),
            np.array(eq_b),
            np.array(in_rows).reshape(-1, n),
            np.array(in_b),
        )

    @property
    def active(self) -> np.ndarray:
        """Q indices of the joints the solver moves, ascending, (n_active,)."""
        return self._active  # type: ignore[attr-defined]

    @property
    def bound_costs(self) -> tuple[CostTerm, ...]:
        """The cost terms bound to the human."""
        return self._bound  # type: ignore[attr-defined]

    @property
    def linear(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Linear constraints over the full q: (A_eq, b_eq, A_ineq, b_ineq)."""
        return self._linear  # type: ignore[attr-defined]

    @property
    def clearance(self) -> Any:
        """The bound hard clearance constraint of the obstacles, or ``None``."""
        return self._clearance  # type: ignore[attr-defined]

    @property
    def hard_goals(self) -> tuple[Goal, ...]:
        """Goals that must hold within their tolerance."""
        return tuple(g for g in self.goals if g.hard)

    @property
    def soft_goals(self) -> tuple[Goal, ...]:
        """Goals whose weighted potential is minimised."""
        return tuple(g for g in self.goals if not g.hard)

    def replace(self, **changes: Any) -> Task:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def with_goal_target(self, index: int, target: npt.ArrayLike) -> Task:
        """A copy whose goal ``index`` has a new target point (for sweeps and viewers)."""
        goals = list(self.goals)
        goals[index] = goals[index].replace(target=np.asarray(target, dtype=float))
        # Only a target changes: the frames, chains, active joints, bound costs and
        # obstacles stay valid, so skip re-validating them (a study solves one task per
        # target; the full __post_init__ cost as much as the solve).
        twin = copy.copy(self)
        object.__setattr__(twin, "goals", tuple(goals))
        return twin

    # Evaluation --------------------------------------------------------------------------

    def kinematics(self, q: np.ndarray) -> Kinematics:
        """Kinematics of the task's human at ``q``."""
        return self.human.kinematics(q)

    def objective(self, q: np.ndarray) -> tuple[float, np.ndarray]:
        """Objective and its gradient over the full q: soft goals + weighted costs.

        Args:
            q: Posture, (nq,).

        Returns:
            Value and gradient (nq,) (Zhao and Badler eqs. 2 and 4).
        """
        return self.objective_at(self.kinematics(q))

    def objective_at(self, kin: Kinematics) -> tuple[float, np.ndarray]:
        """:meth:`objective` from kinematics already computed, (value, (nq,))."""
        value, grad = 0.0, np.zeros(self.human.nq)
        for goal in self.goals:
            if goal.hard or goal.weight == 0.0:
                continue
            r, jac = goal.residual(kin), goal.jacobian(kin)
            value += goal.weight * float(r @ r)
            grad += 2.0 * goal.weight * (jac.T @ r)
        for term in self.bound_costs:
            if term.weight == 0.0:
                continue
            v, g = term.value_and_gradient(kin)
            value += term.weight * v
            grad += term.weight * g
        return value, grad

    def hard_constraints(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hard constraints g(q) <= 0 (normalised, dimensionless) and their Jacobian.

        The hard goals' constraints, then the obstacles' clearance constraints.

        Returns:
            Values (c,) and Jacobian (c, nq).
        """
        kin = self.kinematics(q)
        values, rows = [], []
        for goal in self.hard_goals:
            g, jac = goal.constraints(kin)
            values.append(g)
            rows.append(jac)
        if self.clearance is not None:
            g, jac = self.clearance.constraints(kin)
            values.append(g)
            rows.append(jac)
        if not values:
            return np.zeros(0), np.zeros((0, self.human.nq))
        return np.concatenate(values), np.vstack(rows)

    def evaluate(self, q: npt.ArrayLike) -> Evaluation:
        """Cost terms, goal errors and reach status of a posture.

        Args:
            q: Posture, (nq,), a list, or a table by joint name.

        Returns:
            The :class:`Evaluation`.
        """
        qv = self.human.posture(q if not isinstance(q, np.ndarray) else q.copy())
        kin = self.kinematics(qv)
        terms: dict[str, float] = {}
        cost = 0.0
        for term in self.bound_costs:
            v = float(term.value(kin))
            key = term.kind if term.kind not in terms else f"{term.kind}_{len(terms)}"
            terms[key] = v
            cost += term.weight * v
        details, errors = [], []
        objective = cost
        for goal in self.goals:
            errs = goal.errors(kin)
            ok = goal.reached(kin)
            if not goal.hard:
                objective += goal.value(kin)
            errors.append(next(iter(errs.values())))
            details.append(
                {
                    "kind": goal.kind,
                    "frame": goal.frame,
                    "label": goal.label,
                    "hard": goal.hard,
                    "errors": errs,
                    "tolerances": goal.tolerances(),
                    "reached": ok,
                }
            )
        clearances: dict[str, float] = {}
        clear = True
        if self.clearance is not None:
            distances = self.clearance.distances(kin)
            for label, dist in zip(self.clearance.labels, distances, strict=True):
                name = label.split("[", 1)[0]
                clearances[name] = min(clearances.get(name, math.inf), float(dist))
            clear = self.clearance.satisfied(kin)
        return Evaluation(
            q=qv,
            clearances=clearances,
            clear=clear,
            objective=float(objective),
            cost=float(cost),
            terms=terms,
            goal_errors=tuple(float(e) for e in errors),
            goal_details=tuple(details),
            reached=all(d["reached"] for d in details),
            limits_held=self.human.within_limits(qv, tol=1e-9),
        )

    # Files -------------------------------------------------------------------------------

    @classmethod
    def from_toml(cls, path: str | Path) -> Task:
        """Read a task file (see ``docs/task-files.md``).

        Args:
            path: A TOML file, or the name of a catalogue task (``"reach_right_hand"``).

        Raises:
            TaskFileError: With the file and the field path of the first problem.
        """
        file = resolve_task_path(path)
        return cls.from_dict(read_toml_file(file), source=str(file), name=file.stem)

    @classmethod
    def from_dict(
        cls, mapping: Mapping[str, Any], source: str | None = None, name: str = ""
    ) -> Task:
        """Build a task from a mapping with the task-file schema.

        Raises:
            TaskFileError: With the field path of the first problem.
        """
        try:
            spec = TaskSpec.model_validate(dict(mapping))
        except pydantic.ValidationError as exc:
            err = exc.errors()[0]
            where = ".".join(str(p) for p in err["loc"])
            raise TaskFileError(_pydantic_message(err), field=where, source=source) from None
        return _build(spec, source, name)


def read_toml_file(file: Path) -> dict[str, Any]:
    """Parse a task or study file.

    Raises:
        TaskFileError: Malformed TOML or an unreadable file, naming the file.
    """
    try:
        with open(file, "rb") as stream:
            return tomllib.load(stream)
    except tomllib.TOMLDecodeError as exc:
        raise TaskFileError(f"malformed TOML: {exc}", source=str(file)) from None
    except OSError as exc:
        raise TaskFileError(f"cannot read: {exc.strerror}", source=str(file)) from None


def resolve_task_path(path: str | Path) -> Path:
    """A task file path, or the catalogue file of a task name.

    Raises:
        TaskFileError: If neither exists, listing the catalogue.
    """
    file = Path(path)
    if file.is_file():
        return file
    stem = file.name[:-5] if file.name.endswith(".toml") else file.name
    candidate = data_dir("tasks") / f"{stem}.toml"
    if candidate.is_file() and file.parent in (Path("."), Path("tasks")):
        return candidate
    names = ", ".join(sorted(p.stem for p in data_dir("tasks").glob("*.toml")))
    raise TaskFileError(
        f"task file '{path}' does not exist and is not a catalogue task (catalogue: {names})"
    )


# Schema ----------------------------------------------------------------------------------

Number = float


class _Strict(pydantic.BaseModel):
    model_config = pydantic.ConfigDict(extra="forbid", arbitrary_types_allowed=False)


class HumanSpec(_Strict):
    """``[human]`` table."""

    name: str = "full_body"
    stature: float | None = pydantic.Field(default=None, gt=0.0, allow_inf_nan=False)
    mass: float | None = pydantic.Field(default=None, gt=0.0, allow_inf_nan=False)
    sex: Literal["male", "female"] | None = None
    percentile: float | None = pydantic.Field(default=None, gt=0.0, lt=100.0)
    preset: str | None = None


class GoalEntry(pydantic.BaseModel):
    """One ``[[goals]]`` entry; its kind is looked up in the registry."""

    model_config = pydantic.ConfigDict(extra="allow")
    kind: str
    frame: str
    weight: float = pydantic.Field(default=1.0, ge=0.0, allow_inf_nan=False)
    hard: bool = False
    tolerance: float | None = pydantic.Field(default=None, gt=0.0, allow_inf_nan=False)
    root: str | None = None
    name: str | None = None


class CostEntry(pydantic.BaseModel):
    """One ``[[costs]]`` entry; its kind is looked up in the registry."""

    model_config = pydantic.ConfigDict(extra="allow")
    kind: str
    weight: float = pydantic.Field(default=1.0, ge=0.0, allow_inf_nan=False)


class ConstraintEntry(_Strict):
    """One ``[[constraints]]`` entry: a^T q = b (``equal``) or a^T q <= b (``less_equal``)."""

    kind: Literal["equal", "less_equal"] = "equal"
    coefficients: dict[str, float]
    value: float = pydantic.Field(default=0.0, allow_inf_nan=False)


class JointsSpec(_Strict):
    """``[joints]`` table: which joints move."""

    active: list[str] | None = None
    frozen: list[str] = []


class SolverSpec(_Strict):
    """``[solver]`` table."""

    method: Literal["projection", "ipopt", "slsqp", "lbfgsb"] = "projection"
    strategy: str | None = None
    max_iterations: int = pydantic.Field(default=500, gt=0)
    starts: int = pydantic.Field(default=4, ge=1)
    seed: int = 0


class TaskSpec(_Strict):
    """A task file."""

    name: str | None = None
    description: str = ""
    human: str | HumanSpec = "full_body"
    initial: str | list[float] | dict[str, float] = "neutral"
    goals: list[GoalEntry] = []
    costs: list[CostEntry] = []
    constraints: list[ConstraintEntry] = []
    obstacles: list[dict[str, Any]] = []
    links: list[dict[str, Any]] = []
    motion: dict[str, Any] | None = None
    joints: JointsSpec = JointsSpec()
    solver: SolverSpec = SolverSpec()

    @pydantic.field_validator("initial")
    @classmethod
    def _finite_initial(cls, value: Any) -> Any:
        values = value.values() if isinstance(value, dict) else value
        if not isinstance(value, str) and not all(math.isfinite(v) for v in values):
            raise ValueError("initial posture values must be finite")
        return value


def _pydantic_message(err: Mapping[str, Any]) -> str:
    msg = str(err.get("msg", "invalid value"))
    if err.get("type") == "extra_forbidden":
        return "unknown field"
    value = err.get("input")
    if isinstance(value, (int, float, str, bool)) and err.get("type") != "missing":
        return f"{msg} (got {value!r})"
    return msg


def _build(spec: TaskSpec, source: str | None, name: str) -> Task:
    try:
        human = _build_human(spec.human, source)
    except PostureError as exc:
        raise TaskFileError(str(exc), field="human", source=source) from None
    goals = []
    for i, entry in enumerate(spec.goals):
        goals.append(_build_goal(entry, f"goals.{i}", source))
    costs = []
    for i, entry in enumerate(spec.costs):
        costs.append(_build_cost(entry, f"costs.{i}", source))
    constraints = tuple(
        LinearConstraint(dict(c.coefficients), c.value, c.kind == "equal") for c in spec.constraints
    )
    obstacles: tuple[Any, ...] = ()
    links: tuple[Any, ...] | None = None
    if spec.obstacles or spec.links:
        from posture.obstacles import default_links, link_from_spec, obstacles_from_specs

        obstacles = tuple(obstacles_from_specs(spec.obstacles, "obstacles", source))
        if spec.links:
            custom = tuple(
                link_from_spec(entry, f"links.{i}", source) for i, entry in enumerate(spec.links)
            )
            base = _guard(lambda: tuple(default_links(human)), "links", source)
            links = base + custom
    strategy = spec.solver.strategy
    if strategy is not None:
        valid = STRATEGIES.get(spec.solver.method, ())
        if strategy not in valid:
            raise TaskFileError(
                f"'{strategy}' is not a strategy of method '{spec.solver.method}'; valid: "
                + (", ".join(valid) or "none"),
                field="solver.strategy",
                source=source,
            )
    options = {
        **({"strategy": strategy} if strategy is not None else {}),
        "max_iterations": spec.solver.max_iterations,
        "starts": spec.solver.starts,
        "seed": spec.solver.seed,
    }
    kwargs: dict[str, Any] = {
        "human": human,
        "costs": tuple(costs),
        "constraints": constraints,
        "obstacles": obstacles,
        "links": links,
        "active_joints": None if spec.joints.active is None else tuple(spec.joints.active),
        "frozen_joints": tuple(spec.joints.frozen),
        "method": spec.solver.method,
        "options": options,
        "name": spec.name or name,
        "description": spec.description,
    }
    # Validate against the human field by field, so that errors carry the field path.
    _guard(lambda: human.posture(spec.initial, "initial"), "initial", source)
    for i, goal in enumerate(goals):
        _guard(lambda g=goal: human.frame_id(g.frame), f"goals.{i}.frame", source)
        if goal.root is not None:
            _guard(lambda g=goal: human.chain(g.frame, g.root), f"goals.{i}.root", source)
    for i, cost in enumerate(costs):
        _guard(lambda c=cost: c.bind(human, human.neutral), f"costs.{i}", source)
    for i, con in enumerate(constraints):
        for joint in con.coefficients:
            _guard(
                lambda j=joint: human.joint_index(j),
                f"constraints.{i}.coefficients",
                source,
            )
    for key in ("active", "frozen"):
        for joint in getattr(spec.joints, key) or []:
            _guard(lambda j=joint: human.joint_index(j), f"joints.{key}", source)
    where = "obstacles" if obstacles else ""
    return _guard(lambda: Task(goals=tuple(goals), initial=spec.initial, **kwargs), where, source)


def _guard(fn: Any, where: str, source: str | None) -> Any:
    try:
        return fn()
    except TaskFileError:
        raise
    except PostureError as exc:
        raise TaskFileError(str(exc), field=where, source=source) from None


def _build_human(spec: str | HumanSpec, source: str | None) -> Human:
    if isinstance(spec, str):
        return load_human(_relative(spec, source))
    return load_human(
        _relative(spec.name, source),
        stature=spec.stature,
        mass=spec.mass,
        sex=spec.sex,
        percentile=spec.percentile,
        preset=spec.preset,
    )


def _relative(name: str, source: str | None) -> str:
    if source and name.endswith((".urdf", ".toml")):
        candidate = Path(source).parent / name
        if candidate.exists():
            return str(candidate)
    return name


def _kind(lookup: Any, kind: str, where: str, source: str | None) -> type:
    try:
        return lookup(kind, "kind")
    except InvalidInput as exc:
        message = str(exc).removeprefix("kind: ")
        raise TaskFileError(message, field=f"{where}.kind", source=source) from None


def _build_goal(entry: GoalEntry, where: str, source: str | None) -> Goal:
    cls = _kind(goal_class, entry.kind, where, source)
    kwargs = entry.model_dump(exclude_none=True, exclude={"kind"})
    valid = {f.name for f in dataclasses.fields(cls) if f.init}
    for key in kwargs:
        if key not in valid:
            raise TaskFileError(
                f"unknown field for a {entry.kind} goal; valid fields: " + ", ".join(sorted(valid)),
                field=f"{where}.{key}",
                source=source,
            )
    missing = [
        f.name
        for f in dataclasses.fields(cls)
        if f.init
        and f.default is dataclasses.MISSING
        and f.default_factory is dataclasses.MISSING
        and f.name not in kwargs
    ]
    if missing:
        raise TaskFileError(
            f"a {entry.kind} goal needs: {', '.join(missing)}",
            field=f"{where}.{missing[0]}",
            source=source,
        )
    try:
        return cls(**kwargs)
    except InvalidInput as exc:
        text = str(exc)
        key = text.split(":", 1)[0]
        at = f"{where}.{key}" if key in valid else where
        message = text.split(":", 1)[1].strip() if key in valid else text
        raise TaskFileError(message, field=at, source=source) from None


def _build_cost(entry: CostEntry, where: str, source: str | None) -> CostTerm:
    cls = _kind(cost_class, entry.kind, where, source)
    kwargs = entry.model_dump(exclude={"kind"})
    valid = {f.name for f in dataclasses.fields(cls) if f.init}
    for key in kwargs:
        if key not in valid:
            raise TaskFileError(
                f"unknown option for a {entry.kind} cost; valid options: "
                + ", ".join(sorted(valid)),
                field=f"{where}.{key}",
                source=source,
            )
    try:
        return cls(**kwargs)
    except (InvalidInput, TypeError) as exc:
        raise TaskFileError(str(exc), field=where, source=source) from None


def catalogue_tasks() -> dict[str, Path]:
    """The task files shipped in ``tasks/``, by name."""
    return {p.stem: p for p in sorted(data_dir("tasks").glob("*.toml"))}


def as_posture(human: Human, values: Sequence[float] | str | Mapping[str, float]) -> np.ndarray:
    """Validate a posture for ``human`` (see :meth:`Human.posture`)."""
    return human.posture(values)
