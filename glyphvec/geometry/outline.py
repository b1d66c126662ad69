"""Outlines as closed contours of single quadratic Bézier segments.

``Outline`` is what the font loader produces and what the distance kernel, the metric and
the rasterizer consume.  It is a pen producer (``draw(pen)``) and is built by a pen
consumer (``QuadSegmentPen``), so it is never a new outline format at the seams: the
fontTools pen protocol is.

Every segment is ``(p0, p1, p2)``: start, control, end.  A straight line is the degenerate
quadratic with its control at the midpoint (uniform parameter, exactly straight).  Runs of
TrueType off-curve points are split with ``decomposeQuadraticSegment`` so implied on-curve
points become explicit; cubics must be converted (``Cu2QuPen``) before they get here.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from fontTools.pens.basePen import AbstractPen, decomposeQuadraticSegment


@dataclass
class Outline:
    contours: list[np.ndarray] = field(default_factory=list)  # each (n, 3, 2) float64

    def __post_init__(self):
        self.contours = [np.asarray(c, dtype=np.float64).reshape(-1, 3, 2)
                         for c in self.contours if len(c)]

    @property
    def segments(self) -> np.ndarray:
        """All segments, ``(N, 3, 2)``."""
        if not self.contours:
            return np.zeros((0, 3, 2))
        return np.concatenate(self.contours, 0)

    def __len__(self) -> int:
        return sum(len(c) for c in self.contours)

    def is_empty(self) -> bool:
        return len(self) == 0

    def draw(self, pen: AbstractPen) -> None:
        for c in self.contours:
            pen.moveTo(tuple(c[0, 0]))
            for (_, p1, p2), line in zip(c, _lines(c)):
                if line:
                    pen.lineTo(tuple(p2))
                else:
                    pen.qCurveTo(tuple(p1), tuple(p2))
            pen.closePath()

    def rounded(self, grid: float = 1.0) -> "Outline":
        """Every point on the nearest multiple of ``grid`` (font units: integers)."""
        return Outline([np.round(c / grid) * grid for c in self.contours])

    def transformed(self, t) -> "Outline":
        """Apply a ``frame.Transform`` (or anything with ``apply``) to every point."""
        return Outline([t.apply(c) for c in self.contours])

    def bounds(self) -> tuple[float, float, float, float]:
        """Exact bounds (curve extrema, not control points)."""
        segs = self.segments
        if len(segs) == 0:
            raise ValueError("empty outline")
        pts = [segs[:, 0], segs[:, 2]]
        a, b, c = segs[:, 0], segs[:, 1], segs[:, 2]
        den = a - 2 * b + c
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(np.abs(den) > 1e-12, (a - b) / den, -1.0)
        for k in range(2):
            tk = t[:, k]
            ok = (tk > 0) & (tk < 1)
            if ok.any():
                tt = tk[ok][:, None]
                pts.append((1 - tt) ** 2 * a[ok] + 2 * (1 - tt) * tt * b[ok] + tt ** 2 * c[ok])
        allp = np.concatenate(pts, 0)
        return (float(allp[:, 0].min()), float(allp[:, 1].min()),
                float(allp[:, 0].max()), float(allp[:, 1].max()))

    def signed_areas(self) -> list[float]:
        """Signed area of each contour (positive = counter-clockwise in a y-up frame)."""
        return [_signed_area(c) for c in self.contours]

    def sample(self, n: int) -> np.ndarray:
        """About ``n`` points spaced evenly by arc length over the whole outline."""
        return sample_segments(self.segments, n)


def _lines(c: np.ndarray) -> np.ndarray:
    """For each segment of a contour ``(N, 3, 2)``: is its control point the chord's
    midpoint (a straight segment), to within 1e-9 of the coordinates' size?  All at once:
    a traced contour has thousands of segments, and a test per segment made drawing them
    the slowest part of reading a blurred picture."""
    c = np.asarray(c, dtype=float)
    mid = (c[:, 0] + c[:, 2]) / 2
    scale = np.maximum(1.0, np.abs(mid).max(1))
    return (np.abs(c[:, 1] - mid) <= (1e-9 * scale)[:, None]).all(1)


def _signed_area(c: np.ndarray) -> float:
    # Green's theorem, exact for quadratics: the polygon of on-curve points plus, for each
    # segment, the parabolic cap between chord and curve, 2/3 of the signed triangle
    # (p0, p1, p2), i.e. cross(p1 - p0, p2 - p0) / 3.
    p0, p1, p2 = c[:, 0], c[:, 1], c[:, 2]
    poly = 0.5 * np.sum(p0[:, 0] * p2[:, 1] - p2[:, 0] * p0[:, 1])
    d1, d2 = p1 - p0, p2 - p0
    bulge = (1.0 / 3.0) * np.sum(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
    return float(poly + bulge)


def eval_quad(segs: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Points of segments ``(N, 3, 2)`` at parameters ``t`` ``(N, k)`` → ``(N, k, 2)``."""
    t = t[..., None]
    a, b, c = segs[:, None, 0], segs[:, None, 1], segs[:, None, 2]
    return (1 - t) ** 2 * a + 2 * (1 - t) * t * b + t ** 2 * c


