"""Compiled inner loops of :mod:`glyphvec.geometry.fitting` (numba): the least-squares fit
of one piece of a sampled contour, and the slide of on-curve points between neighbours.
Same mathematics as the numpy versions there, which the tests compare them with."""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _residual(tj, qx, qy, ax, ay, cx, cy):
    """At parameter ``tj``: the control point's weight ``2(1-t)t`` and what is left of the
    sample once the two ends' terms are taken off: the least-squares fit's terms."""
    w = 2.0 * (1.0 - tj) * tj
    return w, qx - (1.0 - tj) ** 2 * ax - tj * tj * cx, qy - (1.0 - tj) ** 2 * ay - tj * tj * cy


@njit(cache=True, inline="always")
def _control(pts, M, i0, step, t, ax, ay, cx, cy):
    """The least-squares control point for samples ``i0 + k·step`` at parameters ``t[k]``."""
    sw = sx = sy = 0.0
    for k in range(t.shape[0]):
        j = (i0 + k * step) % M
        w, rx, ry = _residual(t[k], pts[j, 0], pts[j, 1], ax, ay, cx, cy)
        sx += w * rx
        sy += w * ry
        sw += w * w
    sw = max(sw, 1e-18)
    return sx / sw, sy / sw


@njit(cache=True, inline="always")
def _sq_error(pts, M, i0, step, t, ax, ay, cx, cy, bx, by):
    """The squared error sum of the quadratic (a, b, c) at those samples and parameters."""
    err = 0.0
    for k in range(t.shape[0]):
        j = (i0 + k * step) % M
        w, rx, ry = _residual(t[k], pts[j, 0], pts[j, 1], ax, ay, cx, cy)
        err += (rx - w * bx) ** 2 + (ry - w * by) ** 2
    return err


