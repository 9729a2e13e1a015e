"""Compiled (numba) kernels of the obstacle distances, their Jacobians and curvatures.

A solve asks for the distance of every protected link to every primitive at each
evaluation: tens of (link, primitive) pairs, hundreds of times. The kernels answer them all
in one call each. :func:`segment_rows` and :func:`box_lambda` are line-for-line ports of the
NumPy primitives (:mod:`posture.obstacles.elementary` and :mod:`~posture.obstacles.box`:
the same cases, candidates and tie-breaking), tested against them for every kind; the
cylinder, cone and envelopes have no kernel. The others chain the results to q: the link
end points and their Jacobians (:func:`link_points`), the PSP gradients of eq. 20
(:func:`pair_gradients`), the kinematic curvature of points fixed to links
(:func:`add_point_curvature`, :func:`pair_curvature`) and the distances' own curvature for
the CasADi callbacks (:func:`distance_curvature`). Arrays are C-contiguous float64
(int64 for codes and indices); lengths in metres.
"""

from __future__ import annotations

import math

import numpy as np

from posture.jit import F1, F2, F3, I1, F, jit

#: Feature names by the kernels' feature code (the cases of Appendix I).
FEATURE_NAMES = ("point", "surface", "face", "edge", "vertex", "inside")


@jit
def box_lambda(a, d, h):  # noqa: ANN001, ANN202
    """Lambda of a segment's closest point to a box, a, d = b - a, h (3,) in the box frame.

    ``posture.obstacles.box._box_segment_lambda`` compiled (Appendix I).
    """
    # _segment_misses_box
    enter, leave = 0.0, 1.0
    misses = False
    for i in range(3):
        if abs(d[i]) < 1e-15:
            if abs(a[i]) > h[i]:
                misses = True
                break
            continue
        t1, t2 = (-h[i] - a[i]) / d[i], (h[i] - a[i]) / d[i]
        if t1 > t2:
            t1, t2 = t2, t1
        enter, leave = max(enter, t1), min(leave, t2)
        if enter > leave:
            misses = True
            break
    if misses:
        # _box_segment_outside
        cuts = np.empty(8)
        cuts[0], cuts[1] = 0.0, 1.0
        nc = 2
        for i in range(3):
            if abs(d[i]) > 1e-15:
                for c in (-h[i], h[i]):
                    t = (c - a[i]) / d[i]
                    if 0.0 < t < 1.0:
                        cuts[nc] = t
                        nc += 1
        cuts = np.sort(cuts[:nc])
        best_t, best_q = 0.0, math.inf
        for j in range(nc - 1):
            lo, hi_t = cuts[j], cuts[j + 1]
            mid = 0.5 * (lo + hi_t)
            num = 0.0
            den = 0.0
            for i in range(3):
                p = a[i] + mid * d[i]
                if p > h[i]:
                    num += (a[i] - h[i]) * d[i]
                elif p < -h[i]:
                    num += (a[i] + h[i]) * d[i]
                else:
                    continue
                den += d[i] * d[i]
            t = min(hi_t, max(lo, -num / den)) if den > 0.0 else lo
            q = 0.0
            for i in range(3):
                excess = abs(a[i] + t * d[i]) - h[i]
                if excess > 0.0:
                    q += excess * excess
            if q < best_q:
                best_t, best_q = t, q
        return best_t
    # _box_segment_general
    if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < 1e-24:
        return 0.0
    cands = np.empty(23)
    cands[0], cands[1] = 0.0, 1.0
    nc = 2
    for i in range(3):
        if abs(d[i]) > 1e-15:
            for c in (-h[i], 0.0, h[i]):
                cands[nc] = (c - a[i]) / d[i]
                nc += 1
    for i in range(3):
        for j in range(i + 1, 3):
            for si in (-1.0, 1.0):
                for sj in (-1.0, 1.0):
                    den = si * d[i] - sj * d[j]
                    if abs(den) > 1e-15:
                        cands[nc] = (h[i] - h[j] - si * a[i] + sj * a[j]) / den
                        nc += 1
    srt = np.sort(np.minimum(np.maximum(cands[:nc], 0.0), 1.0))
    lam = np.empty(2 * nc)
    m = 0
    for j in range(nc):
        if m == 0 or srt[j] != lam[m - 1]:
            lam[m] = srt[j]
            m += 1
    total = m
    for j in range(m - 1):
        lo, hi = lam[j], lam[j + 1]
        mid = 0.5 * (lo + hi)
        num = 0.0
        den = 0.0
        for i in range(3):
            p = a[i] + mid * d[i]
            if abs(p) > h[i]:
                sign = 1.0 if p >= 0.0 else -1.0
                num += (sign * a[i] - h[i]) * sign * d[i]
                den += d[i] * d[i]
        star = -num / den if den > 0.0 else lo
        lam[total] = min(max(star, lo), hi)
        total += 1
    best, best_sd = 0, math.inf
    for j in range(total):
        outside = 0.0
        top = -math.inf
        for i in range(3):
            q = abs(a[i] + lam[j] * d[i]) - h[i]
            if q > 0.0:
                outside += q * q
            top = max(top, q)
        sd = math.sqrt(outside) + min(top, 0.0)
        if sd < best_sd:
            best, best_sd = j, sd
    return lam[best]


