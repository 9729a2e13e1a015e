"""Study files: a base task, the goal target swept over a grid, a population and methods.

A study file is TOML (``docs/studies.md`` lists every field)::

    name = "right-hand-envelope"
    task = "../reach_right_hand.toml"   # relative to this file, or an inline [task] table
    sweep = 0                           # index of the goal whose target is swept
    methods = ["slsqp"]                 # default: the task's method

    [grid]
    kind = "box"                        # box | sphere | cylinder | shell | points
    start = [0.0, -0.8, -0.4]           # [m], world frame
    stop = [0.8, 0.2, 0.8]
    step = 0.05                         # or [dx, dy, dz]

    [population]                        # optional
    humans = ["female_p5", "male_p50", {stature = 1.80, mass = 80.0, sex = "male"}]

It is validated like a task file: every error is a :class:`~posture.exceptions.TaskFileError`
naming the file and the field path (``grid.step``, ``population.humans.1.stature``,
``task.goals.0.target``). :meth:`Study.from_toml` resolves the base task, reads a CSV of
points, builds the grid and every human once, and computes the spec hash that the results
store uses to refuse resuming a changed study.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import pydantic

from posture.exceptions import InvalidInput, PostureError, TaskFileError
from posture.humans import Human, load_human
from posture.study.grid import GRID_KINDS, Grid, make_grid
from posture.task import Task, resolve_task_path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: When the runner also solves from the task's initial posture (a cold start).
COLD_START_POLICIES = ("auto", "failure", "always")

#: Goal kinds whose ``target`` is a point that a study can sweep.
SWEEPABLE_KINDS = ("position", "pose", "direction")

FiniteFloat = pydantic.confloat(allow_inf_nan=False)
PositiveFloat = pydantic.confloat(gt=0.0, allow_inf_nan=False)
Vec3 = pydantic.conlist(FiniteFloat, min_length=3, max_length=3)


class _Strict(pydantic.BaseModel):
    model_config = pydantic.ConfigDict(extra="forbid")


def _step_value(value: Any) -> Any:
    """A step is a number or three numbers, each > 0 [m]."""
    values = value if isinstance(value, (list, tuple)) else [value]
    if len(values) not in (1, 3):
        raise ValueError(f"expected a number or 3 numbers, got {len(values)} values")
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"expected numbers, got {v!r}")
        if not (math.isfinite(v) and v > 0.0):
            raise ValueError("every step must be a finite number > 0")
        out.append(float(v))
    return out[0] if len(out) == 1 else out


#: A lattice spacing: a number or [dx, dy, dz], each > 0 [m].
StepValue = Annotated[Any, pydantic.AfterValidator(_step_value)]


class BoxSpec(_Strict):
    """``kind = "box"``: a lattice from ``start`` to ``stop``."""

    kind: Literal["box"]
    start: Vec3
    stop: Vec3
    step: StepValue


class SphereSpec(_Strict):
    """``kind = "sphere"``: lattice points within ``radius`` of ``center``."""

    kind: Literal["sphere"]
    center: Vec3
    radius: PositiveFloat
    step: StepValue


class CylinderSpec(_Strict):
    """``kind = "cylinder"``: lattice points within a cylinder around a world axis."""

    kind: Literal["cylinder"]
    center: Vec3
    radius: PositiveFloat
    height: PositiveFloat
    axis: Literal["x", "y", "z"] = "z"
    step: StepValue


class ShellSpec(_Strict):
    """``kind = "shell"``: cell centres of a spherical shell (sector)."""

    kind: Literal["shell"]
    center: Vec3
    inner: pydantic.confloat(ge=0.0, allow_inf_nan=False) = 0.0
    outer: PositiveFloat
    radial_step: PositiveFloat
    angle_step: PositiveFloat
    azimuth: pydantic.conlist(FiniteFloat, min_length=2, max_length=2) = [-math.pi, math.pi]
    elevation: pydantic.conlist(FiniteFloat, min_length=2, max_length=2) = [
        -0.5 * math.pi,
        0.5 * math.pi,
    ]


class PointsSpec(_Strict):
    """``kind = "points"``: a CSV file (``file``) or an inline list (``points``)."""

    kind: Literal["points"]
    file: str | None = None
    points: list[Vec3] | None = None
    cell_volume: PositiveFloat | None = None


GRID_SPECS: dict[str, type[_Strict]] = {
    "box": BoxSpec,
    "sphere": SphereSpec,
    "cylinder": CylinderSpec,
    "shell": ShellSpec,
    "points": PointsSpec,
}


class HumanEntry(_Strict):
    """One table of ``population.humans``: a body to scale the model to."""

    name: str | None = None
    model: str | None = None
    preset: str | None = None
    stature: PositiveFloat | None = None
    mass: PositiveFloat | None = None
    sex: Literal["male", "female"] | None = None
    percentile: pydantic.confloat(gt=0.0, lt=100.0) | None = None


class PopulationSpec(_Strict):
    """``[population]`` table."""

    humans: list[Any] = pydantic.Field(min_length=1)


class SolverSettings(_Strict):
    """``[solver]`` table: how each target is solved."""

    warm_start: bool = True
    cold_start: Literal["auto", "failure", "always"] = "auto"
    cost_jump: pydantic.confloat(ge=0.0, allow_inf_nan=False) = 0.5
    chunk: pydantic.conint(ge=1, le=100_000) = 32
    retries: pydantic.conint(ge=0, le=100) = 3
    options: dict[str, Any] = {}
    warm_options: dict[str, Any] = {}
    cold_options: dict[str, Any] = {}


class ReportSettings(_Strict):
    """``[report]`` table: defaults of ``posture report``."""

    heights: list[FiniteFloat] | None = None
    threshold: pydantic.confloat(ge=0.0, allow_inf_nan=False) | None = None
    term: str | None = None
    hardest: pydantic.conint(ge=1, le=10_000) = 10


class StudyFile(_Strict):
    """A study file, before its task, grid and humans are resolved."""

    name: str | None = None
    description: str = ""
    task: str | dict[str, Any]
    sweep: pydantic.conint(ge=0) = 0
    grid: dict[str, Any]
    population: PopulationSpec | None = None
    methods: list[str] | None = pydantic.Field(default=None, min_length=1)
    solver: SolverSettings = SolverSettings()
    report: ReportSettings = ReportSettings()

    @pydantic.field_validator("task", mode="before")
    @classmethod
    def _task_kind(cls, value: Any) -> Any:
        if not isinstance(value, (str, dict)):
            raise ValueError("expected a task file name or an inline [task] table")
        return value


@dataclass(frozen=True)
class HumanChoice:
    """One human of a study's population.

    Attributes:
        label: Name in the results store (``human`` column).
        model: Model to load and scale (``full_body``, a path, ...).
        preset: Population preset, or ``None``.
        stature: Body height [m], or ``None``.
        mass: Body mass [kg], or ``None``.
        sex: ``"male"`` / ``"female"``, or ``None``.
        percentile: Stature percentile of ``sex``, or ``None``.
    """

    label: str
    model: str
    preset: str | None = None
    stature: float | None = None
    mass: float | None = None
    sex: str | None = None
    percentile: float | None = None

    def load(self) -> Human:
        """Build the human (scaled when any body field is given)."""
        return load_human(
            self.model,
            stature=self.stature,
            mass=self.mass,
            sex=self.sex,
            percentile=self.percentile,
            preset=self.preset,
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping (the fields)."""
        return {
            "label": self.label,
            "model": self.model,
            "preset": self.preset,
            "stature": self.stature,
            "mass": self.mass,
            "sex": self.sex,
            "percentile": self.percentile,
        }


