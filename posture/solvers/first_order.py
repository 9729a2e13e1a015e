"""The compiled kernels of the first-order check (:mod:`posture.solvers.optimality`).

``_first_order`` estimates the multipliers of the active rows at a returned posture and
measures the Lagrangian's projected gradient; ``_nnls`` is Lawson and Hanson's nonnegative
least squares. A kernel module of its own (``posture.jit.SOURCES``): editing the check's
Python does not make the ahead-of-time extension stale.
"""

from __future__ import annotations

import math

import numpy as np

from posture.jit import B1, F1, F2, I1, F
from posture.jit import jit as _jit


@_jit(export=(F1, F1, F1, F1, F2, F1, I1, F1, F2, B1, F, F))
def _first_order(grad, x, lo, hi, ball_d, ball_r, ball_k, ball_tol, rows, free, tol, penalty):  # noqa: ANN001, ANN202
    """The residual, the target shift and the number of active columns (module docstring).

    Columns: per ball goal J_r^T u (multiplier >= 0) and J_r^T t_j for the tangents t_j of
    the Householder frame of u = r / ||r|| (free, with Tikhonov rows ``penalty``), then
    ``rows`` (>= 0 unless ``free``), then the bounds within ``tol * scale`` of x (>= 0).
    """
    n = x.shape[0]
    scale = 1.0
    for i in range(n):
        scale = max(scale, abs(grad[i]))
    band = tol * scale
    n_ball = ball_d.shape[1]
    n_rows = rows.shape[1]
    n_bounds = 0
    for i in range(n):
        if x[i] - lo[i] <= band:
            n_bounds += 1
        if hi[i] - x[i] <= band:
            n_bounds += 1
    k = n_ball + n_rows + n_bounds
    basis = np.zeros((n, k))
    signed = np.ones(k, dtype=np.bool_)  # multiplier >= 0
    tangent = np.zeros(k, dtype=np.bool_)
    start = 0
    for b in range(ball_k.shape[0]):
        m = ball_k[b]
        r = ball_r[start : start + m]
        radius = math.sqrt(np.sum(r * r))
        # Householder: H = I - 2 v v^T / v^T v with v = u + sign(u_0) e_0 maps e_0 to
        # -sign(u_0) u; its other columns are orthonormal tangents of u.
        v = r / radius
        sign = 1.0 if v[0] >= 0.0 else -1.0
        v[0] += sign
        vv = np.sum(v * v)
        for j in range(m):
            col = start + j
            if j == 0:
                frame = r / radius
            else:
                frame = -2.0 * v[j] / vv * v
                frame[j] += 1.0
            for i in range(n):
                s = 0.0
                for a in range(m):
                    s += ball_d[i, start + a] * frame[a]
                basis[i, col] = s
            if j > 0:
                signed[col] = False
                tangent[col] = True
        start += m
    for c in range(n_rows):
        for i in range(n):
            basis[i, n_ball + c] = rows[i, c]
        signed[n_ball + c] = not free[c]
    c = n_ball + n_rows
    for i in range(n):
        if x[i] - lo[i] <= band:
            basis[i, c] = -1.0
            c += 1
        if hi[i] - x[i] <= band:
            basis[i, c] = 1.0
            c += 1
    # Unit columns (zero ones dropped), Tikhonov rows on the tangents, then the fit.
    norms = np.zeros(k)
    count = 0
    for j in range(k):
        norms[j] = math.sqrt(np.sum(basis[:, j] ** 2))
    top = 0.0
    for j in range(k):
        top = max(top, norms[j])
    use = np.zeros(k, dtype=np.bool_)
    for j in range(k):
        use[j] = norms[j] > 1e-12 * max(1.0, top)
        if use[j]:
            count += 1
    idx = np.flatnonzero(use)
    n_tan = 0
    for j in idx:
        if tangent[j]:
            n_tan += 1
    a = np.zeros((n + n_tan, idx.size))
    rhs = np.zeros(n + n_tan)
    for i in range(n):
        rhs[i] = -grad[i]
    t = 0
    for col in range(idx.size):
        j = idx[col]
        for i in range(n):
            a[i, col] = basis[i, j] / norms[j]
        if tangent[j]:
            a[n + t, col] = penalty
            t += 1
    lam_used = _nnls(a, rhs, signed[idx])
    lam = np.zeros(k)
    for col in range(idx.size):
        lam[idx[col]] = lam_used[col] / norms[idx[col]]
    # The Lagrangian's gradient without the bounds, projected onto the box.
    residual = 0.0
    for i in range(n):
        g = grad[i]
        for j in range(n_ball + n_rows):
            g += basis[i, j] * lam[j]
        p = min(max(x[i] - g, lo[i]), hi[i]) - x[i]
        residual = max(residual, abs(p))
    residual /= scale
    # Target shift of each ball goal whose tangential multipliers matter.
    shift = 0.0
    start = 0
    for b in range(ball_k.shape[0]):
        m = ball_k[b]
        r = ball_r[start : start + m]
        radius = math.sqrt(np.sum(r * r))
        part = 0.0
        for i in range(n):
            s = 0.0
            for j in range(1, m):
                s += basis[i, start + j] * lam[start + j]
            part = max(part, abs(s))
        if part > tol * scale:
            nu_u = lam[start]
            tangential = 0.0
            for j in range(1, m):
                tangential += lam[start + j] ** 2
            norm = math.sqrt(nu_u * nu_u + tangential)
            gap = math.sqrt((1.0 - nu_u / norm) ** 2 + tangential / norm**2)
            shift = max(shift, radius * gap / ball_tol[b])
        start += m
    return residual, shift, count