@jit(export=(I1, F2, F3, F2, F2, F2, F1, F1, F2, I1))
def segment_rows(kind, param, rot, origin, m1, m2, lam, rho, normal, feature):  # noqa: ANN001, ANN202, E501
    """Closest points of world segments m1 m2 to primitives placed by (rot, origin).

    Per row: ``lam`` of the segment's closest point m, the signed distance ``rho`` of m
    (no capsule radius), the outward unit normal (the gradient of rho at m, world) and
    the feature code (:data:`FEATURE_NAMES`). The Python methods' cases, one for one, in
    the primitive's frame: a = R^T (m1 - o), b = R^T (m2 - o).
    """
    count = kind.shape[0]
    a = np.empty((count, 3))
    b = np.empty((count, 3))
    for r in range(count):
        for i in range(3):
            sa = 0.0
            sb = 0.0
            for j in range(3):
                sa += rot[r, j, i] * (m1[r, j] - origin[r, j])
                sb += rot[r, j, i] * (m2[r, j] - origin[r, j])
            a[r, i] = sa
            b[r, i] = sb
    d = np.empty(3)
    p = np.empty(3)
    n = np.empty(3)
    for r in range(count):
        for i in range(3):
            d[i] = b[r, i] - a[r, i]
        k = kind[r]
        if k <= 1:  # point, sphere: eq. A1-1 from the origin
            l2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
            t = 0.0
            if l2 >= 1e-24:
                t = -(a[r, 0] * d[0] + a[r, 1] * d[1] + a[r, 2] * d[2]) / l2
                t = min(1.0, max(0.0, t))
        elif k == 2:  # half-space z <= 0
            if abs(a[r, 2] - b[r, 2]) < 1e-15:
                t = 0.5
            else:
                t = 0.0 if a[r, 2] < b[r, 2] else 1.0
        elif k == 3:  # two-sided plane z = 0
            if a[r, 2] * b[r, 2] <= 0.0 and abs(a[r, 2] - b[r, 2]) > 1e-15:
                t = a[r, 2] / (a[r, 2] - b[r, 2])
            elif abs(abs(a[r, 2]) - abs(b[r, 2])) < 1e-15:
                t = 0.5
            else:
                t = 0.0 if abs(a[r, 2]) < abs(b[r, 2]) else 1.0
        else:  # box
            t = box_lambda(a[r], d, param[r])
        lam[r] = t
        for i in range(3):
            p[i] = a[r, i] + t * d[i]
            n[i] = 0.0
        if k <= 1:
            norm = math.sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2])
            if norm < 1e-15:
                n[0] = 1.0
            else:
                for i in range(3):
                    n[i] = p[i] / norm
            rho[r] = norm if k == 0 else norm - param[r, 0]
            feature[r] = 0 if k == 0 else 1
        elif k == 2:
            rho[r] = p[2]
            n[2] = 1.0
            feature[r] = 2
        elif k == 3:
            rho[r] = abs(p[2])
            n[2] = 1.0 if p[2] >= 0.0 else -1.0
            feature[r] = 2
        else:
            h = param[r]
            outside = 0
            top, kk = -math.inf, 0
            for i in range(3):
                q = abs(p[i]) - h[i]
                if q > 0.0:
                    outside += 1
                if q > top:
                    top, kk = q, i
            if outside:
                v0 = p[0] - min(max(p[0], -h[0]), h[0])
                v1 = p[1] - min(max(p[1], -h[1]), h[1])
                v2 = p[2] - min(max(p[2], -h[2]), h[2])
                norm = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
                if norm < 1e-15:
                    n[0] = 1.0
                else:
                    n[0], n[1], n[2] = v0 / norm, v1 / norm, v2 / norm
                rho[r] = norm
                feature[r] = 1 + outside
            else:
                n[kk] = 1.0 if p[kk] >= 0.0 else -1.0
                rho[r] = top
                feature[r] = 5
        if k == 3 and rho[r] <= 1e-15:
            # A two-sided plane crossed by the link pushes it to its start's side
            # (Plane.segment_distance).
            n[0], n[1], n[2] = 0.0, 0.0, (1.0 if a[r, 2] >= 0.0 else -1.0)
        for i in range(3):
            normal[r, i] = rot[r, i, 0] * n[0] + rot[r, i, 1] * n[1] + rot[r, i, 2] * n[2]