@dataclass(frozen=True, eq=False)
class Study:
    """A resolved study: everything a run needs, validated.

    Attributes:
        name: Study name (default: the file stem).
        description: One line.
        source: The study file, or ``None`` for a mapping.
        task: The base task (its own human).
        task_mapping: The base task as a task-file mapping (what workers rebuild it from).
        task_source: The task file (relative paths in it resolve from there), or ``None``.
        sweep: Index of the goal whose target is swept.
        grid: The targets.
        grid_spec: The ``[grid]`` table with a CSV read into ``points``.
        humans: The population (one entry, the task's human, without ``[population]``).
        tasks: The base task with each human, by label.
        methods: Solver methods, in order.
        solver: Per-target solve settings.
        report: Report defaults.
        hash: SHA-256 of everything that determines the rows (hex).
    """

    name: str
    description: str
    source: str | None
    task: Task
    task_mapping: Mapping[str, Any]
    task_source: str | None
    sweep: int
    grid: Grid
    grid_spec: Mapping[str, Any]
    humans: tuple[HumanChoice, ...]
    tasks: Mapping[str, Task]
    methods: tuple[str, ...]
    solver: SolverSettings
    report: ReportSettings
    hash: str = field(default="")

    def __repr__(self) -> str:
        return (
            f"Study(name={self.name!r}, targets={self.grid.count}, humans="
            f"{[h.label for h in self.humans]}, methods={list(self.methods)}, "
            f"hash={self.hash[:12]!r})"
        )

    @property
    def total(self) -> int:
        """Rows of a complete study: humans x methods x targets."""
        return len(self.humans) * len(self.methods) * self.grid.count

    @property
    def term_names(self) -> tuple[str, ...]:
        """Cost-term names of a result (``Result.terms`` keys), in order.

        For models whose segments the ergonomics module maps, the RULA, REBA and OWAS
        grand scores of each predicted posture follow as columns (``rula``, ``reba``,
        ``owas_category``), so that a report can map them over the reach envelope.
        """
        from posture.ergonomics import SCORE_COLUMNS, has_body_mapping

        terms = tuple(self.task.evaluate(self.task.initial).terms)
        if has_body_mapping(self.task.human):
            terms += SCORE_COLUMNS
        return terms

    def solve_options(self, cold: bool = False) -> dict[str, Any]:
        """Options the study passes to :func:`posture.solve` (over the task's own).

        Args:
            cold: For a cold start (``solver.options`` updated by ``solver.cold_options``),
                else for a warm one (updated by ``solver.warm_options``).
        """
        return solver_options(self.solver, cold)

    def record(self) -> dict[str, Any]:
        """The resolved spec as a JSON-ready mapping (stored in the results database)."""
        return {
            "name": self.name,
            "description": self.description,
            "source": self.source,
            "task": _jsonable(self.task_mapping),
            "task_source": self.task_source,
            "sweep": self.sweep,
            "grid": _jsonable(self.grid_spec),
            "population": [h.to_dict() for h in self.humans],
            "methods": list(self.methods),
            "solver": self.solver.model_dump(),
            "report": self.report.model_dump(),
            "targets": self.grid.count,
        }

    def payload(self) -> dict[str, Any]:
        """What a worker needs to rebuild the tasks (plain data, small, picklable)."""
        return {
            "hash": self.hash,
            "task": _jsonable(self.task_mapping),
            "task_source": self.task_source,
            "task_name": self.task.name,
            "sweep": self.sweep,
            "humans": [h.to_dict() for h in self.humans],
            "solver": self.solver.model_dump(),
        }

    @classmethod
    def from_toml(cls, path: str | Path) -> Study:
        """Read and resolve a study file.

        Raises:
            TaskFileError: With the file and the field path of the first problem.
        """
        file = Path(path)
        if not file.is_file():
            raise TaskFileError(f"study file '{path}' does not exist")
        from posture.task import read_toml_file

        return cls.from_dict(read_toml_file(file), source=str(file), name=file.stem)

    @classmethod
    def from_dict(
        cls, mapping: Mapping[str, Any], source: str | None = None, name: str = ""
    ) -> Study:
        """Resolve a study from a mapping with the study-file schema.

        Args:
            mapping: The study-file fields.
            source: The file it came from (relative paths resolve from its folder).
            name: Default name.

        Raises:
            TaskFileError: With the field path of the first problem.
        """
        spec = _validate(StudyFile, dict(mapping), "", source)
        return _resolve(spec, source, name)


