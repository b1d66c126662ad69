"""Outlines right as outlines (glyphvec/geometry/structure.py, fitting.py, apps/refine.py):
the check finds folds and crossings; vectorize's outputs have none, keep straight edges
exactly straight, and say which glyph failed if one ever does."""
from __future__ import annotations

import random

import numpy as np
import pytest

from conftest import _ttf, draw_box, real_fonts
from glyphvec.geometry.outline import Outline
from glyphvec.geometry.structure import problems


def _line(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return [a, (a + b) / 2, b]


def _contour(points):
    """A closed chain of straight quadratics through ``points``."""
    return np.array([_line(points[i], points[(i + 1) % len(points)])
                     for i in range(len(points))])


def test_a_box_is_clean_and_a_fold_is_not():
    box = [(0, 0), (0, 10), (4, 10), (4, 0)]
    assert problems(Outline([_contour(box)])) == []
    # the left stem runs down, back up, and down again (the folded I of issue 17)
    folded = [(0, 10), (0, 6), (0, 8), (0, 0), (4, 0), (4, 10)]
    assert any("folds" in p for p in problems(Outline([_contour(folded)])))


def test_crossing_contours_are_found():
    a = _contour([(0, 0), (0, 10), (4, 10), (4, 0)])
    b = _contour([(2, 2), (2, 8), (6, 8), (6, 2)])
    assert problems(Outline([a, b])) == ["contours 0 and 1 cross"]
    inner = _contour([(1, 1), (3, 1), (3, 9), (1, 9)])  # a counter inside: fine
    assert problems(Outline([a, inner])) == []


def _stem_font(path):
    """An I (a plain rectangle) and a B (a straight stem, two bowls of quadratics)."""
    def draw_b(p):
        p.moveTo((100, 0))
        p.lineTo((100, 1400))
        p.lineTo((520, 1400))
        p.qCurveTo((880, 1400), (880, 1060), (700, 760))
        p.qCurveTo((940, 700), (940, 380), (940, 0), (560, 0))
        p.closePath()
        p.moveTo((300, 160))
        p.lineTo((540, 160))
        p.qCurveTo((740, 160), (740, 400), (740, 640), (540, 640))
        p.lineTo((300, 640))
        p.closePath()
        p.moveTo((300, 800))
        p.lineTo((500, 800))
        p.qCurveTo((680, 800), (680, 1000), (680, 1240), (500, 1240))
        p.lineTo((300, 1240))
        p.closePath()
    fb = _ttf({"I": lambda p: draw_box(p, 200, 0, 400, 1400), "B": draw_b},
              {ord("I"): "I", ord("B"): "B"}, widths={"I": 600, "B": 1000})
    fb.save(str(path))
    return path


@pytest.fixture(scope="module")
def predictor():
    from glyphvec.apps.predict import Predictor
    return Predictor()


def test_the_I_and_the_B_stem_come_out_without_folds(predictor, tmp_path):
    import ufoLib2
    from glyphvec.apps.vectorize import vectorize_font
    font = _stem_font(tmp_path / "Stems-Regular.ttf")
    for extra in ({}, {"max_error": 0.25}):
        out = tmp_path / f"out{len(extra)}"
        r = vectorize_font(predictor, font, out, "IB", force=True, formats=("ufo",), **extra)
        assert r["glyphs"] == 2 and r["failed"] == [], r["failed"]
        ufo = ufoLib2.Font.open(out / "Stems-Regular.ufo")
        for name in "IB":
            g = ufo[name]
            pts = [(p.x, p.y) for c in g.contours for p in c.points]
            assert all(float(x).is_integer() and float(y).is_integer() for x, y in pts)
            from glyphvec.geometry.outline import QuadSegmentPen
            pen = QuadSegmentPen()
            g.draw(pen)
            assert problems(pen.outline()) == [], (name, problems(pen.outline()))
        # the I's left stem is exactly vertical at x=200, its points in order along it
        stem = [(p.x, p.y) for p in ufo["I"].contours[0].points if p.x == 200]
        ys = [y for _, y in stem]
        assert len(stem) >= 2 and (ys == sorted(ys) or ys == sorted(ys, reverse=True))
        xs_left = [p.x for p in ufo["I"].contours[0].points if p.x < 300]
        assert set(xs_left) == {200}  # no point of the left edge wanders off it
        # the B's stem (x = 100) likewise
        assert {p.x for p in ufo["B"].contours[0].points if p.x < 200} == {100}


def test_a_random_set_of_glyphs_comes_out_clean(predictor, tmp_path):
    from glyphvec.apps.refine import refined
    from glyphvec.apps.vectorize import written_outline
    from glyphvec.inputs.canvas import sample_letters
    from glyphvec.inputs.fonts import FontSource
    fonts = [f for f in real_fonts() if f.name.startswith("DejaVu")][:4]
    if not fonts:
        pytest.skip("DejaVu fonts are not installed")
    rng = random.Random(17)
    bad = []
    for f in fonts:
        letters = "".join(rng.sample(predictor.alphabet, 8))
        samples, _ = sample_letters(FontSource(f), letters)
        curves = predictor.curves([s.raster for s in samples], [s.char for s in samples],
                                  [s.transform for s in samples])
        for max_error in (None, 0.25):
            out = refined(curves, [s.outline for s in samples], None, max_error)
            bad += [(f.name, s.char, max_error, problems(written_outline(c)))
                    for s, c in zip(samples, out) if problems(written_outline(c))]
    assert bad == []


def test_vectorize_names_a_glyph_whose_outline_is_not_clean(predictor, tmp_path, monkeypatch):
    from glyphvec.apps import vectorize as V
    from glyphvec.geometry.curves import CurveSet, Topology
    font = tmp_path / "Box-Regular.ttf"
    _ttf({"A": lambda p: draw_box(p, 100, 0, 700, 700)}, {ord("A"): "A"},
         widths={"A": 800}).save(str(font))

    def folded(curves, targets, steps, max_error=None, max_curves=96, pred=None):
        out = []
        for cs in curves:  # a loop that runs down, back up and down again
            pts = np.array([[0.3, 0.1], [0.3, 0.5], [0.3, 0.3], [0.3, 0.9], [0.7, 0.9],
                            [0.7, 0.1]])
            loop = np.stack([pts, (pts + np.roll(pts, -1, 0)) / 2], 1)
            out.append(CurveSet(loop, Topology((6,)), None, cs.transform, cs.character))
        return out
    monkeypatch.setattr(V, "refined", folded)
    r = V.vectorize_font(predictor, font, tmp_path / "out", "A", force=True,
                         formats=("json",))
    assert len(r["failed"]) == 1
    assert "glyph 'A'" in r["failed"][0] and "not clean" in r["failed"][0]


def test_the_compiled_slide_is_the_numpy_slide():
    from glyphvec.geometry import fitting as F
    from glyphvec.geometry.outline import QuadSegmentPen
    from conftest import draw_circle_quads
    pen = QuadSegmentPen()
    draw_circle_quads(pen, 0.5, 0.5, 0.3)
    draw_box(pen, 0.1, 0.1, 0.2, 0.6)
    o = pen.outline()
    for seg in o.contours:
        ct = F.sample_contour(seg)
        idx = np.linspace(0, len(ct), 7, endpoint=False).astype(np.int64) + 3
        assert np.array_equal(F.slide(ct, idx), F._slide(ct, idx))


def test_repair_and_no_refine_write_no_curve_that_doubles_back():
    from glyphvec.apps.refine import refined
    from glyphvec.apps.repair import repair_batch
    from glyphvec.geometry.curves import CurveSet, Topology
    from glyphvec.geometry.frame import Transform
    from glyphvec.geometry.structure import doubled_back
    t = Transform(1 / 128, 1 / 128, 0, 0)
    # a box whose left edge has a control point beyond its start: a hairpin on the stem
    pts = np.array([[[0.3, 0.1], [0.3, 0.05]], [[0.3, 0.9], [0.5, 0.9]],
                    [[0.7, 0.9], [0.7, 0.5]], [[0.7, 0.1], [0.5, 0.1]]])

    class Prior:
        def curves(self, rasters, chars, transforms, local=True):
            return [CurveSet(pts, Topology((4,)), transform=t, character="D")
                    for _ in rasters]
    folded = Prior().curves([None], ["D"], [t])[0]
    assert doubled_back(folded.segments).any()
    img = np.zeros((128, 128), np.uint8)
    (out,) = repair_batch(Prior(), [img], [t], ["D"], steps=0)
    assert not doubled_back(out.segments).any()
    (net,) = refined([folded], [folded.outline()], 0)  # --no-refine
    assert not doubled_back(net.segments).any()
    assert np.allclose(net.points[:, 0], folded.points[:, 0])  # on-curve points kept


def test_the_outline_wins_where_contours_and_loops_differ(predictor, tmp_path):
    """An I in two separate pieces (the template has one loop) and an O with no counter
    (the template has two): the pieces of the outline, not the template's, come out."""
    from conftest import draw_circle_quads
    from glyphvec.apps.refine import refined
    from glyphvec.geometry.metrics import chamfer_px
    from glyphvec.inputs.canvas import sample_letters
    from glyphvec.inputs.fonts import FontSource
    font = tmp_path / "Pieces-Regular.ttf"
    _ttf({"I": lambda p: (draw_box(p, 200, 0, 400, 600), draw_box(p, 200, 800, 400, 1400)),
          "O": lambda p: draw_circle_quads(p, 500, 500, 450)},
         {ord("I"): "I", ord("O"): "O"}, widths={"I": 600, "O": 1000}).save(str(font))
    samples, _ = sample_letters(FontSource(font), "IO")
    curves = predictor.curves([s.raster for s in samples], [s.char for s in samples],
                              [s.transform for s in samples])
    assert [len(c.topology.loop_sizes) for c in curves] == [1, 2]
    out = refined(curves, [s.outline for s in samples], None)
    assert [len(c.topology.loop_sizes) for c in out] == [2, 1]
    for s, c in zip(samples, out):
        assert problems(c.outline()) == []
        assert chamfer_px(s.outline, c.outline()) < 0.5
    assert -1 in out[0].origin  # the added loop descends from no template curve


def test_no_refine_fits_a_glyph_whose_network_curves_cross():
    """--no-refine: a loop the network twisted into a figure eight is not written as it
    is: the glyph is fitted to its outline (no polish) and comes out clean; the network's
    own figure (``network_only``, what eval scores) keeps it."""
    from glyphvec.apps.refine import refined
    from glyphvec.geometry.curves import CurveSet, Topology
    # on-curve points of a box visited in a crossing order: a bow tie
    on = np.array([[0.3, 0.1], [0.7, 0.9], [0.3, 0.9], [0.7, 0.1]])
    pts = np.stack([on, 0.5 * (on + np.roll(on, -1, 0))], 1)
    twisted = CurveSet(pts, Topology((4,)), character="D")
    assert problems(twisted.outline())
    box = Outline([_contour([(0.3, 0.1), (0.3, 0.9), (0.7, 0.9), (0.7, 0.1)])])
    (raw,) = refined([twisted], [box], 0, network_only=True)
    assert problems(raw.outline())
    (out,) = refined([twisted], [box], 0)
    assert problems(out.outline()) == []
    assert out.topology.loop_sizes == (4,)  # the template's curves, on the box's corners
    assert np.allclose(np.sort(out.points[:, 0], 0), np.sort(box.contours[0][:, 0], 0))


def test_the_fit_on_two_threads_is_the_fit_on_one(predictor, monkeypatch):
    """refine_clean fits glyphs on two threads (the compiled parts release the GIL): the
    curves are the same as one by one."""
    import glyphvec.apps.refine as R
    from glyphvec.inputs.canvas import sample_letters
    from glyphvec.inputs.fonts import FontSource
    fonts = [f for f in real_fonts() if f.name.startswith("DejaVu")][:1]
    if not fonts:
        pytest.skip("DejaVu fonts are not installed")
    samples, _ = sample_letters(FontSource(fonts[0]), "ABGQRS")
    curves = predictor.curves([s.raster for s in samples], [s.char for s in samples],
                              [s.transform for s in samples])
    targets = [s.outline for s in samples]
    monkeypatch.setattr(R.torch, "get_num_threads", lambda: 2)
    two = R.refine_clean(curves, targets, steps=0)
    monkeypatch.setattr(R.torch, "get_num_threads", lambda: 1)
    one = R.refine_clean(curves, targets, steps=0)
    for a, b in zip(one, two):
        assert a.topology == b.topology and np.array_equal(a.points, b.points)


def test_mix_never_writes_a_folded_outline():
    """A structure whose curves would turn STYLE's box inside out: the whole warp folds
    it, so the largest share of the warp that keeps it clean is applied (and said)."""
    from glyphvec.apps.mix import mix_outline
    from glyphvec.apps.query import Query
    from glyphvec.geometry.curves import CurveSet, Topology
    from glyphvec.geometry.frame import Transform
    box = Outline([_contour([(0.3, 0.1), (0.3, 0.9), (0.7, 0.9), (0.7, 0.1)])])
    on = box.contours[0][:, 0]
    mine = np.stack([on, 0.5 * (on + np.roll(on, -1, 0))], 1)
    flipped = mine.copy()
    flipped[1, 0], flipped[2, 0] = mine[2, 0], mine[1, 0]  # the top edge's ends swapped

    class Prior:
        def curves(self, rasters, chars, transforms, local=True):
            return [CurveSet(mine, Topology((4,))), CurveSet(flipped, Topology((4,)))]
    t = Transform(1 / 128, 1 / 128, 0, 0)
    style = Query("D", np.zeros((128, 128), np.uint8), t, "style", box)
    structure = Query("D", np.zeros((128, 128), np.uint8), t, "structure", None)
    out, share = mix_outline(Prior(), style, structure, with_share=True)
    assert problems(out) == [] and 0.0 <= share < 1.0
    assert problems(Outline([CurveSet(flipped, Topology((4,))).outline().contours[0]]))


def test_mix_of_letters_drawn_in_different_pieces(predictor, tmp_path):
    """STYLE's I in two pieces, STRUCTURE's in one: refinement gives them different
    topologies; the mix uses the network's curves (one to one) and does not fail."""
    from glyphvec.apps.mix import mix_outline
    from glyphvec.apps.query import load_query
    two, one = tmp_path / "Two-Regular.ttf", tmp_path / "One-Regular.ttf"
    _ttf({"I": lambda p: (draw_box(p, 200, 0, 400, 600), draw_box(p, 200, 800, 400, 1400))},
         {ord("I"): "I"}, widths={"I": 600}).save(str(two))
    _ttf({"I": lambda p: draw_box(p, 150, 0, 450, 1400)}, {ord("I"): "I"},
         widths={"I": 600}).save(str(one))
    qs, qt = load_query(predictor, str(two), "I"), load_query(predictor, str(one), "I")
    out, share = mix_outline(predictor, qs, qt, with_share=True)
    assert problems(out) == [] and len(out.contours) == 2


def test_repair_fits_a_glyph_whose_curves_still_cross(monkeypatch):
    """repair's refinement leaves a twisted loop (stubbed here to change nothing): the
    glyph is fitted to the image's own contour and comes out clean."""
    import glyphvec.apps.refine as R
    from glyphvec.apps.repair import repair_batch
    from glyphvec.geometry.curves import CurveSet, Topology
    from glyphvec.geometry.frame import Transform
    on = np.array([[0.3, 0.1], [0.7, 0.9], [0.3, 0.9], [0.7, 0.1]])  # a bow tie
    pts = np.stack([on, 0.5 * (on + np.roll(on, -1, 0))], 1)

    class Prior:
        def curves(self, rasters, chars, transforms, local=True):
            return [CurveSet(pts, Topology((4,)), transform=t, character="D")
                    for t in transforms]
    monkeypatch.setattr(R, "refine", lambda curves, targets, cfg=None: curves)
    img = np.zeros((128, 128), np.uint8)
    img[13:115, 38:90] = 255
    t = Transform(1 / 128, 1 / 128, 0, 0)
    (out,) = repair_batch(Prior(), [img], [t], ["D"], passes=1)
    assert problems(out.outline()) == []
    lo, hi = out.points[:, 0].min(0), out.points[:, 0].max(0)
    assert np.allclose(lo, [38 / 128, 13 / 128], atol=0.01)
    assert np.allclose(hi, [90 / 128, 115 / 128], atol=0.01)


def test_interpolate_draws_between_refined_compatible_ends(predictor, tmp_path):
    """Two fonts: the frames run between their refined curves (the ends on the fonts'
    outlines, not the network's approximations) and every frame is clean."""
    from glyphvec.apps.interpolate import write_interpolation
    from glyphvec.apps.query import curves_of, load_query
    from glyphvec.geometry.metrics import chamfer_px
    thin, bold = tmp_path / "Thin-Regular.ttf", tmp_path / "Bold-Regular.ttf"
    _ttf({"L": lambda p: _polygon(p, [(100, 0), (100, 700), (180, 700), (180, 80),
                                      (500, 80), (500, 0)])}, {ord("L"): "L"},
         widths={"L": 560}).save(str(thin))
    _ttf({"L": lambda p: _polygon(p, [(100, 0), (100, 700), (380, 700), (380, 250),
                                      (620, 250), (620, 0)])}, {ord("L"): "L"},
         widths={"L": 700}).save(str(bold))
    qa, qb = load_query(predictor, str(thin), "L"), load_query(predictor, str(bold), "L")

    class NoIndex:
        def search(self, ch, p, k):
            return []
    said = []
    n, strip = write_interpolation(predictor, NoIndex(), qa, qb, 5, tmp_path / "out",
                                   echo=said.append)
    assert n == 5 and strip.exists() and not [s for s in said if "not clean" in s]
    # the ends are the fonts' letters refined: closer than the network's curves
    from glyphvec.apps.interpolate import frame_curves
    frames, drawn = frame_curves(predictor, qa, qb, 5)
    assert len(drawn) == 5 and all(problems(cs.outline()) == [] for cs in drawn)
    for q, cs in ((qa, drawn[0]), (qb, drawn[-1])):
        assert chamfer_px(q.outline, cs.outline()) < 0.2
        assert chamfer_px(q.outline, curves_of(predictor, q).outline()) > \
            chamfer_px(q.outline, cs.outline())


def _polygon(pen, pts):
    pen.moveTo(pts[0])
    for p in pts[1:]:
        pen.lineTo(p)
    pen.closePath()


def test_a_folded_frame_is_fitted_to_the_region_it_fills():
    """A blend frame whose curve folds into a small curl (its corner pulled back across
    the stem) comes out clean: fitted to what it fills, the curl's sliver dropped."""
    from glyphvec.apps.interpolate import _unfolded
    from glyphvec.geometry.curves import CurveSet, Topology
    on = np.array([[0.3, 0.1], [0.3, 0.9], [0.285, 0.885], [0.7, 0.1]])
    pts = np.stack([on, 0.5 * (on + np.roll(on, -1, 0))], 1)
    curled = CurveSet(pts, Topology((4,)), character="D")
    assert problems(curled.outline())
    out = _unfolded(curled)
    assert problems(out.outline()) == [] and out.topology == curled.topology
    box = np.array([[0.3, 0.1], [0.3, 0.9], [0.7, 0.9], [0.7, 0.1]])
    clean = CurveSet(np.stack([box, 0.5 * (box + np.roll(box, -1, 0))], 1), Topology((4,)))
    assert _unfolded(clean) is clean  # a clean frame is left alone
