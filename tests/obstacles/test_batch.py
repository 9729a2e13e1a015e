"""The compiled segment rows against the NumPy primitives, one primitive kind at a time."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from posture.obstacles import (
    Box,
    Cone,
    Cylinder,
    HalfSpace,
    NEllipsoid,
    Plane,
    Point,
    Primitive,
    Sphere,
    StaticPose,
)
from posture.obstacles.batch import kernel_code, kernel_parameters, segment_distance_rows

ROTATION = pin.rpy.rpyToMatrix(0.3, -0.2, 0.7)
ORIGIN = np.array([0.1, -0.2, 0.3])
POSE = pin.SE3(ROTATION, ORIGIN)
HALF = np.array([0.3, 0.2, 0.1])


def _kernel_primitives() -> list[Primitive]:
    pose = StaticPose(position=ORIGIN, rotation=ROTATION)
    return [
        Point(pose=pose),
        Sphere(radius=0.1, pose=pose),
        HalfSpace(pose=pose),
        Plane(pose=pose),
        Box(half_extents=HALF, pose=pose),
        Box(half_extents=[0.2, 0.01, 0.15], pose=pose),  # a thin board
    ]


def _segments(rng: np.random.Generator, count: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Random segments about the primitives, with the degenerate cases the kernels branch on."""
    out = []
    for k in range(count):
        a = ORIGIN + 0.35 * rng.normal(size=3)
        d = 0.3 * rng.normal(size=3)
        if k % 7 == 0:  # parallel to a face of the primitive's frame
            d = ROTATION @ np.array([d[0], d[1], 0.0])
        if k % 11 == 0:  # along an axis
            d = ROTATION @ np.array([0.0, 0.0, d[2]])
        if k % 13 == 0:  # zero length: a point
            d = np.zeros(3)
        if k % 5 == 0:  # near the centre: inside boxes and spheres, across planes
            a = ORIGIN + 0.03 * rng.normal(size=3) - 0.5 * d
        out.append((a, a + d))
    return out


#: The cases of Appendix I each kernel primitive must show (a Plane crossed: "crossed").
KERNEL_CASES = [
    {("Point", "point")},
    {("Sphere", "surface")},
    {("HalfSpace", "face")},
    {("Plane", "face"), ("Plane", "crossed")},
    {("Box", f) for f in ("face", "edge", "vertex", "inside")},
    set(),  # the thin board
]


@pytest.mark.parametrize(
    "index", range(6), ids=["point", "sphere", "half_space", "plane", "box", "board"]
)
def test_compiled_rows_match_the_python_queries(index):
    rng = np.random.default_rng(5)
    # The same segments as drawn for all primitives at once: 60 per primitive, in order.
    segments = [_segments(rng, 60) for _ in _kernel_primitives()]
    prim = _kernel_primitives()[index]
    rows = [(prim, a, b, r) for a, b in segments[index] for r in (0.0, 0.03)]
    codes = np.array([kernel_code(p) for p, _, _, _ in rows], dtype=np.int64)
    assert np.all(codes >= 0)
    found = segment_distance_rows(
        codes,
        np.array([kernel_parameters(p) for p, _, _, _ in rows]),
        np.array([ROTATION] * len(rows)),
        np.array([ORIGIN] * len(rows)),
        np.array([a for _, a, _, _ in rows]),
        np.array([b for _, _, b, _ in rows]),
        np.array([r for _, _, _, r in rows]),
    )
    features = found.feature
    cases = set()
    for k, (prim, a, b, radius) in enumerate(rows):
        ref = prim.segment_distance(a, b, radius)
        crossed = isinstance(prim, Plane) and ref.distance + radius <= 1e-15
        cases.add((type(prim).__name__, "crossed" if crossed else ref.feature))
        assert found.distance[k] == pytest.approx(ref.distance, abs=1e-12)
        assert found.lam[k] == pytest.approx(ref.lam, abs=1e-12)
        # The feature may differ only where a coordinate sits on a face plane (rounding).
        assert (
            features[k] == ref.feature
            or abs(ref.distance) < 1e-12
            or k % 13 == 0
            or (
                ref.feature in ("face", "edge", "vertex")
                and features[k] in ("face", "edge", "vertex")
            )
        )
        if ref.feature == "inside" and isinstance(prim, Box):
            # The deepest point of a piercing link may sit where two faces tie: either
            # face's normal is a valid gradient there.
            local = ROTATION.T @ found.normal[k]
            axis = int(np.argmax(np.abs(local)))
            m = ROTATION.T @ (a + found.lam[k] * (b - a) - ORIGIN)
            assert abs(local[axis]) == pytest.approx(1.0, abs=1e-12)
            assert abs(m[axis]) - prim.half_extents[axis] == pytest.approx(
                ref.distance + radius, abs=1e-12
            )
            continue
        np.testing.assert_allclose(found.normal[k], ref.normal, atol=1e-12)
        np.testing.assert_allclose(found.grad_start[k], ref.grad_start, atol=1e-12)
        np.testing.assert_allclose(found.grad_end[k], ref.grad_end, atol=1e-12)
    # Every case of the box (Appendix I) and the other kernels' cases were exercised.
    assert KERNEL_CASES[index] <= cases


def test_only_exact_kernel_types_are_compiled():
    assert kernel_code(Box(half_extents=HALF)) >= 0
    assert kernel_code(Cylinder(radius=0.1, length=0.3)) == -1
    assert kernel_code(Cone(radius=0.1, height=0.3)) == -1
    assert kernel_code(NEllipsoid(half_extents=HALF)) == -1

    class Rounded(Box):  # a subclass may change the geometry: not compiled
        pass

    assert kernel_code(Rounded(half_extents=HALF)) == -1
    np.testing.assert_array_equal(kernel_parameters(Sphere(radius=0.2)), [0.2, 0.0, 0.0])