def solver_options(settings: SolverSettings, cold: bool) -> dict[str, Any]:
    """``options`` updated by ``cold_options`` (cold starts) or ``warm_options`` (warm)."""
    options = dict(settings.options)
    options.update(settings.cold_options if cold else settings.warm_options)
    return options


def load_study(path: str | Path) -> Study:
    """Read a study file (see :meth:`Study.from_toml`)."""
    return Study.from_toml(path)


# Validation ------------------------------------------------------------------------------

# Parts of a pydantic error location that name a union member, not a field.
_TYPE_TAGS = {"str", "int", "float", "bool", "list", "dict", "none"}


def _clean_loc(loc: Sequence[Any]) -> list[str]:
    parts = []
    for item in loc:
        text = str(item)
        if isinstance(item, str) and (
            text in _TYPE_TAGS
            or "[" in text
            or text[:1].isupper()
            or text.startswith(("function-", "constrained-"))
        ):
            continue
        parts.append(text)
    return parts


def _message(err: Mapping[str, Any]) -> str:
    msg = str(err.get("msg", "invalid value"))
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, ") :]
    if err.get("type") == "extra_forbidden":
        return "unknown field"
    value = err.get("input")
    if isinstance(value, (int, float, str, bool)) and err.get("type") != "missing":
        return f"{msg} (got {value!r})"
    return msg


