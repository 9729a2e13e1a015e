"""Start-up time: ``import posture``, the first solve after it, and ``posture solve``.

Every figure is the wall time of a fresh subprocess (warm disk cache, warm numba cache),
median of ``--runs`` runs; the runs of the trees and measurements are interleaved (A B A B)
so that the load of the shared machine falls on all of them alike. Measured:

- ``import``: ``python -c "import posture"``, the whole process [s];
- ``first solve``: in ``python -c``, ``posture.solve`` of ``reach_right_hand`` timed inside
  the process after ``import posture`` and ``Task.from_toml`` [ms] (with the time of
  ``from_toml`` and of a second solve);
- ``cli``: ``posture solve reach_right_hand`` (``python -m posture.cli``), the whole
  process, output discarded [s].

The processes' CPU time (user + system) is given beside the wall time of ``import`` and
``cli``: on a loaded machine the wall time grows with the load, the CPU time much less.

Each subprocess also reports the kernel back-end it ran on (:func:`posture.jit.backend`,
``aot`` or ``jit``). ``--trees`` compares source trees (each put first on ``PYTHONPATH``):
a branch against main, say. ``--backends aot,jit`` compares the back-ends of one tree by
``POSTURE_KERNELS``. The load average is printed before and after.

Run: ``.venv/bin/python benchmarks/start_time.py [--runs 5] [--trees . /path/to/main]
[--backends auto,jit]``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

TASK = "reach_right_hand"

FIRST_SOLVE = f"""
import json, time
t0 = time.perf_counter()
import posture
t1 = time.perf_counter()
task = posture.Task.from_toml({TASK!r})
t2 = time.perf_counter()
result = posture.solve(task)
t3 = time.perf_counter()
posture.solve(task)
t4 = time.perf_counter()
assert result.reached
print(json.dumps({{"import": t1 - t0, "from_toml": t2 - t1, "first": t3 - t2,
                  "second": t4 - t3}}))
"""

BACKEND = """
try:
    from posture.jit import backend
except ImportError:  # a tree before the AOT back-end
    print("jit")
else:
    print(backend())
"""


def _env(tree: str, kernels: str) -> dict[str, str]:
    env = dict(os.environ)
    tree = str(Path(tree).resolve())
    env["PYTHONPATH"] = os.pathsep.join([tree, env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env.pop("POSTURE_KERNELS", None)
    if kernels != "auto":
        env["POSTURE_KERNELS"] = kernels
    return env


def _run(cmd: list[str], env: dict[str, str]) -> subprocess.CompletedProcess:
    # In the tree: ``-c`` and ``-m`` put the working directory first on sys.path.
    cwd = env["PYTHONPATH"].split(os.pathsep)[0]
    return subprocess.run(cmd, env=env, cwd=cwd, check=True, capture_output=True, text=True)


def _cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _wall(cmd: list[str], env: dict[str, str]) -> tuple[float, float]:
    """Wall time and CPU time (user + system) of a subprocess [s]."""
    c0, t0 = _cpu(), time.perf_counter()
    _run(cmd, env)
    return time.perf_counter() - t0, _cpu() - c0


def _first_solve(env: dict[str, str]) -> dict:
    out = _run([sys.executable, "-c", FIRST_SOLVE], env)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _backend(env: dict[str, str]) -> str:
    code = BACKEND + "import posture; print(posture.__file__)\n"
    backend, where = _run([sys.executable, "-c", code], env).stdout.split()
    assert Path(where).is_relative_to(env["PYTHONPATH"].split(os.pathsep)[0]), where
    return backend


def _bytecode(tree: str) -> str:
    """Whether posture's modules of a tree have fresh pyc files (``make install`` writes them)."""
    sources = list((Path(tree) / "posture").rglob("*.py"))
    fresh = 0
    for src in sources:
        pyc = Path(importlib.util.cache_from_source(str(src)))
        fresh += pyc.exists() and pyc.stat().st_mtime >= src.stat().st_mtime
    return f"{fresh}/{len(sources)} posture modules with fresh pyc files"


def _load() -> str:
    try:
        return " ".join(f"{v:.2f}" for v in os.getloadavg())
    except OSError:  # pragma: no cover - not on every platform
        return "n/a"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--trees", nargs="+", default=[str(Path(__file__).parents[1])])
    parser.add_argument("--backends", default="auto", help="auto, aot, jit (comma-separated)")
    args = parser.parse_args()
    configs = [(t, b) for t in args.trees for b in args.backends.split(",")]
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores, load {_load()}")
    write = os.environ.get("PYTHONDONTWRITEBYTECODE")
    for tree in args.trees:
        print(f"{tree}: {_bytecode(tree)} (PYTHONDONTWRITEBYTECODE={write})")
    cli = [sys.executable, "-m", "posture.cli", "solve", TASK]
    rows: dict[tuple[str, str], dict[str, list[float]]] = {c: {} for c in configs}
    for config in configs:  # compile or load once, outside the runs
        _first_solve(_env(*config))
    for _ in range(args.runs):
        for config in configs:
            env = _env(*config)
            row = rows[config]
            wall, cpu = _wall([sys.executable, "-c", "import posture"], env)
            row.setdefault("import", []).append(wall)
            row.setdefault("import_cpu", []).append(cpu)
            inner = _first_solve(env)
            for key in ("from_toml", "first", "second"):
                row.setdefault(key, []).append(inner[key])
            wall, cpu = _wall(cli, env)
            row.setdefault("cli", []).append(wall)
            row.setdefault("cli_cpu", []).append(cpu)
    print(f"load after: {_load()}; median of {args.runs} runs")
    print()
    print(
        "| tree | kernels | back-end | import posture [s] (CPU) | from_toml [ms] "
        "| first solve [ms] | second solve [ms] | posture solve (CLI) [s] (CPU) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for (tree, kernels), row in rows.items():
        med = {k: statistics.median(v) for k, v in row.items()}
        print(
            f"| {tree} | {kernels} | {_backend(_env(tree, kernels))} "
            f"| {med['import']:.3f} ({med['import_cpu']:.3f}) "
            f"| {1e3 * med['from_toml']:.1f} | {1e3 * med['first']:.1f} "
            f"| {1e3 * med['second']:.2f} | {med['cli']:.3f} ({med['cli_cpu']:.3f}) |"
        )


if __name__ == "__main__":
    main()
