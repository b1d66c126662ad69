import numpy as np

from glyphvec.fonts import FontSource
from glyphvec.metrics import chamfer_px
from glyphvec.refine import RefineConfig, refine
from glyphvec.sample import sample_glyph
from glyphvec.templates import letter_templates


def test_refine_moves_template_curves_onto_the_glyph(quad_font):
    s = sample_glyph(FontSource(quad_font).glyph("D"))
    start = letter_templates()["D"].curves  # DejaVu's D on the canvas, not this font's
    before = chamfer_px(s.outline, start.outline())
    out = refine([start], [s.outline], RefineConfig(steps=150))[0]
    after = chamfer_px(s.outline, out.outline())
    assert out.topology == start.topology  # topology and curve order kept
    assert after < 0.5 and after < 0.2 * before, (before, after)
    assert np.isfinite(out.points).all()
