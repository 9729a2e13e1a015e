"""Reports of a reach study: plots (PNG), summaries (JSON, Markdown) and exports (CSV, Parquet).

:func:`write_report` reads a results store and writes, into one folder:

* ``envelope_<human>_<method>.png``: top views (x forward up the page, y to the left) of
  horizontal slices of the grid at chosen heights, each reached target coloured by a cost
  term (discomfort by default), unreached targets grey, the reachable boundary drawn (the
  0.5 level of the reached indicator) and the pelvis origin marked;
* ``comfort_<human>_<method>.png``: the same slices in three classes, comfortable (reached,
  term <= threshold), reachable and unreachable, with both boundaries;
* ``population.png``: per human and method, the reachable volume (or fraction of targets
  reached when the grid has no cell volumes), the median term over the targets every group
  reached, and the reach boundaries of all groups at one height overlaid;
* ``hist_<term>.png``: a histogram of each cost term (and the weighted cost) over the
  reached targets, one outline per group;
* ``summary.json`` and ``summary.md``: counts per status (of all rows and of the reached
  ones: ``converged`` against ``stalled``), the first-order residual of the reached rows,
  reached, reachable volume [m^3],
  term statistics, the hardest reachable targets (highest term) and the settings used;
* ``results.csv`` (``q`` as a JSON list in joint order) and ``results.parquet`` when
  pyarrow is importable (``q`` as a list column).

The reachable volume is the sum of the cell volumes of the reached targets (lattice grids:
the lattice cell, ``step_x step_y step_z``; shells: the exact spherical cell), an estimate
whose error shrinks with the step.
"""

from __future__ import annotations

import csv as csv_module
import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from posture.exceptions import InvalidInput
from posture.study.grid import Grid, make_grid
from posture.study.store import BASE_COLUMNS, ResultStore, StudyRecord

#: Most slices drawn when the heights are not given.
DEFAULT_SLICES = 4


@dataclass(frozen=True)
class Results:
    """The rows of a results store as columns.

    Attributes:
        path: The store.
        record: Its study record.
        grid: The study's grid, rebuilt from the record.
        columns: Column name -> array over rows (ordered by human, method, idx); text
            columns are object arrays, ``q`` holds lists (or ``None``).
        terms: Cost-term names; ``columns`` has one column per term (same name unless
            it had to be renamed, see :func:`posture.study.store.term_columns`).
    """

    path: Path
    record: StudyRecord
    grid: Grid
    columns: Mapping[str, np.ndarray]
    terms: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.columns["idx"])

    @property
    def groups(self) -> list[tuple[str, str]]:
        """(human, method) pairs present, in study order."""
        humans = list(self.record.humans)
        methods = list(self.record.spec.get("methods", []))
        present = set(zip(self.columns["human"], self.columns["method"], strict=True))
        return [(h, m) for h in humans for m in methods if (h, m) in present]

    def mask(self, human: str, method: str) -> np.ndarray:
        """Rows of one group, (n,) bool."""
        return (self.columns["human"] == human) & (self.columns["method"] == method)

    def term_column(self, term: str) -> str:
        """Column name of a cost term, ``cost`` for the weighted cost."""
        if term == "cost":
            return "cost"
        cols = self.record.columns()
        if term in self.terms:
            return cols[self.terms.index(term)]
        raise InvalidInput(
            f"--term: '{term}' is not a cost term of this study; valid: "
            f"{', '.join([*self.terms, 'cost'])}"
        )

    def values(self, term: str) -> np.ndarray:
        """A term (or ``cost``) over rows as floats, NaN where missing, (n,)."""
        return _floats(self.columns[self.term_column(term)])


@dataclass(frozen=True)
class Report:
    """What :func:`write_report` wrote.

    Attributes:
        out: The folder.
        files: Files written, in order.
        summary: The summary (``summary.json``'s content).
    """

    out: Path
    files: tuple[Path, ...]
    summary: Mapping[str, Any]

    def check(self) -> None:
        """Raise :class:`InvalidInput` if a file is missing or empty."""
        for path in self.files:
            if not path.is_file() or path.stat().st_size == 0:
                raise InvalidInput(f"report: {path} is missing or empty")


