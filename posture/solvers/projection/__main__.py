"""``python -m posture.solvers.projection``: make the kernels ready (``make install``).

Builds the extension of the exported kernels ahead of time (:mod:`posture.aot`) and checks
it with a test solve in a fresh process; if the build fails, or with ``--jit``, compiles the
kernels with numba's JIT instead (cached on disk) by one solve. ``--both`` does the two: the
JIT cache serves the kernels the extension does not export (tests, direct calls).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

_CHECK = (
    "import posture, posture.jit as j; "
    "r = posture.solve(posture.Task.from_toml('reach_right_hand')); "
    "print(j.backend(), j.status().reason, r.reached)"
)


def warm(verbose: bool = True) -> float:
    """Compile the kernels with the JIT (numba caches them on disk) by one solve; seconds."""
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


def check_extension() -> str:
    """A test solve in a fresh process; returns its ``backend reason reached`` line."""
    env = dict(os.environ)
    env.pop("POSTURE_KERNELS", None)
    out = subprocess.run(
        [sys.executable, "-c", _CHECK], env=env, capture_output=True, text=True, check=True
    )
    return out.stdout.strip()


def main(argv: list[str] | None = None) -> int:
    """Build (and check) the extension, or warm the JIT; returns the exit status."""
    from posture import aot

    parser = argparse.ArgumentParser(description="Make posture's kernels ready.")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--jit", action="store_true", help="only the JIT cache, no extension")
    group.add_argument("--both", action="store_true", help="the extension and the JIT cache")
    args = parser.parse_args(argv)
    if not args.jit:
        if aot.main([]) == 0:
            line = check_extension()
            print(f"test solve on the extension: {line}", flush=True)
            if not line.startswith("aot ") or not line.endswith(" True"):
                print("the extension is not used; the JIT runs", file=sys.stderr)
                args.both = True
        else:
            args.both = True
    if args.jit or args.both:
        os.environ["POSTURE_KERNELS"] = "jit"
        warm()
    return 0


if __name__ == "__main__":
    sys.exit(main())