@njit(cache=True, nogil=True)
def piece_fit(pts, M, i0, i1, reparam):
    """Control point (bx, by) and squared error sum of the least-squares quadratic from
    sample ``i0`` to ``i1`` (inclusive, indices modulo ``M``) of ``pts``."""
    n = i1 - i0 + 1
    ax, ay = pts[i0 % M, 0], pts[i0 % M, 1]
    cx, cy = pts[i1 % M, 0], pts[i1 % M, 1]
    if n < 3:
        return 0.5 * (ax + cx), 0.5 * (ay + cy), 0.0
    t = np.empty(n)
    t[0] = 0.0
    for j in range(1, n):
        p, q = pts[(i0 + j) % M], pts[(i0 + j - 1) % M]
        t[j] = t[j - 1] + np.sqrt((p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2)
    total = t[n - 1]
    if total <= 0.0:
        return 0.5 * (ax + cx), 0.5 * (ay + cy), 0.0
    for j in range(n):
        t[j] /= total
    bx = by = 0.0
    for it in range(reparam + 1):
        bx, by = _control(pts, M, i0, 1, t, ax, ay, cx, cy)
        if it == reparam:
            break
        for j in range(1, n - 1):  # one Newton step of each sample's parameter
            tj = t[j]
            w = 2.0 * (1.0 - tj) * tj
            u0, u2 = (1.0 - tj) ** 2, tj * tj
            px = u0 * ax + w * bx + u2 * cx - pts[(i0 + j) % M, 0]
            py = u0 * ay + w * by + u2 * cy - pts[(i0 + j) % M, 1]
            dx = 2.0 * (1.0 - tj) * (bx - ax) + 2.0 * tj * (cx - bx)
            dy = 2.0 * (1.0 - tj) * (by - ay) + 2.0 * tj * (cy - by)
            ddx, ddy = 2.0 * (ax - 2.0 * bx + cx), 2.0 * (ay - 2.0 * by + cy)
            g = px * dx + py * dy
            h = dx * dx + dy * dy + px * ddx + py * ddy
            if h < 1e-18:
                h = 1e-18
            tn = tj - g / h
            t[j] = min(max(tn, 0.0), 1.0)
    return bx, by, _sq_error(pts, M, i0, 1, t, ax, ay, cx, cy, bx, by)


@njit(cache=True, nogil=True)
def slide(pts, corner, idx, passes, tries, reparam):
    """Move the on-curve points at sample ``idx`` (unwrapped, increasing, one turn) that
    are not on corners between their neighbours to lower the fit error of their curves."""
    M, n = pts.shape[0], idx.shape[0]
    idx = idx.copy()
    if n < 3:
        return idx
    for _ in range(passes):
        moved = False
        for k in range(n):
            if corner[idx[k] % M]:
                continue
            lo = idx[k - 1] if k > 0 else idx[n - 1] - M
            hi = idx[k + 1] if k + 1 < n else idx[0] + M
            if hi - lo < 3:
                continue
            cur = piece_fit(pts, M, lo, idx[k], reparam)[2] + \
                piece_fit(pts, M, idx[k], hi, reparam)[2]
            best, best_s = cur, idx[k]
            for r in range(tries):
                s = lo + 1 + int(round((hi - lo - 2) * r / max(tries - 1, 1)))
                if s == idx[k]:
                    continue
                e = piece_fit(pts, M, lo, s, reparam)[2] + piece_fit(pts, M, s, hi, reparam)[2]
                if e < best - 1e-15:
                    best, best_s = e, s
            if best_s != idx[k]:
                idx[k] = best_s
                moved = True
        if not moved:
            break
    base = idx[0]
    for k in range(n):
        if idx[k] < base:
            idx[k] += M
    return idx


@njit(cache=True, nogil=True)
def _arc(cum, L, M, i):
    """Arc length at unwrapped sample index ``i`` (``cum``: prefix lengths, ``L``: one turn)."""
    return cum[i % M] + (i // M) * L


@njit(cache=True, nogil=True)
def chord_fit_error(pts, cum, L, i0, i1, stride):
    """Squared error sum (times ``stride``) of the least-squares quadratic from sample
    ``i0`` to ``i1`` with chord-length parameters, on every ``stride``-th sample: the
    programme's estimate of how well one curve can cover that piece."""
    M = pts.shape[0]
    n = i1 - i0 + 1
    if n < 3:
        return 0.0
    ax, ay = pts[i0 % M, 0], pts[i0 % M, 1]
    cx, cy = pts[i1 % M, 0], pts[i1 % M, 1]
    s0 = _arc(cum, L, M, i0)
    total = _arc(cum, L, M, i1) - s0
    if total <= 0.0:
        return 0.0
    m = (n - 1) // stride + 1
    t = np.empty(m)
    for k in range(m):
        t[k] = (_arc(cum, L, M, i0 + k * stride) - s0) / total
    bx, by = _control(pts, M, i0, stride, t, ax, ay, cx, cy)
    return _sq_error(pts, M, i0, stride, t, ax, ay, cx, cy, bx, by) * stride


@njit(cache=True, nogil=True)
def span_errors(pts, cand, max_span, stride):
    """E[i, s]: :func:`chord_fit_error` of the piece from candidate ``cand[i]`` to the
    candidate ``s`` further on (cyclic, unwrapped by the contour's length), s <= max_span."""
    M, K = pts.shape[0], cand.shape[0]
    cum = np.zeros(M)
    for j in range(1, M):
        cum[j] = cum[j - 1] + np.sqrt((pts[j, 0] - pts[j - 1, 0]) ** 2 +
                                      (pts[j, 1] - pts[j - 1, 1]) ** 2)
    L = cum[M - 1] + np.sqrt((pts[0, 0] - pts[M - 1, 0]) ** 2 + (pts[0, 1] - pts[M - 1, 1]) ** 2)
    E = np.full((K, max_span + 1), np.inf)
    for i in range(K):
        for s in range(1, max_span + 1):
            j = i + s
            end = cand[j % K] + (M if j >= K else 0)
            if end - cand[i] >= M:
                break
            E[i, s] = chord_fit_error(pts, cum, L, cand[i], end, stride)
    return E


@njit(cache=True, nogil=True)
def place(unary, is_corner, E, starts, corner_penalty, fit_weight):
    """The dynamic programme of :func:`glyphvec.geometry.fitting.place_points`: for each
    start candidate, positions (candidate indices, walked from it) of the n on-curve points
    minimising unary (distance to the network's point) + corner penalties + the pieces' fit
    error; returns the best (cost, positions in candidate indices)."""
    n, K = unary.shape
    S = E.shape[1] - 1
    best_cost = np.inf
    best = np.zeros(n, np.int64)
    INF = np.inf
    for si in range(starts.shape[0]):
        m0 = starts[si]
        cc = np.zeros(K + 1)  # corners among the first x candidates of the walk
        for x in range(K):
            cc[x + 1] = cc[x] + is_corner[(m0 + x) % K]
        cost = np.full(K, INF)
        cost[0] = unary[0, m0]
        back = np.zeros((n, K), np.int64)
        for k in range(1, n):
            new = np.full(K, INF)
            for j in range(1, K):
                u = unary[k, (m0 + j) % K]
                lo = max(0, j - S)
                bj, bv = -1, INF
                for jp in range(lo, j):
                    c = cost[jp]
                    if c == INF:
                        continue
                    v = c + fit_weight * E[(m0 + jp) % K, j - jp] + \
                        corner_penalty * (cc[j] - cc[jp + 1])
                    if v < bv:
                        bv, bj = v, jp
                if bj >= 0:
                    new[j] = bv + u
                    back[k, j] = bj
            cost = new
        # the closing piece back to the start, one turn on
        for j in range(K):
            if cost[j] == INF or K - j > S:
                continue
            v = cost[j] + fit_weight * E[(m0 + j) % K, K - j] + \
                corner_penalty * (cc[K] - cc[j + 1])
            if v < best_cost:
                best_cost = v
                pos = np.zeros(n, np.int64)
                pos[n - 1] = j
                for k in range(n - 1, 0, -1):
                    pos[k - 1] = back[k, pos[k]]
                for k in range(n):
                    best[k] = (m0 + pos[k]) % K
    return best_cost, best