def load_results(path: str | Path) -> Results:
    """Read every row of a results store.

    Raises:
        StoreError: Not a results store.
    """
    with ResultStore.open(path) as store:
        record = store.record
        names = store.columns
        rows = list(store.rows())
    grid = make_grid(record.spec["grid"])
    columns: dict[str, np.ndarray] = {}
    for name in names:
        values = [r[name] for r in rows]
        if name in ("human", "method", "status", "start", "message", "q"):
            arr = np.empty(len(values), dtype=object)
            arr[:] = values
        elif name in ("idx", "iterations", "tries"):
            arr = np.array([-1 if v is None else v for v in values], dtype=np.int64)
        elif name == "reached":
            arr = np.array(values, dtype=bool)
        else:
            arr = _floats(values)
        columns[name] = arr
    return Results(Path(path), record, grid, columns, tuple(record.terms))


def _floats(values: Any) -> np.ndarray:
    return np.array([np.nan if v is None else float(v) for v in values], dtype=float)


# Summary ---------------------------------------------------------------------------------


def summarize(results: Results, term: str, threshold: float, hardest: int = 10) -> dict[str, Any]:
    """Counts, reachable volume, term statistics and hardest reachable targets per group.

    Args:
        results: The rows.
        term: The cost term the report colours by (or ``cost``).
        threshold: Comfort threshold on ``term``.
        hardest: How many of the hardest reachable targets to list per group.

    Returns:
        A JSON-ready mapping (``summary.json``).
    """
    cols = results.columns
    grid = results.grid
    record = results.record
    groups = []
    for human, method in results.groups:
        mask = results.mask(human, method)
        reached = mask & cols["reached"]
        statuses: dict[str, int] = {}
        for status in cols["status"][mask]:
            statuses[str(status)] = statuses.get(str(status), 0) + 1
        # Among the reached rows: verified optima (converged) against the rest (stalled,
        # time_limit, ...), and the first-order residual (NULL in stores before it).
        reached_statuses: dict[str, int] = {}
        for status in cols["status"][reached]:
            reached_statuses[str(status)] = reached_statuses.get(str(status), 0) + 1
        residuals = cols["optimality"][reached] if "optimality" in cols else np.zeros(0)
        idx = cols["idx"]
        volume = grid.volume(np.isin(np.arange(grid.count), idx[reached]))
        comfortable = reached & (results.values(term) <= threshold)
        comfort_volume = grid.volume(np.isin(np.arange(grid.count), idx[comfortable]))
        term_stats = {}
        for name in [*results.terms, "cost"]:
            vals = results.values(name)[reached]
            vals = vals[np.isfinite(vals)]
            term_stats[name] = _stats(vals)
        order = np.argsort(-np.nan_to_num(results.values(term)[reached], nan=-np.inf))
        rows = np.flatnonzero(reached)[order[:hardest]]
        hard = [
            {
                "idx": int(idx[r]),
                "x": float(cols["x"][r]),
                "y": float(cols["y"][r]),
                "z": float(cols["z"][r]),
                term: _num(results.values(term)[r]),
                "cost": _num(cols["cost"][r]),
                "status": str(cols["status"][r]),
            }
            for r in rows
        ]
        times = cols["time_s"][mask]
        groups.append(
            {
                "human": human,
                "method": method,
                "targets": int(record.targets),
                "stored": int(mask.sum()),
                "reached": int(reached.sum()),
                "unreached": int((mask & ~cols["reached"]).sum()),
                "failed": int(sum(statuses.get(s, 0) for s in ("error", "nan"))),
                "statuses": statuses,
                "reached_statuses": reached_statuses,
                "reached_converged_fraction": float(
                    reached_statuses.get("converged", 0) / max(1, int(reached.sum()))
                ),
                "optimality": _stats(residuals[np.isfinite(residuals)]),
                "reached_fraction": float(reached.sum() / max(1, mask.sum())),
                "reachable_volume_m3": volume,
                "comfortable": int(comfortable.sum()),
                "comfortable_volume_m3": comfort_volume,
                "terms": term_stats,
                "hardest_reachable": hard,
                "solve_time_s": _stats(times[np.isfinite(times)]),
                "body": record.humans.get(human, {}).get("body"),
            }
        )
    return {
        "study": record.name,
        "hash": record.hash,
        "results": str(results.path),
        "grid": {
            "kind": grid.kind,
            "targets": grid.count,
            "bounds_m": [b.tolist() for b in grid.bounds()],
            "volume_m3": grid.volume(),
        },
        "term": term,
        "threshold": threshold,
        "groups": groups,
    }


