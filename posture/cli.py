"""The ``posture`` command line.

Exit status: 0 on success, 2 on bad input (a one-line message naming the problem), 1 on an
internal error. Set ``POSTURE_DEBUG=1`` to see tracebacks.
"""

from __future__ import annotations

import functools
import json
import os
import sys
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from posture.exceptions import InvalidInput, PostureError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="Predict and evaluate the postures people adopt for a task.",
    pretty_exceptions_enable=False,
)
console = Console(width=None if sys.stdout.isatty() else 110)


class _Exit(Exception):
    def __init__(self, code: int, message: str):
        self.code, self.message = code, message


def _fail(exc: BaseException) -> None:
    raise _Exit(2, str(exc)) from exc


def _emit_json(payload: dict[str, Any], target: str) -> None:
    text = json.dumps(payload, indent=2)
    if target == "-":
        sys.stdout.write(text + "\n")
    else:
        Path(target).write_text(text + "\n")


def _summary(task: Any, result_or_eval: Any, title: str) -> None:
    """Print goals (mm / deg), cost terms, reach status and joint angles (deg)."""
    human = task.human
    console.print(f"[bold]{title}[/bold]  human: {human.name}  ({human.nq} joints)")
    goals = Table(title="Goals", show_edge=False)
    for col in ("#", "goal", "frame", "type", "error", "tolerance", "reached"):
        goals.add_column(col)
    for i, d in enumerate(result_or_eval.goal_details):
        errs = ", ".join(_fmt_error(k, v) for k, v in d["errors"].items())
        tols = ", ".join(_fmt_error(k, v) for k, v in d["tolerances"].items())
        goals.add_row(
            str(i),
            d["kind"],
            d["frame"],
            "hard" if d["hard"] else "soft",
            errs,
            tols,
            "[green]yes[/green]" if d["reached"] else "[red]no[/red]",
        )
    if result_or_eval.goal_details:
        console.print(goals)
    terms = Table(title="Cost terms", show_edge=False)
    terms.add_column("term")
    terms.add_column("value", justify="right")
    for key, value in result_or_eval.terms.items():
        terms.add_row(key, f"{value:.4f}")
    terms.add_row("[bold]weighted cost[/bold]", f"{result_or_eval.cost:.4f}")
    console.print(terms)
    joints = Table(title="Joint angles (moving joints)", show_edge=False)
    for col in ("joint", "angle \\[deg]", "lower \\[deg]", "upper \\[deg]"):
        joints.add_column(col, justify="right" if col != "joint" else "left")
    for i in task.active:
        joints.add_row(
            human.joint_names[i],
            f"{np.degrees(result_or_eval.q[i]):8.2f}",
            f"{np.degrees(human.lower[i]):7.1f}",
            f"{np.degrees(human.upper[i]):7.1f}",
        )
    console.print(joints)
    reached = "[green]yes[/green]" if result_or_eval.reached else "[red]no[/red]"
    console.print(f"reached: {reached}")


def _fmt_error(key: str, value: float) -> str:
    if key == "angle":
        return f"{np.degrees(value):.3f} deg"
    return f"{value * 1000.0:.3f} mm"


@app.command()
def solve(
    task: Annotated[str, typer.Argument(help="Task file, or a catalogue task name.")],
    method: Annotated[
        str | None,
        typer.Option(help="Solver method: projection (default), ipopt, slsqp, lbfgsb."),
    ] = None,
    strategy: Annotated[
        str | None,
        typer.Option(
            help="projection: local, multistart, sections; "
            "ipopt: constrained, weighted, feasibility_first, nested."
        ),
    ] = None,
    json_out: Annotated[
        str | None,
        typer.Option("--json", help="Write the result as JSON to PATH, or - ."),
    ] = None,
) -> None:
    """Predict the posture of a task and print (or write) the result."""
    from posture import solve as solve_task
    from posture.task import Task

    try:
        spec = Task.from_toml(task)
        extra = {} if strategy is None else {"strategy": strategy}
        result = solve_task(spec, method=method, **extra)
    except PostureError as exc:
        _fail(exc)
    if json_out is not None:
        _emit_json(result.to_dict(), json_out)
        if json_out == "-":
            return
    _summary(spec, result, f"{spec.name}: {result.method}, {result.status}")
    console.print(f"iterations: {result.iterations}   time: {result.time_s * 1000:.1f} ms")


@app.command()
def evaluate(
    task: Annotated[str, typer.Argument(help="Task file, or a catalogue task name.")],
    q: Annotated[
        str | None,
        typer.Option(help="Posture: comma-separated values in joint order [rad]."),
    ] = None,
    degrees: Annotated[bool, typer.Option(help="--q is in degrees.")] = False,
    json_out: Annotated[
        str | None,
        typer.Option("--json", help="Write the evaluation as JSON to PATH, or - ."),
    ] = None,
) -> None:
    """Evaluate cost terms and goal errors of a given (e.g. measured) posture."""
    from posture.task import Task

    try:
        spec = Task.from_toml(task)
        values: Any = "neutral" if q is None else _parse_q(q)
        if degrees and not isinstance(values, str):
            values = np.radians(values)
        ev = spec.evaluate(values)
    except PostureError as exc:
        _fail(exc)
    payload = {
        "joint_names": list(spec.human.joint_names),
        "q": [float(v) for v in ev.q],
        "reached": ev.reached,
        "goal_errors": list(ev.goal_errors),
        "cost": ev.cost,
        "objective": ev.objective,
        "terms": ev.terms,
        "limits_held": ev.limits_held,
        "goals": [
            {**d, "errors": dict(d["errors"]), "tolerances": dict(d["tolerances"])}
            for d in ev.goal_details
        ],
    }
    try:
        from posture.ergonomics import score_all, task_load_kg

        scores = score_all(spec.human, ev.q, load_kg=task_load_kg(spec))
    except PostureError as exc:  # a model without a body-segment mapping
        scores = {"ergonomics": f"not scored: {exc}"}
    payload.update(scores)
    if json_out is not None:
        _emit_json(payload, json_out)
        if json_out == "-":
            return
    _summary(spec, ev, f"{spec.name}: evaluation")
    _ergonomics_summary(scores)
    if not ev.limits_held:
        console.print("[yellow]warning: the posture is outside the joint limits[/yellow]")


