"""Goldfarb and Idnani's dual active-set QP (the Newton-metric step's model)."""

from __future__ import annotations

import numpy as np

from posture.solvers.projection.qp import solve_qp


def _random_qp(rng: np.random.Generator, n: int, m: int):
    M = rng.normal(size=(n, n))
    Q = M @ M.T / n + 0.05 * np.eye(n)
    p = 3.0 * rng.normal(size=n)
    C = rng.normal(size=(m, n))
    # Feasible by construction: a point with slack on half of the rows.
    b = C @ rng.normal(size=n) + rng.uniform(0.0, 1.0, m) * (rng.uniform(size=m) < 0.5)
    return Q, p, C, b


def test_solve_qp_meets_the_kuhn_tucker_conditions():
    from scipy.optimize import nnls

    rng = np.random.default_rng(3)
    active_counts = []
    for _ in range(60):
        n, m = int(rng.integers(2, 16)), int(rng.integers(1, 30))
        Q, p, C, b = _random_qp(rng, n, m)
        x = solve_qp(np.linalg.inv(Q), p, C, b)
        assert x is not None
        slack = b - C @ x
        assert slack.min() >= -1e-9 * (1.0 + np.abs(b).max())
        # Stationarity with non-negative multipliers on the active rows.
        active = slack <= 1e-8 * (1.0 + np.abs(b).max())
        grad = Q @ x + p
        if active.any():
            mu, residual = nnls(C[active].T, -grad)
            assert residual <= 1e-7 * (1.0 + np.linalg.norm(grad))
        else:
            assert np.linalg.norm(grad) <= 1e-9 * (1.0 + np.linalg.norm(p))
        active_counts.append(int(active.sum()))
    assert max(active_counts) >= 3 and min(active_counts) == 0


def test_solve_qp_unconstrained_and_infeasible():
    Q = np.diag([2.0, 4.0])
    p = np.array([-2.0, 4.0])
    free = solve_qp(np.linalg.inv(Q), p, np.zeros((0, 2)), np.zeros(0))
    np.testing.assert_allclose(free, [1.0, -1.0])
    # x0 <= 0 and x0 >= 1 cannot both hold.
    rows = np.array([[1.0, 0.0], [-1.0, 0.0]])
    assert solve_qp(np.linalg.inv(Q), p, rows, np.array([0.0, -1.0])) is None


def test_solve_qp_matches_proxsuite() -> None:
    """The compiled dual active-set QP (own: ~9 us against ~200 us for a proxsuite dense
    QP set up per call, on these 13-variable Newton-step problems) gives proxsuite's
    minimiser."""
    import proxsuite

    rng = np.random.default_rng(4)
    for n, m in ((5, 3), (13, 15), (13, 40)):
        a = rng.normal(size=(n, n))
        hess = a @ a.T + n * np.eye(n)
        grad = rng.normal(size=n) * 3.0
        cons = rng.normal(size=(m, n))
        cons /= np.linalg.norm(cons, axis=1)[:, None]
        upper = rng.random(m) * 0.1
        rows = np.vstack([cons, np.eye(n), -np.eye(n)])
        bounds = np.concatenate([upper, 0.3 * np.ones(n), 0.3 * np.ones(n)])
        mine = solve_qp(np.linalg.inv(hess), grad, rows, bounds)
        qp = proxsuite.proxqp.dense.QP(n, 0, m + n)
        qp.settings.eps_abs = 1e-11
        qp.settings.verbose = False
        box = np.vstack([cons, np.eye(n)])
        qp.init(
            hess, grad, None, None, box,
            np.concatenate([-1e20 * np.ones(m), -0.3 * np.ones(n)]),
            np.concatenate([upper, 0.3 * np.ones(n)]),
        )  # fmt: skip
        qp.solve()
        assert mine is not None
        np.testing.assert_allclose(mine, qp.results.x, atol=1e-8)
