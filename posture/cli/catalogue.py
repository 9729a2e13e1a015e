"""``posture humans`` and ``posture tasks``: list the catalogue's human models and tasks."""

from __future__ import annotations

from rich.table import Table

from posture.cli.output import console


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
