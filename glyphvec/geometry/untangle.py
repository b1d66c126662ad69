"""Small folds of a contour taken out: what the network's own curves need where a contour
crosses itself in a small loop or turns back on itself at a point (:mod:`glyphvec.geometry.
structure`'s "folds or crosses itself" and "doubles back over a neighbour").

Where points of a letter lie close together (a Q's tail where it meets the bowl, a G's
spur) the network can place two of them a pixel out of order: the contour runs past the
place and comes back, a loop of a few pixels, or a hook whose end turns back along the
next curve.  A filled render hardly shows either; a
font editor shows a contour that crosses itself.

A loop is cut out at its crossing: the curve that enters it is kept up to the crossing,
the curve that leaves it from there, each an exact piece of the quadratic it was (de
Casteljau), so the outline is the one drawn less the loop, with a corner on a point where
the two meet.  The contour keeps its number of curves and its order (curves the loop held
become pieces of its neighbours), so correspondence with the template survives: index,
interpolation and exploration still compare curve k with curve k.  Only a loop whose
length is at most ``MAX_LOOP_PX``, or at most ``MAX_THIN_LOOP_PX`` while it holds no more
ink than a strip ``THIN_LOOP_PX`` wide along it (a thin loop: the contour runs out and
back along itself, a fold), or, on a counter, of any length where it holds one point of
the contour and cutting it changes the glyph's fill by no more than ``HIDDEN_PX2`` (a
corner of the counter run on into the ink around it and back, as a Q's into its bowl:
the two fills rendered and compared), is cut; a long crossing (two arms of a K laid over
each other) is a wrong shape, not a fold, and stays for the checks to report, and a
longer loop of a thin or decorative face can be a piece of the letter drawn crossed.
Where what stays of a curve at the crossing is a stub under ``STUB_PX`` (it would turn
back at the next point), the stub goes and its neighbour's end moves to the crossing
instead.

A hook (a curve that runs on past the point by at most ``HOOK_PX`` before it turns back
to it) is undone: its control point moved back along its chord until the curve meets the
point square to its chord, so that it no longer runs on and keeps its bulge.  A flick (a
nearly straight curve whose control point lies within ``HOOK_PX`` of the point, so that
its last fraction of a pixel turns back against the next curve: an F's crossbar corner)
is made straight, and so is a stub there (a curve shorter than ``STUB_PX``, whose
control point only turns it back).  A longer hook, up to ``FOLD_PX``, whose fold lies
along the curve beside it (within ``FOLD_GAP_PX`` of it) is cut instead: where it leaves
that curve clear of turning back, or else at its turn; both curves become the exact
pieces of themselves that stay, meeting there.
"""
from __future__ import annotations

import numpy as np

from glyphvec.constants import RES
from glyphvec.geometry.curves import segments_from_points
from glyphvec.geometry.outline import Outline, eval_quad
from glyphvec.geometry.raster import coverage
from glyphvec.geometry.structure import FLATTEN, _ring, cusps, doubled_back  # the check's own