@_jit
def _householder(a, col, start, v):  # noqa: ANN001, ANN202
    """The Householder vector v (rows start..) that zeroes a[start+1:, col]; its beta."""
    m = a.shape[0]
    norm = 0.0
    for i in range(start, m):
        norm += a[i, col] * a[i, col]
    norm = math.sqrt(norm)
    for i in range(m):
        v[i] = 0.0
    if norm == 0.0:
        return 0.0
    alpha = -norm if a[start, col] >= 0.0 else norm
    for i in range(start, m):
        v[i] = a[i, col]
    v[start] -= alpha
    vv = 0.0
    for i in range(start, m):
        vv += v[i] * v[i]
    return 0.0 if vv == 0.0 else 2.0 / vv


@_jit
def _reflect(a, v, beta, start, first_col):  # noqa: ANN001, ANN202
    """a[start:, first_col:] -= beta v (v^T a) (one Householder reflection)."""
    m, k = a.shape
    for j in range(first_col, k):
        s = 0.0
        for i in range(start, m):
            s += v[i] * a[i, j]
        s *= beta
        for i in range(start, m):
            a[i, j] -= s * v[i]


@_jit
def _lstsq(a, b):  # noqa: ANN001, ANN202
    """Minimum-norm least squares min ||a x - b||_2, (k,): ``np.linalg.lstsq`` without LAPACK.

    Householder QR with column pivoting (rank to 1e-13 of the largest pivot), then for a
    rank-deficient a the minimum-norm solution of R_11 y_1 + R_12 y_2 = c from the QR of
    [R_11 R_12]^T (a complete orthogonal decomposition). numba's ``lstsq`` would load
    SciPy's LAPACK bindings (0.2 s) at the first solve of a process.
    """
    m, k = a.shape
    w = np.empty((m, k + 1))
    for i in range(m):
        for j in range(k):
            w[i, j] = a[i, j]
        w[i, k] = b[i]
    perm = np.arange(k)
    norms = np.zeros(k)
    for j in range(k):
        for i in range(m):
            norms[j] += w[i, j] * w[i, j]
    v = np.empty(m)
    steps = min(m, k)
    rank = 0
    top = 0.0
    for p in range(steps):
        # The remaining column of largest norm first.
        best, pick = -1.0, p
        for j in range(p, k):
            s = 0.0
            for i in range(p, m):
                s += w[i, j] * w[i, j]
            norms[j] = s
            if s > best:
                best, pick = s, j
        if pick != p:
            for i in range(m):
                w[i, p], w[i, pick] = w[i, pick], w[i, p]
            perm[p], perm[pick] = perm[pick], perm[p]
        beta = _householder(w, p, p, v)
        _reflect(w, v, beta, p, p)
        d = abs(w[p, p])
        if p == 0:
            top = d
        if d <= 1e-13 * top or d == 0.0:
            break
        rank += 1
    y = np.zeros(k)
    if rank == 0:
        return y
    c = w[:rank, k].copy()
    if rank == k:
        for i in range(rank - 1, -1, -1):
            s = c[i]
            for j in range(i + 1, k):
                s -= w[i, j] * y[j]
            y[i] = s / w[i, i]
    else:
        # S = R[:rank, :] (rank x k); S^T = Q2 R2; y = Q2 [R2^-T c; 0].
        st = np.zeros((k, rank))
        for i in range(rank):
            for j in range(i, k):
                st[j, i] = w[i, j]
        betas = np.zeros(rank)
        vs = np.zeros((rank, k))
        u = np.empty(k)
        for p in range(rank):
            beta = _householder(st, p, p, u)
            _reflect(st, u, beta, p, p)
            betas[p] = beta
            vs[p] = u
        z = np.zeros(k)
        for i in range(rank):
            s = c[i]
            for j in range(i):
                s -= st[j, i] * z[j]
            z[i] = s / st[i, i]
        for p in range(rank - 1, -1, -1):
            s = 0.0
            for i in range(p, k):
                s += vs[p, i] * z[i]
            s *= betas[p]
            for i in range(p, k):
                z[i] -= s * vs[p, i]
        y = z
    x = np.zeros(k)
    for j in range(k):
        x[perm[j]] = y[j]
    return x