def _ergonomics_summary(scores: dict[str, Any]) -> None:
    if "rula" not in scores:
        console.print(str(scores.get("ergonomics", "")))
        return
    table = Table(title="Ergonomic scores", show_edge=False)
    for col in ("method", "score", "level"):
        table.add_column(col)
    rula, reba, owas = scores["rula"], scores["reba"], scores["owas"]
    table.add_row("RULA", str(rula.get("grand_score")), f"action level {rula.get('action_level')}")
    table.add_row("REBA", str(reba.get("score")), str(reba.get("risk")))
    table.add_row("OWAS", str(owas.get("code")), f"action category {owas.get('action_category')}")
    console.print(table)


def _parse_q(text: str) -> list[float]:
    try:
        return [float(v) for v in text.replace(" ", "").split(",") if v != ""]
    except ValueError:
        raise InvalidInput(f"--q: '{text}' is not a comma-separated list of numbers") from None


@app.command()
def humans() -> None:
    """List the human models and population presets."""
    from posture.humans import catalogue
    from posture.humans.anthropometry import preset, preset_names

    table = Table(title="Human models", show_edge=False)
    table.add_column("name")
    table.add_column("description")
    for name, spec in catalogue().items():
        table.add_row(name, spec.description)
    console.print(table)
    presets = Table(title="Population presets (full_body scaled)", show_edge=False)
    for col in ("preset", "sex", "stature \\[m]", "mass \\[kg]"):
        presets.add_column(col)
    for name in preset_names():
        body = preset(name)
        presets.add_row(name, body.sex, f"{body.stature:.3f}", f"{body.mass:.1f}")
    console.print(presets)


@app.command()
def tasks() -> None:
    """List the catalogue tasks."""
    from posture.humans.loading import _read_toml
    from posture.task import catalogue_tasks

    table = Table(title="Catalogue tasks", show_edge=False)
    table.add_column("name")
    table.add_column("description")
    for name, path in catalogue_tasks().items():
        raw = _read_toml(path)
        table.add_row(name, str(raw.get("description", "")))
    console.print(table)


@app.command()
def motion(
    task: Annotated[str, typer.Argument(help="Task file, or a catalogue task name.")],
    out: Annotated[str, typer.Option("--out", "-o", help="Trajectory JSON to write.")],
) -> None:
    """Simulate the reach motion of a task (Khatib 1986 operational-space control)."""
    from posture.humans.loading import _read_toml
    from posture.motion import motion_settings_from_spec, simulate_task
    from posture.task import Task, resolve_task_path

    try:
        path = resolve_task_path(task)
        spec = Task.from_toml(path)
        settings = motion_settings_from_spec(_read_toml(path).get("motion"), source=str(path))
        trajectory = simulate_task(
            spec, obstacles=spec.obstacles or None, links=spec.links, settings=settings
        )
    except PostureError as exc:
        _fail(exc)
    trajectory.to_json(out)
    console.print(
        f"{spec.name}: {trajectory.status} after {trajectory.times[-1]:.2f} s simulated, "
        f"{len(trajectory.times)} samples, final error {1e3 * trajectory.final_error:.2f} mm "
        f"-> {out}"
    )


def _one_line_errors(fn):  # noqa: ANN001, ANN202
    """Wrap a command so that bad input exits 2 with one line (typer keeps the options)."""

    @functools.wraps(fn)
    def command(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except PostureError as exc:
            _fail(exc)

    return command


def _register_optional_commands() -> None:
    from posture.study.commands import report_command, study_command
    from posture.viewer.commands import view_command

    app.command("view", help="Inspect and steer postures live in the browser (viser).")(
        _one_line_errors(view_command)
    )

    app.command("study", help="Run a reach study (a target grid, populations, methods).")(
        _one_line_errors(study_command)
    )
    app.command("report", help="Plots, summaries and exports of a study's results.")(
        _one_line_errors(report_command)
    )


_register_optional_commands()


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit status."""
    try:
        code = app(args=argv, standalone_mode=False)
        # With standalone_mode=False typer returns (not raises) the code of an Exit or of
        # an interrupted command (130).
        if isinstance(code, int) and not isinstance(code, bool) and code:
            if code == 130:
                sys.stderr.write("interrupted\n")
            return code
    except _Exit as exc:
        sys.stderr.write(f"error: {exc.message}\n")
        return exc.code
    except typer.Exit as exc:
        return int(exc.exit_code or 0)
    except (typer.Abort, KeyboardInterrupt):
        sys.stderr.write("interrupted\n")
        return 130
    except Exception as exc:  # noqa: BLE001 - usage errors and internal failures
        if isinstance(exc, typer.exceptions.TyperException) and hasattr(exc, "format_message"):
            sys.stderr.write(f"error: {exc.format_message()}\n")
            return 2
        if os.environ.get("POSTURE_DEBUG"):
            raise
        sys.stderr.write(f"internal error: {type(exc).__name__}: {exc}\n")
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