#: the longest loop cut out (its length along the contour, pixels at 128²): points a pixel
#: or two out of order make a loop of a few pixels; a longer one can be a piece of the
#: letter drawn crossed (a thin face's tail, a decorative spur), whose ink a cut removes
MAX_LOOP_PX = 10.0
#: the longest hook undone: how far its curve runs on past the point it turns back at
#: (pixels at 128², along its chord): within a pixel of the raster the network sees; a
#: longer one can be a spike of the letter's own (a thin face's Q tail: 1.7 px)
HOOK_PX = 1.0
#: a longer loop is cut when its area is at most this many pixels times its length (its
#: mean width, pixels at 128²): a fold the network drew out and back along itself, whose
#: ink a filled render cannot show.  A hairpin's mean width is about half the gap between
#: its sides, so this cuts one whose sides are under a pixel apart; a hairline stroke is
#: 1 px wide or more.  (0.25 until issue 19's thirty-third session, which left Quicksand's
#: Q counter, a 34 px loop 0.39 px wide, crossing itself; docs/accuracy.md, structure.)
THIN_LOOP_PX = 0.5
#: ... and at most this long (pixels at 128²): a thin loop longer still can trace a part of
#: the letter (a decorative face's rule, 148 px), which a cut leaves with no outline near it
MAX_THIN_LOOP_PX = 40.0
#: a loop of a counter of any length that holds one point of the contour (a corner run
#: on into the ink around the counter and back) is cut when cutting it changes the
#: glyph's fill by at most this (pixels² at 128²: one pixel of the raster the network
#: sees), as where a Q's counter runs out into its bowl and back (Quicksand's, 34–40 px;
#: Mukta ExtraBold's, 53 px, 2 px wide): a filled render cannot show it at all.  A loop
#: over more points can trace a part of the letter that its crossing hid (Modak's E, the
#: slit of its upper arm: 87 px over four curves, cut, 0.96 → 3.44 px), and so can one
#: of an outer contour (decorative and script faces': docs/accuracy.md, structure); both
#: are left to the rules above
HIDDEN_PX2 = 1.0
#: what stays of a curve at a cut shorter than this (pixels at 128²) is a stub, and goes
STUB_PX = 0.5
#: the longest fold cut at its turn (pixels at 128², how far the curve runs on past the
#: point, or back before it, along its chord): a hook too long to undo by its control
#: point (FreeFarsi Bold Italic's T, 1.5 px back along the bar's edge before it turns;
#: undoing it moves the curve's bulge) whose fold lies along the curve beside it, so
#: that cutting it at the turn changes the fill by no more than a strip that long and
#: ``FOLD_GAP_PX`` wide could hold.  (3 until issue 19's thirty-seventh session, which
#: left the same face's L, 5.2 px back along its foot, and M PLUS 2 Thin's P turned
#: back; at 8, a decorative U cut 4.35 → 4.57 px: docs/accuracy.md, structure.)
FOLD_PX = 6.0
#: ... where the fold lies within this of the curve beside it (pixels at 128²)
FOLD_GAP_PX = 0.5
#: a fold is cut where, cut there, the outline turns by less than this (degrees): clear of
#: the check's ``structure.CUSP_DEG`` (175°), so that the glyph stays clean once its font
#: units are rounded
FOLD_TURN_DEG = 170.0
#: at most this many loops cut from one contour
MAX_CUTS = 4


def _at(seg, t):
    a, b, c = seg
    return (1 - t) ** 2 * a + 2 * (1 - t) * t * b + t * t * c


def _tangent(seg, t):
    a, b, c = seg
    return 2 * (1 - t) * (b - a) + 2 * t * (c - b)


