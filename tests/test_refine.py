import numpy as np

from glyphvec.inputs.fonts import FontSource
from glyphvec.geometry.metrics import chamfer_px
from glyphvec.apps.refine import RefineConfig, refine
from glyphvec.inputs.canvas import sample_glyph
from glyphvec.model.templates import letter_templates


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
    from glyphvec.geometry.frame import Transform
    from glyphvec.geometry.raster import coverage
    from glyphvec.geometry.trace import iso_outline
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
    from glyphvec.apps.refine import adaptive, curve_errors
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


def test_iso_outline_drops_specks_and_robust_refinement_ignores_far_ink():
    from glyphvec.geometry.curves import CurveSet, Topology
    from glyphvec.geometry.frame import Transform
    from glyphvec.geometry.outline import Outline
    from glyphvec.geometry.trace import iso_outline
    ink = np.zeros((64, 64), np.float32)
    ink[16:48, 16:48] = 1.0
    ink[2, 60] = 1.0  # a one-pixel speck
    px = Transform(1 / 64, 1 / 64, 0, 0)
    assert len(iso_outline(ink, px).contours) == 2
    clean = iso_outline(ink, px, min_area=4 / 64 ** 2)
    assert len(clean.contours) == 1
    # a square of 4 straight curves on the box; the target also holds a far-away blob:
    # robust refinement leaves the square where it is, plain refinement drags it off
    sq = np.array([[0.25, 0.25], [0.75, 0.25], [0.75, 0.75], [0.25, 0.75]])
    pts = np.stack([sq, (sq + np.roll(sq, -1, 0)) / 2], 1)
    cs = CurveSet(pts, Topology((4,)))
    blob = Outline([np.array([[[0.9, 0.02], [0.95, 0.02], [0.98, 0.02]],
                              [[0.98, 0.02], [0.98, 0.06], [0.98, 0.1]],
                              [[0.98, 0.1], [0.94, 0.1], [0.9, 0.1]],
                              [[0.9, 0.1], [0.9, 0.06], [0.9, 0.02]]])])
    target = Outline(clean.contours + blob.contours)
    robust = refine([cs], [target], RefineConfig(steps=60, robust_px=2.0))[0]
    plain = refine([cs], [target], RefineConfig(steps=60))[0]
    drift = lambda c: np.abs(c.points[:, 0] - pts[:, 0]).max() * 128  # noqa: E731
    assert drift(robust) < 1.5 < drift(plain)


def test_a_tangled_start_is_retried_from_the_template(quad_font):
    from glyphvec.geometry.curves import CurveSet
    s = sample_glyph(FontSource(quad_font).glyph("D"))
    tpl = letter_templates()["D"].curves
    rng = np.random.default_rng(1)
    scrambled = tpl.points.copy()
    scrambled[:15] = scrambled[rng.permutation(15)]  # the outer loop's points shuffled
    bad = CurveSet(scrambled, tpl.topology)
    cfg = RefineConfig(steps=60)
    plain = refine([bad], [s.outline], cfg)[0]
    retried = refine([bad], [s.outline], cfg, templates=[tpl.points])[0]
    e_plain = chamfer_px(s.outline, plain.outline())
    e_retry = chamfer_px(s.outline, retried.outline())
    assert e_retry < 0.5 < e_plain, (e_plain, e_retry)
    assert retried.topology == bad.topology
