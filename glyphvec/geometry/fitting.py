"""Refinement by correspondence: the network's curves fitted to the exact outline so that the
result is right as an outline (docs/design.md, Export; docs/accuracy.md, structure).

The gradient refinement compared point sets (curve samples against outline samples): a loss
that is blind to the order in which the curves run, so spare curves along a straight stem
could fold back over each other at no cost.  Here the order is part of the method:

1. Each loop of the prediction is matched to a contour of the target (the assignment with
   the least mean distance), and the contour is walked in the loop's own direction.
2. The loop's on-curve points are placed *on* the contour, in order, one turn in all: a
   dynamic programme over positions along the contour keeps each point near where the
   network put it (the correspondence that makes curve k the same part of the letter in
   every font), puts on-curve points on the contour's corners (a turn over 30°: a penalty
   for each corner that falls inside a curve) and between them pieces that one quadratic
   covers well (each piece's estimated fit error is part of the cost).
3. Each curve's control point is the least-squares fit of its piece of the contour (fixed
   ends, chord-length parameters): a straight piece gives a straight curve, exactly along a
   vertical or horizontal source edge.  The points that are not on corners then slide
   between their neighbours to lower the fit error of the two curves they join.

On-curve points advance along the true outline by construction, so a curve cannot double
back; :mod:`glyphvec.geometry.structure` checks the result.  Adaptive splitting
(``max_error_px``) inserts on-curve points where a piece is fitted worst.  The fit is the
start of a short polish (:func:`glyphvec.apps.refine.refine_clean`) that moves points off
the contour where that lowers the error, holding corners and straight edges.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from glyphvec.constants import RES
from glyphvec.geometry.curves import CurveSet, Topology, segments_from_points

#: a turn of the contour's tangent above this (degrees) is a corner
CORNER_DEG = 30.0
#: target samples per pixel of contour length (at 128²)
SAMPLES_PER_PX = 4.0
#: dynamic programme: at most this many candidate positions per contour (plus corners)
DP_CANDIDATES = 120
#: weight of the pieces' fit error (squared px along the contour) in the programme
FIT_WEIGHT = 12.0
#: the programme's piece errors are estimated on every DP_STRIDE-th sample
DP_STRIDE = 4
#: penalty for a corner left inside a curve, against the squared distance (px²) from where
#: the network put an on-curve point
CORNER_PENALTY = 400.0
#: slide passes over the points that are not on corners, and positions tried per point
SLIDE_PASSES = 6
SLIDE_TRIES = 20
#: Newton re-parametrisations of a piece's samples in its least-squares fit
REPARAM = 2


@dataclass
class Contour:
    """One target contour, densely sampled by arc length (canvas units)."""
    pts: np.ndarray  # (M, 2), the first sample of every source segment included
    corner: np.ndarray  # (M,) bool: an on-curve point belongs here
    area: float  # signed area (shoelace on the samples)
    line: np.ndarray  # (M, 2): unit direction of the straight source edge a sample lies on
    # (its segment's, or at a joint the straight neighbour's), else zeros

    def reversed(self) -> "Contour":
        """The same contour walked the other way (a corner stays on its sample)."""
        return Contour(self.pts[::-1].copy(), self.corner[::-1].copy(), -self.area,
                       self.line[::-1].copy())

    def __len__(self) -> int:
        return len(self.pts)


def _signed_area(p: np.ndarray) -> float:
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def sample_contour(segs: np.ndarray, per_unit: float = SAMPLES_PER_PX * RES) -> Contour:
    """(N, 3, 2) closed chain of quadratics → dense samples, corners marked at the joints
    where the tangent turns more than ``CORNER_DEG``."""
    a, b, c = segs[:, 0], segs[:, 1], segs[:, 2]
    chord = np.linalg.norm(b - a, axis=1) + np.linalg.norm(c - b, axis=1)
    keep = chord > 1e-12
    a, b, c = a[keep], b[keep], c[keep]
    chord = chord[keep]
    pts, corner = [], []
    d_in = np.where((np.linalg.norm(b - a, axis=1) > 1e-12)[:, None], b - a, c - a)
    d_out = np.where((np.linalg.norm(c - b, axis=1) > 1e-12)[:, None], c - b, c - a)
    cos_lim = np.cos(np.radians(CORNER_DEG))
    ac = c - a
    L = np.linalg.norm(ac, axis=1)
    off = np.abs(ac[:, 0] * (b - a)[:, 1] - ac[:, 1] * (b - a)[:, 0]) / np.maximum(L, 1e-18)
    straight = (L > 1e-12) & (off <= 1e-9 * np.maximum(L, 1.0))
    dirs = np.where(straight[:, None], ac / np.maximum(L, 1e-18)[:, None], 0.0)
    lines = []
    for i in range(len(a)):
        n = max(1, int(np.ceil(chord[i] * per_unit)))
        t = (np.arange(n) / n)[:, None]
        pts.append((1 - t) ** 2 * a[i] + 2 * (1 - t) * t * b[i] + t ** 2 * c[i])
        u, v = d_out[i - 1], d_in[i]
        cos = float(np.dot(u, v) / max(np.linalg.norm(u) * np.linalg.norm(v), 1e-18))
        flags = np.zeros(n, bool)
        flags[0] = cos < cos_lim
        corner.append(flags)
        ln = np.repeat(dirs[i][None], n, 0)
        if not straight[i] and straight[i - 1] and not flags[0]:
            ln[0] = dirs[i - 1]  # a smooth joint where a straight edge ends
        lines.append(ln)
    p = np.concatenate(pts) if pts else np.zeros((0, 2))
    return Contour(p, np.concatenate(corner) if corner else np.zeros(0, bool),
                   _signed_area(p) if len(p) > 2 else 0.0,
                   np.concatenate(lines) if lines else np.zeros((0, 2)))


def _piece(ct: Contour, i0: int, i1: int) -> np.ndarray:
    """Samples from index ``i0`` to ``i1`` inclusive, walking forward (indices unwrapped)."""
    M = len(ct)
    return ct.pts[np.arange(i0, i1 + 1) % M]


def fit_piece(q: np.ndarray) -> tuple[np.ndarray, float]:
    """The control point of the quadratic from q[0] to q[-1] that fits the samples ``q``
    best in least squares (chord-length parameters), and the fit's squared error sum."""
    a, c = q[0], q[-1]
    if len(q) < 3:
        return 0.5 * (a + c), 0.0
    d = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))]
    if d[-1] <= 0:
        return 0.5 * (a + c), 0.0
    t = d / d[-1]
    for it in range(REPARAM + 1):
        w = 2 * (1 - t) * t
        rhs = q - ((1 - t) ** 2)[:, None] * a - (t ** 2)[:, None] * c
        b = (w[:, None] * rhs).sum(0) / max(float((w * w).sum()), 1e-18)
        if it == REPARAM:
            break
        # the samples' parameters: one Newton step towards their closest points
        p = ((1 - t) ** 2)[:, None] * a + w[:, None] * b + (t ** 2)[:, None] * c
        d1 = 2 * (1 - t)[:, None] * (b - a) + 2 * t[:, None] * (c - b)
        d2 = 2 * (a - 2 * b + c)
        r = p - q
        g = (r * d1).sum(1)
        h = (d1 * d1).sum(1) + (r * d2).sum(1)
        t = np.clip(t - g / np.where(h > 1e-18, h, 1e-18), 0.0, 1.0)
        t[0], t[-1] = 0.0, 1.0
    err = rhs - w[:, None] * b
    return b, float((err * err).sum())


