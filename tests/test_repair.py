"""Repair of damaged glyph images: the pixel-coordinate outputs, despeckling, passes, the
blurred-image edge, the gap fill, the command's defaults."""
import json

import numpy as np
from PIL import Image

from conftest import cli_run as run


def test_repair_writes_pixel_coordinates_and_a_comparison(tiny_model, tmp_path):
    img = Image.new("L", (200, 160), 255)
    img.paste(0, (60, 30, 120, 130))
    img.paste(255, (60, 70, 120, 80))  # a cut through the stroke
    img.save(tmp_path / "broken.png")
    (tmp_path / "not.png").write_bytes(b"no image")
    out = tmp_path / "fixed"
    r = run("repair", tmp_path / "broken.png", tmp_path / "not.png", "-o", out, "--letter", "D",
            "--model", tiny_model)
    assert r.exit_code == 1 and "not.png" in r.output  # the bad one fails, the other is done
    doc = json.loads((out / "broken.json").read_text())
    pts = np.array([p for lp in doc["glyphs"][0]["pixels"] for p in lp])
    assert 30 < pts[:, 0].mean() < 150 and 10 < pts[:, 1].mean() < 150
    assert doc["size"] == [200, 160] and doc["glyphs"][0]["character"] == "D"
    assert (out / "broken.svg").exists()
    assert Image.open(out / "broken.compare.png").size == (512, 256 + 18)


def test_isolated_noise_pixels_do_not_reach_the_repair_prior(tiny_model):
    from glyphvec.apps.repair import repair_batch
    from glyphvec.geometry.trace import despeckle
    from glyphvec.geometry.frame import Transform
    from glyphvec.apps.predict import Predictor
    clean = np.zeros((128, 128), np.uint8)
    clean[20:108, 30:60] = 255  # a stem and a bowl-ish block, strokes far wider than 1 px
    clean[20:50, 60:100] = 255
    noisy = clean.copy()
    rng = np.random.default_rng(0)
    ys, xs = rng.integers(2, 126, 60), rng.integers(2, 126, 60)
    keep = (np.abs(ys[:, None] - ys[None]) + np.abs(xs[:, None] - xs[None]) > 3).sum(1) == 59
    noisy[ys[keep], xs[keep]] = 255 - noisy[ys[keep], xs[keep]]  # isolated salt and pepper
    assert (noisy != clean).sum() > 20
    assert np.array_equal(despeckle(noisy), despeckle(clean))
    f = clean.astype(np.float32) / 255
    assert np.array_equal(despeckle(f), despeckle(clean).astype(np.float32) / 255)
    pred = Predictor(tiny_model, "cpu")
    t = Transform(1 / 128, 1 / 128, 0, 0)
    a, b = repair_batch(pred, [clean, noisy], [t, t], ["D", "D"], steps=0)
    assert np.array_equal(a.points, b.points)
    c = pred.curves([noisy], ["D"], [t])[0]  # without despeckling the noise does move it
    assert not np.array_equal(a.points, c.points)


def _thin_bar(width_px: float, blur: float = 0.0) -> np.ndarray:
    """A vertical bar of exact coverage (``width_px`` wide, 80 tall) on 128², optionally
    Gaussian-blurred, as ink in [0, 1]."""
    from PIL import Image, ImageFilter
    x = np.arange(128) + 0.5
    lo, hi = 64 - width_px / 2, 64 + width_px / 2
    col = np.clip(np.minimum(x + 0.5, hi) - np.maximum(x - 0.5, lo), 0, 1)
    ink = np.zeros((128, 128))
    ink[24:104] = col[None]
    if blur:
        im = Image.fromarray(np.uint8(np.rint(ink * 255))).filter(ImageFilter.GaussianBlur(blur))
        ink = np.asarray(im, np.float64) / 255
    return ink


