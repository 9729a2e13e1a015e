"""Planning a study run: the chunks of consecutive targets that workers solve.

A chunk is ``solver.chunk`` consecutive targets of the sweep order of one human and one
method: what a worker solves and what the store commits in one transaction. It is fixed by
the study spec alone (not by the number of workers or the backend), so every backend
stores the same rows. A resumed run cuts a chunk stored in part into its missing runs,
each seeded with the stored posture before it (:func:`plan_chunks`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from posture.study.spec import Study
from posture.study.store import ResultStore

__all__ = ["Chunk", "plan_chunks"]


@dataclass(frozen=True)
class Chunk:
    """Consecutive targets of one human and method, solved in sweep order by one worker.

    Attributes:
        human: Human label.
        method: Solver method.
        number: Chunk number within (human, method), in sweep order.
        indices: Grid indices of the targets, in sweep order.
        points: The targets, one (x, y, z) [m] per index.
        seed: Warm start of the first target, ``(q, objective)``, or ``None`` (cold).
        attempt: 0 for the first try, then 1, 2, ... on retries.
    """

    human: str
    method: str
    number: int
    indices: tuple[int, ...]
    points: tuple[tuple[float, float, float], ...]
    seed: tuple[tuple[float, ...], float] | None = None
    attempt: int = 0


def plan_chunks(study: Study, store: ResultStore | None = None) -> list[Chunk]:
    """The chunks a run still has to solve.

    Args:
        study: The study.
        store: A store of the same study; its rows are skipped (``None``: nothing stored).

    Returns:
        Chunks in (human, method, sweep) order. A chunk stored in part is cut into its
        missing runs of consecutive targets, each seeded with the stored posture before it.
    """
    done = store.done() if store is not None else {}
    size = study.solver.chunk
    order = study.grid.order
    points = study.grid.points
    chunks = []
    for choice in study.humans:
        for method in study.methods:
            stored = done.get((choice.label, method), set())
            for number, begin in enumerate(range(0, len(order), size)):
                block = [int(i) for i in order[begin : begin + size]]
                for run in _missing_runs(block, stored):
                    seed = None
                    first = block.index(run[0])
                    if first > 0 and store is not None and study.solver.warm_start:
                        found = store.warm_seed(choice.label, method, block[first - 1])
                        if found is not None:
                            seed = (tuple(found[0]), found[1])
                    chunks.append(
                        Chunk(
                            human=choice.label,
                            method=method,
                            number=number,
                            indices=tuple(run),
                            points=tuple(tuple(float(v) for v in points[i]) for i in run),
                            seed=seed,
                        )
                    )
    return chunks


def _missing_runs(block: Sequence[int], stored: set[int]) -> list[list[int]]:
    runs: list[list[int]] = []
    current: list[int] = []
    for idx in block:
        if idx in stored:
            if current:
                runs.append(current)
                current = []
        else:
            current.append(idx)
    if current:
        runs.append(current)
    return runs