def _fit_err(ct: Contour, i0: int, i1: int) -> float:
    return fit_piece(_piece(ct, i0, i1))[1]


def place_points(ct: Contour, guess: np.ndarray) -> np.ndarray:
    """Sample indices (unwrapped, increasing, within one turn) for the on-curve points
    ``guess`` (n, 2) of a loop walked in the contour's direction: near the guesses, on the
    corners, and where the pieces between them are fitted well by one quadratic (a
    dynamic programme, compiled: glyphvec/geometry/_fitting_numba.py)."""
    from glyphvec.geometry import _fitting_numba as nb
    M, n = len(ct), len(guess)
    step = max(1, M // DP_CANDIDATES)
    cand = np.unique(np.r_[np.arange(0, M, step), np.nonzero(ct.corner)[0]])
    if len(cand) < n:  # a tiny contour: every sample is a candidate
        cand = np.arange(M)
    if len(cand) < n:
        return np.sort(np.linspace(0, M, n, endpoint=False).astype(int))
    K = len(cand)
    unary = ((guess[:, None, :] - ct.pts[cand][None]) ** 2).sum(-1) * RES ** 2  # px²
    is_corner = ct.corner[cand].astype(np.float64)
    starts = np.argsort(unary[0])[:6]
    corner_starts = np.nonzero(is_corner)[0]
    if len(corner_starts):  # also the corner nearest the first guess
        starts = np.unique(np.r_[starts, corner_starts[np.argmin(unary[0, corner_starts])]])
    span = int(min(K - 1, max(8, (3 * K) // n)))
    E = nb.span_errors(np.ascontiguousarray(ct.pts), cand.astype(np.int64), span, DP_STRIDE)
    cost, pos = nb.place(np.ascontiguousarray(unary), is_corner, E, starts.astype(np.int64),
                         CORNER_PENALTY, FIT_WEIGHT * RES ** 2 / SAMPLES_PER_PX)
    if not np.isfinite(cost):  # no placement within the spans: evenly from the first guess
        first = int(np.argmin(unary[0]))
        pos = (first + np.round(np.arange(n) * K / n).astype(np.int64)) % K
    s = cand[pos]
    return np.where(s < s[0], s + M, s)


def _slide(ct: Contour, idx: np.ndarray) -> np.ndarray:
    """Move the on-curve points that are not on corners between their neighbours to lower
    the fit error of the two curves they join."""
    M, n = len(ct), len(idx)
    if n < 3:
        return idx
    idx = idx.copy()
    fixed = ct.corner[idx % M]
    for _ in range(SLIDE_PASSES):
        moved = False
        for k in range(n):
            if fixed[k]:
                continue
            lo = idx[k - 1] if k else idx[-1] - M
            hi = idx[k + 1] if k + 1 < n else idx[0] + M
            if hi - lo < 3:
                continue
            tries = np.unique(np.linspace(lo + 1, hi - 1, SLIDE_TRIES).round().astype(int))
            errs = [_fit_err(ct, lo, s) + _fit_err(ct, s, hi) for s in tries]
            s = int(tries[int(np.argmin(errs))])
            cur = _fit_err(ct, lo, idx[k]) + _fit_err(ct, idx[k], hi)
            if min(errs) < cur - 1e-15 and s != idx[k]:
                idx[k] = s
                moved = True
        if not moved:
            break
    # indices kept in one turn from the first point
    base = idx[0]
    return np.where(idx < base, idx + M, idx)


def slide(ct: Contour, idx: np.ndarray) -> np.ndarray:
    """:func:`_slide`, compiled (glyphvec/geometry/_fitting_numba.py)."""
    from glyphvec.geometry._fitting_numba import slide as _nb
    return _nb(np.ascontiguousarray(ct.pts), ct.corner, np.asarray(idx, np.int64),
               SLIDE_PASSES, SLIDE_TRIES, REPARAM)


def _loop_points(ct: Contour, idx: np.ndarray) -> np.ndarray:
    """(n, 2, 2) on-curve points and fitted control points of a loop at sample ``idx``."""
    from glyphvec.geometry._fitting_numba import piece_fit
    M = len(ct)
    n = len(idx)
    pts = np.ascontiguousarray(ct.pts)
    out = np.zeros((n, 2, 2))
    for k in range(n):
        i0, i1 = int(idx[k]), int(idx[(k + 1) % n] + (M if k + 1 == n else 0))
        out[k, 0] = pts[i0 % M]
        out[k, 1] = piece_fit(pts, M, i0, i1, REPARAM)[:2]
    return out


def _freedom(ct: Contour, idx: np.ndarray) -> np.ndarray:
    """(n, 2, 2, 2) the projections of :func:`fit_constrained` for a loop at ``idx``."""
    M, n = len(ct), len(idx)
    out = np.zeros((n, 2, 2, 2))
    line = ct.line
    # corners are held only where the loop has a point for every one of them; where it has
    # not (a serif face's 15 curves against its 30 corners), the polish may move them
    hold = int(ct.corner.sum()) <= n
    for k in range(n):
        j = idx[k] % M
        d = line[j]
        if ct.corner[j] and hold:
            pass  # stays
        elif np.any(d):
            out[k, 0] = np.outer(d, d)
        else:
            out[k, 0] = np.eye(2)
        i1 = idx[(k + 1) % n] + (M if k + 1 == n else 0)
        ln = line[np.arange(idx[k], max(i1, idx[k] + 1)) % M]  # the end is the next piece's
        d = ln[0]
        if np.any(d) and np.all(np.abs(np.abs(ln @ d) - 1) < 1e-9):
            out[k, 1] = np.outer(d, d)
        else:
            out[k, 1] = np.eye(2)
    return out


def _piece_errors_px(ct: Contour, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per curve of a loop: the largest distance (px) of its piece's samples from the fitted
    curve at their parameters, and the sample index where it is largest."""
    M, n = len(ct), len(idx)
    err, where = np.zeros(n), np.zeros(n, np.int64)
    for k in range(n):
        i0, i1 = idx[k], idx[(k + 1) % n] + (M if k + 1 == n else 0)
        q = _piece(ct, i0, i1)
        b, _ = fit_piece(q)
        if len(q) < 3:
            continue
        d = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))]
        t = (d / max(d[-1], 1e-18))[:, None]
        fitted = (1 - t) ** 2 * q[0] + 2 * (1 - t) * t * b + t ** 2 * q[-1]
        e = np.linalg.norm(fitted - q, axis=1) * RES
        j = int(np.argmax(e))
        err[k], where[k] = e[j], i0 + j
    return err, where


def _mean_nearest(a: np.ndarray, b: np.ndarray) -> float:
    """Mean distance from the points ``a`` to their nearest of ``b``."""
    d = ((a[:, None, :] - b[None]) ** 2).sum(-1)
    return float(np.sqrt(d.min(1)).mean())


def match_loops(loops: list[np.ndarray], contours: list[Contour]) -> list[int | None]:
    """For each predicted loop (its on-curve points), the target contour it stands for
    (least total mean distance both ways, each contour at most once), or None."""
    import itertools
    if not contours:
        return [None] * len(loops)
    cost = np.array([[_mean_nearest(lp, c.pts) + _mean_nearest(c.pts[::8], lp)
                      for c in contours] for lp in loops])
    L, C = cost.shape
    if max(L, C) <= 6:  # a glyph's few loops: every assignment
        best, pick = np.inf, None
        for perm in itertools.permutations(range(max(L, C)), L):
            total = sum(cost[i, j] if j < C else 1e9 for i, j in enumerate(perm))
            if total < best:
                best, pick = total, perm
        return [int(j) if j < C else None for j in pick]
    from scipy.optimize import linear_sum_assignment
    rows, cols = linear_sum_assignment(cost)
    out: list[int | None] = [None] * len(loops)
    for r, c in zip(rows, cols):
        out[r] = int(c)
    return out


def _fit_loop(ct: Contour, guess: np.ndarray, origin: list, max_error_px, budget: int):
    """One loop fitted to its contour (already walked in the loop's direction): points,
    their freedom, the origins (grown by any splits) and how many curves splitting added."""
    idx = slide(ct, place_points(ct, guess))
    added = 0
    if max_error_px:
        for _ in range(8):
            err, where = _piece_errors_px(ct, idx)
            bad = [k for k in np.argsort(-err) if err[k] > max_error_px][:max(budget - added, 0)]
            ins = {}
            for k in bad:
                i0 = idx[k]
                i1 = idx[(k + 1) % len(idx)] + (len(ct) if k + 1 == len(idx) else 0)
                w = int(where[k])
                if not (i0 < w < i1):
                    w = (i0 + i1) // 2
                if i0 < w < i1:
                    ins[k] = w
            if not ins:
                break
            idx2, org2 = [], []
            for k in range(len(idx)):
                idx2.append(idx[k])
                org2.append(origin[k])
                if k in ins:
                    idx2.append(ins[k])
                    org2.append(origin[k])
            added += len(ins)
            idx, origin = slide(ct, np.array(idx2)), org2
    return _loop_points(ct, idx), _freedom(ct, idx), origin, added


#: curves of a loop added for a contour that no loop of the template stands for
NEW_LOOP_CURVES = 8


def _loop_jobs(cs: CurveSet, target) -> list[tuple]:
    """What :func:`fit_constrained` fits: per loop kept, (contour walked in the loop's
    direction, the loop's on-curve points as guesses, their origins); loops with no contour
    are left out, contours with no loop get a new one (origin -1) after the others."""
    contours = [sample_contour(c) for c in target.contours]
    contours = [c for c in contours if len(c) >= 3]
    sizes = list(cs.topology.loop_sizes)
    starts = np.r_[0, np.cumsum(sizes)[:-1]]
    loops_pts = [cs.points[s:s + n, 0] for s, n in zip(starts, sizes)]
    which = match_loops(loops_pts, contours)
    jobs = []
    for li, (s, n) in enumerate(zip(starts, sizes)):
        j = which[li]
        if j is None:
            continue  # no contour for this loop: dropped
        own = cs.points[s:s + n, 0]
        ct = contours[j]
        if (_signed_area(own) if n > 2 else 0.0) * ct.area < 0:
            ct = ct.reversed()  # walk the contour in the loop's direction
        jobs.append((ct, own, list(cs.origin[s:s + n])))
    for j in sorted(set(range(len(contours))) - {w for w in which if w is not None}):
        ct = contours[j]
        n = int(min(max(NEW_LOOP_CURVES, ct.corner.sum()), 15, len(ct) // 2))
        if n < 2:
            continue
        guess = ct.pts[np.linspace(0, len(ct), n, endpoint=False).astype(int)]
        jobs.append((ct, guess, [-1] * n))
    return jobs


def fit_constrained(cs: CurveSet, target, max_error_px: float | None = None,
                    max_curves: int = 96) -> tuple[CurveSet, np.ndarray]:
    """The curves ``cs`` (canvas) fitted to the outline ``target`` (canvas) by
    correspondence (module docstring).  Topology and curve order are kept where the
    glyph's contours and the template's loops stand for each other one to one; with
    ``max_error_px``, curves whose piece is fitted worse than that are split (their halves
    keep the curve's place and ``origin``) until all are within it or the glyph has
    ``max_curves`` curves.  Where they are not one to one, the outline wins over the
    template: a loop with no contour to stand for is dropped, and a contour with no loop
    (a letter drawn in more pieces than its template has loops) gets a loop of its own
    (``NEW_LOOP_CURVES`` curves, or one per corner, origin -1), after the others.

    Also returns, per point, the projection (C, 2, 2, 2) onto where it may move in a later
    polish and stay right: 0 for an on-curve point on a corner, ``d dᵀ`` for a point on a
    straight source edge of direction ``d`` (on-curve points on it, control points of a
    piece wholly on it), the identity otherwise."""
    jobs = _loop_jobs(cs, target)
    if not jobs:  # nothing to fit to: the curves as they are
        return cs, np.broadcast_to(np.eye(2), (cs.topology.n_curves, 2, 2, 2)).copy()
    budget = max_curves - cs.topology.n_curves
    new_pts, new_sizes, new_origin, new_proj = [], [], [], []
    for ct, guess, origin in jobs:
        pts, proj, origin, added = _fit_loop(ct, guess, origin, max_error_px, budget)
        budget -= added
        new_pts.append(pts)
        new_proj.append(proj)
        new_sizes.append(len(pts))
        new_origin += origin
    out = CurveSet(np.concatenate(new_pts), Topology(tuple(new_sizes)), None, cs.transform,
                   cs.character, cs.template, np.array(new_origin))
    return out, np.concatenate(new_proj)


class IncompatibleError(ValueError):
    """The masters of :func:`fit_compatible` cannot have the same curves: ``master`` (its
    index) is drawn in pieces that do not stand for the template's loops one to one."""

    def __init__(self, master: int, reason: str):
        super().__init__(reason)
        self.master = master


def _piece_length(ct: Contour, i0: int, i1: int) -> np.ndarray:
    """Cumulative arc length along the samples ``i0`` … ``i1`` (from 0)."""
    q = _piece(ct, i0, i1)
    return np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))]


def _ends(ct: Contour, idx: np.ndarray, k: int) -> tuple[int, int]:
    n = len(idx)
    return int(idx[k]), int(idx[(k + 1) % n] + (len(ct) if k + 1 == n else 0))


def _fraction(ct: Contour, idx: np.ndarray, k: int, where: int) -> float:
    """Where the sample ``where`` lies along curve ``k``'s piece, as a fraction of its
    length (0.5 where it is not inside)."""
    i0, i1 = _ends(ct, idx, k)
    if not i0 < where < i1:
        return 0.5
    d = _piece_length(ct, i0, i1)
    return float(d[where - i0] / d[-1]) if d[-1] > 0 else 0.5


def _at_fraction(ct: Contour, idx: np.ndarray, k: int, frac: float) -> int:
    """The sample of curve ``k``'s piece at ``frac`` of its length."""
    i0, i1 = _ends(ct, idx, k)
    d = _piece_length(ct, i0, i1)
    return i0 + int(np.argmin(np.abs(d - frac * d[-1])))


def _split_at(ct: Contour, idx: np.ndarray, k: int, where: int) -> int | None:
    """A sample index inside curve ``k``'s piece to split it at (``where`` if it is
    inside, else the middle), or None where the piece is too short to split."""
    n = len(idx)
    i0, i1 = int(idx[k]), int(idx[(k + 1) % n] + (len(ct) if k + 1 == n else 0))
    w = int(where) if i0 < where < i1 else (i0 + i1) // 2
    return w if i0 < w < i1 else None


#: rounds of :func:`_consensus` in :func:`fit_compatible`
CONSENSUS_ROUNDS = 2
#: weight in the consensus of a point on a corner against a free point: where one master
#: has a corner and another a smooth stretch, the smooth one follows the corner
CONSENSUS_CORNER_WEIGHT = 10.0


def _consensus(jobs, idx):
    """Each master's on-curve points placed again (:func:`place_points`) near one guess for
    all masters: the mean of where they are now, each master's points taken relative to its
    letter's bounding box, a point on a corner weighing ``CONSENSUS_CORNER_WEIGHT``.  Each
    master's own network guess puts a free point (one not on a corner) on the top bar of
    one font's Z and on the diagonal of another's, so the loop's points do not stand for
    the same parts of the letter and the instances between them cut across; one guess for
    all makes the same choice in every master.  The points are not slid afterwards
    (:func:`slide` lowers each master's own fit error with no regard for where the other
    masters' points are: it undid the consensus on a smooth counter)."""
    boxes = []
    for jm in jobs:
        allp = np.concatenate([ct.pts for ct, _, _ in jm])
        lo, hi = allp.min(0), allp.max(0)
        boxes.append((lo, np.maximum(hi - lo, 1e-9)))
    out = [list(ix) for ix in idx]
    for li in range(len(jobs[0])):
        rel, wts = [], []
        for m, (lo, size) in enumerate(boxes):
            ct = jobs[m][li][0]
            at = idx[m][li] % len(ct)
            rel.append((ct.pts[at] - lo) / size)
            wts.append(np.where(ct.corner[at], CONSENSUS_CORNER_WEIGHT, 1.0))
        wts = np.array(wts)[..., None]
        mean = (np.array(rel) * wts).sum(0) / wts.sum(0)
        for m, (lo, size) in enumerate(boxes):
            ct = jobs[m][li][0]
            out[m][li] = place_points(ct, lo + mean * size)
    return out


def fit_compatible(css: list[CurveSet], targets, max_error_px: float | None = None,
                   max_curves: int = 96) -> list[tuple[CurveSet, np.ndarray]]:
    """:func:`fit_constrained` of one letter in several masters so that every master gets
    the same topology and curve order (interpolation-compatible): each master's loops must
    stand for its contours one to one (else :class:`IncompatibleError`); the on-curve
    points are placed near one guess for all masters (:func:`_consensus`), so that each
    stands for the same part of the letter in every master; with
    ``max_error_px``, a curve is split in *every* master where *any* master's piece is fitted
    worse than that (the union of what each needs), at the same fraction of its length in
    every master (where the worst-fitted master's piece is farthest from its curve), until
    all are within it or a master has ``max_curves`` curves."""
    jobs = []
    for m, (cs, t) in enumerate(zip(css, targets)):
        jm = _loop_jobs(cs, t)
        n_loops = len(cs.topology.loop_sizes)
        if len(jm) != n_loops or any(o == -1 for _, _, org in jm for o in org):
            n_ct = len([c for c in t.contours if len(c)])
            raise IncompatibleError(m, f"drawn in {n_ct} contour(s) that do not stand for the "
                                       f"template's {n_loops} loop(s) one to one")
        jobs.append(jm)
    idx = [[slide(ct, place_points(ct, guess)) for ct, guess, _ in jm] for jm in jobs]
    for _ in range(CONSENSUS_ROUNDS if len(css) > 1 else 0):
        idx = _consensus(jobs, idx)
    origin = [list(org) for _, _, org in jobs[0]]
    if max_error_px:
        total = sum(len(o) for o in origin)
        for _ in range(8):
            grown = False
            for li in range(len(origin)):
                errs = [_piece_errors_px(jobs[m][li][0], idx[m][li]) for m in range(len(css))]
                worst = np.max([e for e, _ in errs], axis=0)
                ins = {}
                for k in np.argsort(-worst):
                    if worst[k] <= max_error_px or total + len(ins) >= max_curves:
                        break
                    # at the same fraction of the piece's length in every master: that of
                    # the worst-fitted master's worst sample (each master's own worst sample
                    # would split different parts of the letter)
                    mw = int(np.argmax([e[k] for e, _ in errs]))
                    frac = _fraction(jobs[mw][li][0], idx[mw][li], int(k), errs[mw][1][k])
                    at = [_split_at(jobs[m][li][0], idx[m][li], int(k),
                                    _at_fraction(jobs[m][li][0], idx[m][li], int(k), frac))
                          for m in range(len(css))]
                    if all(w is not None for w in at):
                        ins[int(k)] = at
                if not ins:
                    continue
                grown = True
                total += len(ins)
                for m in range(len(css)):
                    new = []
                    for k, i in enumerate(idx[m][li]):
                        new.append(int(i))
                        if k in ins:
                            new.append(ins[k][m])
                    idx[m][li] = np.array(new, np.int64)  # not slid: see _consensus
                org = []
                for k, o in enumerate(origin[li]):
                    org += [o, o] if k in ins else [o]
                origin[li] = org
            if not grown:
                break
    out = []
    for m, cs in enumerate(css):
        pts = [_loop_points(ct, ix) for (ct, _, _), ix in zip(jobs[m], idx[m])]
        proj = [_freedom(ct, ix) for (ct, _, _), ix in zip(jobs[m], idx[m])]
        out.append((CurveSet(np.concatenate(pts), Topology(tuple(len(p) for p in pts)), None,
                             cs.transform, cs.character, cs.template,
                             np.array(sum(origin, []))), np.concatenate(proj)))
    return out


def straighten_folds(cs: CurveSet) -> CurveSet:
    """The curves with every curve that doubles back on itself (a thin hairpin:
    :func:`glyphvec.geometry.structure.doubled_back`) made straight, its control point at
    its chord's middle: what the network's own curves need to be written without folds
    when they are not refined (``--no-refine``).  Topology and order are kept."""
    from glyphvec.geometry.structure import doubled_back
    seg = cs.segments
    bad = doubled_back(seg)
    if not bad.any():
        return cs
    pts = cs.points.copy()
    pts[bad, 1] = 0.5 * (seg[bad, 0] + seg[bad, 2])
    return CurveSet(pts, cs.topology, cs.strokes, cs.transform, cs.character, cs.template,
                    cs.origin)


def untangled(cs: CurveSet) -> CurveSet:
    """:func:`straighten_folds`, then, on a contour that still crosses itself or turns back
    at a point, each small loop cut out at its crossing and each small hook that turns back
    along its neighbour undone (:mod:`glyphvec.geometry.untangle`), kept where the
    glyph has fewer problems for it: the network's own curves where there is no outline to
    fit a folded glyph to (``eval --no-refine``'s figure, ``explore``).  Where there is
    one (``vectorize --no-refine``, ``repair``), a glyph that still folds after
    :func:`straighten_folds` is fitted to it instead, which is closer.  Topology and order
    are kept; a glyph with nothing to take out is returned as it is."""
    return _untangled(straighten_folds(cs))


def _untangled(cs: CurveSet) -> CurveSet:
    """:func:`untangled`'s second part: small loops cut and small hooks undone, on the
    contours that need it, then longer hooks that fold along their neighbour cut; each
    step kept where it leaves the glyph fewer problems, the loops also where they do so
    only with the folds cut after them.  Two steps, so that a fold cut is not what lets
    loop cuts that clear nothing through (a decorative O whose loops, cut, still cross:
    0.13 px further for no clean glyph)."""
    from glyphvec.geometry.structure import problems
    counted: dict[int, int] = {}

    def count(c: CurveSet) -> int:  # each candidate's problems, found once
        if id(c) not in counted:
            counted[id(c)] = len(problems(c.outline()))
        return counted[id(c)]

    seg = cs.segments
    turned = _turned(cs, seg)  # found once for both steps where the first changes nothing
    cut = _untangle_step(cs, False, turned, seg)  # cs itself where there is nothing to cut
    start = cut if cut is not cs and count(cut) < count(cs) else cs
    folded = (_untangle_step(cs, True, turned, seg) if start is cs
              else _untangle_step(start, True))
    best = folded if folded is not start and count(folded) < count(start) else start
    if cut is not cs and start is cs:  # the loops, kept with the folds cut after them
        both = _untangle_step(cut, True)
        if both is not cut and count(both) < count(best):
            best = both
    return best


def _turned(cs: CurveSet, seg: np.ndarray) -> np.ndarray:
    """Which of ``cs``'s contours (its segments ``seg``) turn back at a point."""
    from glyphvec.geometry.structure import cusps
    nxt = cs.topology.next_index()
    prev = np.empty_like(nxt)
    prev[nxt] = np.arange(len(nxt))
    return np.bincount(cs.topology.loop_of()[cusps(seg, prev)],
                       minlength=cs.topology.n_loops) > 0


def _untangle_step(cs: CurveSet, folds: bool, turned: np.ndarray | None = None,
                   seg: np.ndarray | None = None) -> CurveSet:
    """One step of :func:`_untangled`: loops and hooks, or (``folds``) folds, on the
    contours that need them; ``cs`` itself where nothing changes.  ``turned`` and
    ``seg``: :func:`_turned` of ``cs`` and its segments, where they are known."""
    import shapely
    from glyphvec.geometry import untangle
    from glyphvec.geometry.structure import FLATTEN, _ring, doubled_back
    if seg is None:
        seg = cs.segments
    nxt = cs.topology.next_index()
    loop = cs.topology.loop_of()
    # which contours turn back at a point or cross themselves: all of the glyph's at once
    if turned is None:
        turned = _turned(cs, seg)
    if folds:  # only the contours that turn back at a point
        if not turned.any():
            return cs
        rings = simple = None
    else:
        rings = shapely.linearrings(_ring(seg), indices=np.repeat(loop, FLATTEN))
        simple = shapely.is_simple(rings)
        if not (turned | ~simple).any():
            return cs
    pts, base = cs.points.copy(), 0
    for li, n in enumerate(cs.topology.loop_sizes):
        sl = slice(base, base + n)
        base += n
        if not turned[li] and (folds or simple[li]):
            continue
        local = (np.arange(n) + 1) % n
        own = seg[sl]
        now = segments_from_points(pts, nxt)
        others = [now[loop == j] for j in range(cs.topology.n_loops) if j != li]
        if folds:  # a hook too long to undo
            cut = untangle.cut_folds(own, others=others)
        else:
            # a counter (its first point within another contour's ring) is cut with the
            # glyph's other contours, whose fill tells where its loops lie in ink
            counter = bool(shapely.contains_xy(
                shapely.polygons(rings[np.arange(len(rings)) != li]), *own[0, 0]).any())
            cut = untangle.cut_loops(own, others=others, counter=counter)  # on a counter
            if cut is not None:
                own = segments_from_points(cut, local)
                back = doubled_back(own)  # a piece of a hook can run back along its chord
                cut[back, 1] = 0.5 * (own[back, 0] + own[back, 2])
                own = segments_from_points(cut, local)
            hooked = untangle.unhook(own)
            if hooked is not None:
                cut = hooked
        if cut is not None:
            pts[sl] = cut
    if np.array_equal(pts, cs.points):
        return cs
    return CurveSet(pts, cs.topology, cs.strokes, cs.transform, cs.character, cs.template,
                    cs.origin)
