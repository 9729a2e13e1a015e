"""RESULTS.md tables from the recorded runs of one commit: the median run and the spread.

Every benchmark invocation writes a JSON record under ``benchmarks/runs/``
(:class:`peers.RunRecord`). This script gathers the records of a commit, groups them by
benchmark, arguments and table, and for each group writes

- the rows of the **median run**: the runs ordered by the table's key figure (posture's
  median time, or its wall time for the study), the middle one (the lower middle for an
  even count); never the best run;
- the **spread**: for each row, the minimum and maximum over the runs of the table's
  spread figures (the run medians, the ratios);
- the runs behind it, with each run's key figure, date and load average.

Runs made from a tree with uncommitted changes are left out (``--include-dirty`` keeps
them): their figures are not the commit's.

Run: ``.venv/bin/python benchmarks/tables.py`` (the checked-out commit; ``--commit`` picks
another, by prefix), ``--write`` appends the tables to ``benchmarks/RESULTS.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from peers import RUNS, cell  # noqa: E402

RESULTS = Path(__file__).with_name("RESULTS.md")

#: Arguments that do not change what a run measures.
IGNORED_ARGS = frozenset({"no_record"})


def load_runs(directory: Path = RUNS) -> list[dict[str, Any]]:
    """Every record under ``directory``, each with its ``path``, oldest first."""
    runs = []
    for path in sorted(directory.glob("*.json")):
        record = json.loads(path.read_text())
        record["path"] = path.name
        runs.append(record)
    return runs


def key_value(table: dict[str, Any]) -> float | None:
    """The table's key figure (``key.field`` of the row of ``key.solver``), if present."""
    key = table["key"]
    for row in table["rows"]:
        if row.get("solver") == key["solver"]:
            value = row.get(key["field"])
            if isinstance(value, (int, float)) and math.isfinite(value):
                return float(value)
    return None


def median_index(values: Sequence[float]) -> int:
    """Index of the median of ``values`` (the lower middle one for an even count)."""
    if not values:
        raise ValueError("no values")
    order = sorted(range(len(values)), key=lambda i: values[i])
    return order[(len(values) - 1) // 2]


def groups(runs: Iterable[dict[str, Any]]) -> dict[tuple[str, str, str], list[tuple]]:
    """(benchmark, arguments, table name) -> [(run, table), ...] in record order."""
    out: dict[tuple[str, str, str], list[tuple]] = {}
    for run in runs:
        args = {k: v for k, v in run["args"].items() if k not in IGNORED_ARGS}
        signature = json.dumps(args, sort_keys=True)
        for table in run["tables"]:
            out.setdefault((run["benchmark"], signature, table["name"]), []).append((run, table))
    return out


def median_run(entries: list[tuple]) -> tuple[dict, dict, list[tuple]]:
    """The median entry by key figure, and the entries that have one (the others skipped)."""
    valid = [(run, table) for run, table in entries if key_value(table) is not None]
    if not valid:
        raise ValueError("no run has the key figure")
    index = median_index([key_value(table) for _, table in valid])
    return valid[index][0], valid[index][1], valid


def spread(valid: list[tuple], solver: str, field: str) -> tuple[float, float] | None:
    """Minimum and maximum of ``field`` of ``solver``'s row over the runs."""
    values = []
    for _, table in valid:
        for row in table["rows"]:
            value = row.get(field)
            if row.get("solver") == solver and isinstance(value, (int, float)):
                if math.isfinite(value):
                    values.append(float(value))
    return (min(values), max(values)) if values else None


def render(benchmark: str, signature: str, entries: list[tuple]) -> list[str]:
    """The Markdown of one group: median run's rows, spread columns, the runs."""
    run, table, valid = median_run(entries)
    columns = [tuple(c) for c in table["columns"]]
    heads = {c[0]: (c[1], c[2]) for c in columns}
    extra = [f for f in table["spread"] if f in heads]
    lines = [
        f"#### {table['title']}",
        "",
        f"`{benchmark}.py` {_arguments(json.loads(signature))}: the median of {len(valid)} "
        f"run(s) by {table['key']['solver']} {table['key']['field']}"
        + (" (the lower middle one of an even count)" if len(valid) % 2 == 0 else "")
        + ", with the min-max of the runs' figures.",
        "",
        "| "
        + " | ".join([c[1] for c in columns] + [f"{heads[f][0]} over runs" for f in extra])
        + " |",
        "|" + "---|" * (len(columns) + len(extra)),
    ]
    for row in table["rows"]:
        cells = [cell(row.get(k), fmt) for k, _, fmt in columns]
        for f in extra:
            span = spread(valid, row.get("solver"), f)
            fmt = heads[f][1]
            cells.append("-" if span is None else f"{cell(span[0], fmt)}-{cell(span[1], fmt)}")
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    lines += [f"- {note}" for note in table["notes"]]
    machine = run["machine"]
    lines += [
        f"- Median run: `{run['path']}`, {run['started'][:19]} UTC, {machine['nproc']} cores, "
        f"load average {machine['load_average'][0]:.2f} at start, "
        f"{machine.get('load_average_end', [math.nan])[0]:.2f} at end; `{machine['uname']}`.",
        "- Runs (key figure): "
        + ", ".join(f"`{r['path']}` ({key_value(t):.3g})" for r, t in valid)
        + ".",
        "",
    ]
    return lines


def _arguments(args: dict[str, Any]) -> str:
    parts = []
    for name, value in sorted(args.items()):
        if isinstance(value, list):
            value = ",".join(str(v) for v in value)
        parts.append(f"{name}={value}")
    return "(" + ", ".join(parts) + ")"


def _head() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            check=True,
        )
    except (OSError, subprocess.SubprocessError):
        return ""
    return out.stdout.strip()


def tables(runs: list[dict[str, Any]], commit: str, include_dirty: bool = False) -> list[str]:
    """The Markdown of every group of the runs of ``commit`` (a prefix)."""
    chosen = [
        r
        for r in runs
        if r.get("commit", "").startswith(commit) and (include_dirty or not r.get("dirty"))
    ]
    if not chosen:
        return []
    lines = [f"### Recorded runs of commit {chosen[0]['commit'][:10]}", ""]
    for (benchmark, signature, name), entries in groups(chosen).items():
        if all(key_value(table) is None for _, table in entries):
            # A table whose rows do not name its key solver cannot be ordered by it.
            lines += [f"- `{benchmark}.py` table `{name}`: no run has its key figure.", ""]
            continue
        lines += render(benchmark, signature, entries)
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--commit", default=None, help="commit (prefix); default: HEAD")
    parser.add_argument("--runs", type=Path, default=RUNS, help="directory of the records")
    parser.add_argument("--include-dirty", action="store_true")
    parser.add_argument("--write", action="store_true", help="append to benchmarks/RESULTS.md")
    args = parser.parse_args()
    commit = args.commit or _head()
    lines = tables(load_runs(args.runs), commit, args.include_dirty)
    if not lines:
        raise SystemExit(f"no recorded runs of commit {commit[:10]} under {args.runs}")
    text = "\n".join(lines)
    print(text)
    if args.write:
        with open(RESULTS, "a") as stream:
            stream.write("\n" + text)


if __name__ == "__main__":
    main()