def _validate(model: type[pydantic.BaseModel], data: Any, prefix: str, source: str | None) -> Any:
    try:
        return model.model_validate(data)
    except pydantic.ValidationError as exc:
        errors = exc.errors()
        # With unions pydantic reports one error per member; the deepest is the telling one.
        err = max(errors, key=lambda e: len(_clean_loc(e["loc"])))
        loc = [prefix] if prefix else []
        loc += _clean_loc(err["loc"])
        raise TaskFileError(_message(err), field=".".join(loc), source=source) from None


def _guard(fn: Any, where: str, source: str | None) -> Any:
    try:
        return fn()
    except TaskFileError:
        raise
    except PostureError as exc:
        raise TaskFileError(str(exc), field=where, source=source) from None


def _resolve(spec: StudyFile, source: str | None, name: str) -> Study:
    base_dir = Path(source).parent if source else Path(".")
    task, mapping, task_source = _resolve_task(spec.task, base_dir, source)
    sweep = _check_sweep(task, spec.sweep, source)
    grid_spec, grid = _resolve_grid(spec.grid, base_dir, source)
    if grid.count == 0:
        raise TaskFileError("the grid has no targets", field="grid", source=source)
    humans = _resolve_humans(spec.population, mapping, task_source, source)
    tasks = _build_tasks(task, humans, source)
    methods = _resolve_methods(spec.methods, task, source)
    _check_options(task, methods, spec.solver, source)
    study = Study(
        name=spec.name or name or task.name or "study",
        description=spec.description,
        source=source,
        task=task,
        task_mapping=mapping,
        task_source=task_source,
        sweep=sweep,
        grid=grid,
        grid_spec=grid_spec,
        humans=humans,
        tasks=tasks,
        methods=methods,
        solver=spec.solver,
        report=spec.report,
    )
    object.__setattr__(study, "hash", spec_hash(study))
    return study


def _resolve_task(
    value: str | dict[str, Any], base_dir: Path, source: str | None
) -> tuple[Task, dict[str, Any], str | None]:
    if isinstance(value, dict):
        # Inline: relative paths inside it resolve from the study file.
        try:
            task = Task.from_dict(value, source=source, name="task")
        except TaskFileError as exc:
            message = _strip_prefix(str(exc), exc.source, exc.field)
            field_path = f"task.{exc.field}" if exc.field else "task"
            raise TaskFileError(message, field=field_path, source=source) from None
        return task, dict(value), source
    candidate = base_dir / value
    try:
        file = candidate if candidate.is_file() else resolve_task_path(value)
    except TaskFileError as exc:
        raise TaskFileError(
            f"'{value}' is neither a file relative to the study nor a catalogue task "
            f"({_strip_prefix(str(exc), exc.source, exc.field)})",
            field="task",
            source=source,
        ) from None
    try:
        with open(file, "rb") as stream:
            raw = tomllib.load(stream)
    except (tomllib.TOMLDecodeError, OSError) as exc:
        raise TaskFileError(
            f"cannot read task file {file}: {exc}", field="task", source=source
        ) from None
    task = Task.from_dict(raw, source=str(file), name=file.stem)
    return task, raw, str(file)


