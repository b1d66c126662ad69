"""The closest-point solver as a compiled CPU loop (numba), with culling.

Same mathematics as ``fields._candidates_d2`` (all real roots of the cubic, the linear
root, two clamped Newton steps each, both endpoints), but per point and per curve in scalar
code, so it can skip work: a curve lies inside the bounding box of its control points, so
when the distance to that box (minus the curve's stroke) is already no better than the best
curve so far, the curve cannot win and its cubic is never solved.  The bound starts
from the nearest curve endpoint, so it is tight before any cubic is solved.  Exactness is unchanged: only
curves that provably cannot win are skipped.  Tests compare it with the torch version.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

_TWO_PI_3 = 2.0 * math.pi / 3.0
# Reassociation and fused multiply-add, but no "no-NaN/no-inf" assumptions: the code uses
# inf as "no curve yet" and checks for NaN roots.
_FM = {"contract", "reassoc", "arcp", "nsz", "afn"}


@njit(cache=True, fastmath=_FM, inline="always")
def _d2_at(t, mx, my, Ax, Ay, Bx, By):
    ex = mx + t * (2.0 * Ax + t * Bx)
    ey = my + t * (2.0 * Ay + t * By)
    return ex * ex + ey * ey


@njit(cache=True, fastmath=_FM, inline="always")
def _polish(t, k3, k2, k1, k0):
    if not (t == t):
        t = 0.5
    t = min(max(t, 0.0), 1.0)
    for _ in range(2):
        f = ((k3 * t + k2) * t + k1) * t + k0
        fp = (3.0 * k3 * t + 2.0 * k2) * t + k1
        if fp > 1e-20:
            t = min(max(t - f / fp, 0.0), 1.0)
    return t


@njit(cache=True, fastmath=_FM)
def closest_one(ax, ay, bx, by, cx, cy, px, py):
    """(squared distance, t) of the closest point of one curve to one point."""
    Ax, Ay = bx - ax, by - ay
    Bx, By = cx - 2.0 * bx + ax, cy - 2.0 * by + ay
    mx, my = ax - px, ay - py
    k3 = Bx * Bx + By * By
    k2 = 3.0 * (Ax * Bx + Ay * By)
    k1 = 2.0 * (Ax * Ax + Ay * Ay) + (mx * Bx + my * By)
    k0 = mx * Ax + my * Ay
    best = mx * mx + my * my
    bt = 0.0
    d = _d2_at(1.0, mx, my, Ax, Ay, Bx, By)
    if d < best:
        best, bt = d, 1.0
    # linear root (exact for straight curves)
    if k1 > 1e-30:
        t = _polish(-k0 / k1, k3, k2, k1, k0)
        d = _d2_at(t, mx, my, Ax, Ay, Bx, By)
        if d < best:
            best, bt = d, t
    if k3 > 1e-12:
        b_ = k2 / k3
        c_ = k1 / k3
        d_ = k0 / k3
        shift = b_ / 3.0
        p = c_ - b_ * shift
        q = (2.0 * b_ * b_ - 9.0 * c_) * b_ / 27.0 + d_
        disc = 0.25 * q * q + (p * p * p) / 27.0
        if disc > 0.0 or p >= 0.0:
            sq = math.sqrt(max(disc, 0.0))
            u = -0.5 * q + sq
            v = -0.5 * q - sq
            r = math.copysign(abs(u) ** (1.0 / 3.0), u) + math.copysign(abs(v) ** (1.0 / 3.0), v)
            t = _polish(r - shift, k3, k2, k1, k0)
            d = _d2_at(t, mx, my, Ax, Ay, Bx, By)
            if d < best:
                best, bt = d, t
        else:
            rr = math.sqrt(-p / 3.0)
            arg = (1.5 * q / p) * math.sqrt(-3.0 / p)
            arg = min(max(arg, -1.0), 1.0)
            phi = math.acos(arg) / 3.0
            for k in range(3):
                t = _polish(2.0 * rr * math.cos(phi - k * _TWO_PI_3) - shift, k3, k2, k1, k0)
                d = _d2_at(t, mx, my, Ax, Ay, Bx, By)
                if d < best:
                    best, bt = d, t
    return best, bt


@njit(cache=True, parallel=True, fastmath=_FM)
def solve_min(seg, strokes, valid, grid, out_idx, out_t):
    """seg (B, C, 3, 2) f8, strokes (B, C) f8, valid (B, C) bool, grid (G, P, 2) f8 with
    G = 1 (one grid for all) or G = B (points per sample) → out_idx (B, P) i8, out_t (B, P)
    f8: winner by lifted distance max(d − s, 0)."""
    B, C = seg.shape[0], seg.shape[1]
    G, P = grid.shape[0], grid.shape[1]
    for job in prange(B * P):
        b = job // P
        i = job - b * P
        gb = b if G > 1 else 0
        px, py = grid[gb, i, 0], grid[gb, i, 1]
        # pass 1: an upper bound from the curves' endpoints (real points of the curves)
        best = np.inf
        for c in range(C):
            if valid[b, c]:
                dx0, dy0 = seg[b, c, 0, 0] - px, seg[b, c, 0, 1] - py
                dx2, dy2 = seg[b, c, 2, 0] - px, seg[b, c, 2, 1] - py
                u = math.sqrt(min(dx0 * dx0 + dy0 * dy0, dx2 * dx2 + dy2 * dy2)) - strokes[b, c]
                best = min(best, u)
        best = best + 1e-12 * (1.0 + abs(best))
        best_raw = np.inf
        bi, bt = 0, 0.0
        # pass 2: solve only the curves whose bounding box can beat the bound
        for c in range(C):
            if not valid[b, c]:
                continue
            s = strokes[b, c]
            ax, ay = seg[b, c, 0, 0], seg[b, c, 0, 1]
            bx, by = seg[b, c, 1, 0], seg[b, c, 1, 1]
            cx, cy = seg[b, c, 2, 0], seg[b, c, 2, 1]
            gx = max(min(ax, bx, cx) - px, 0.0, px - max(ax, bx, cx))
            gy = max(min(ay, by, cy) - py, 0.0, py - max(ay, by, cy))
            if math.sqrt(gx * gx + gy * gy) - s > best:
                continue
            d2, t = closest_one(ax, ay, bx, by, cx, cy, px, py)
            d = math.sqrt(d2)
            score = d - s
            if score < best or (score == best and d < best_raw):
                best, best_raw, bi, bt = score, d, c, t
        out_idx[b, i] = bi
        out_t[b, i] = bt
