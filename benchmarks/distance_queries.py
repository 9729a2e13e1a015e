"""Segment (capsule) distance queries per second, per primitive (issue 5's speed figure).

For each primitive, 20,000 seeded random segments around it (end points uniform in a cube
of twice its size, capsule radius 2 cm): the Python method ``Primitive.segment_distance``
one query at a time, and, for the primitives with a compiled kernel (point, sphere,
half-space, plane, box), ``segment_distance_rows`` on all rows at once. Both return the
distance, the closest points and the gradients with respect to the end points.

Run: ``.venv/bin/python benchmarks/distance_queries.py [--write]``.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import time
from pathlib import Path

import numpy as np

from posture.obstacles import Box, Cone, Cylinder, Sphere
from posture.obstacles.batch import kernel_code, kernel_parameters, segment_distance_rows

RESULTS = Path(__file__).with_name("RESULTS.md")


def primitives() -> dict[str, object]:
    return {
        "box": Box(half_extents=[0.2, 0.15, 0.1]),
        "sphere": Sphere(radius=0.15),
        "cylinder": Cylinder(radius=0.1, length=0.3),
        "cone": Cone(radius=0.12, height=0.3),
    }


def measure(name: str, primitive, count: int, seed: int) -> dict[str, float]:  # noqa: ANN001
    rng = np.random.default_rng(seed)
    starts = rng.uniform(-0.4, 0.4, (count, 3))
    ends = rng.uniform(-0.4, 0.4, (count, 3))
    radius = 0.02
    python_n = min(count, 5000)
    t0 = time.perf_counter()
    python = [
        primitive.segment_distance(a, b, radius)
        for a, b in zip(starts[:python_n], ends[:python_n], strict=True)
    ]  # noqa: E501
    python_rate = python_n / (time.perf_counter() - t0)
    row = {"primitive": name, "python_per_s": python_rate, "compiled_per_s": float("nan")}
    code = kernel_code(primitive)
    if code >= 0:
        codes = np.full(count, code, dtype=np.int64)
        params = np.tile(kernel_parameters(primitive), (count, 1))
        rot = np.tile(np.eye(3), (count, 1, 1))
        org = np.zeros((count, 3))
        radii = np.full(count, radius)
        segment_distance_rows(
            codes[:10], params[:10], rot[:10], org[:10], starts[:10], ends[:10], radii[:10]
        )  # noqa: E501
        t0 = time.perf_counter()
        rows = segment_distance_rows(codes, params, rot, org, starts, ends, radii)
        row["compiled_per_s"] = count / (time.perf_counter() - t0)
        gap = max(abs(float(rows.distance[i]) - p.distance) for i, p in enumerate(python))
        row["max_difference_m"] = gap
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--write", action="store_true", help="append to benchmarks/RESULTS.md")
    args = parser.parse_args()
    rows = [measure(n, p, args.count, args.seed) for n, p in primitives().items()]
    lines = [
        "### Segment distance queries (`benchmarks/distance_queries.py`)",
        "",
        f"{dt.date.today().isoformat()}, {platform.machine()}, {os.cpu_count()} cores, "
        f"load {os.getloadavg()[0]:.1f}; capsule radius 2 cm, random segments around each "
        "primitive; distance, closest points and end-point gradients per query.",
        "",
        "| primitive | Python, one at a time [queries/s] | compiled rows [queries/s] | "
        "max difference [m] |",
        "|---|---|---|---|",
    ]
    for r in rows:
        compiled = (
            f"{r['compiled_per_s']:,.0f}" if np.isfinite(r["compiled_per_s"]) else "no kernel"
        )
        diff = f"{r['max_difference_m']:.1e}" if "max_difference_m" in r else "-"
        lines.append(f"| {r['primitive']} | {r['python_per_s']:,.0f} | {compiled} | {diff} |")
    text = "\n".join(lines)
    print(text)
    if args.write:
        with RESULTS.open("a") as fh:
            fh.write("\n" + text + "\n")


if __name__ == "__main__":
    main()
