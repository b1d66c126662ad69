"""Is an outline right as an outline, not only as a picture (docs/design.md, Export)?

Each contour, flattened densely, must be a simple closed curve (no fold: a curve doubling
back over itself or a neighbour has zero area and is invisible when filled, but makes the
flattened ring touch itself), and no two contours may cross or touch.  shapely (GEOS) does
the geometry: robust predicates on the flattened rings, which is what overlap removal and
stroking tools meet in a font editor.
"""
from __future__ import annotations

import numpy as np

#: points per quadratic when flattening (uniform in t, the endpoint of the last included)
FLATTEN = 16


def _ring(segments: np.ndarray, k: int = FLATTEN) -> np.ndarray:
    """(N, 3, 2) closed chain of quadratics → (N·k, 2) points of its flattening."""
    t = (np.arange(k) / k)[None, :, None]
    a, b, c = segments[:, None, 0], segments[:, None, 1], segments[:, None, 2]
    pts = (1 - t) ** 2 * a + 2 * (1 - t) * t * b + t ** 2 * c
    return pts.reshape(-1, 2)


#: a curve doubles back when its tangent at an end points backwards along its chord by
#: more than this share of the chord (a control point beyond an end, as on a folded stem)
BACK_TOL = 1e-3
#: ... while its control point is this close to the chord's line (a share of the chord):
#: a thin hairpin that retraces itself, not a hook that encloses area
THIN = 0.1


def doubled_back(seg: np.ndarray) -> np.ndarray:
    """(N, 3, 2) quadratics → (N,) bool: the curve runs back along itself.  Its tangent is
    linear in t, so it points against the chord somewhere exactly when it does at an end;
    a curve with no chord but a control point elsewhere is a spike.  Only a thin one
    counts (the control point near the chord's line): that is a fold, whose doubled part
    has no area and hides in a filled render; a hook that turns sharply but encloses area
    is a curve, if an unusual one."""
    a, b, c = seg[:, 0], seg[:, 1], seg[:, 2]
    ch = c - a
    L2 = (ch * ch).sum(1)
    spike = (L2 <= 1e-24) & (((b - a) ** 2).sum(1) > 1e-24)
    lim = -BACK_TOL * np.maximum(L2, 1e-300)
    back = (((b - a) * ch).sum(1) < lim) | (((c - b) * ch).sum(1) < lim)
    cross = np.abs((b - a)[:, 0] * ch[:, 1] - (b - a)[:, 1] * ch[:, 0])
    thin = cross < THIN * np.maximum(L2, 1e-300)
    return spike | (back & thin & (L2 > 1e-24))


#: at an on-curve point the outline doubles back over its neighbour when it turns more
#: than this (degrees): a cusp, the hairpin of two curves folded onto each other
CUSP_DEG = 175.0


def cusps(seg: np.ndarray, prev: np.ndarray | None = None) -> np.ndarray:
    """(N, 3, 2) closed chain → (N,) bool: the outline turns back at the start of curve k
    (the end tangent of curve k-1 against the start tangent of curve k).  ``prev``: for
    the curves of several contours at once, the index of the curve before each."""
    a, b, c = seg[:, 0], seg[:, 1], seg[:, 2]
    t_out = np.where((np.abs(b - a).sum(1) > 1e-12)[:, None], b - a, c - a)
    t_in = np.where((np.abs(c - b).sum(1) > 1e-12)[:, None], c - b, c - a)
    t_in = np.roll(t_in, 1, 0) if prev is None else t_in[prev]
    n = np.linalg.norm(t_in, axis=1) * np.linalg.norm(t_out, axis=1)
    cos = (t_in * t_out).sum(1) / np.maximum(n, 1e-300)
    return (n > 1e-24) & (cos < np.cos(np.radians(CUSP_DEG)))


def problems(outline, k: int = FLATTEN) -> list[str]:
    """What is wrong with ``outline`` as an outline: [] when no curve doubles back, every
    contour is simple and no two contours cross or touch; otherwise one short description
    per problem."""
    from shapely.geometry import LinearRing
    rings, out = [], []
    for i, seg in enumerate(outline.contours):  # each (n, 3, 2) float64
        back = np.nonzero(doubled_back(seg))[0]
        if len(back):
            out.append(f"contour {i}: curve {int(back[0])} doubles back"
                       + (f" (and {len(back) - 1} more)" if len(back) > 1 else ""))
        cusp = np.nonzero(cusps(seg))[0]
        if len(cusp):
            out.append(f"contour {i}: doubles back over a neighbour at point {int(cusp[0])}")
        pts = _ring(seg, k)
        keep = np.r_[True, np.any(np.abs(np.diff(pts, axis=0)) > 1e-12, axis=1)]
        pts = pts[keep]
        if len(pts) < 3:
            out.append(f"contour {i} is degenerate")
            rings.append(None)
            continue
        ring = LinearRing(pts)
        if not ring.is_simple:
            out.append(f"contour {i} folds or crosses itself")
        rings.append(ring)
    for i in range(len(rings)):
        for j in range(i + 1, len(rings)):
            if rings[i] is not None and rings[j] is not None and rings[i].intersects(rings[j]):
                out.append(f"contours {i} and {j} cross")
    return out


def is_clean(outline) -> bool:
    return not problems(outline)
