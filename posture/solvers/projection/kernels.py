r"""The compiled back-end of the projection method: numba kernels, one call per solve.

For fused tasks (frame point targets, joint quadratic costs) everything runs in machine
code: the kinematic chains of the goal frames, the merit with its gradient and exact
Hessian (``_merit``, the function of :class:`~posture.solvers.projection.merit.NewtonMerit`),
projected Newton (``_projected_newton``, the compiled
:func:`~posture.solvers.projection.newton.projected_newton`), the method of multipliers
(``_multipliers``, the compiled
:func:`~posture.solvers.projection.multipliers.method_of_multipliers` with the Newton
schedule), the SQP predictor (:func:`predict`) and the feasibility-first fallback
(:func:`solve`). Cholesky factorisations (:func:`cholesky`, :func:`cholesky_apply`) serve
the QP of :mod:`~posture.solvers.projection.qp` too.

Own kinematics: a Pinocchio call from compiled code is not possible, so the chains are read
from the Pinocchio model (joint placements, axes, frame placements) when a task is compiled
(:func:`native_chains`); joints: revolute and prismatic about any axis. Every kernel takes
arrays and tuples of arrays only and releases the GIL (:func:`posture.jit.jit`).

Status codes of :func:`solve`: 0 ``kkt``, 1 ``max_iterations``, 2 ``no_descent``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from posture.humans.joints import AXES, PRISMATIC_JOINTS, REVOLUTE_JOINTS
from posture.jit import B1, B2, F1, F2, F3, I1, B, F, I
from posture.jit import jit as _jit

# Argument types of the exported kernels (posture.jit; docs/design/start.md).
_MODEL = (I1, I1, F2, F3, F2, I1, F1, I1, F2, B2)
_GOALS = (F2, F1, B1, F1, F1)
_QUAD = (F2, F2, F2)
_WORK = (F3, F2, F2, F1, F2, F2, F2)

STATUS = ("kkt", "max_iterations", "no_descent")

_REVOLUTE, _PRISMATIC = 0, 1


@dataclass(frozen=True)
class Chains:
    """The kinematic tree of some frames, as flat arrays for the compiled kernels.

    The joints are the union of the frames' supports, parents first (``m`` of them).

    Attributes:
        parent: Index of each joint's parent in this list, -1 for the model root, (m,).
        kind: 0 revolute, 1 prismatic, (m,).
        axis: Joint axis in the joint frame, (m, 3).
        rotation: Joint placement in its parent, rotation, (m, 3, 3).
        translation: Joint placement in its parent, translation [m], (m, 3).
        q_index: Index of each joint in q, (m,).
        frame_joint: Index (in this list) of each frame's parent joint, (k,).
        frame_offset: Frame origin in its parent joint's frame [m], (k, 3).
        ancestor: ``ancestor[f, j]`` is True if joint j moves frame f, (k, m).
    """

    parent: np.ndarray
    kind: np.ndarray
    axis: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    q_index: np.ndarray
    frame_joint: np.ndarray
    frame_offset: np.ndarray
    ancestor: np.ndarray


def native_chains(model: pin.Model, frame_ids: list[int]) -> Chains | None:
    """The chains of the given frames, or None if a joint on them is not supported."""
    joints: set[int] = set()
    for fid in frame_ids:
        joints.update(list(model.supports[model.frames[fid].parentJoint])[1:])
    order = sorted(joints)  # Pinocchio numbers parents before children
    where = {j: i for i, j in enumerate(order)}
    m = len(order)
    parent = np.full(m, -1, dtype=np.int64)
    kind = np.zeros(m, dtype=np.int64)
    axis = np.zeros((m, 3))
    rotation = np.zeros((m, 3, 3))
    translation = np.zeros((m, 3))
    q_index = np.zeros(m, dtype=np.int64)
    for i, j in enumerate(order):
        name = model.joints[j].shortname()
        if model.nqs[j] != 1 or model.nvs[j] != 1:
            return None
        if name in REVOLUTE_JOINTS[:3]:
            kind[i], axis[i] = _REVOLUTE, AXES[name[-1]]
        elif name in PRISMATIC_JOINTS[:3]:
            kind[i], axis[i] = _PRISMATIC, AXES[name[-1]]
        elif name == "JointModelRevoluteUnaligned":
            kind[i], axis[i] = _REVOLUTE, model.joints[j].extract().axis
        elif name == "JointModelPrismaticUnaligned":
            kind[i], axis[i] = _PRISMATIC, model.joints[j].extract().axis
        else:
            return None
        p = model.parents[j]
        parent[i] = where.get(p, -1)
        if p != 0 and p not in where:  # pragma: no cover - supports are closed upward
            return None
        placement = model.jointPlacements[j]
        rotation[i] = placement.rotation
        translation[i] = placement.translation
        q_index[i] = model.idx_qs[j]
    k = len(frame_ids)
    frame_joint = np.zeros(k, dtype=np.int64)
    frame_offset = np.zeros((k, 3))
    ancestor = np.zeros((k, m), dtype=np.bool_)
    for f, fid in enumerate(frame_ids):
        frame = model.frames[fid]
        frame_joint[f] = where[frame.parentJoint]
        frame_offset[f] = frame.placement.translation
        for j in list(model.supports[frame.parentJoint])[1:]:
            ancestor[f, where[j]] = True
    return Chains(
        parent, kind, axis, rotation, translation, q_index, frame_joint, frame_offset, ancestor
    )


# ----------------------------------------------------------------------------- kinematics


@_jit
def _forward(q, parent, kind, axis, rotation, translation, o_rot, o_pos, o_axis):  # noqa: ANN001, ANN202
    """World placements and axes of the chain joints at the joint values q (m,)."""
    m = parent.shape[0]
    r0 = np.empty((3, 3))
    for i in range(m):
        p = parent[i]
        # r0 = R_parent @ M_R, p0 = p_parent + R_parent @ M_p
        for a in range(3):
            for b in range(3):
                s = 0.0
                for c in range(3):
                    pr = (1.0 if a == c else 0.0) if p < 0 else o_rot[p, a, c]
                    s += pr * rotation[i, c, b]
                r0[a, b] = s
            s = 0.0 if p < 0 else o_pos[p, a]
            for c in range(3):
                pr = (1.0 if a == c else 0.0) if p < 0 else o_rot[p, a, c]
                s += pr * translation[i, c]
            o_pos[i, a] = s
        ax, ay, az = axis[i, 0], axis[i, 1], axis[i, 2]
        for a in range(3):
            o_axis[i, a] = r0[a, 0] * ax + r0[a, 1] * ay + r0[a, 2] * az
        if kind[i] == _REVOLUTE:
            c = math.cos(q[i])
            s = math.sin(q[i])
            t = 1.0 - c
            # Rodrigues: rot = c I + s [a]x + t a a^T
            e00, e01, e02 = c + t * ax * ax, t * ax * ay - s * az, t * ax * az + s * ay
            e10, e11, e12 = t * ay * ax + s * az, c + t * ay * ay, t * ay * az - s * ax
            e20, e21, e22 = t * az * ax - s * ay, t * az * ay + s * ax, c + t * az * az
            for a in range(3):
                x0, x1, x2 = r0[a, 0], r0[a, 1], r0[a, 2]
                o_rot[i, a, 0] = x0 * e00 + x1 * e10 + x2 * e20
                o_rot[i, a, 1] = x0 * e01 + x1 * e11 + x2 * e21
                o_rot[i, a, 2] = x0 * e02 + x1 * e12 + x2 * e22
        else:
            for a in range(3):
                o_pos[i, a] += o_axis[i, a] * q[i]
                for b in range(3):
                    o_rot[i, a, b] = r0[a, b]


@_jit
def _frame_jacobian(
    f, var, kind, frame_joint, frame_offset, ancestor, o_rot, o_pos, o_axis, pos, jac
):  # noqa: ANN001, ANN202, E501
    """Frame origin (3,) and its Jacobian over the variables, linear then angular, (6, n)."""
    j = frame_joint[f]
    for a in range(3):
        pos[a] = (
            o_pos[j, a]
            + o_rot[j, a, 0] * frame_offset[f, 0]
            + o_rot[j, a, 1] * frame_offset[f, 1]
            + o_rot[j, a, 2] * frame_offset[f, 2]
        )
    n = var.shape[0]
    for v in range(n):
        i = var[v]
        if i < 0 or not ancestor[f, i]:
            for a in range(6):
                jac[a, v] = 0.0
            continue
        wx, wy, wz = o_axis[i, 0], o_axis[i, 1], o_axis[i, 2]
        if kind[i] == _REVOLUTE:
            dx, dy, dz = pos[0] - o_pos[i, 0], pos[1] - o_pos[i, 1], pos[2] - o_pos[i, 2]
            jac[0, v] = wy * dz - wz * dy
            jac[1, v] = wz * dx - wx * dz
            jac[2, v] = wx * dy - wy * dx
            jac[3, v] = wx
            jac[4, v] = wy
            jac[5, v] = wz
        else:
            jac[0, v] = wx
            jac[1, v] = wy
            jac[2, v] = wz
            jac[3, v] = 0.0
            jac[4, v] = 0.0
            jac[5, v] = 0.0


@_jit
def _add_curvature(h, jac, vx, vy, vz, scale):  # noqa: ANN001, ANN202
    """Add scale * d^2(v . x)/dx^2 to h (Kinematics.point_hessian_dot); parents first.

    Entry (a, b), a <= b, is w_a . (J_b x v).
    """
    n = h.shape[0]
    for b in range(n):
        cx = jac[1, b] * vz - jac[2, b] * vy
        cy = jac[2, b] * vx - jac[0, b] * vz
        cz = jac[0, b] * vy - jac[1, b] * vx
        for a in range(b + 1):
            e = scale * (jac[3, a] * cx + jac[4, a] * cy + jac[5, a] * cz)
            h[a, b] += e
            if a != b:
                h[b, a] += e


# ----------------------------------------------------------------------------- merit


@_jit
def _merit(x, want_h, mode, model, goals, quad, lam, mu, work, g, h):  # noqa: ANN001, ANN202
    """Merit value; gradient into g (n,) and, with want_h, the Hessian into h (n, n).

    ``mode`` 0: soft goals, quadratic costs and the hard goals' augmented-Lagrangian ball
    terms (``merit.NewtonMerit``). ``mode`` 1: the feasibility problem, hard goals as
    unit-weight soft goals and nothing else (``merit.FeasibilityMerit`` without its 1e-9 I).
    """
    parent, kind, axis, rotation, translation, var, q = model[:7]
    frame_joint, frame_offset, ancestor = model[7:10]
    target, weight, hard, radius, exact_within = goals
    centre, below, above = quad
    o_rot, o_pos, o_axis, pos, jac, de = work[0], work[1], work[2], work[3], work[4], work[5]
    n = x.shape[0]
    for v in range(n):
        if var[v] >= 0:
            q[var[v]] = x[v]
    _forward(q, parent, kind, axis, rotation, translation, o_rot, o_pos, o_axis)
    f = 0.0
    for a in range(n):
        g[a] = 0.0
    if want_h:
        for a in range(n):
            for b in range(n):
                h[a, b] = 0.0
    if mode == 0:
        for t in range(centre.shape[0]):
            for a in range(n):
                d = x[a] - centre[t, a]
                w = below[t, a] if d < 0.0 else above[t, a]
                f += w * d * d
                g[a] += 2.0 * w * d
                if want_h:
                    h[a, a] += 2.0 * w
    for k in range(target.shape[0]):
        is_hard = hard[k]
        if mode == 1 and not is_hard:
            continue
        if mode == 0 and not is_hard and weight[k] == 0.0:
            continue
        _frame_jacobian(
            k, var, kind, frame_joint, frame_offset, ancestor, o_rot, o_pos, o_axis, pos, jac
        )
        rx, ry, rz = pos[0] - target[k, 0], pos[1] - target[k, 1], pos[2] - target[k, 2]
        if mode == 1 or not is_hard:
            wk = 1.0 if mode == 1 else weight[k]
            f += wk * (rx * rx + ry * ry + rz * rz)
            for a in range(n):
                g[a] += 2.0 * wk * (jac[0, a] * rx + jac[1, a] * ry + jac[2, a] * rz)
            if want_h:
                for a in range(n):
                    for b in range(a, n):
                        e = (
                            2.0
                            * wk
                            * (
                                jac[0, a] * jac[0, b]
                                + jac[1, a] * jac[1, b]
                                + jac[2, a] * jac[2, b]
                            )
                        )
                        h[a, b] += e
                        if a != b:
                            h[b, a] += e
                _add_curvature(h, jac, rx, ry, rz, 2.0 * wk)
            continue
        norm = math.sqrt(rx * rx + ry * ry + rz * rz)
        rad = radius[k]
        if norm <= rad:
            if want_h:
                for a in range(n):
                    for b in range(a, n):
                        e = mu * (
                            jac[0, a] * jac[0, b] + jac[1, a] * jac[1, b] + jac[2, a] * jac[2, b]
                        )
                        h[a, b] += e
                        if a != b:
                            h[b, a] += e
            continue
        ux, uy, uz = rx / norm, ry / norm, rz / norm
        s = rad / norm
        ex, ey, ez = rx * (1.0 - s), ry * (1.0 - s), rz * (1.0 - s)
        wx = lam[k, 0] + mu * ex
        wy = lam[k, 1] + mu * ey
        wz = lam[k, 2] + mu * ez
        f += lam[k, 0] * ex + lam[k, 1] * ey + lam[k, 2] * ez
        f += 0.5 * mu * (ex * ex + ey * ey + ez * ez)
        # de = (1 - s) Jp + s u (u^T Jp): the ball residual's Jacobian, (3, n).
        for a in range(n):
            ujp = ux * jac[0, a] + uy * jac[1, a] + uz * jac[2, a]
            de[0, a] = (1.0 - s) * jac[0, a] + s * ux * ujp
            de[1, a] = (1.0 - s) * jac[1, a] + s * uy * ujp
            de[2, a] = (1.0 - s) * jac[2, a] + s * uz * ujp
            g[a] += de[0, a] * wx + de[1, a] * wy + de[2, a] * wz
        if not want_h:
            continue
        for a in range(n):
            for b in range(a, n):
                e = mu * (de[0, a] * de[0, b] + de[1, a] * de[1, b] + de[2, a] * de[2, b])
                h[a, b] += e
                if a != b:
                    h[b, a] += e
        if norm < exact_within[k]:
            uw = ux * wx + uy * wy + uz * wz
            px, py, pz = wx - ux * uw, wy - uy * uw, wz - uz * uw
            c = rad / (norm * norm)
            # ball = c (uw (I - u u^T) + p u^T + u p^T), h += Jp^T ball Jp
            b00 = c * (uw * (1.0 - ux * ux) + 2.0 * px * ux)
            b11 = c * (uw * (1.0 - uy * uy) + 2.0 * py * uy)
            b22 = c * (uw * (1.0 - uz * uz) + 2.0 * pz * uz)
            b01 = c * (-uw * ux * uy + px * uy + ux * py)
            b02 = c * (-uw * ux * uz + px * uz + ux * pz)
            b12 = c * (-uw * uy * uz + py * uz + uy * pz)
            for a in range(n):
                t0 = b00 * jac[0, a] + b01 * jac[1, a] + b02 * jac[2, a]
                t1 = b01 * jac[0, a] + b11 * jac[1, a] + b12 * jac[2, a]
                t2 = b02 * jac[0, a] + b12 * jac[1, a] + b22 * jac[2, a]
                for b in range(a, n):
                    e = t0 * jac[0, b] + t1 * jac[1, b] + t2 * jac[2, b]
                    h[a, b] += e
                    if a != b:
                        h[b, a] += e
            _add_curvature(h, jac, wx - s * px, wy - s * py, wz - s * pz, 1.0)
    return f


# ----------------------------------------------------------------------------- Newton step


@_jit(export=(F2, F2))
def cholesky(a, low):  # noqa: ANN001, ANN202
    """Lower Cholesky factor of a into low; False if a is not positive definite."""
    m = a.shape[0]
    for j in range(m):
        s = a[j, j]
        for k in range(j):
            s -= low[j, k] * low[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        low[j, j] = d
        for i in range(j + 1, m):
            s = a[i, j]
            for k in range(j):
                s -= low[i, k] * low[j, k]
            low[i, j] = s / d
    return True


@_jit(export=(F2, F1, F1))
def cholesky_apply(low, b, out):  # noqa: ANN001, ANN202
    """Solve (low low^T) out = b."""
    m = b.shape[0]
    for i in range(m):
        s = b[i]
        for k in range(i):
            s -= low[i, k] * out[k]
        out[i] = s / low[i, i]
    for i in range(m - 1, -1, -1):
        s = out[i]
        for k in range(i + 1, m):
            s -= low[k, i] * out[k]
        out[i] = s / low[i, i]


@_jit
def _cholesky_solve(hf, gf, step):  # noqa: ANN001, ANN202
    """Solve step = -hf^-1 gf by Cholesky; False (step unset) if hf is not positive definite."""
    low = np.zeros(hf.shape)
    if not cholesky(hf, low):
        return False
    cholesky_apply(low, gf, step)
    for i in range(step.shape[0]):
        step[i] = -step[i]
    return True


@_jit
def _newton_direction(h, g, free, s):  # noqa: ANN001, ANN202
    """Newton step on the free joints: -Z (Z^T H Z)^-1 Z^T g, eigenvalues lifted positive."""
    n = g.shape[0]
    idx = np.empty(n, dtype=np.int64)
    m = 0
    for a in range(n):
        s[a] = 0.0
        if free[a]:
            idx[m] = a
            m += 1
    if m == 0:
        return
    hf = np.empty((m, m))
    gf = np.empty(m)
    for a in range(m):
        gf[a] = g[idx[a]]
        for b in range(m):
            hf[a, b] = h[idx[a], idx[b]]
    step = np.empty(m)
    if not _cholesky_solve(hf, gf, step):
        vals, vecs = np.linalg.eigh(hf)
        top = 1.0
        for a in range(m):
            top = max(top, abs(vals[a]))
        floor = 1e-6 * top
        coef = np.zeros(m)
        for a in range(m):
            for b in range(m):
                coef[a] += vecs[b, a] * gf[b]
            coef[a] /= max(abs(vals[a]), floor)
        for a in range(m):
            step[a] = 0.0
            for b in range(m):
                step[a] -= vecs[a, b] * coef[b]
    for a in range(m):
        s[idx[a]] = step[a]


# ----------------------------------------------------------------------------- predictor


@_jit
def _sqp_eval(x, model, goals, quad, work, g, w, res, jh, jfull):  # noqa: ANN001, ANN202
    """Objective f, its gradient g (n,) and Gauss-Newton Hessian w (n, n); hard residuals.

    f is the soft goals plus the costs; res (3k,) stacks the hard goals' residuals, jh
    (3k, n) their position Jacobians and jfull (k, 6, n) their full Jacobians.
    """
    parent, kind, axis, rotation, translation, var, q = model[:7]
    frame_joint, frame_offset, ancestor = model[7:10]
    target, weight, hard = goals[0], goals[1], goals[2]
    centre, below, above = quad
    o_rot, o_pos, o_axis, pos, jac = work[0], work[1], work[2], work[3], work[4]
    n = x.shape[0]
    for v in range(n):
        if var[v] >= 0:
            q[var[v]] = x[v]
    _forward(q, parent, kind, axis, rotation, translation, o_rot, o_pos, o_axis)
    f = 0.0
    for a in range(n):
        g[a] = 0.0
        for b in range(n):
            w[a, b] = 0.0
    for t in range(centre.shape[0]):
        for a in range(n):
            d = x[a] - centre[t, a]
            wt = below[t, a] if d < 0.0 else above[t, a]
            f += wt * d * d
            g[a] += 2.0 * wt * d
            w[a, a] += 2.0 * wt
    row = 0
    for k in range(target.shape[0]):
        if not hard[k] and weight[k] == 0.0:
            continue
        _frame_jacobian(
            k, var, kind, frame_joint, frame_offset, ancestor, o_rot, o_pos, o_axis, pos, jac
        )
        if hard[k]:
            for a in range(3):
                res[row + a] = pos[a] - target[k, a]
                for v in range(n):
                    jh[row + a, v] = jac[a, v]
            for a in range(6):
                for v in range(n):
                    jfull[row // 3, a, v] = jac[a, v]
            row += 3
            continue
        wk = weight[k]
        rx, ry, rz = pos[0] - target[k, 0], pos[1] - target[k, 1], pos[2] - target[k, 2]
        f += wk * (rx * rx + ry * ry + rz * rz)
        for a in range(n):
            g[a] += 2.0 * wk * (jac[0, a] * rx + jac[1, a] * ry + jac[2, a] * rz)
            for b in range(n):
                w[a, b] += (
                    2.0
                    * wk
                    * (jac[0, a] * jac[0, b] + jac[1, a] * jac[1, b] + jac[2, a] * jac[2, b])
                )
    return f


@_jit
def _sqp_step(x, lo, hi, g, w, res, jh, d, lam):  # noqa: ANN001, ANN202
    """Step d (n,) and multipliers lam (3k,) of the equality QP on the free joints.

    The QP: min 1/2 d^T W d + g^T d s.t. J d = -r, over the joints no bound holds.

    A joint whose step would leave its bound is held and the QP solved again. Returns
    False if the reduced W or J W^-1 J^T is singular.
    """
    n = x.shape[0]
    m = res.shape[0]
    held = np.zeros(n, dtype=np.bool_)
    for _ in range(n + 1):
        idx = np.empty(n, dtype=np.int64)
        nf = 0
        for a in range(n):
            if not held[a]:
                idx[nf] = a
                nf += 1
        wf = np.empty((nf, nf))
        for a in range(nf):
            for b in range(nf):
                wf[a, b] = w[idx[a], idx[b]]
            wf[a, a] += 1e-9
        # W_F^-1 [g_F, J_F^T] from one Cholesky factorisation.
        low = np.zeros((nf, nf))
        if not cholesky(wf, low):
            return False
        wg = np.empty(nf)
        rhs = np.empty(nf)
        for a in range(nf):
            rhs[a] = -g[idx[a]]
        cholesky_apply(low, rhs, wg)  # wg = -W^-1 g
        wj = np.empty((m, nf))
        col = np.empty(nf)
        for i in range(m):
            for a in range(nf):
                rhs[a] = jh[i, idx[a]]
            cholesky_apply(low, rhs, col)
            for a in range(nf):
                wj[i, a] = col[a]  # W^-1 J^T, row i
        schur = np.empty((m, m))
        right = np.empty(m)
        for i in range(m):
            s = res[i]
            for a in range(nf):
                s += jh[i, idx[a]] * wg[a]  # r - J W^-1 g
            right[i] = -s
            for j in range(m):
                t = 0.0
                for a in range(nf):
                    t += jh[i, idx[a]] * wj[j, a]
                schur[i, j] = t
            schur[i, i] += 1e-14
        sol = np.empty(m)
        if not _cholesky_solve(schur, right, sol):  # sol = (J W^-1 J^T)^-1 (r - J W^-1 g)
            return False
        for i in range(m):
            lam[i] = sol[i]
        for a in range(n):
            d[a] = 0.0
        for a in range(nf):
            s = wg[a]
            for i in range(m):
                s -= wj[i, a] * lam[i]
            d[idx[a]] = s  # -W^-1 (g + J^T lam)
        leaving = False
        for a in range(n):
            if not held[a] and (
                (x[a] <= lo[a] + 1e-12 and d[a] < 0.0) or (x[a] >= hi[a] - 1e-12 and d[a] > 0.0)
            ):
                held[a] = True
                leaving = True
        if not leaving:
            return True
    return True


@_jit(export=(F1, F1, F1, _MODEL, _GOALS, _QUAD, _WORK, I, F, F, I1))
def predict(x0, lo, hi, model, goals, quad, work, max_iterations, reach, settle, counter):  # noqa: ANN001, ANN202, E501
    """SQP predictor: a posture on the hard goals' targets, near the objective's minimum.

    Sequential quadratic programming on min f s.t. x(q) = p over the bounds, globalised
    by the exact penalty f + nu sum_k |r_k| with Armijo backtracking. The Hessian is the
    Lagrangian's (Gauss-Newton of f plus the multiplier-weighted kinematic curvature) where
    it is positive definite on the free joints, Gauss-Newton of f where not.

    Returns:
        (x, converged, iterations): converged when every |r_k| <= ``reach`` and the last
        step moved no joint more than ``settle``.
    """
    n = x0.shape[0]
    m = 3 * _count_hard(goals[2])
    x = np.minimum(np.maximum(x0, lo), hi)
    g = np.empty(n)
    w = np.empty((n, n))
    res = np.empty(m)
    jh = np.empty((m, n))
    gt = np.empty(n)
    wt = np.empty((n, n))
    rt = np.empty(m)
    jt = np.empty((m, n))
    d = np.empty(n)
    xt = np.empty(n)
    lam = np.zeros(m)
    jf = np.empty((m // 3, 6, n))
    jft = np.empty((m // 3, 6, n))
    lagrangian = np.empty((n, n))
    counter[0] += 1
    f = _sqp_eval(x, model, goals, quad, work, g, w, res, jh, jf)
    nu = 1.0
    for it in range(max_iterations):
        # Newton's Lagrangian Hessian with the last multipliers where it is positive
        # definite on the free joints (quadratic convergence), Gauss-Newton where not.
        for a in range(n):
            for b in range(n):
                lagrangian[a, b] = w[a, b]
        for k in range(m // 3):
            _add_curvature(lagrangian, jf[k], lam[3 * k], lam[3 * k + 1], lam[3 * k + 2], 1.0)
        if not _sqp_step(x, lo, hi, g, lagrangian, res, jh, d, lam):
            if not _sqp_step(x, lo, hi, g, w, res, jh, d, lam):
                return x, False, it
        viol = 0.0
        for k in range(m // 3):
            nu = max(
                nu, 2.0 * math.sqrt(lam[3 * k] ** 2 + lam[3 * k + 1] ** 2 + lam[3 * k + 2] ** 2)
            )
            viol += math.sqrt(res[3 * k] ** 2 + res[3 * k + 1] ** 2 + res[3 * k + 2] ** 2)
        phi = f + nu * viol
        slope = -nu * viol
        for a in range(n):
            slope += g[a] * d[a]
        alpha = 1.0
        accepted = False
        ft = 0.0
        for _ in range(30):
            for a in range(n):
                xt[a] = min(max(x[a] + alpha * d[a], lo[a]), hi[a])
            counter[0] += 1
            ft = _sqp_eval(xt, model, goals, quad, work, gt, wt, rt, jt, jft)
            vt = 0.0
            for k in range(m // 3):
                vt += math.sqrt(rt[3 * k] ** 2 + rt[3 * k + 1] ** 2 + rt[3 * k + 2] ** 2)
            if ft + nu * vt <= phi + 1e-4 * alpha * min(slope, 0.0):
                accepted = True
                break
            alpha *= 0.5
        if not accepted:
            return x, False, it + 1
        moved = 0.0
        for a in range(n):
            moved = max(moved, abs(xt[a] - x[a]))
        x, xt = xt, x
        g, gt = gt, g
        w, wt = wt, w
        res, rt = rt, res
        jh, jt = jt, jh
        jf, jft = jft, jf
        f = ft
        worst = 0.0
        for k in range(m // 3):
            worst = max(
                worst, math.sqrt(res[3 * k] ** 2 + res[3 * k + 1] ** 2 + res[3 * k + 2] ** 2)
            )
        if worst <= reach and moved <= settle:
            return x, True, it + 1
    return x, False, max_iterations


@_jit
def _count_hard(hard):  # noqa: ANN001, ANN202
    count = 0
    for k in range(hard.shape[0]):
        if hard[k]:
            count += 1
    return count


# ----------------------------------------------------------------------------- solvers


@_jit
def _projected_newton(
    x0, lo, hi, max_iterations, gtol, delta1, mode, model, goals, quad, lam, mu, work, counter
):  # noqa: ANN001, ANN202, E501
    """Projected Newton (``newton.projected_newton`` without its stall rule and step bound).

    Returns:
        (x, f, status, iterations); the merit evaluations are added to counter[0].
    """
    n = x0.shape[0]
    x = np.minimum(np.maximum(x0, lo), hi)
    g = np.empty(n)
    h = np.empty((n, n))
    gt = np.empty(n)
    ht = np.empty((n, n))
    s = np.empty(n)
    xt = np.empty(n)
    free = np.empty(n, dtype=np.bool_)
    counter[0] += 1
    f = _merit(x, True, mode, model, goals, quad, lam, mu, work, g, h)
    status = 1
    it = 0
    while True:
        pgn = 0.0
        for a in range(n):
            pg = min(max(x[a] - g[a], lo[a]), hi[a]) - x[a]
            pgn += pg * pg
        pgn = math.sqrt(pgn)
        if pgn <= gtol:
            status = 0
            break
        if it >= max_iterations:
            break
        eps = min(1e-3, pgn)
        for a in range(n):
            binding = (x[a] <= lo[a] + eps and g[a] > 0.0) or (x[a] >= hi[a] - eps and g[a] < 0.0)
            free[a] = not binding
        _newton_direction(h, g, free, s)
        found = False
        have_h = False
        gamma = 1.0
        ft = 0.0
        slope = 0.0
        for a in range(n):
            slope += g[a] * s[a]
        for trial in range(12):
            decrease = 0.0
            for a in range(n):
                xt[a] = min(max(x[a] + gamma * s[a], lo[a]), hi[a])
                decrease += g[a] * (xt[a] - x[a])
            counter[0] += 1
            ft = _merit(xt, trial == 0, mode, model, goals, quad, lam, mu, work, gt, ht)
            if decrease < 0.0 and ft <= f + delta1 * decrease:
                found = True
                have_h = trial == 0
                break
            denom = 2.0 * (ft - f - slope * gamma)
            trial_gamma = -slope * gamma * gamma / denom if denom > 0.0 else 0.5 * gamma
            gamma = min(max(trial_gamma, 0.1 * gamma), 0.5 * gamma)
            if gamma < 1e-12:
                break
        it += 1
        if not found:
            status = 2
            break
        moved = 0.0
        top = 0.0
        for a in range(n):
            moved = max(moved, abs(xt[a] - x[a]))
        gained = f - ft
        for a in range(n):
            x[a] = xt[a]
            g[a] = gt[a]
            top = max(top, abs(x[a]))
        f = ft
        if have_h:
            for a in range(n):
                for b in range(n):
                    h[a, b] = ht[a, b]
        else:
            counter[0] += 1
            f = _merit(x, True, mode, model, goals, quad, lam, mu, work, g, h)
        if moved <= 1e-12 * (1.0 + top) or gained <= 1e-15 * (1.0 + abs(f)):
            status = 0 if pgn <= 1e3 * gtol else 2
            break
    return x, f, status, it


@_jit
def _worst_error(x, model, goals, work, tolerance):  # noqa: ANN001, ANN202
    """Largest |r_k| / tol_k over the hard goals at x; residuals into work[6] (k, 3)."""
    parent, kind, axis, rotation, translation, var, q = model[:7]
    frame_joint, frame_offset = model[7], model[8]
    target, _, hard = goals[0], goals[1], goals[2]
    o_rot, o_pos, o_axis = work[0], work[1], work[2]
    raw = work[6]
    for v in range(x.shape[0]):
        if var[v] >= 0:
            q[var[v]] = x[v]
    _forward(q, parent, kind, axis, rotation, translation, o_rot, o_pos, o_axis)
    worst = 0.0
    for k in range(target.shape[0]):
        if not hard[k]:
            continue
        j = frame_joint[k]
        norm = 0.0
        for a in range(3):
            p = (
                o_pos[j, a]
                + o_rot[j, a, 0] * frame_offset[k, 0]
                + o_rot[j, a, 1] * frame_offset[k, 1]
                + o_rot[j, a, 2] * frame_offset[k, 2]
            )
            raw[k, a] = p - target[k, a]
            norm += raw[k, a] * raw[k, a]
        worst = max(worst, math.sqrt(norm) / tolerance[k])
    return worst


@_jit
def _estimate_multipliers(x, lo, hi, model, goals, quad, work, lam):  # noqa: ANN001, ANN202
    """Least-squares multipliers of the hard goals at x: min |Z^T (grad f + J^T lam)|.

    ``f`` is the objective without the hard goals (soft goals and costs), J stacks the hard
    goals' position Jacobians and Z keeps the joints no bound holds. At a solution this is
    the exact multiplier, so a warm start from a solved posture needs no penalty detour.
    Returns False (lam untouched) if J Z^T is rank-deficient.
    """
    var, kind = model[5], model[1]
    frame_joint, frame_offset, ancestor = model[7], model[8], model[9]
    hard = goals[2]
    o_rot, o_pos, o_axis, pos, jac = work[0], work[1], work[2], work[3], work[4]
    n = x.shape[0]
    zero = np.zeros_like(lam)
    g = np.empty(n)
    h = np.empty((1, 1))
    _merit(x, False, 0, model, goals, quad, zero, 0.0, work, g, h)  # leaves the FK in work
    rows = np.zeros((3 * hard.shape[0], n))
    count = 0
    for k in range(hard.shape[0]):
        if not hard[k]:
            continue
        _frame_jacobian(
            k, var, kind, frame_joint, frame_offset, ancestor, o_rot, o_pos, o_axis, pos, jac
        )
        for a in range(3):
            for v in range(n):
                held = (x[v] <= lo[v] and g[v] > 0.0) or (x[v] >= hi[v] and g[v] < 0.0)
                rows[count + a, v] = 0.0 if held else jac[a, v]
        count += 3
    normal = np.zeros((count, count))
    rhs = np.zeros(count)
    for a in range(count):
        for v in range(n):
            rhs[a] += rows[a, v] * g[v]
        for b in range(count):
            for v in range(n):
                normal[a, b] += rows[a, v] * rows[b, v]
        normal[a, a] += 1e-12
    sol = np.empty(count)
    if not _cholesky_solve(normal, rhs, sol):
        return False
    count = 0
    for k in range(hard.shape[0]):
        if hard[k]:
            for a in range(3):
                lam[k, a] = sol[count + a]
            count += 3
    return True


@_jit
def _multipliers(
    x0,
    lo,
    hi,
    max_iterations,
    gtol,
    penalty,
    max_outer,
    model,
    goals,
    quad,
    tolerance,
    lam,
    work,
    counter,
    loose,
    estimate,
):  # noqa: ANN001, ANN202, E501
    """The method of multipliers with the Newton schedule (``multipliers.method_of_multipliers``).

    Returns:
        (x, f, status, feasible, outer, iterations).
    """
    radius = goals[3]
    hard = goals[2]
    raw = work[6]
    mu = penalty
    x = x0.copy()
    prev = math.inf
    total = 0
    stalled = 0
    last_worst = math.inf
    best_worst = math.inf
    best_x = x0.copy()
    best_f = 0.0
    best_status = 1
    outer = 0
    tol = max(gtol, loose)
    if estimate > 0.0 and _worst_error(x, model, goals, work, tolerance) <= estimate:
        _estimate_multipliers(x, lo, hi, model, goals, quad, work, lam)
    for outer in range(1, max_outer + 1):
        x, f, status, its = _projected_newton(
            x, lo, hi, max_iterations, tol, 1e-4, 0, model, goals, quad, lam, mu, work, counter
        )
        total += its
        worst = _worst_error(x, model, goals, work, tolerance)
        if worst <= 1.0 and status != 1 and tol > gtol:
            x, f, status, its = _projected_newton(
                x,
                lo,
                hi,
                max_iterations,
                gtol,
                1e-4,
                0,
                model,
                goals,
                quad,
                lam,
                mu,
                work,
                counter,
            )
            total += its
            worst = _worst_error(x, model, goals, work, tolerance)
        tol = max(gtol, 0.1 * tol)
        if worst < best_worst:
            best_worst, best_x, best_f, best_status = worst, x.copy(), f, status
        stalled = stalled + 1 if worst > 1.0 and worst >= 0.95 * last_worst else 0
        last_worst = worst
        if stalled >= 2:
            break
        if worst <= 1.0 and status != 1:
            return x, f, status, True, outer, total
        norm = 0.0
        for k in range(raw.shape[0]):
            if not hard[k]:
                continue
            dist = math.sqrt(raw[k, 0] ** 2 + raw[k, 1] ** 2 + raw[k, 2] ** 2)
            scale = max(0.0, 1.0 - radius[k] / dist) if dist > 0.0 else 1.0
            e2 = 0.0
            for a in range(3):
                e = raw[k, a] * scale
                lam[k, a] += mu * e
                e2 += e * e
            norm = max(norm, math.sqrt(e2))
        if norm > 0.25 * prev:
            mu *= 10.0
        prev = norm
        if mu > 1e12:
            break
    return best_x, best_f, best_status, best_worst <= 1.0, outer, total


@_jit
def _predicted(
    x0,
    lo,
    hi,
    inner,
    gtol,
    penalty,
    max_outer,
    model,
    goals,
    quad,
    tolerance,
    lam,
    work,
    counter,
    loose,
):  # noqa: ANN001, ANN202, E501
    """The hard goals' constrained minimum from the SQP predictor (:func:`_predict`).

    1. The predictor reaches the targets exactly, near the minimum.
    2. The method of multipliers with equality residuals (no tolerance ball) finishes it
       from least-squares multipliers: Newton steps on a smooth merit, a few iterations.
    3. The tolerance ball: relaxing x(q) = p to x(q) = p + delta changes the minimum by
       -lam . delta to first order, so the ball's minimum is near delta = rho lam / |lam|.
       The targets move there and step 2 runs again (one or two iterations). The ball of
       the method of multipliers around the raw targets would give the same point, but its
       curvature (|lam| / rho across the ball, rho = 0.09 mm) costs tens of iterations.

    Returns:
        (x, f, status, feasible, outer, iterations); not feasible if any step failed.
    """
    target, weight, hard, radius = goals[0], goals[1], goals[2], goals[3]
    n_goals = hard.shape[0]
    x, ok, its = predict(
        x0, lo, hi, model, goals, quad, work, 60, 10.0 * _smallest(tolerance, hard), 5e-2, counter
    )
    if not ok:
        return x, 0.0, 1, False, 0, its
    flat = np.zeros(n_goals)
    exact = np.full(n_goals, np.inf)
    tight = 0.01 * tolerance
    moved = target.copy()
    aims = (moved, weight, hard, flat, exact)
    outer = 0
    s2 = 1
    # Round 0 aims at the targets; rounds 1-2 at the ball's boundary along the multipliers,
    # once more if the multipliers turned (the shift is first-order).
    for round_ in range(3):
        x, _, s2, ok, o, t = _multipliers(
            x, lo, hi, inner, gtol, penalty, max_outer, model, aims, quad, tight, lam, work,
            counter, loose, np.inf,
        )  # fmt: skip
        its += t
        outer += o
        if not ok:
            return x, 0.0, s2, False, outer, its
        if round_ == 2:
            break
        _estimate_multipliers(x, lo, hi, model, aims, quad, work, lam)
        change = 0.0
        for k in range(n_goals):
            norm = math.sqrt(lam[k, 0] ** 2 + lam[k, 1] ** 2 + lam[k, 2] ** 2)
            if hard[k] and norm > 0.0:
                for a in range(3):
                    aim = target[k, a] + radius[k] * lam[k, a] / norm
                    change = max(change, abs(aim - moved[k, a]) / radius[k])
                    moved[k, a] = aim
        if round_ > 0 and change <= 1e-3:
            break
    if _worst_error(x, model, goals, work, tolerance) > 1.0:
        return x, 0.0, s2, False, outer, its
    # The merit of the raw task at x (reported as the final value).
    g = np.empty(x0.shape[0])
    h = np.empty((1, 1))
    f = _merit(x, False, 0, model, goals, quad, np.zeros_like(lam), 0.0, work, g, h)
    return x, f, s2, True, outer, its


@_jit
def _smallest(values, mask):  # noqa: ANN001, ANN202
    out = np.inf
    for k in range(values.shape[0]):
        if mask[k]:
            out = min(out, values[k])
    return out


@_jit(export=(F1, F1, F1, I, F, F, I, B, _MODEL, _GOALS, _QUAD, F1, _WORK, F, F, B))
def solve(
    x0,
    lo,
    hi,
    max_iterations,
    gtol,
    penalty,
    max_outer,
    feasibility_first,
    model,
    goals,
    quad,
    tolerance,
    work,
    loose,
    estimate,
    predictor,
):  # noqa: ANN001, ANN201, E501
    """A fused task solved (``multipliers.solve_fused``); with ``predictor``, _predicted first.

    Returns:
        (x, f, status, feasible, outer, iterations, evaluations).
    """
    counter = np.zeros(1, dtype=np.int64)
    hard = goals[2]
    n_goals = hard.shape[0]
    lam = np.zeros((n_goals, 3))
    inner = min(max_iterations, 100)
    any_hard = False
    for k in range(n_goals):
        any_hard = any_hard or hard[k]
    if not any_hard:
        x, f, status, its = _projected_newton(
            x0, lo, hi, max_iterations, gtol, 1e-4, 0, model, goals, quad, lam, 0.0, work, counter
        )
        return x, f, status, True, 0, its, counter[0]
    total = 0
    outer = 0
    if predictor and not feasibility_first:
        out = _predicted(
            x0,
            lo,
            hi,
            inner,
            gtol,
            penalty,
            max_outer,
            model,
            goals,
            quad,
            tolerance,
            lam,
            work,
            counter,
            loose,
        )
        total += out[5]
        if out[3]:
            return out[0], out[1], out[2], True, out[4], total, counter[0]
        lam[:] = 0.0
    if not feasibility_first:
        x1, f1, s1, first, outer, t1 = _multipliers(
            x0,
            lo,
            hi,
            inner,
            gtol,
            penalty,
            max_outer,
            model,
            goals,
            quad,
            tolerance,
            lam,
            work,
            counter,
            loose,
            estimate,
        )
        total += t1
        if first:
            return x1, f1, s1, True, outer, total, counter[0]
    # Feasibility first (CONS-DOT).
    xr, fr, sr, itr = _projected_newton(
        x0, lo, hi, inner, 1e-12, 1e-4, 1, model, goals, quad, lam, 0.0, work, counter
    )
    total += itr
    if _worst_error(xr, model, goals, work, tolerance) > 1.0:
        # Out of reach from here: the closest posture is the best compromise.
        g = np.empty(x0.shape[0])
        h = np.empty((1, 1))
        f = _merit(xr, False, 0, model, goals, quad, lam, penalty, work, g, h)
        return xr, f, sr, False, outer, total, counter[0]
    lam[:] = 0.0
    x2, f2, s2, second, outer2, total2 = _multipliers(
        xr,
        lo,
        hi,
        inner,
        gtol,
        penalty,
        max_outer,
        model,
        goals,
        quad,
        tolerance,
        lam,
        work,
        counter,
        loose,
        0.0,
    )
    total += total2
    return x2, f2, s2, second, outer + outer2, total, counter[0]


def work_buffers(m: int, n: int, k: int) -> tuple:
    """The ``work`` tuple of the kernels for m chain joints, n variables and k goals.

    Chain placements (m, 3, 3), positions (m, 3) and axes (m, 3); a frame's position (3,)
    and Jacobian (6, n); a ball residual's Jacobian (3, n); the goals' residuals (k, 3).
    """
    return (
        np.zeros((m, 3, 3)),
        np.zeros((m, 3)),
        np.zeros((m, 3)),
        np.zeros(3),
        np.zeros((6, n)),
        np.zeros((3, n)),
        np.zeros((k, 3)),
    )


__all__ = [
    "STATUS",
    "Chains",
    "cholesky",
    "cholesky_apply",
    "native_chains",
    "predict",
    "solve",
    "work_buffers",
]
