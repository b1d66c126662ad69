"""Interpolation (``glyphvec interpolate``): a straight path in curve space between two
glyphs of one topology, drawn as frames, with the nearest real glyph of an index per step."""
from __future__ import annotations

import numpy as np


def interpolate_points(a: np.ndarray, b: np.ndarray, steps: int) -> list[np.ndarray]:
    """``steps`` evenly spaced points of the straight path from ``a`` to ``b`` (both ends)."""
    ts = np.linspace(0.0, 1.0, max(steps, 2))
    return [(1 - t) * a + t * b for t in ts]