@_jit(export=(F2, F1, B1))
def _nnls(a, b, signed):  # noqa: ANN001, ANN202
    """Min ||a x - b||_2 s.t. x_j >= 0 where ``signed`` (Lawson and Hanson), (k,).

    First the unconstrained least squares, kept when it has the signs; the unsigned entries
    stay in the passive set.
    """
    k = a.shape[1]
    if k == 0:
        return np.zeros(0)
    x = _lstsq(a, b)
    ok = True
    for j in range(k):
        if signed[j] and x[j] < 0.0:
            ok = False
    if ok:
        return x
    passive = ~signed
    x = np.zeros(k)
    if passive.any():
        idx = np.flatnonzero(passive)
        sol = _lstsq(np.ascontiguousarray(a[:, idx]), b)
        for c in range(idx.size):
            x[idx[c]] = sol[c]
    top = 1.0
    for j in range(k):
        for i in range(a.shape[0]):
            top = max(top, abs(a[i, j]))
    bmax = 1.0
    for i in range(b.shape[0]):
        bmax = max(bmax, abs(b[i]))
    tol = 1e-12 * top * bmax
    for _ in range(3 * k + 10):
        w = np.ascontiguousarray(a.T) @ (b - a @ x)
        best, pick = tol, -1
        for j in range(k):
            if not passive[j] and w[j] > best:
                best, pick = w[j], j
        if pick < 0:
            break
        passive[pick] = True
        for _ in range(k + 1):
            idx = np.flatnonzero(passive)
            sol = _lstsq(np.ascontiguousarray(a[:, idx]), b)
            z = np.zeros(k)
            for c in range(idx.size):
                z[idx[c]] = sol[c]
            alpha = np.inf
            for j in idx:
                if signed[j] and z[j] <= 0.0:
                    alpha = min(alpha, x[j] / (x[j] - z[j]))
            if alpha == np.inf:
                x = z
                break
            x = x + alpha * (z - x)
            for j in range(k):
                if signed[j] and x[j] <= 1e-15:
                    passive[j] = False
                    x[j] = 0.0
    return x