def _stats(values: np.ndarray) -> dict[str, float | None]:
    if len(values) == 0:
        return {"min": None, "median": None, "mean": None, "max": None}
    return {
        "min": float(np.min(values)),
        "median": float(np.median(values)),
        "mean": float(np.mean(values)),
        "max": float(np.max(values)),
    }


def _num(value: Any) -> float | None:
    v = float(value)
    return v if math.isfinite(v) else None


def summary_markdown(summary: Mapping[str, Any]) -> str:
    """The summary as Markdown (``summary.md``)."""
    term = summary["term"]
    lines = [
        f"# Reach study `{summary['study']}`",
        "",
        f"Results: `{summary['results']}` (spec hash `{summary['hash'][:12]}`). Grid: "
        f"{summary['grid']['kind']}, {summary['grid']['targets']} targets. Colour term: "
        f"`{term}`, comfort threshold {summary['threshold']:.4g}.",
        "",
        "| human | method | stored | reached | unreached | failed | reachable volume [m^3] "
        f"| comfortable | median {term} | max {term} |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for g in summary["groups"]:
        stats = g["terms"].get(term, {})
        lines.append(
            f"| {g['human']} | {g['method']} | {g['stored']}/{g['targets']} | {g['reached']} "
            f"| {g['unreached']} | {g['failed']} | {_fmt(g['reachable_volume_m3'])} "
            f"| {g['comfortable']} | {_fmt(stats.get('median'))} | {_fmt(stats.get('max'))} |"
        )
    for g in summary["groups"]:
        lines += [
            "",
            f"## {g['human']} / {g['method']}",
            "",
            "Statuses: " + ", ".join(f"{k} {v}" for k, v in sorted(g["statuses"].items())) + ".",
            "",
            "Reached targets by status: "
            + (", ".join(f"{k} {v}" for k, v in sorted(g["reached_statuses"].items())) or "none")
            + f"; first-order residual median {_fmt(g['optimality']['median'])}, "
            f"max {_fmt(g['optimality']['max'])}.",
            "",
            f"Hardest reachable targets (highest {term}):",
            "",
            f"| idx | x [m] | y [m] | z [m] | {term} | cost |",
            "|---|---|---|---|---|---|",
        ]
        for h in g["hardest_reachable"]:
            lines.append(
                f"| {h['idx']} | {h['x']:.3f} | {h['y']:.3f} | {h['z']:.3f} "
                f"| {_fmt(h[term])} | {_fmt(h['cost'])} |"
            )
    return "\n".join(lines) + "\n"


def _fmt(value: Any) -> str:
    return "-" if value is None else f"{value:.4g}"


# Exports ---------------------------------------------------------------------------------


def export_csv(results: Results, path: str | Path) -> Path:
    """Every row as CSV (``q`` as a JSON list); returns the path."""
    cols = results.columns
    names = list(cols)
    with open(path, "w", newline="") as stream:
        writer = csv_module.writer(stream)
        writer.writerow(names)
        for i in range(len(results)):
            row = []
            for name in names:
                v = cols[name][i]
                if name == "q":
                    row.append("" if v is None else json.dumps(v))
                elif isinstance(v, (float, np.floating)):
                    row.append("" if not math.isfinite(v) else repr(float(v)))
                elif isinstance(v, np.bool_):
                    row.append(int(v))
                else:
                    row.append("" if v is None else v)
            writer.writerow(row)
    return Path(path)


def export_parquet(results: Results, path: str | Path) -> Path | None:
    """Every row as Parquet when pyarrow is importable (``None`` otherwise)."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    arrays = {}
    for name, values in results.columns.items():
        if name == "q":
            arrays[name] = pa.array(list(values), type=pa.list_(pa.float64()))
        elif values.dtype == object:
            arrays[name] = pa.array(list(values), type=pa.string())
        else:
            arrays[name] = pa.array(values)
    pq.write_table(pa.table(arrays), str(path))
    return Path(path)


# Slices ----------------------------------------------------------------------------------


def default_heights(grid: Grid, count: int = DEFAULT_SLICES) -> list[float]:
    """Slice heights: up to ``count`` of the grid's z levels (lattices), else z quantiles."""
    z = np.unique(np.round(grid.points[:, 2], 9))
    if len(z) <= count:
        return [float(v) for v in z]
    if grid.spacing is not None:
        picks = np.unique(np.round(np.linspace(0, len(z) - 1, count)).astype(int))
        return [float(z[i]) for i in picks]
    return [float(v) for v in np.quantile(grid.points[:, 2], np.linspace(0.2, 0.8, count))]


def slab_half_width(grid: Grid) -> float:
    """Half thickness of a slice [m]: half the z spacing, or half the typical gap."""
    if grid.spacing is not None:
        return 0.5 * grid.spacing[2] * (1.0 + 1e-6)
    if grid.count < 2:
        return 1e-6
    from scipy.spatial import cKDTree

    dist, _ = cKDTree(grid.points).query(grid.points, k=2)
    return 0.5 * float(np.median(dist[:, 1])) * (1.0 + 1e-6)


@dataclass(frozen=True)
class _Slice:
    x: np.ndarray
    y: np.ndarray
    reached: np.ndarray
    value: np.ndarray


def _slice(results: Results, mask: np.ndarray, term: str, height: float, half: float) -> _Slice:
    cols = results.columns
    sel = mask & (np.abs(cols["z"] - height) <= half)
    return _Slice(cols["x"][sel], cols["y"][sel], cols["reached"][sel], results.values(term)[sel])


def _lattice(s: _Slice) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """The slice as 2-D arrays (rows y, columns x) when its points form a lattice."""
    xs = np.unique(np.round(s.x, 9))
    ys = np.unique(np.round(s.y, 9))
    if len(xs) < 2 or len(ys) < 2 or len(xs) * len(ys) > 4 * len(s.x):
        return None
    ix = np.searchsorted(xs, np.round(s.x, 9))
    iy = np.searchsorted(ys, np.round(s.y, 9))
    reached = np.full((len(xs), len(ys)), np.nan)
    value = np.full((len(xs), len(ys)), np.nan)
    reached[ix, iy] = s.reached.astype(float)
    value[ix, iy] = np.where(s.reached, s.value, np.nan)
    return xs, ys, reached, value


def _edges(centres: np.ndarray) -> np.ndarray:
    mid = 0.5 * (centres[1:] + centres[:-1])
    return np.concatenate([[2 * centres[0] - mid[0]], mid, [2 * centres[-1] - mid[-1]]])


def _boundary(ax: Any, s: _Slice, lattice: Any, color: str, label: str | None = None) -> bool:
    """Draw the 0.5 level of the reached indicator; returns whether a line was drawn."""
    if not s.reached.any() or s.reached.all():
        return False
    try:
        if lattice is not None:
            xs, ys, reached, _ = lattice
            field = np.nan_to_num(reached, nan=0.0)
            cs = ax.contour(ys, xs, field, levels=[0.5], colors=color, linewidths=1.6)
        else:
            cs = ax.tricontour(
                s.y, s.x, s.reached.astype(float), levels=[0.5], colors=color, linewidths=1.6
            )
    except (ValueError, RuntimeError):  # degenerate slices (collinear points)
        return False
    if label is not None and cs.allsegs and any(len(seg) for seg in cs.allsegs[0]):
        ax.plot([], [], color=color, label=label)
    return True


def _frame_axes(ax: Any, bounds: tuple[np.ndarray, np.ndarray], title: str) -> None:
    lo, hi = bounds
    pad = 0.05 * max(hi[0] - lo[0], hi[1] - lo[1], 0.1)
    ax.set_xlim(hi[1] + pad, lo[1] - pad)  # y to the left, as seen from above
    ax.set_ylim(lo[0] - pad, hi[0] + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("y [m] (left)")
    ax.set_ylabel("x [m] (forward)")
    ax.set_title(title, fontsize=10)
    ax.plot([0.0], [0.0], marker="+", color="k", markersize=9, linestyle="none")
    ax.grid(True, alpha=0.25)


def _figure(count: int) -> tuple[Any, list[Any]]:
    from matplotlib.figure import Figure

    ncols = min(count, 3)
    nrows = math.ceil(count / ncols)
    fig = Figure(figsize=(4.6 * ncols, 4.2 * nrows), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel().tolist()
    for ax in axes[count:]:
        ax.set_visible(False)
    return fig, axes[:count]


def plot_envelope(
    results: Results,
    human: str,
    method: str,
    heights: Sequence[float],
    term: str,
    path: str | Path,
) -> Path:
    """Reach-envelope slices of one group coloured by ``term``; returns the path."""
    from matplotlib import colormaps
    from matplotlib.colors import Normalize

    mask = results.mask(human, method)
    half = slab_half_width(results.grid)
    vals = results.values(term)[mask & results.columns["reached"]]
    vals = vals[np.isfinite(vals)]
    norm = Normalize(*(np.min(vals), np.max(vals)) if len(vals) else (0.0, 1.0))
    cmap = colormaps["viridis"]
    fig, axes = _figure(len(heights))
    mappable = None
    for ax, h in zip(axes, heights, strict=True):
        s = _slice(results, mask, term, h, half)
        _frame_axes(ax, results.grid.bounds(), f"z = {h:.3f} m")
        if len(s.x) == 0:
            ax.text(
                0.5, 0.5, f"no targets within {half:.3f} m", transform=ax.transAxes, ha="center"
            )
            continue
        lattice = _lattice(s)
        if lattice is not None:
            xs, ys, reached, value = lattice
            unreached = np.where(reached == 0.0, 1.0, np.nan)
            ax.pcolormesh(_edges(ys), _edges(xs), unreached, cmap="Greys", vmin=0, vmax=3)
            mappable = ax.pcolormesh(_edges(ys), _edges(xs), value, cmap=cmap, norm=norm)
        else:
            ax.scatter(s.y[~s.reached], s.x[~s.reached], c="0.75", marker="x", s=14)
            mappable = ax.scatter(
                s.y[s.reached], s.x[s.reached], c=s.value[s.reached], cmap=cmap, norm=norm, s=22
            )
        _boundary(ax, s, lattice, "k", "reach boundary")
    if mappable is not None:
        fig.colorbar(mappable, ax=axes, label=term, shrink=0.85)
    fig.suptitle(f"Reach envelope: {human}, {method} (grey: not reached)")
    fig.savefig(path, dpi=100)
    return Path(path)


def plot_comfort(
    results: Results,
    human: str,
    method: str,
    heights: Sequence[float],
    term: str,
    threshold: float,
    path: str | Path,
) -> Path:
    """Comfort-zone maps of one group (``term <= threshold``); returns the path."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    colours = ["0.8", "#f4a259", "#5b9a68"]  # unreachable, reachable, comfortable
    cmap = ListedColormap(colours)
    mask = results.mask(human, method)
    half = slab_half_width(results.grid)
    fig, axes = _figure(len(heights))
    for ax, h in zip(axes, heights, strict=True):
        s = _slice(results, mask, term, h, half)
        _frame_axes(ax, results.grid.bounds(), f"z = {h:.3f} m")
        if len(s.x) == 0:
            continue
        comfy = s.reached & (s.value <= threshold)
        cls = np.where(comfy, 2.0, np.where(s.reached, 1.0, 0.0))
        lattice = _lattice(s)
        if lattice is not None:
            xs, ys, reached, value = lattice
            grid_cls = np.where(
                np.isnan(reached), np.nan, np.where(value <= threshold, 2.0, reached)
            )
            ax.pcolormesh(_edges(ys), _edges(xs), grid_cls, cmap=cmap, vmin=-0.5, vmax=2.5)
            comfy_lattice = (xs, ys, np.where(np.isnan(reached), np.nan, grid_cls == 2.0), None)
        else:
            ax.scatter(s.y, s.x, c=cls, cmap=cmap, vmin=-0.5, vmax=2.5, s=22)
            comfy_lattice = None
        _boundary(ax, s, lattice, "k")
        _boundary(ax, _Slice(s.x, s.y, comfy, s.value), comfy_lattice, "#1d5b2a")
    handles = [
        Patch(color=colours[2], label=f"comfortable ({term} <= {threshold:.3g})"),
        Patch(color=colours[1], label="reachable"),
        Patch(color=colours[0], label="not reached"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncols=3)
    fig.suptitle(f"Comfort zones: {human}, {method}")
    fig.savefig(path, dpi=100)
    return Path(path)


def plot_population(
    results: Results, summary: Mapping[str, Any], height: float, term: str, path: str | Path
) -> Path:
    """Per-group comparison: volume (or fraction), median term, boundaries; returns the path."""
    from matplotlib import colormaps
    from matplotlib.figure import Figure

    groups = results.groups
    labels = [
        f"{h}\n{m}" if len(results.record.spec.get("methods", [])) > 1 else h for h, m in groups
    ]
    fig = Figure(figsize=(15, 4.6), layout="constrained")
    ax_vol, ax_term, ax_env = fig.subplots(1, 3)
    colours = colormaps["tab10"].colors
    by_group = {(g["human"], g["method"]): g for g in summary["groups"]}
    if all(by_group[g]["reachable_volume_m3"] is not None for g in groups):
        heights = [by_group[g]["reachable_volume_m3"] for g in groups]
        ax_vol.set_ylabel("reachable volume [m^3]")
    else:
        heights = [by_group[g]["reached_fraction"] for g in groups]
        ax_vol.set_ylabel("fraction of targets reached")
    ax_vol.bar(range(len(groups)), heights, color=[colours[i % 10] for i in range(len(groups))])
    ax_vol.set_xticks(range(len(groups)), labels, fontsize=8)
    ax_vol.set_title("Reach")
    # Median over the targets every group reached, so that groups are compared alike.
    cols = results.columns
    common = None
    for h, m in groups:
        idx = set(cols["idx"][results.mask(h, m) & cols["reached"]].tolist())
        common = idx if common is None else common & idx
    medians = []
    for h, m in groups:
        sel = results.mask(h, m) & np.isin(cols["idx"], sorted(common or []))
        vals = results.values(term)[sel]
        vals = vals[np.isfinite(vals)]
        medians.append(float(np.median(vals)) if len(vals) else 0.0)
    ax_term.bar(range(len(groups)), medians, color=[colours[i % 10] for i in range(len(groups))])
    ax_term.set_xticks(range(len(groups)), labels, fontsize=8)
    ax_term.set_ylabel(f"median {term}")
    ax_term.set_title(f"{term} over the {len(common or [])} targets all reached")
    half = slab_half_width(results.grid)
    _frame_axes(ax_env, results.grid.bounds(), f"Reach boundaries at z = {height:.3f} m")
    for i, (h, m) in enumerate(groups):
        s = _slice(results, results.mask(h, m), term, height, half)
        if len(s.x) == 0:
            continue
        label = labels[i].replace("\n", " ")
        if not _boundary(ax_env, s, _lattice(s), colours[i % 10], label):
            ax_env.scatter(s.y[s.reached], s.x[s.reached], color=colours[i % 10], s=8, label=label)
    if ax_env.get_legend_handles_labels()[0]:
        ax_env.legend(fontsize=8, loc="best")
    fig.suptitle(f"Population comparison: {results.record.name}")
    fig.savefig(path, dpi=100)
    return Path(path)


def plot_histogram(results: Results, term: str, path: str | Path) -> Path:
    """Histogram of a term over reached targets, one outline per group; returns the path."""
    from matplotlib import colormaps
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.2), layout="constrained")
    ax = fig.subplots()
    cols = results.columns
    values = results.values(term)
    finite = values[cols["reached"] & np.isfinite(values)]
    bins = np.histogram_bin_edges(finite, bins=20) if len(finite) else 10
    colours = colormaps["tab10"].colors
    for i, (h, m) in enumerate(results.groups):
        vals = values[results.mask(h, m) & cols["reached"]]
        vals = vals[np.isfinite(vals)]
        if len(vals):
            ax.hist(
                vals,
                bins=bins,
                histtype="step",
                linewidth=1.8,
                color=colours[i % 10],
                label=f"{h} / {m} ({len(vals)})",
            )
    ax.set_xlabel(term if term != "cost" else "weighted cost")
    ax.set_ylabel("reached targets")
    ax.set_title(f"{term} of reached targets")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    fig.savefig(path, dpi=100)
    return Path(path)


# Entry point -----------------------------------------------------------------------------


def write_report(
    results: str | Path | Results,
    out: str | Path,
    *,
    heights: Sequence[float] | None = None,
    threshold: float | None = None,
    term: str | None = None,
    csv: bool = True,
    parquet: bool = True,
    hardest: int | None = None,
) -> Report:
    """Write the plots, summaries and exports of a study's results.

    Args:
        results: A results store (or loaded :class:`Results`).
        out: Folder (created).
        heights: Slice heights z [m]; default: the study's ``report.heights``, else
            :func:`default_heights`.
        threshold: Comfort threshold on ``term``; default: the study's
            ``report.threshold``, else the median of ``term`` over every reached target.
        term: Cost term to colour by; default: the study's ``report.term``, else
            ``discomfort`` when the study has it, else ``cost``.
        csv: Write ``results.csv``.
        parquet: Write ``results.parquet`` when pyarrow is importable.
        hardest: Hardest reachable targets listed per group; default: the study's (10).

    Returns:
        The :class:`Report`.

    Raises:
        StoreError: Not a results store.
        InvalidInput: Unknown term, bad heights or threshold, or an empty store.
    """
    res = results if isinstance(results, Results) else load_results(results)
    if len(res) == 0:
        raise InvalidInput(f"results: '{res.path}' holds no rows yet")
    settings = res.record.spec.get("report", {}) or {}
    term = term or settings.get("term") or ("discomfort" if "discomfort" in res.terms else "cost")
    res.term_column(term)  # validates
    if heights is None:
        heights = settings.get("heights") or default_heights(res.grid)
    heights = [float(h) for h in heights]
    if not heights or not all(math.isfinite(h) for h in heights):
        raise InvalidInput(f"--heights: expected finite heights [m], got {heights}")
    if threshold is None:
        threshold = settings.get("threshold")
    if threshold is None:
        vals = res.values(term)[res.columns["reached"]]
        vals = vals[np.isfinite(vals)]
        threshold = float(np.median(vals)) if len(vals) else 0.0
    if not (math.isfinite(threshold) and threshold >= 0.0):
        raise InvalidInput(f"--threshold: must be a finite number >= 0, got {threshold}")
    hardest = int(hardest or settings.get("hardest") or 10)
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    summary = summarize(res, term, float(threshold), hardest)
    summary["heights"] = heights
    files = []
    for human, method in res.groups:
        stem = f"{_safe(human)}_{_safe(method)}"
        files.append(
            plot_envelope(res, human, method, heights, term, folder / f"envelope_{stem}.png")
        )
        files.append(
            plot_comfort(
                res, human, method, heights, term, float(threshold), folder / f"comfort_{stem}.png"
            )
        )
    middle = heights[len(heights) // 2]
    files.append(plot_population(res, summary, middle, term, folder / "population.png"))
    for name in [*res.terms, "cost"]:
        files.append(plot_histogram(res, name, folder / f"hist_{_safe(name)}.png"))
    if csv:
        files.append(export_csv(res, folder / "results.csv"))
    if parquet:
        written = export_parquet(res, folder / "results.parquet")
        if written is not None:
            files.append(written)
    summary["files"] = [p.name for p in files] + ["summary.json", "summary.md"]
    (folder / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    (folder / "summary.md").write_text(summary_markdown(summary))
    files += [folder / "summary.json", folder / "summary.md"]
    return Report(folder, tuple(files), summary)


def _safe(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", text).strip("-") or "x"


__all__ = [
    "BASE_COLUMNS",
    "Report",
    "Results",
    "default_heights",
    "export_csv",
    "export_parquet",
    "load_results",
    "plot_comfort",
    "plot_envelope",
    "plot_histogram",
    "plot_population",
    "slab_half_width",
    "summarize",
    "summary_markdown",
    "write_report",
]