def test_each_repair_pass_shows_the_network_the_image_with_the_last_curves_filled_in(
        tiny_model):
    from glyphvec.apps.repair import repair_batch
    from glyphvec.geometry.trace import despeckle
    from glyphvec.geometry.frame import Transform
    from glyphvec.apps.predict import Predictor
    from glyphvec.geometry.raster import rasterize
    img = np.zeros((128, 128), np.uint8)
    img[20:108, 40:70] = 255
    img[60:70, 40:70] = 0  # a cut through the stem
    pred = Predictor(tiny_model, "cpu")
    seen, made = [], []
    real = pred.curves

    def spy(rasters, chars, transforms, local=True):
        seen.append([np.array(r) for r in rasters])
        return real(rasters, chars, transforms, local)
    pred.curves = spy
    t = Transform(1 / 128, 1 / 128, 0, 0)
    one = repair_batch(pred, [img], [t], ["D"], steps=5, passes=1)[0]
    assert len(seen) == 1
    seen.clear()
    import glyphvec.apps.refine as refine_mod
    real_refine = refine_mod.refine

    def keep(curves, *a, **k):
        out = real_refine(curves, *a, **k)
        made.append(out[0])
        return out
    refine_mod.refine = keep
    try:
        three = repair_batch(pred, [img], [t], ["D"], steps=5, passes=3)[0]
    finally:
        refine_mod.refine = real_refine
    assert len(seen) == 3 and len(made) == 3
    assert np.array_equal(seen[0][0], despeckle(img))  # the first pass: the image itself
    for n in (1, 2):  # later ones: the image, plus the last pass's refined curves inked in
        want = np.maximum(despeckle(img), rasterize(made[n - 1].outline(), 128))
        assert np.array_equal(seen[n][0], want)
        assert (seen[n][0] > img).any()
    assert np.allclose(three.points, made[2].points)
    assert not np.array_equal(three.points, one.points)


def test_a_blurred_stroke_keeps_its_width_in_the_repair_target():
    from glyphvec.geometry.frame import Transform
    from glyphvec.geometry.trace import blur_target, edge_width, iso_outline

    def width(ink):
        edge, level = blur_target(ink)
        o = iso_outline(edge, Transform(1, 1, 0, 0), level)
        xs = np.concatenate([c[:, 0, 0] for c in o.contours])
        return xs.max() - xs.min()
    sharp = _thin_bar(2.5)
    edge, level = blur_target(sharp)
    assert edge_width(sharp) < 1.5 and level == 0.5 and edge is sharp  # left as it is
    assert abs(width(sharp) - 2.5) < 0.25  # marching squares between pixel centres
    # at 0.5 the thin ones would vanish from the blurred image: their peak is below 0.5
    assert _thin_bar(2.5, blur=2).max() < 0.5
    for w in (1.5, 2.5, 4, 8, 20):
        blurred = _thin_bar(w, blur=2)
        assert edge_width(blurred) > 4
        assert abs(width(blurred) - w) < 0.5, w  # the ink balance was ~1 px out
    assert abs(width(_thin_bar(8, blur=3)) - 8) < 0.5


def test_blur_sigma_and_deblur_undo_a_gaussian_blur():
    from glyphvec.geometry.trace import blur_sigma, deblur
    for sigma in (1.5, 2, 3):
        ink = _thin_bar(20, blur=sigma)
        assert abs(blur_sigma(ink) - sigma) < 0.3 * sigma, sigma
    assert blur_sigma(_thin_bar(20)) < 0.8  # sharp: the box filter of a pixel alone
    assert blur_sigma(np.zeros((16, 16))) == 0.0
    ink = _thin_bar(8, blur=2)
    u = deblur(ink, [2.0, 1.0])
    assert u.shape == (2, 128, 128) and u.min() >= 0 and u.max() <= 1
    row = u[0, 64]
    assert np.abs(np.diff(row)).max() > 0.6  # a steep edge again (blurred: < 0.2)
    assert np.abs(np.diff(ink[64])).max() < 0.2
    assert abs((row > 0.5).sum() - 8) <= 1  # at its width
    assert abs(u[0].sum() - ink.sum()) < 0.03 * ink.sum()  # ink kept


def _bar_ink(x0, x1, y0, y1, size=128):
    ink = np.zeros((size, size))
    ink[y0:y1, x0:x1] = 1.0
    return ink


