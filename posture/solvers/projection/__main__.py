"""``python -m posture.solvers.projection``: compile the kernels once (``make install``)."""

from __future__ import annotations

import time


def warm(verbose: bool = True) -> float:
    """Compile the kernels (numba caches them on disk) by one solve; returns the seconds."""
    from posture.solvers import solve
    from posture.task import Task

    if verbose:
        print("compiling posture's solver kernels with numba (once per install)...", flush=True)
    t0 = time.perf_counter()
    result = solve(Task.from_toml("reach_right_hand"))
    elapsed = time.perf_counter() - t0
    if verbose:
        state = "reached" if result.reached else "NOT reached"
        print(f"solver kernels ready in {elapsed:.1f} s (test solve {state})", flush=True)
    return elapsed


if __name__ == "__main__":
    warm()