def segment_lengths(segs: np.ndarray, fine: int = 64) -> np.ndarray:
    """Arc length of each segment (polyline of ``fine`` pieces, as ``sample_segments``)."""
    tt = np.linspace(0.0, 1.0, fine + 1)
    pts = eval_quad(np.asarray(segs, dtype=np.float64), np.broadcast_to(tt, (len(segs), fine + 1)))
    return np.linalg.norm(np.diff(pts, axis=1), axis=-1).sum(1)


def sample_segments(segs: np.ndarray, n: int, fine: int = 64) -> np.ndarray:
    """``n`` points evenly spaced by arc length along the union of segments."""
    segs = np.asarray(segs, dtype=np.float64)
    if len(segs) == 0:
        return np.zeros((0, 2))
    tt = np.linspace(0.0, 1.0, fine + 1)
    pts = eval_quad(segs, np.broadcast_to(tt, (len(segs), fine + 1)))  # (N, f+1, 2)
    seglen = np.linalg.norm(np.diff(pts, axis=1), axis=-1)  # (N, f)
    cum = np.concatenate([[0.0], np.cumsum(seglen.ravel())])
    total = cum[-1]
    if total <= 0:
        return np.repeat(segs[:1, 0], n, 0)
    s = (np.arange(n) + 0.5) * total / n
    idx = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, seglen.size - 1)
    frac = (s - cum[idx]) / np.maximum(seglen.ravel()[idx], 1e-300)
    si, fi = np.divmod(idx, fine)
    t = (fi + np.clip(frac, 0, 1)) / fine
    return eval_quad(segs[si], t[:, None])[:, 0]


class QuadSegmentPen(AbstractPen):
    """Pen consumer that collects an ``Outline`` of single quadratic segments.

    Accepts lines and (possibly multi-point, possibly all-off-curve) quadratic runs;
    raises on cubics so a missing ``Cu2QuPen`` is caught, not silently approximated.
    Open contours are closed; zero-length segments are dropped.
    """

    def __init__(self):
        self.contours: list[list] = []
        self._cur: list | None = None
        self._start = None
        self._last = None

    def moveTo(self, pt):
        self._flush()
        self._cur = []
        self._start = self._last = np.asarray(pt, dtype=np.float64)

    def lineTo(self, pt):
        p = np.asarray(pt, dtype=np.float64)
        self._add(self._last, (self._last + p) / 2, p)
        self._last = p

    def qCurveTo(self, *points):
        if points[-1] is None:  # a contour of off-curve points only (TrueType)
            offs = [np.asarray(p, dtype=np.float64) for p in points[:-1]]
            self._flush()
            n = len(offs)
            if n == 0:
                return
            mids = [(offs[i] + offs[(i + 1) % n]) / 2 for i in range(n)]
            self._cur = []
            for i in range(n):
                self._cur.append((mids[i - 1], offs[i], mids[i]))
            self._start = self._last = mids[-1]
            self._flush()
            return
        for p1, p2 in decomposeQuadraticSegment(points) if len(points) > 2 else [points]:
            p1 = np.asarray(p1, dtype=np.float64)
            p2 = np.asarray(p2, dtype=np.float64)
            self._add(self._last, p1, p2)
            self._last = p2

    def curveTo(self, *points):
        raise ValueError("cubic segment reached QuadSegmentPen: convert with Cu2QuPen first")

    def closePath(self):
        self._flush()

    endPath = closePath

    def addComponent(self, glyphName, transformation):
        raise ValueError("component reached QuadSegmentPen: decompose first")

    def _add(self, p0, p1, p2):
        if self._cur is None:
            raise ValueError("segment without moveTo")
        if np.allclose(p0, p2) and np.allclose(p0, p1):
            return
        self._cur.append((p0, p1, p2))

    def _flush(self):
        if self._cur is not None and self._start is not None and self._last is not None:
            if not np.allclose(self._last, self._start):
                self._add(self._last, (self._last + self._start) / 2, self._start)
            if self._cur:
                self.contours.append(np.array(self._cur, dtype=np.float64))
        self._cur = None
        self._start = self._last = None

    def outline(self) -> Outline:
        self._flush()
        return Outline(list(self.contours))