def _strip_prefix(text: str, source: str | None, field_path: str) -> str:
    if source and text.startswith(f"{source}: "):
        text = text[len(source) + 2 :]
    if field_path and text.startswith(f"{field_path}: "):
        text = text[len(field_path) + 2 :]
    return text


def _check_sweep(task: Task, sweep: int, source: str | None) -> int:
    if not task.goals:
        raise TaskFileError("the base task has no goals to sweep", field="sweep", source=source)
    if sweep >= len(task.goals):
        raise TaskFileError(
            f"goal {sweep} does not exist; the base task has {len(task.goals)} goal(s), "
            f"valid: 0 to {len(task.goals) - 1}",
            field="sweep",
            source=source,
        )
    goal = task.goals[sweep]
    if goal.kind not in SWEEPABLE_KINDS:
        raise TaskFileError(
            f"goal {sweep} is a {goal.kind} goal; only goals with a target point can be "
            f"swept ({', '.join(SWEEPABLE_KINDS)})",
            field="sweep",
            source=source,
        )
    return sweep


def _resolve_grid(
    raw: Mapping[str, Any], base_dir: Path, source: str | None
) -> tuple[dict[str, Any], Grid]:
    kind = raw.get("kind")
    if kind is None:
        raise TaskFileError(
            f"missing; one of {', '.join(GRID_KINDS)}", field="grid.kind", source=source
        )
    if kind not in GRID_SPECS:
        raise TaskFileError(
            f"'{kind}' is not one of {', '.join(GRID_KINDS)}", field="grid.kind", source=source
        )
    spec = _validate(GRID_SPECS[kind], dict(raw), "grid", source)
    out = spec.model_dump(exclude_none=True)
    if kind == "points":
        if (spec.file is None) == (spec.points is None):
            raise TaskFileError(
                "give either 'file' (a CSV of x, y, z) or 'points' (a list), not both",
                field="grid.file" if spec.file is not None else "grid.points",
                source=source,
            )
        if spec.file is not None:
            out["points"] = read_points_csv(base_dir / spec.file, source)
            out.pop("file")
        if not out["points"]:
            raise TaskFileError("the grid has no points", field="grid.points", source=source)
    for key in ("start", "stop", "center", "step", "points", "azimuth", "elevation"):
        if key in out and isinstance(out[key], tuple):
            out[key] = list(out[key])
    try:
        grid = make_grid(out)
    except InvalidInput as exc:
        key, _, rest = str(exc).partition(": ")
        at = f"grid.{key}" if key.isidentifier() else "grid"
        raise TaskFileError(rest if at != "grid" else str(exc), field=at, source=source) from None
    return out, grid


