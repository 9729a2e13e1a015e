"""A reach study's results as the viewer reads them (``posture view --study results.sqlite``).

The results store (:mod:`posture.study.store`: table ``results`` with ``human, method, idx,
x, y, z, reached, distance, cost, q, ...`` and one column per cost term) is read once, before
the server starts, into a :class:`StudyData`; :func:`study_task` rebuilds the study's base
task from the mapping the store keeps.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from posture.exceptions import InvalidInput, PostureError
from posture.task import Task


@dataclass(frozen=True)
class StudyData:
    """What the viewer reads from a results store.

    Attributes:
        path: The SQLite file.
        name: Study name.
        spec: The resolved study (``study.spec``): ``task`` (a task-file mapping),
            ``task_source``, ``sweep``, ...
        humans: Per human label: ``joint_names``, ``model``, ``body``, ``choice``.
        terms: Cost-term names (columns of ``results``).
        rows: Every stored row (``q`` decoded), ordered by human, method and index.
    """

    path: Path
    name: str
    spec: Mapping[str, Any]
    humans: Mapping[str, Any]
    terms: tuple[str, ...]
    rows: tuple[dict[str, Any], ...]

    @property
    def sweep(self) -> int:
        """Index of the swept goal."""
        return int(self.spec.get("sweep", 0))

    @property
    def groups(self) -> tuple[tuple[str, str], ...]:
        """The (human, method) pairs that have rows."""
        return tuple(sorted({(r["human"], r["method"]) for r in self.rows}))

    def value_columns(self) -> tuple[str, ...]:
        """Columns a target can be coloured by: the cost terms, then ``cost``."""
        present = set(self.rows[0]) if self.rows else set()
        return tuple(c for c in (*self.terms, "cost") if c in present)


def load_study_data(path: str | Path) -> StudyData:
    """Read a study's results store.

    Raises:
        InvalidInput: The file does not exist, is not a results store, or holds no rows.
    """
    from posture.study.store import ResultStore, term_columns

    file = Path(path)
    if not file.is_file():
        raise InvalidInput(f"--study: results file '{path}' does not exist")
    try:
        store = ResultStore.open(file)
    except PostureError as exc:
        raise InvalidInput(f"--study: {exc}") from None
    try:
        record = store.record
        rows = tuple(store.rows())
    finally:
        store.close()
    if not rows:
        raise InvalidInput(f"--study: '{path}' holds no results yet (was the study run?)")
    # The term columns are SQL identifiers made from the term names.
    terms = tuple(term_columns(record.terms))
    return StudyData(file, record.name, record.spec, record.humans, terms, rows)


def study_task(data: StudyData) -> Task:
    """The study's base task, rebuilt from the mapping the store keeps.

    Raises:
        InvalidInput: The store does not say what the task was.
    """
    mapping = data.spec.get("task")
    if not isinstance(mapping, Mapping):
        raise InvalidInput(
            f"--study: '{data.path}' does not record its base task; give the task file as TASK"
        )
    source = data.spec.get("task_source")
    return Task.from_dict(mapping, source=source, name=str(data.spec.get("name", data.name)))
