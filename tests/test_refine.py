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


def test_iso_outline_of_a_grey_image_is_sub_pixel(quad_font):
    """The 0.5 iso-contour of an anti-aliased render lies on the true outline to a small
    fraction of a pixel; thresholding the same render is off by about half a pixel."""
    from glyphvec.frame import Transform
    from glyphvec.raster import coverage
    from glyphvec.trace import iso_outline
    s = sample_glyph(FontSource(quad_font).glyph("D"))
    res = 128
    ink = coverage(s.outline, res)  # anti-aliased, canvas placement
    px = Transform(1.0 / res, 1.0 / res, 0.0, 0.0)  # image pixels → canvas
    iso = iso_outline(ink, px)
    assert len(iso.contours) == 2  # outer contour and counter
    assert chamfer_px(s.outline, iso) < 0.15
    mask = (ink >= 0.5).astype(float)
    assert chamfer_px(s.outline, iso_outline(mask, px)) > 2 * chamfer_px(s.outline, iso)



def test_adaptive_splits_until_within_the_tolerance(quad_font):
    from glyphvec.refine import adaptive, curve_errors
    s = sample_glyph(FontSource(quad_font).glyph("D"))
    start = letter_templates()["D"].curves
    plain = refine([start], [s.outline], RefineConfig(steps=100))[0]
    ad = adaptive([start], [s.outline], 0.2, RefineConfig(steps=100), max_curves=60)[0]
    err, _ = curve_errors(ad, s.outline)
    assert ad.topology.n_curves > start.topology.n_curves
    assert ad.topology.n_loops == start.topology.n_loops
    assert err.max() <= 0.2 or ad.topology.n_curves >= 60 - 1
    assert chamfer_px(s.outline, ad.outline()) < chamfer_px(s.outline, plain.outline())
    assert set(ad.origin.tolist()) <= set(range(start.topology.n_curves))
    # a budget caps the number of curves
    capped = adaptive([start], [s.outline], 0.01, RefineConfig(steps=20), max_curves=22)[0]
    assert capped.topology.n_curves <= 22