def read_points_csv(path: Path, source: str | None = None) -> list[list[float]]:
    """Read target points from a CSV file.

    The file has one point a line, ``x, y, z`` in metres in the world frame. A header line
    is optional; with one, the columns named ``x``, ``y`` and ``z`` are used (other columns
    are ignored), without one the first three columns. Blank lines and lines starting with
    ``#`` are skipped.

    Raises:
        TaskFileError: Naming the file and line (field ``grid.file``).
    """
    try:
        text = path.read_text()
    except OSError as exc:
        raise TaskFileError(
            f"cannot read points file {path}: {exc.strerror}", field="grid.file", source=source
        ) from None
    rows = [
        (n, row)
        for n, row in enumerate(csv.reader(text.splitlines()), start=1)
        if row and any(c.strip() for c in row) and not row[0].lstrip().startswith("#")
    ]
    columns = [0, 1, 2]
    if rows and not _numeric(rows[0][1][0]):
        header = [c.strip().lower() for c in rows[0][1]]
        missing = [c for c in "xyz" if c not in header]
        if missing:
            raise TaskFileError(
                f"{path}: the header has no column {', '.join(missing)} (columns: "
                f"{', '.join(header)})",
                field="grid.file",
                source=source,
            )
        columns = [header.index(c) for c in "xyz"]
        rows = rows[1:]
    points = []
    for n, row in rows:
        try:
            point = [float(row[c]) for c in columns]
        except (IndexError, ValueError):
            raise TaskFileError(
                f"{path}:{n}: expected numbers x, y, z, got {','.join(row)!r}",
                field="grid.file",
                source=source,
            ) from None
        if not all(math.isfinite(v) for v in point):
            raise TaskFileError(
                f"{path}:{n}: the point is not finite", field="grid.file", source=source
            )
        points.append(point)
    if not points:
        raise TaskFileError(f"{path}: no points", field="grid.file", source=source)
    return points


def _numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _base_model(mapping: Mapping[str, Any], task_source: str | None) -> tuple[str, str]:
    """The base task's model name (to scale) and a label for its human."""
    from posture.humans.anthropometry import preset_names

    human = mapping.get("human", "full_body")
    if isinstance(human, str):
        if human in preset_names():
            return "full_body", human
        model = _relative(human, task_source)
        return model, Path(human).stem if human.endswith((".urdf", ".toml")) else human
    name = str(human.get("name", "full_body"))
    label = human.get("preset") or Path(name).stem
    if human.get("percentile") is not None and human.get("sex"):
        label = f"{human['sex']}_p{human['percentile']:g}"
    return _relative(name, task_source), str(label)


def _relative(name: str, task_source: str | None) -> str:
    if task_source and name.endswith((".urdf", ".toml")):
        candidate = Path(task_source).parent / name
        if candidate.exists():
            return str(candidate.resolve())
    return name


def _resolve_humans(
    population: PopulationSpec | None,
    mapping: Mapping[str, Any],
    task_source: str | None,
    source: str | None,
) -> tuple[HumanChoice, ...]:
    from posture.humans.anthropometry import preset_names

    model, label = _base_model(mapping, task_source)
    if population is None:
        # The task's own human: mark it with model = "" so that workers use the task as is.
        return (HumanChoice(label=label, model=""),)
    presets = preset_names()
    humans = []
    for i, entry in enumerate(population.humans):
        where = f"population.humans.{i}"
        if isinstance(entry, str):
            if entry not in presets:
                raise TaskFileError(
                    f"'{entry}' is not a population preset; valid: {', '.join(presets)} "
                    "(or a table {stature, mass, sex})",
                    field=where,
                    source=source,
                )
            humans.append(HumanChoice(label=entry, model="full_body", preset=entry))
            continue
        if not isinstance(entry, dict):
            raise TaskFileError(
                f"expected a preset name or a table {{stature, mass, sex}}, got {entry!r}",
                field=where,
                source=source,
            )
        spec = _validate(HumanEntry, entry, where, source)
        if spec.preset is not None and spec.preset not in presets:
            raise TaskFileError(
                f"'{spec.preset}' is not a population preset; valid: {', '.join(presets)}",
                field=f"{where}.preset",
                source=source,
            )
        if spec.preset is None and all(
            v is None for v in (spec.stature, spec.mass, spec.sex, spec.percentile)
        ):
            raise TaskFileError(
                "give a preset or at least one of stature, mass, sex, percentile",
                field=where,
                source=source,
            )
        humans.append(
            HumanChoice(
                label=spec.name or _body_label(spec),
                model=_relative(spec.model, source) if spec.model else model,
                preset=spec.preset,
                stature=spec.stature,
                mass=spec.mass,
                sex=spec.sex,
                percentile=spec.percentile,
            )
        )
    labels = [h.label for h in humans]
    for i, lab in enumerate(labels):
        if labels.index(lab) != i:
            raise TaskFileError(
                f"two humans are labelled '{lab}'; give one a 'name'",
                field=f"population.humans.{i}",
                source=source,
            )
    return tuple(humans)


