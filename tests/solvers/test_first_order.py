"""The first-order check's kernels: a LAPACK-free minimum-norm least squares."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from posture.solvers.first_order import _lstsq


@pytest.mark.parametrize("seed", range(4))
def test_lstsq_is_numpys_minimum_norm_solution(seed: int) -> None:
    """Tall, wide, rank-deficient and badly scaled systems: numpy.linalg.lstsq's answer."""
    rng = np.random.default_rng(seed)
    for trial in range(60):
        m, k = int(rng.integers(1, 12)), int(rng.integers(1, 10))
        a = rng.normal(size=(m, k))
        if trial % 3 == 0 and k > 1:
            a[:, -1] = 2.0 * a[:, 0]  # rank-deficient: the minimum-norm solution counts
        if trial % 5 == 0:
            a[:, : k // 2] *= 1e-3
        b = rng.normal(size=m)
        expected = np.linalg.lstsq(a, b, rcond=None)[0]
        got = _lstsq(np.ascontiguousarray(a), b)
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


def test_the_first_solve_needs_no_scipy() -> None:
    """numba's np.linalg would import SciPy's LAPACK bindings (0.2 s) at the first check."""
    import subprocess

    code = (
        "import sys, posture; t = posture.Task.from_toml('reach_right_hand'); "
        "r = posture.solve(t); print(r.status, 'scipy' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["converged", "False"]
