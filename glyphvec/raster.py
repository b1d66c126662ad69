"""Rasters of outlines on the canvas, with FreeType (through fontTools' FreeTypePen).

Outlines come in canvas units (unit square, y down); the raster has ``res`` pixels a side,
row 0 at the top, values 0 (background) to 255 (ink), anti-aliased, nonzero fill.
"""
from __future__ import annotations

import numpy as np
from fontTools.pens.transformPen import TransformPen


def rasterize(drawable, res: int = 128) -> np.ndarray:
    """Render anything with ``draw(pen)`` in canvas units to a ``(res, res)`` uint8 array."""
    from fontTools.pens.freetypePen import FreeTypePen
    pen = FreeTypePen(None)
    # canvas (y down, unit) → FreeType pixel space (y up): x*res, res - y*res
    drawable.draw(TransformPen(pen, (res, 0, 0, -res, 0, res)))
    buf, size = pen.buffer(width=res, height=res)
    return np.frombuffer(buf, dtype=np.uint8).reshape(res, res).copy()


def coverage(drawable, res: int = 128) -> np.ndarray:
    """Filled area per pixel in [0, 1] (float32)."""
    return rasterize(drawable, res).astype(np.float32) / 255.0