def _body_label(spec: HumanEntry) -> str:
    if spec.preset:
        return spec.preset
    parts = [spec.sex or "body"]
    if spec.percentile is not None:
        parts.append(f"p{spec.percentile:g}")
    if spec.stature is not None:
        parts.append(f"{spec.stature:.2f}m")
    if spec.mass is not None:
        parts.append(f"{spec.mass:.0f}kg")
    return "_".join(parts)


def _build_tasks(
    task: Task, humans: tuple[HumanChoice, ...], source: str | None
) -> dict[str, Task]:
    tasks = {}
    for i, choice in enumerate(humans):
        if not choice.model:
            tasks[choice.label] = task
            continue
        where = f"population.humans.{i}"
        human = _guard(choice.load, where, source)
        if human.joint_names != task.human.joint_names:
            raise TaskFileError(
                f"human '{choice.label}' ({human.name}) does not have the joints of the base "
                f"task's human ({task.human.name}); a population scales the task's model",
                field=where,
                source=source,
            )
        tasks[choice.label] = _guard(lambda h=human: task.replace(human=h), where, source)
    return tasks


def task_for(task: Task, human: Human) -> Task:
    """The base task with another human (same joints), costs bound to it."""
    return task.replace(human=human)


def _resolve_methods(methods: list[str] | None, task: Task, source: str | None) -> tuple[str, ...]:
    from posture.task import METHODS

    if methods is None:
        return (task.method,)
    for i, m in enumerate(methods):
        if m not in METHODS:
            raise TaskFileError(
                f"'{m}' is not a solver method; valid: {', '.join(METHODS)}",
                field=f"methods.{i}",
                source=source,
            )
        if methods.index(m) != i:
            raise TaskFileError(f"'{m}' is listed twice", field=f"methods.{i}", source=source)
    return tuple(methods)


def _check_options(
    task: Task, methods: tuple[str, ...], settings: SolverSettings, source: str | None
) -> None:
    """Let :func:`posture.solve` judge each method and the options: one iteration each."""
    import posture

    tables: list[tuple[str, dict[str, Any]]] = [("", {})]
    tables.append(("solver.options", dict(settings.options)))
    if settings.warm_options:
        tables.append(("solver.warm_options", solver_options(settings, cold=False)))
    if settings.cold_options:
        tables.append(("solver.cold_options", solver_options(settings, cold=True)))
    for i, method in enumerate(methods):
        for where, options in tables:
            try:
                posture.solve(task, method=method, **{**options, "max_iterations": 1})
            except InvalidInput as exc:
                if not where:  # the method itself cannot solve this task
                    raise TaskFileError(
                        f"'{method}' cannot solve the base task: {exc}",
                        field=f"methods.{i}",
                        source=source,
                    ) from None
                raise TaskFileError(
                    f"{exc} (method {method})", field=where, source=source
                ) from None
            except (PostureError, TypeError, ValueError, ArithmeticError):
                continue  # one iteration is not a solve; only the options are checked


# Hash ------------------------------------------------------------------------------------


def spec_hash(study: Study) -> str:
    """SHA-256 (hex) of what determines the rows of a study.

    Covers the base task mapping, the swept goal, the grid points, the population, the
    methods and the per-target solve settings; not the name, the description, the report
    settings or ``retries`` (which change no row).
    """
    settings = study.solver.model_dump(exclude={"retries"})
    payload = {
        "task": _jsonable(study.task_mapping),
        "sweep": study.sweep,
        "points": hashlib.sha256(np.ascontiguousarray(study.grid.points).tobytes()).hexdigest(),
        "humans": [h.to_dict() for h in study.humans],
        "methods": list(study.methods),
        "solver": settings,
    }
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if hasattr(value, "isoformat"):
        return value.isoformat()
    return value