@jit(export=(F2, F3, F3, I1, F2, F2, F3))
def link_points(fpos, frot, fjac, frame, offset, points, jac):  # noqa: ANN001, ANN202
    """Points fixed in frames and their [linear; angular] Jacobians, compiled.

    Point l is ``offset[l]`` in frame ``frame[l]`` (placed by fpos, frot; Jacobian fjac,
    (F, 6, n)): p = o + R c, J_lin = J_o - skew(R c) J_w.
    """
    n = fjac.shape[2]
    for li in range(frame.shape[0]):
        f = frame[li]
        r0, r1, r2 = 0.0, 0.0, 0.0
        for a in range(3):
            r = frot[f, a, 0] * offset[li, 0] + frot[f, a, 1] * offset[li, 1]
            r += frot[f, a, 2] * offset[li, 2]
            points[li, a] = fpos[f, a] + r
            if a == 0:
                r0 = r
            elif a == 1:
                r1 = r
            else:
                r2 = r
        for v in range(n):
            wx, wy, wz = fjac[f, 3, v], fjac[f, 4, v], fjac[f, 5, v]
            # J_lin - r x w... = J_lin + w x r
            jac[li, 0, v] = fjac[f, 0, v] + wy * r2 - wz * r1
            jac[li, 1, v] = fjac[f, 1, v] + wz * r0 - wx * r2
            jac[li, 2, v] = fjac[f, 2, v] + wx * r1 - wy * r0
            jac[li, 3, v] = wx
            jac[li, 4, v] = wy
            jac[li, 5, v] = wz


@jit(export=(I1, F2, F2, F3, F3, F2))
def pair_gradients(link_row, ga, gb, start_jac, end_jac, gradient):  # noqa: ANN001, ANN202
    """gradient[r] = ga[r] . J_m1 + gb[r] . J_m2 of each row's link (eq. 20)."""
    n = gradient.shape[1]
    for r in range(link_row.shape[0]):
        li = link_row[r]
        for v in range(n):
            s = 0.0
            for a in range(3):
                s += ga[r, a] * start_jac[li, a, v] + gb[r, a] * end_jac[li, a, v]
            gradient[r, v] = s


@jit(export=(F2, F, F, F, F2))
def add_point_curvature(jac, vx, vy, vz, out):  # noqa: ANN001, ANN202
    """Add d2 (v . p) / dq dq of a point p fixed in a frame to ``out`` (n, n), compiled.

    The compiled form of :meth:`posture.humans.Kinematics.point_hessian_dot` (which it
    equals for a frame origin, tested): column b of p's Jacobian turns with every joint a
    at or above it, so entry (a, b), a <= b in the model's joint order (parents first), is
    w_a . (J_b x v), and the matrix is symmetric; exact for fixed-base trees of 1-DOF
    joints, whatever point of the last body p is. It stays a kernel of its own because
    :func:`pair_curvature` calls it from compiled code, for offset link end points and on
    a subset of the columns, which the NumPy method does not take.

    Args:
        jac: [linear Jacobian of p; angular Jacobian of its frame], (6, n).
        vx: x of the weight v, world.
        vy: y of v.
        vz: z of v.
        out: Accumulator, (n, n); columns a subset of q's, in increasing order.
    """
    n = out.shape[0]
    for b in range(n):
        cx = jac[1, b] * vz - jac[2, b] * vy
        cy = jac[2, b] * vx - jac[0, b] * vz
        cz = jac[0, b] * vy - jac[1, b] * vx
        for a in range(b + 1):
            e = jac[3, a] * cx + jac[4, a] * cy + jac[5, a] * cz
            out[a, b] += e
            if a != b:
                out[b, a] += e


