"""The outline of a grey glyph image: its 0.5 iso-contour, at sub-pixel precision.

An anti-aliased image encodes the edge position within a pixel in its grey levels; a
thresholded mask throws that away.  Marching squares (contourpy) on the ink coverage
recovers the edge as a polyline; its segments (straight lines as degenerate quadratics)
are the refinement target for image inputs, as the font's own outline is for fonts.
"""
from __future__ import annotations

import numpy as np

from .frame import Transform
from .outline import Outline


def iso_outline(ink: np.ndarray, transform: Transform, level: float = 0.5,
                min_step: float = 0.25 / 128, min_area: float = 0.0) -> Outline:
    """Closed polylines where ``ink`` (H, W) crosses ``level``, mapped by ``transform``
    (image pixels → canvas); vertices closer than ``min_step`` canvas units are merged and
    contours enclosing less than ``min_area`` (canvas units²) dropped (specks, like
    potrace's ``--turdsize``)."""
    import contourpy
    z = np.pad(np.asarray(ink, dtype=np.float64), 1)  # every contour closes inside the pad
    gen = contourpy.contour_generator(z=z, line_type=contourpy.LineType.Separate)
    contours = []
    for line in gen.lines(level):
        pts = transform.apply(np.asarray(line, dtype=np.float64) - 1.0 + 0.5)  # pixel centres
        keep = [pts[0]]
        for q in pts[1:]:
            if np.hypot(*(q - keep[-1])) >= min_step:
                keep.append(q)
        pts = np.array(keep)
        if len(pts) >= 2 and np.hypot(*(pts[-1] - pts[0])) < min_step:
            pts = pts[:-1]  # the closing vertex repeats the first
        if len(pts) < 3:
            continue
        x, y = pts[:, 0], pts[:, 1]
        if min_area and 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) \
                < min_area:
            continue
        a, c = pts, np.roll(pts, -1, axis=0)
        contours.append(np.stack([a, 0.5 * (a + c), c], 1))
    return Outline(contours)