def piece(seg: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """(3, 2) quadratic → (3, 2) the same curve between parameters ``t0`` and ``t1``
    (exact: its control is where the tangents at the two ends meet)."""
    p0 = _at(seg, t0)
    return np.array([p0, p0 + 0.5 * (t1 - t0) * _tangent(seg, t0), _at(seg, t1)])


def crossings(seg: np.ndarray, k: int = FLATTEN) -> list[tuple[float, float]]:
    """(n, 3, 2) closed chain → where its flattening crosses itself: pairs (u1, u2),
    u1 < u2, of positions along the contour in curves (curve index + t)."""
    P = _ring(seg, k)
    N = len(P)
    Q = np.roll(P, -1, 0)
    d = Q - P
    i, j = _near_edges(np.minimum(P, Q), np.maximum(P, Q), k)
    keep = (j >= i + 2) & ~((i == 0) & (j == N - 1))  # the closing edge meets the first
    i, j = i[keep], j[keep]
    r, s, w = d[i], d[j], P[j] - P[i]
    den = r[:, 0] * s[:, 1] - r[:, 1] * s[:, 0]
    ok = np.abs(den) > 1e-18
    den = np.where(ok, den, 1.0)
    x = (w[:, 0] * s[:, 1] - w[:, 1] * s[:, 0]) / den
    y = (w[:, 0] * r[:, 1] - w[:, 1] * r[:, 0]) / den
    hit = np.nonzero(ok & (x >= 0) & (x < 1) & (y >= 0) & (y < 1))[0]
    return [((i[h] + x[h]) / k, (j[h] + y[h]) / k) for h in hit]


def _near_edges(lo: np.ndarray, hi: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The pairs (i, j), i <= j, of a flattening's edges (their boxes ``lo``, ``hi``,
    ``k`` edges a curve) whose curves' boxes meet, in the order of ``np.triu_indices``:
    only they can cross, and :func:`crossings` tests no others."""
    n = len(lo) // k
    clo, chi = lo.reshape(n, k, 2).min(1) - 1e-9, hi.reshape(n, k, 2).max(1) + 1e-9
    meet = np.all((clo[:, None] <= chi[None]) & (clo[None] <= chi[:, None]), axis=2)
    a, b = np.nonzero(np.triu(meet))
    r = np.arange(k)
    i, j = (x.ravel() for x in np.broadcast_arrays(a[:, None, None] * k + r[None, :, None],
                                                   b[:, None, None] * k + r[None, None, :]))
    keep = i <= j
    i, j = i[keep], j[keep]
    order = np.lexsort((j, i))
    return i[order], j[order]


def _length(P: np.ndarray, u1: float, u2: float, k: int = FLATTEN) -> float:
    """Length of the contour from position ``u1`` forward to ``u2`` (> u1), along its
    flattening ``P`` (:func:`glyphvec.geometry.structure._ring`, ``k`` points a curve)."""
    idx = np.arange(int(np.floor(u1 * k)), int(np.floor(u2 * k)) + 2) % len(P)
    return float(np.linalg.norm(np.diff(P[idx], axis=0), axis=1).sum())


def _area(P: np.ndarray, u1: float, u2: float, k: int = FLATTEN) -> float:
    """Area enclosed by the contour from position ``u1`` forward to ``u2`` (a loop whose
    ends meet at a crossing), along its flattening ``P``: the shoelace of its points."""
    idx = np.arange(int(np.floor(u1 * k)) + 1, int(np.floor(u2 * k)) + 1) % len(P)
    q = P[idx]
    if len(q) < 3:
        return 0.0
    x, y = q[:, 0], q[:, 1]
    return 0.5 * abs(float(x @ np.roll(y, -1) - y @ np.roll(x, -1)))


def _exact(seg: np.ndarray, u1: float, u2: float) -> tuple[float, float]:
    """The crossing of the flattening made the curves' own (Newton, each position held
    in its curve); the flattening's where Newton goes further than a sample from it (to
    another crossing of the same two curves)."""
    n = len(seg)
    guess = (u1, u2)
    lo1, lo2 = np.floor(u1), np.floor(u2)
    for _ in range(8):
        s1, s2 = seg[int(lo1) % n], seg[int(lo2) % n]
        t1, t2 = u1 - lo1, u2 - lo2
        f = _at(s1, t1) - _at(s2, t2)
        J = np.stack([_tangent(s1, t1), -_tangent(s2, t2)], 1)
        if abs(np.linalg.det(J)) < 1e-18:
            break
        du = np.linalg.solve(J, -f)
        u1 = float(np.clip(u1 + du[0], lo1, lo1 + 1 - 1e-9))
        u2 = float(np.clip(u2 + du[1], lo2, lo2 + 1 - 1e-9))
    if max(abs(u1 - guess[0]), abs(u2 - guess[1])) > 1.0 / FLATTEN:
        return guess
    return u1, u2


def _cut(seg: np.ndarray, u1: float, u2: float, res: int = RES) -> np.ndarray | None:
    """The contour's (n, 2, 2) start and control points with the part from ``u1`` forward
    to ``u2`` cut out, or None where both lie on one curve.  The curves from the one at
    ``u1`` to the one at ``u2`` are refilled with the two pieces that stay, each split in
    parameter into as many curves as its share of their length; a piece shorter than
    ``STUB_PX`` gets none, and the point where it met its neighbour moves to the
    crossing."""
    n = len(seg)
    i, j = int(np.floor(u1)) % n, int(np.floor(u2)) % n
    m = (j - i) % n
    if m == 0:
        return None
    A = piece(seg[i], 0.0, u1 - np.floor(u1))
    B = piece(seg[j], u2 - np.floor(u2), 1.0)
    A[2] = B[0] = 0.5 * (A[2] + B[0])
    la, lb = (float(np.linalg.norm(p[2] - p[0])) + 1e-12 for p in (A, B))
    na = int(np.clip(round((m + 1) * la / (la + lb)), 1, m))
    out = seg[:, :2].copy()
    if (j + 1) % n != i and min(la, lb) * res < STUB_PX:  # the stub goes
        if lb <= la:
            na = m + 1
            out[(j + 1) % n, 0] = A[2]  # the next curve starts at the crossing
        else:
            na = 0
            # the curve before ends there: B's pieces start there, below
    q = i
    for p, cnt in ((A, na), (B, m + 1 - na)):
        for r in range(cnt):
            out[q % n] = piece(p, r / cnt, (r + 1) / cnt)[:2]
            q += 1
    return out


#: how much finer than the canvas :func:`fill_change` renders (4: a sixteenth of a pixel)
FILL_SUPERSAMPLE = 4


def fill_change(before: np.ndarray, after: np.ndarray, others=(), res: int = RES) -> float:
    """Area (pixels² at ``res``) where the fill of one contour ``before`` (n, 3, 2) and
    the glyph's ``others`` differs from that of ``after`` and the same others: what a
    filled render can show of a change to the contour.  Both are rendered as the metric's
    IoU and a font's renderer fill them (FreeType, non-zero winding), ``FILL_SUPERSAMPLE``
    times finer than ``res``, and their coverage compared."""
    return _fill_change(_fill(before, others, res), after, others, res)


def _fill(contour: np.ndarray, others, res: int) -> np.ndarray:
    """:func:`fill_change`'s render of one contour and the glyph's ``others``."""
    k = FILL_SUPERSAMPLE
    return coverage(Outline([contour, *others]), res * k).astype(np.float64)


def _fill_change(before: np.ndarray, after: np.ndarray, others, res: int) -> float:
    """:func:`fill_change` with the render ``before`` made already (:func:`_fill`)."""
    k = FILL_SUPERSAMPLE
    return float(np.abs(before - _fill(after, others, res)).sum()) / (k * k)


def cut_loops(seg: np.ndarray, max_px: float = MAX_LOOP_PX, res: int = RES, others=(),
              counter: bool = False) -> np.ndarray | None:
    """(n, 3, 2) closed chain → its (n, 2, 2) points with each loop of at most ``max_px``
    long, or thin (no more ink than a strip ``THIN_LOOP_PX`` wide along it) and at most
    ``MAX_THIN_LOOP_PX`` long, or, where the contour is a ``counter`` (it lies within
    another), of any length where it holds one of the contour's points and cutting it
    changes the fill of the glyph (this contour and its ``others``, (m, 3, 2) chains) by at
    most ``HIDDEN_PX2`` (a corner of the counter run on into the ink around it and back,
    which a filled render cannot show), cut out at its crossing (the outermost first, so
    loops within it go with it), or None where there is none."""
    n = len(seg)
    nxt = (np.arange(n) + 1) % n
    pts, cut = seg[:, :2].copy(), False
    for _ in range(MAX_CUTS):
        s = segments_from_points(pts, nxt)
        P, best = _ring(s), None
        for u1, u2 in crossings(s):
            fwd, back = _length(P, u1, u2), _length(P, u2, u1 + n)
            size, a, b = (fwd, u1, u2) if fwd <= back else (back, u2, u1 + n)
            if best is not None and size <= best[0]:
                continue
            if (size * res <= max_px or (size * res <= MAX_THIN_LOOP_PX and  # a thin loop
                                         _area(P, a, b) * res <= THIN_LOOP_PX * size)
                    or (counter and np.floor(b) - np.floor(a) <= 1
                        and _hidden(s, a, b, others, res))):
                best = (size, a, b)
        if best is None:
            break
        new = _cut(s, *_exact(s, best[1], best[2]), res=res)
        if new is None:
            break
        pts, cut = new, True
    return pts if cut else None


def _hidden(s: np.ndarray, a: float, b: float, others, res: int) -> bool:
    """Whether cutting the loop of chain ``s`` from ``a`` to ``b`` changes the fill of the
    glyph (``s`` and its ``others``) by at most ``HIDDEN_PX2`` pixels² at ``res``."""
    new = _cut(s, *_exact(s, a, b), res=res)
    if new is None:
        return False
    after = segments_from_points(new, (np.arange(len(s)) + 1) % len(s))
    return fill_change(s, after, others, res) <= HIDDEN_PX2


def overshoot(seg: np.ndarray, end: bool) -> float:
    """How far a (3, 2) quadratic runs on past its end (``end``) or back before its start,
    along its chord, before it turns back to that point (0 where it does not)."""
    L = _chord(seg)
    if L <= 1e-12:
        return 0.0
    _, along = _along(seg, 64)
    return float(max(along.max() - L, 0.0) if end else max(-along.min(), 0.0))


def _along(curve: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """``k`` + 1 parameters evenly over [0, 1], and how far the (3, 2) quadratic's points
    there lie along its chord from its start (canvas units)."""
    tt = np.linspace(0.0, 1.0, k + 1)
    u = (curve[2] - curve[0]) / _chord(curve)
    return tt, (eval_quad(curve[None], tt[None])[0] - curve[0]) @ u


def unhook(seg: np.ndarray, max_px: float = HOOK_PX, res: int = RES) -> np.ndarray | None:
    """(n, 3, 2) closed chain → its (n, 2, 2) points with, at each point where the outline
    turns back on itself (:func:`glyphvec.geometry.structure.cusps`), the curve whose end
    (or start) runs on past that point along its chord, by at most ``max_px``, no longer
    doing so: its control point moved along the chord until the curve meets the point
    square to its chord, keeping its bulge; None where there is none.  Where neither curve
    runs on, or the point still turns back once it does not (its neighbour leaves the
    other way), a curve whose control point lies within ``max_px`` of that point and of
    its chord's line (a flick: a nearly straight curve whose last fraction of a pixel
    turns back against its neighbour) is made straight, which moves it by at most half
    that; so is a curve there shorter than ``STUB_PX`` (a stub: too short for a render to
    show its bend, its control point only turns it back)."""
    at = np.nonzero(cusps(seg))[0]
    pts = seg[:, :2].copy()
    n, done = len(seg), False
    for k in at:
        ends = (((k - 1) % n, True), (k, False))  # the curve into the point, the one out
        undone = False
        for c, end in ends:
            over = overshoot(seg[c], end)
            if 0.0 < over * res <= max_px:
                a, b, e = seg[c]
                u = (e - a) / np.linalg.norm(e - a)
                back = (e - b) @ u if end else (b - a) @ u  # < 0: its tangent runs back
                if back < 0:
                    pts[c, 1] = b + back * u if end else b - back * u
                    done = undone = True
        if undone:  # unless the point still turns back: its neighbour leaves the other way
            undone = not cusps(segments_from_points(pts, (np.arange(n) + 1) % n))[k]
        straight = None if undone else next(  # a flick or a stub
            (c for c, end in ends if _flick(seg[c], end, max_px, res)
             or _chord(seg[c]) * res < STUB_PX), None)
        if straight is not None:
            pts[straight, 1] = 0.5 * (seg[straight, 0] + seg[straight, 2])
            done = True
    return pts if done else None


def cut_folds(seg: np.ndarray, others=(), max_px: float = FOLD_PX,
              res: int = RES) -> np.ndarray | None:
    """(n, 3, 2) closed chain → its (n, 2, 2) points with each fold cut, or None where
    there is none.  A fold: at a point where the outline turns back
    (:func:`glyphvec.geometry.structure.cusps`), the curve into it runs on past it (or
    the curve out of it runs back before it) along its chord by at most ``max_px``, and
    runs back along the curve beside it, within ``FOLD_GAP_PX`` of it.  Both curves are
    cut where the fold stops turning back (:func:`_fold_cuts`), each to the exact piece of
    its quadratic that stays, and meet there, so the point moves along the curve beside it
    toward where the fold turned; kept only where the point no longer turns back and the
    fill of the glyph (this contour and its ``others``, (m, 3, 2) chains) changes by no
    more than a strip ``max_px`` long and ``FOLD_GAP_PX`` wide (pixels² at ``res``)."""
    n = len(seg)
    nxt = (np.arange(n) + 1) % n
    pts, done = seg[:, :2].copy(), False

    def kept(new: np.ndarray, s: np.ndarray, k: int, before: list) -> bool:
        after = segments_from_points(new, nxt)
        if cusps(after)[k]:
            return False
        if not before:  # the fill before, rendered once for the cuts at this point
            before.append(_fill(s, others, res))
        return _fill_change(before[0], after, others, res) <= max_px * FOLD_GAP_PX

    for k in np.nonzero(cusps(seg))[0]:
        s = segments_from_points(pts, nxt)
        before: list = []
        for c, end in (((k - 1) % n, True), (k, False)):
            if not 0.0 < overshoot(s[c], end) * res <= max_px:
                continue
            new = next((x for x in _fold_cuts(s, pts, c, end, res)
                        if kept(x, s, k, before)), None)
            if new is not None:
                pts, done = new, True
                break
    return pts if done else None


def _fold_cuts(s: np.ndarray, pts: np.ndarray, c: int, end: bool,
               res: int) -> list[np.ndarray]:
    """:func:`cut_folds`' cuts to try, in turn, of curve ``c`` of chain ``s`` (points
    ``pts``), which folds past its end (``end``) or before its start along the curve
    beside it.  Walked from the point toward the fold's turn while it lies within
    ``FOLD_GAP_PX`` of that curve: the first place where the outline, cut there, turns by
    less than ``FOLD_TURN_DEG`` and the piece left does not run back along itself; then
    its turn, if that lies within ``FOLD_GAP_PX`` of the curve beside.  The curve beside
    is cut at its point nearest the cut, and the two meet where the folded curve was
    cut."""
    n = len(s)
    curve = s[c]
    tt, along = _along(curve, 256)
    turn = int(np.argmax(along) if end else np.argmin(along))
    b = (c + 1) % n if end else (c - 1) % n  # the curve beside, which the fold ran along
    on = eval_quad(s[b][None], tt[None])[0]
    at = eval_quad(curve[None], tt[None])[0]
    dx, dy = at[:, None, 0] - on[None, :, 0], at[:, None, 1] - on[None, :, 1]
    near = np.sqrt(dx * dx + dy * dy)  # each of its points from each of the curve beside
    gap = near.min(1) * res  # how far each of its points lies from the curve beside
    last = len(tt) - 1
    clear = np.cos(np.radians(FOLD_TURN_DEG))

    def cut_at(q: int, turned: bool) -> np.ndarray | None:
        i = int(np.argmin(near[q]))
        if near[q, i] * res > FOLD_GAP_PX or i in (0, last) or q in (0, last):
            return None
        kept = piece(curve, 0.0, float(tt[q])) if end else piece(curve, float(tt[q]), 1.0)
        beside = piece(s[b], float(tt[i]), 1.0) if end else piece(s[b], 0.0, float(tt[i]))
        cut = kept[2] if end else kept[0]
        t_in, t_out = ((cut - kept[1], beside[1] - cut) if end
                       else (cut - beside[1], kept[1] - cut))
        norm = np.linalg.norm(t_in) * np.linalg.norm(t_out)
        if not turned and (norm <= 1e-24 or (t_in @ t_out) / norm < clear
                           or doubled_back(kept[None])[0]):
            return None  # cut here, it would still turn back (or nearly), or run back
        out = pts.copy()
        out[c] = kept[:2]
        out[b] = (cut, beside[1]) if end else beside[:2]
        return out

    nearest = near.argmin(1)
    rough = _turns(curve, s[b], tt, nearest, end) >= clear - 1e-6  # cut_at decides
    cuts = []
    for q in range(last - 1, turn - 1, -1) if end else range(1, turn + 1):
        if gap[q] > FOLD_GAP_PX:
            break  # it has left the curve beside
        if not rough[q] or nearest[q] in (0, last):
            continue  # it would turn back there (or nearly), or leave the curve beside
        out = cut_at(q, False)
        if out is not None:
            cuts.append(out)
            break
    out = cut_at(turn, True)
    return cuts if out is None else cuts + [out]


def _turns(curve: np.ndarray, beside: np.ndarray, tt: np.ndarray, nearest: np.ndarray,
           end: bool) -> np.ndarray:
    """For each parameter of ``tt``, the cosine of the outline's turn where
    :func:`_fold_cuts` would cut the (3, 2) quadratic ``curve`` there and ``beside`` at
    its parameter ``tt[nearest]``: the same tangents as its ``cut_at`` takes, for all
    the parameters at once (so that only those it keeps are tried one by one)."""
    t, u = tt[:, None], tt[nearest][:, None]
    at, on = _at(curve, t), _at(beside, u)
    if end:  # the curve kept up to t, the curve beside from u (piece's controls)
        t_in = at - (curve[0] + 0.5 * t * _tangent(curve, 0.0))
        t_out = on + 0.5 * (1 - u) * _tangent(beside, u) - at
    else:  # the curve beside up to u, the curve kept from t
        t_in = at - (beside[0] + 0.5 * u * _tangent(beside, 0.0))
        t_out = 0.5 * (1 - t) * _tangent(curve, t)
    norm = np.linalg.norm(t_in, axis=1) * np.linalg.norm(t_out, axis=1)
    cos = (t_in * t_out).sum(1) / np.maximum(norm, 1e-300)
    return np.where(norm <= 1e-24, -2.0, cos)


def _chord(curve: np.ndarray) -> float:
    """The (3, 2) quadratic's chord length."""
    return float(np.linalg.norm(curve[2] - curve[0]))


def _flick(curve: np.ndarray, end: bool, max_px: float, res: int) -> bool:
    """Whether the (3, 2) quadratic is a flick at its end (``end``) or start: longer than
    ``2 * max_px`` pixels, its control point within ``max_px`` of that point and of its
    chord's line, so that only its last fraction of a pixel turns."""
    a, b, e = curve
    ch = e - a
    L = _chord(curve)
    if L * res <= 2 * max_px:
        return False  # a short curve: its control sets its direction, not a flick
    off = abs(float((b - a)[0] * ch[1] - (b - a)[1] * ch[0])) / L  # from the line
    near = float(np.linalg.norm(b - (e if end else a)))
    return near * res <= max_px and off * res <= max_px