def test_fill_gaps_puts_the_prior_in_where_a_stroke_is_cut_and_nowhere_else():
    from glyphvec.geometry.trace import fill_gaps
    bar = _bar_ink(50, 62, 20, 108)  # a 12 px stem
    cut = bar.copy()
    cut[60:66] = 0  # a 6 px band across it
    assert np.array_equal(fill_gaps(cut, 0.5, bar), bar)  # the gap takes the prior's ink
    fat = _bar_ink(48, 64, 18, 110)  # a prior 2 px too wide all round: its own misfit
    assert np.array_equal(fill_gaps(bar, 0.5, fat), bar)  # the image's edge stands
    assert fill_gaps(bar, 0.5, fat) is bar and fill_gaps(bar, 0.5, bar) is bar  # as given
    both = fill_gaps(cut, 0.5, fat)
    assert both[60:66, 50:62].min() == 1.0  # the gap is filled, from rim to rim
    far = np.r_[20:52, 74:108]  # away from the gap the image's edge stands
    assert np.array_equal(both[far], bar[far])
    assert both[:, 48:64].max(0)[[0, -1]].tolist() == [1.0, 1.0]  # the prior's width in it
    # a gap narrower than the disk (a 4 px stem cut) is left alone: the rule has a size
    thin, thin_cut = _bar_ink(60, 64, 20, 108), _bar_ink(60, 64, 20, 108)
    thin_cut[60:70] = 0
    assert np.array_equal(fill_gaps(thin_cut, 0.5, thin), thin_cut)
    # the sizes are pixels at 128²: an image four times as large, with px=4, is the same
    big = lambda a: np.kron(a, np.ones((4, 4)))  # noqa: E731
    assert np.array_equal(fill_gaps(big(cut), 0.5, big(bar), px=4), big(bar))
    assert np.array_equal(fill_gaps(big(bar), 0.5, big(fat), px=4), big(bar))
    assert not np.array_equal(fill_gaps(big(bar), 0.5, big(fat), px=1), big(bar))


def test_repair_keeps_the_prior_across_a_cut_instead_of_pinching_to_its_rims():
    from glyphvec.apps.repair import repair_batch
    from glyphvec.geometry.curves import CurveSet, Topology
    from glyphvec.geometry.frame import Transform
    from glyphvec.geometry.metrics import score
    from glyphvec.geometry.outline import Outline
    from glyphvec.geometry.raster import coverage
    x0, x1, y0, y1 = 50, 66, 20, 108  # a 16 px stem, its sides in curves of 4 px or so
    down, up = np.linspace(y0, y1, 23), np.linspace(y1, y0, 23)
    ring = np.concatenate([[[x, y0] for x in np.linspace(x0, x1, 5)[:-1]],
                           [[x1, y] for y in down[:-1]],
                           [[x, y1] for x in np.linspace(x1, x0, 5)[:-1]],
                           [[x0, y] for y in up[:-1]]]) / 128
    pts = np.stack([ring, 0.5 * (ring + np.roll(ring, -1, 0))], 1)
    t = Transform(1 / 128, 1 / 128, 0, 0)
    truth = CurveSet(pts, Topology((len(ring),)), transform=t, character="I")

    class Prior:  # a network that knows the letter: the whole stem, whatever it sees
        def curves(self, rasters, chars, transforms, local=True):
            return [CurveSet(truth.points.copy(), truth.topology, transform=t,
                             character="I") for _ in rasters]
    img = np.zeros((128, 128), np.uint8)
    img[y0:y1, x0:x1] = 255
    img[58:66] = 0  # an 8 px cut through the stem
    out = repair_batch(Prior(), [img], [t], ["I"], steps=60, passes=2)[0]
    err = score(Outline(truth.loops()), out.outline())["chamfer_px"]
    assert err < 0.1, err  # refined against the raw edge, the sides bend into the gap
    assert coverage(out.outline())[58:66, 51:65].min() > 0.95


