"""Rasters of outlines on the canvas, with FreeType (through fontTools' FreeTypePen).

Outlines come in canvas units (unit square, y down); the raster has ``res`` pixels a side,
row 0 at the top, values 0 (background) to 255 (ink), anti-aliased, nonzero fill.
"""
from __future__ import annotations

import ctypes

import numpy as np
from fontTools.pens.transformPen import TransformPen

from glyphvec.constants import RES


def rasterize(drawable, res: int = RES) -> np.ndarray:
    """Render anything with ``draw(pen)`` in canvas units to a ``(res, res)`` uint8 array."""
    # canvas (y down, unit) → FreeType pixel space (y up): x*res, res - y*res
    return _render(drawable, (res, 0, 0, -res, 0, res), res, res)


def coverage(drawable, res: int = RES) -> np.ndarray:
    """Filled area per pixel in [0, 1] (float32)."""
    return rasterize(drawable, res).astype(np.float32) / 255.0


def coverage_on(drawable, transform, height: int, width: int) -> np.ndarray:
    """Filled area per pixel in [0, 1] (float64) of a canvas-unit drawable on an image's
    own ``height`` × ``width`` pixel grid, ``transform`` mapping that image's pixels (origin
    top-left, y down) to the canvas, as an image input's frame does."""
    sx, _, _, sy, dx, dy = transform.inverse().affine()  # canvas → image pixels
    # image pixels (y down) → FreeType pixel space (y up): x, height - y
    return _render(drawable, (sx, 0, 0, -sy, dx, height - dy), height,
                   width).astype(np.float64) / 255


def _render(drawable, affine, height: int, width: int) -> np.ndarray:
    """``drawable`` drawn through ``affine`` (fontTools' 6-tuple) into FreeType's pixel
    space and rendered on a ``height`` × ``width`` grid → uint8 (height, width).

    An :class:`Outline` goes to FreeType as arrays (:func:`_outline_arrays`), the same
    points and tags fontTools' ``FreeTypePen`` would build from it point by point, so the
    same bytes come back (tested); a traced picture's contours have thousands of points,
    and building them one Python call at a time was half the cost of reading a blurred
    picture (docs/benchmarks.md). Anything else is drawn through the pen."""
    from glyphvec.geometry.outline import Outline
    if isinstance(drawable, Outline):
        arrays = _outline_arrays(drawable, affine)
        if arrays is not None:
            return _ft_bitmap(*arrays, height, width)
    from fontTools.pens.freetypePen import FreeTypePen
    pen = FreeTypePen(None)
    drawable.draw(TransformPen(pen, affine))
    buf, _ = pen.buffer(width=width, height=height)
    return np.frombuffer(buf, dtype=np.uint8).reshape(height, width).copy()


#: FreeType's outline point tags and the most points an FT_Outline holds (a C short)
_TAG_ON, _TAG_CONIC, _MAX_POINTS = 1, 0, 32767
#: FreeType's coordinate type, FT_Pos: a C long (64 bits on Linux and macOS, 32 on Windows)
_FT_POS = np.dtype(f"i{ctypes.sizeof(ctypes.c_long)}")


def _outline_arrays(outline, affine):
    """(points (N, 2) FT_Pos in 26.6 fixed point, tags (N,) uint8, contour ends (K,) int16)
    of ``outline`` through ``affine`` as ``Outline.draw`` into ``TransformPen`` into
    ``FreeTypePen`` gives them: each contour's start on the curve, then per segment its
    end (a line) or its control and end (a quadratic), the transform computed in the same
    order (``xx*x + yx*y + dx``) and rounded as ``otRound(v * 64)``; None if there are
    more points than an FT_Outline holds, an empty contour or a coordinate that is not
    finite (the pen's path then says what happens, as it did before)."""
    from glyphvec.geometry.outline import _lines
    xx, xy, yx, yy, dx, dy = (float(v) for v in affine)
    pts, tags, ends, n = [], [], [], 0
    for c in outline.contours:
        c = np.asarray(c, dtype=np.float64)
        if len(c) == 0:
            return None
        keep = np.stack([~_lines(c), np.ones(len(c), bool)], 1).ravel()
        p = np.concatenate([c[:1, 0], c[:, 1:].reshape(-1, 2)[keep]])
        t = np.concatenate([[_TAG_ON], np.tile([_TAG_CONIC, _TAG_ON], len(c))[keep]])
        pts.append(p)
        tags.append(t)
        n += len(p)
        ends.append(n - 1)
    if not pts:
        return np.zeros((0, 2), _FT_POS), np.zeros(0, np.uint8), np.zeros(0, np.int16)
    if n > _MAX_POINTS:
        return None
    p = np.concatenate(pts)
    x, y = p[:, 0], p[:, 1]
    q = np.stack([xx * x + yx * y + dx, xy * x + yy * y + dy], 1)
    if not np.isfinite(q).all():
        return None
    fixed = np.floor(q * 64 + 0.5).astype(_FT_POS)
    return fixed, np.concatenate(tags).astype(np.uint8), np.asarray(ends, np.int16)


def _ft_bitmap(points, tags, ends, height: int, width: int) -> np.ndarray:
    """FreeType's anti-aliased, nonzero-fill rendering of an outline given as arrays
    (:func:`_outline_arrays`), as ``FreeTypePen.buffer`` makes it → uint8 (height, width)."""
    import freetype
    from freetype.ft_structs import FT_Bitmap, FT_Outline, FT_Vector
    from freetype.raw import FT_Outline_Get_Bitmap
    out = np.zeros((height, width), np.uint8)
    if len(points) == 0:
        return out
    points = np.ascontiguousarray(points, _FT_POS)
    tags = np.ascontiguousarray(tags, np.uint8)
    ends = np.ascontiguousarray(ends, np.int16)
    outline = FT_Outline(
        ctypes.c_short(len(ends)), ctypes.c_short(len(points)),
        points.ctypes.data_as(ctypes.POINTER(FT_Vector)),
        tags.ctypes.data_as(ctypes.POINTER(ctypes.c_ubyte)),
        ends.ctypes.data_as(ctypes.POINTER(ctypes.c_short)), ctypes.c_int(0))
    bitmap = FT_Bitmap(ctypes.c_int(height), ctypes.c_int(width), ctypes.c_int(width),
                       out.ctypes.data_as(ctypes.POINTER(ctypes.c_ubyte)),
                       ctypes.c_short(256), ctypes.c_ubyte(2), ctypes.c_char(0),
                       ctypes.c_void_p(None))
    err = FT_Outline_Get_Bitmap(freetype.get_handle(), ctypes.byref(outline),
                                ctypes.byref(bitmap))
    if err != 0:
        from freetype.ft_errors import FT_Exception
        raise FT_Exception(err)
    return out
