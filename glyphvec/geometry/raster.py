"""Rasters of outlines on the canvas, with FreeType (through fontTools' FreeTypePen).

Outlines come in canvas units (unit square, y down); the raster has ``res`` pixels a side,
row 0 at the top, values 0 (background) to 255 (ink), anti-aliased, nonzero fill.
"""
from __future__ import annotations

import numpy as np
from fontTools.pens.transformPen import TransformPen

from glyphvec.constants import RES


def rasterize(drawable, res: int = RES) -> np.ndarray:
    """Render anything with ``draw(pen)`` in canvas units to a ``(res, res)`` uint8 array."""
    from fontTools.pens.freetypePen import FreeTypePen
    pen = FreeTypePen(None)
    # canvas (y down, unit) → FreeType pixel space (y up): x*res, res - y*res
    drawable.draw(TransformPen(pen, (res, 0, 0, -res, 0, res)))
    buf, size = pen.buffer(width=res, height=res)
    return np.frombuffer(buf, dtype=np.uint8).reshape(res, res).copy()


def coverage(drawable, res: int = RES) -> np.ndarray:
    """Filled area per pixel in [0, 1] (float32)."""
    return rasterize(drawable, res).astype(np.float32) / 255.0


def coverage_on(drawable, transform, height: int, width: int) -> np.ndarray:
    """Filled area per pixel in [0, 1] (float64) of a canvas-unit drawable on an image's
    own ``height`` × ``width`` pixel grid, ``transform`` mapping that image's pixels (origin
    top-left, y down) to the canvas, as an image input's frame does."""
    from fontTools.pens.freetypePen import FreeTypePen
    sx, _, _, sy, dx, dy = transform.inverse().affine()  # canvas → image pixels
    pen = FreeTypePen(None)
    # image pixels (y down) → FreeType pixel space (y up): x, height - y
    drawable.draw(TransformPen(pen, (sx, 0, 0, -sy, dx, height - dy)))
    buf, _ = pen.buffer(width=width, height=height)
    return np.frombuffer(buf, dtype=np.uint8).reshape(height, width).astype(np.float64) / 255