def test_repair_command_defaults_are_the_library_defaults():
    from glyphvec.apps import repair as apps
    from glyphvec.cli.library import repair
    d = {p.name: p.default for p in repair.params}
    assert d["passes"] == apps.REPAIR_PASSES and d["refine_steps"] == apps.REPAIR_STEPS


def test_repair_of_one_image_may_name_its_svg(tiny_model, tmp_path):
    img = Image.new("L", (120, 140), 255)
    img.paste(0, (40, 20, 80, 120))
    img.save(tmp_path / "broken.png")
    img.save(tmp_path / "other.png")
    r = run("repair", tmp_path / "broken.png", "-o", tmp_path / "out" / "fixed.svg",
            "--letter", "D", "--model", tiny_model)
    assert r.exit_code == 0, r.output
    got = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert got == ["fixed.compare.png", "fixed.json", "fixed.svg"]
    assert (tmp_path / "out" / "fixed.svg").read_text().lstrip().startswith("<")
    r = run("repair", tmp_path / "broken.png", "-o", tmp_path / "out" / "fixed.svg",
            "--letter", "D", "--model", tiny_model)
    assert r.exit_code == 1 and "exists" in r.output  # not overwritten without --force
    r = run("repair", tmp_path / "broken.png", tmp_path / "other.png", "-o",
            tmp_path / "two.svg", "--letter", "D", "--model", tiny_model)
    assert r.exit_code == 1 and "two.svg" in r.output and "2 images" in r.output
    assert not (tmp_path / "two.svg").exists()


def test_the_passes_before_the_last_refine_a_share_of_the_steps(monkeypatch):
    from glyphvec.apps import repair as apps
    from glyphvec.geometry.curves import CurveSet, Topology
    from glyphvec.geometry.frame import Transform
    import glyphvec.apps.refine as refine_mod
    t = Transform(1 / 128, 1 / 128, 0, 0)
    box = np.array([[40, 20], [80, 20], [80, 100], [40, 100]]) / 128
    pts = np.stack([box, 0.5 * (box + np.roll(box, -1, 0))], 1)

    class Prior:
        def curves(self, rasters, chars, transforms, local=True):
            return [CurveSet(pts, Topology((4,)), transform=t, character="D") for _ in rasters]
    steps, real = [], refine_mod.refine

    def spy(curves, outlines, cfg=None, templates=None):
        steps.append(cfg.steps)
        return real(curves, outlines, cfg, templates)
    monkeypatch.setattr(refine_mod, "refine", spy)
    img = np.zeros((128, 128), np.uint8)
    img[20:100, 40:80] = 255
    apps.repair_batch(Prior(), [img], [t], ["D"], steps=8, passes=3)
    mid = max(1, round(8 * apps.REPAIR_MID_SHARE))
    assert mid < 8 and steps == [mid, mid, 8]  # a share of 8, then all 8 for the result
    steps.clear()
    apps.repair_batch(Prior(), [img], [t], ["D"], steps=8, passes=1)
    assert steps == [8]


def test_each_repair_pass_takes_the_local_correction_as_the_passes_it_names(monkeypatch):
    """A model with a local correction: the passes in REPAIR_LOCAL_PASSES take its
    points, the others those of the network beneath it."""
    from glyphvec.apps import repair as apps
    from glyphvec.geometry.curves import CurveSet, Topology
    from glyphvec.geometry.frame import Transform
    t = Transform(1 / 128, 1 / 128, 0, 0)
    box = np.array([[40, 20], [80, 20], [80, 100], [40, 100]]) / 128
    pts = np.stack([box, 0.5 * (box + np.roll(box, -1, 0))], 1)
    asked = []

    class Prior:
        def curves(self, rasters, chars, transforms, local=True):
            asked.append(local)
            return [CurveSet(pts, Topology((4,)), transform=t, character="D") for _ in rasters]
    img = np.zeros((128, 128), np.uint8)
    img[20:100, 40:80] = 255
    for passes, want in (({0, 2}, [True, False, True]), (set(), [False, False, False])):
        monkeypatch.setattr(apps, "REPAIR_LOCAL_PASSES", frozenset(passes))
        asked.clear()
        apps.repair_batch(Prior(), [img], [t], ["D"], steps=2, passes=3)
        assert asked == want
    asked.clear()  # the network alone (no refinement): the correction's prior
    apps.repair_batch(Prior(), [img], [t], ["D"], steps=0, passes=3)
    assert asked == [True]


