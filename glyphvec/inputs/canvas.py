"""A glyph placed on the canvas: raster, frame and exact target field (docs/design.md, The data path)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from glyphvec.constants import RES
from glyphvec.errors import GlyphError, GlyphvecError
from glyphvec.inputs.fonts import Glyph
from glyphvec.geometry.frame import Transform, frame_for_bounds
from glyphvec.geometry.outline import Outline
from glyphvec.geometry.raster import rasterize


@dataclass
class GlyphSample:
    char: str
    raster: np.ndarray  # (res, res) uint8, ink = 255
    transform: Transform  # source units → canvas
    outline: Outline  # canvas units
    advance: float = 0.0
    field: np.ndarray | None = None  # (res, res) float32, pixels

    @property
    def res(self) -> int:
        return self.raster.shape[0]


def place(outline_src: Outline, y_up: bool = True) -> tuple[Transform, Outline]:
    t = frame_for_bounds(outline_src.bounds(), y_up=y_up)
    return t, outline_src.transformed(t)


def sample_glyph(glyph: Glyph, res: int = RES, field: bool = False,
                 field_res: int | None = None) -> GlyphSample:
    t, oc = place(glyph.outline)
    s = GlyphSample(glyph.char, rasterize(oc, res), t, oc, glyph.advance)
    if field:
        from glyphvec.geometry.fields import outline_field
        s.field = outline_field(oc.segments, field_res or res).numpy()
    return s


def sample_letters(src, letters, res: int = RES, field: bool = False,
                   report_missing: bool = True) -> tuple[list[GlyphSample], list[GlyphvecError]]:
    """Each of ``letters`` of the font ``src`` (a :class:`~glyphvec.inputs.fonts.FontSource`)
    placed on the canvas, in order.  A letter that cannot be used is an error in the second
    list, not an exception, so a font's other letters go on: one missing from the cmap
    (when ``report_missing``; otherwise it is skipped silently) or with an unusable outline."""
    samples, errors = [], []
    for ch in letters:
        if not src.has(ch):
            if report_missing:
                errors.append(GlyphError("character is not in the font's cmap", src.path, ch))
            continue
        try:
            samples.append(sample_glyph(src.glyph(ch), res=res, field=field))
        except GlyphvecError as e:
            errors.append(e)
    return samples, errors