@jit(export=(F1, I1, F2, F2, F3, F3, F2))
def pair_curvature(weights, link_row, ga, gb, start_jac, end_jac, out):  # noqa: ANN001, ANN202
    """Add sum_r w_r (kinematic curvature of row r's end-point gradients) to ``out``."""
    links = start_jac.shape[0]
    vs = np.zeros((links, 3))
    ve = np.zeros((links, 3))
    used = np.zeros(links, dtype=np.bool_)
    for r in range(weights.shape[0]):
        w = weights[r]
        if w == 0.0:
            continue
        li = link_row[r]
        used[li] = True
        for a in range(3):
            vs[li, a] += w * ga[r, a]
            ve[li, a] += w * gb[r, a]
    for li in range(links):
        if used[li]:
            add_point_curvature(start_jac[li], vs[li, 0], vs[li, 1], vs[li, 2], out)
            add_point_curvature(end_jac[li], ve[li, 0], ve[li, 1], ve[li, 2], out)


@jit(export=(I1, F3, F3, F1, F2, F2, F3))
def distance_curvature(rows, g, rot, lam, normal, delta, out):  # noqa: ANN001, ANN202
    """The distance Hessians of ``ClearanceRows.curvature`` (symbolic module) from dn/dm.

    Row ``rows[k]`` of ``out`` (c, 6, 6) from ``g[k]``, the forward differences of the
    normal in the obstacle frame ``rot[k]`` (3, 3), and ``delta[k]`` = m2 - m1; ``lam``
    and ``normal`` are indexed by row: G = R sym(g) R^T, then B^T G B and, when the
    closest point moves along the link, the rank-one correction.
    """
    big = np.empty((3, 3))
    sym = np.empty((3, 3))
    gd = np.empty(3)
    cross = np.empty(6)
    for k in range(rows.shape[0]):
        r = rows[k]
        for i in range(3):
            for j in range(3):
                sym[i, j] = 0.5 * (g[k, i, j] + g[k, j, i])
        for i in range(3):
            for j in range(3):
                s = 0.0
                for a in range(3):
                    acc = 0.0
                    for b in range(3):
                        acc += sym[a, b] * rot[k, j, b]
                    s += rot[k, i, a] * acc
                big[i, j] = s
        w, v = 1.0 - lam[r], lam[r]
        for i in range(3):
            for j in range(3):
                out[r, i, j] = w * w * big[i, j]
                out[r, i, j + 3] = w * v * big[i, j]
                out[r, i + 3, j] = v * w * big[i, j]
                out[r, i + 3, j + 3] = v * v * big[i, j]
        along, length = 0.0, 0.0
        for i in range(3):
            gd[i] = big[i, 0] * delta[k, 0] + big[i, 1] * delta[k, 1] + big[i, 2] * delta[k, 2]
            along += delta[k, i] * gd[i]
            length += delta[k, i] * delta[k, i]
        if 0.0 < v < 1.0 and along > 1e-12 * max(length, 1e-12):
            for i in range(3):
                cross[i] = -normal[r, i] + w * gd[i]
                cross[i + 3] = normal[r, i] + v * gd[i]
            for i in range(6):
                for j in range(6):
                    out[r, i, j] -= cross[i] * cross[j] / along


__all__ = [
    "FEATURE_NAMES",
    "add_point_curvature",
    "box_lambda",
    "distance_curvature",
    "link_points",
    "pair_curvature",
    "pair_gradients",
    "segment_rows",
]