def test_specks_away_from_the_glyph_are_not_fitted_as_loops_of_their_own():
    """A raster with 3 × 3 px specks (bench/repair.py's blur+specks): each is larger than
    the target's speck filter, so before the specks were told from the glyph as an image's
    are (`glyph_ink`), a prediction that still crossed itself after refinement was fitted
    to the target by correspondence with every speck a loop (Lato's I: 11 loops, 11 px)."""
    from glyphvec.apps.repair import REPAIR_SPECK_PX2, repair_batch
    from glyphvec.constants import RES
    from glyphvec.geometry.curves import CurveSet, Topology
    from glyphvec.geometry.frame import Transform
    from glyphvec.geometry.metrics import score
    from glyphvec.geometry.outline import Outline
    from glyphvec.geometry.trace import blur_target, iso_outline
    x0, x1, y0, y1 = 50, 66, 20, 108
    t = Transform(1 / 128, 1 / 128, 0, 0)

    def ring(corners):
        r = np.array(corners, float) / 128
        return CurveSet(np.stack([r, 0.5 * (r + np.roll(r, -1, 0))], 1), Topology((4,)),
                        transform=t, character="I")
    truth = ring([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    bow = ring([[x0, y0], [x1, y1], [x1, y0], [x0, y1]])  # a prior that crosses itself

    class Prior:
        def curves(self, rasters, chars, transforms, local=True):
            return [CurveSet(bow.points.copy(), bow.topology, transform=t,
                             character="I") for _ in rasters]
    img = np.zeros((128, 128), np.uint8)
    img[y0:y1, x0:x1] = 255
    for y, x in ((10, 10), (100, 100), (30, 110), (115, 20), (64, 90)):
        img[y:y + 3, x:x + 3] = 255
    edge, level = blur_target(img.astype(np.float32) / 255)
    assert len(iso_outline(edge, t, level, min_area=REPAIR_SPECK_PX2 / RES ** 2).contours) == 6
    for given in (img, img.astype(np.float32) / 255):  # uint8 or ink in [0, 1]
        out = repair_batch(Prior(), [given], [t], ["I"], steps=1, passes=1)[0]
        assert len(out.loops()) == 1
        assert score(Outline(truth.loops()), out.outline())["chamfer_px"] < 0.2


def test_a_piece_an_erasure_cut_far_off_stays_while_specks_go():
    """The raster is already the glyph's frame: a stem cut by an erasure wider than the
    image reader's NEAR_SHARE keeps both pieces (dropping one sent Open Sans' U of
    bench/repair.py's erase+salt-pepper to 23 px); specks of dust at any distance go."""
    from glyphvec.apps.repair import _glyph_only
    from glyphvec.inputs.images import NEAR_SHARE, glyph_ink
    img = np.zeros((128, 128), np.uint8)
    img[20:48, 50:70] = 255  # 28 rows above an erasure of 40 (> NEAR_SHARE of 88)
    img[88:108, 50:70] = 255
    assert 40 > NEAR_SHARE * 88
    img[100:103, 100:103] = 255  # a 3 × 3 speck
    img[5:6, 5:7] = 255
    framed, _ = glyph_ink(img.astype(np.float32) / 255)  # the reader's rule drops a piece
    assert framed[20:48].max() == 0 or framed[88:108].max() == 0
    out = _glyph_only(img)
    assert out.dtype == np.uint8
    assert np.array_equal(out[20:48, 50:70], img[20:48, 50:70])
    assert np.array_equal(out[88:108, 50:70], img[88:108, 50:70])
    assert out[95:110, 95:110].max() == 0 and out[:10, :10].max() == 0
    f = _glyph_only(img.astype(np.float32) / 255)
    assert f.dtype == np.float32 and np.array_equal(np.rint(f * 255).astype(np.uint8), out)
