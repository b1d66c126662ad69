import io

import numpy as np
import pytest
from fontTools.pens.areaPen import AreaPen

from glyphvec.output.export import build_ufo, glyph_svg, orient, write_ufo
from glyphvec.inputs.fonts import FontSource
from glyphvec.geometry.outline import Outline
from glyphvec.geometry.raster import rasterize
from glyphvec.inputs.canvas import sample_glyph


def contour_areas(glyph_like) -> list[float]:
    out = []
    for c in glyph_like:
        pen = AreaPen()
        c.draw(pen)
        out.append(pen.value)
    return out


@pytest.fixture()
def glyphs(box_font, quad_font, cff_font):
    out = []
    for path, chars in ((box_font, "ABC"), (quad_font, "DO"), (cff_font, "O")):
        src = FontSource(path)
        for ch in chars:
            out.append((src, src.glyph(ch)))
    return out


def test_orientation_by_geometry():
    outer = np.array([[[0, 0], [5, 0], [10, 0]], [[10, 0], [10, 5], [10, 10]],
                      [[10, 10], [5, 10], [0, 10]], [[0, 10], [0, 5], [0, 0]]], float)
    inner = np.array([[[3, 3], [5, 3], [7, 3]], [[7, 3], [7, 5], [7, 7]],
                      [[7, 7], [5, 7], [3, 7]], [[3, 7], [3, 5], [3, 3]]], float)
    # both given counter-clockwise: the counter must come out clockwise
    o = orient(Outline([outer[::-1, ::-1].copy(), inner]))
    a = o.signed_areas()
    assert a[0] > 0 and a[1] < 0


def test_ufo_round_trip_compiles_and_renders(tmp_path, quad_font, box_font):
    import ufoLib2
    from ufo2ft import compileTTF
    for path, chars in ((quad_font, "DO"), (box_font, "ABC")):
        src = FontSource(path)
        gl = [(ch, src.glyph(ch).outline, src.glyph(ch).advance) for ch in chars]
        ufo = build_ufo(gl, src.info)
        out = tmp_path / f"{path.stem}.ufo"
        write_ufo(ufo, out)
        back = ufoLib2.Font.open(out, validate=True)
        assert back.info.unitsPerEm == src.info.units_per_em
        for ch in chars:
            g = next(g for g in back if g.unicodes == [ord(ch)])
            assert g.width == src.glyph(ch).advance
            # outer counter-clockwise, counters clockwise (AreaPen: positive = CCW)
            areas = contour_areas(g.contours)
            assert max(areas) > 0
            assert sum(1 for a in areas if a < 0) == len(areas) - 1
        # ufo2ft's defaults (what `fontmake -u X.ufo -o ttf` uses) are right for our
        # quadratic, PostScript-direction UFOs: cu2qu leaves qcurves alone and the contours
        # are reversed into TrueType's clockwise order (docs/export.md)
        ttf = compileTTF(back)
        first = next(g for g in back if g.unicodes == [ord(chars[0])])
        ap = AreaPen(ttf.getGlyphSet())
        ttf.getGlyphSet()[ttf.getBestCmap()[ord(chars[0])]].draw(ap)
        up = AreaPen()
        first.draw(up)
        assert ap.value == -up.value  # same area, opposite winding
        ttf_path = tmp_path / f"{path.stem}-rt.ttf"
        ttf.save(str(ttf_path))
        rt = FontSource(ttf_path)
        for ch in chars:
            a = sample_glyph(src.glyph(ch)).raster.astype(int)
            b = sample_glyph(rt.glyph(ch)).raster.astype(int)
            assert np.abs(a - b).mean() < 0.5, ch


def test_svg_renders_back_like_the_raster(glyphs):
    import resvg_py
    from fontTools.pens.freetypePen import FreeTypePen
    from fontTools.pens.transformPen import TransformPen
    from PIL import Image
    for src, g in glyphs:
        svg = glyph_svg(g.outline, src.info, g.advance)
        info = src.info
        w_units, h_units = g.advance, info.ascender - info.descender
        W = 200
        png = bytes(resvg_py.svg_to_bytes(svg_string=svg, width=W))
        im = np.asarray(Image.open(io.BytesIO(png)).convert("RGBA"), dtype=float)
        H = im.shape[0]
        assert abs(H - W * h_units / w_units) <= 1
        ink_svg = im[..., 3] / 255.0
        pen = FreeTypePen(None)
        sx, sy = W / w_units, H / h_units
        g.outline.draw(TransformPen(pen, (sx, 0, 0, sy, 0, -info.descender * sy)))
        ref = pen.array(width=W, height=H)
        assert ink_svg.shape == ref.shape
        assert np.abs(ink_svg - ref).mean() < 0.01, g.char
        assert ink_svg.sum() > 0.05 * W * H


def test_image_svg_in_pixel_coordinates():
    o = Outline([np.array([[[10, 10], [20, 10], [30, 10]], [[30, 10], [30, 20], [30, 30]],
                           [[30, 30], [20, 30], [10, 30]], [[10, 30], [10, 20], [10, 10]]],
                          float)])
    svg = glyph_svg(o, image_size=(40, 50))
    assert 'viewBox="0 0 40 50"' in svg and "M10 10" in svg


def test_raster_of_box_has_its_area(box_font):
    s = sample_glyph(FontSource(box_font).glyph("A"))
    # 600x700 box → 0.8*6/7 x 0.8 of the canvas
    want = (0.8 * 600 / 700) * 0.8 * 128 * 128
    assert s.raster.sum() / 255 == pytest.approx(want, rel=0.01)
    assert rasterize(s.outline, 64).shape == (64, 64)


def _through_the_pen(outline, affine, height, width):
    """What fontTools' FreeTypePen renders of ``outline`` drawn through ``affine``."""
    from fontTools.pens.freetypePen import FreeTypePen
    from fontTools.pens.transformPen import TransformPen
    pen = FreeTypePen(None)
    outline.draw(TransformPen(pen, affine))
    buf, _ = pen.buffer(width=width, height=height)
    return np.frombuffer(buf, dtype=np.uint8).reshape(height, width)


def test_an_outline_renders_to_the_bytes_the_freetype_pen_gives():
    """Outlines go to FreeType as arrays, not point by point through the pen: the same
    bytes on lines and quadratics, several contours, either direction, points on the
    rounding boundaries of 26.6 fixed point, a traced picture's thousands of points,
    the canvas and an image's own grid, and an empty outline."""
    from glyphvec.geometry.frame import Transform
    from glyphvec.geometry.raster import coverage_on
    from glyphvec.geometry.trace import iso_outline
    rng = np.random.default_rng(3)
    outlines = []
    for _ in range(20):
        loops = []
        for _ in range(rng.integers(1, 4)):
            n = int(rng.integers(3, 12))
            ang = np.sort(rng.uniform(0, 2 * np.pi, n)) * rng.choice([1, -1])
            r = rng.uniform(0.1, 0.45)
            on = 0.5 + r * np.stack([np.cos(ang), np.sin(ang)], 1) + rng.normal(0, 0.02, (n, 2))
            if rng.random() < 0.5:
                on = np.round(on * 128 * 64 + 0.5) / (128 * 64)  # halves of 1/64 px
            nxt = np.roll(on, -1, 0)
            ctrl = np.where(rng.random((n, 1)) < 0.5, (on + nxt) / 2,
                            (on + nxt) / 2 + rng.normal(0, 0.03, (n, 2)))
            loops.append(np.stack([on, ctrl, nxt], 1))
        outlines.append(Outline(loops))
    yy, xx = np.mgrid[0:90, 0:70]
    ink = np.clip(14 - np.hypot(xx - 35.3, yy - 44.8) / 2, 0, 1) \
        - np.clip(7 - np.hypot(xx - 31.0, yy - 47.1) / 2, 0, 1)
    px = Transform(1.0, 1.0, 0.0, 0.0)
    traced = iso_outline(ink, px, 0.35)
    assert len(traced) > 200
    outlines += [traced, Outline([])]
    lines = 0
    for o in outlines:
        for res in (128, 61):
            a = rasterize(o, res)
            assert a.dtype == np.uint8
            assert np.array_equal(a, _through_the_pen(o, (res, 0, 0, -res, 0, res), res, res))
        lines += sum(int(np.isclose(c[:, 1], (c[:, 0] + c[:, 2]) / 2).all(1).sum())
                     for c in o.contours)
    assert lines > 100 and rasterize(outlines[0]).any()
    cov = coverage_on(traced, px, 90, 70)
    assert np.array_equal(np.rint(cov * 255).astype(np.uint8),
                          _through_the_pen(traced, (1.0, 0, 0, -1.0, 0.0, 90.0), 90, 70))
    assert 0.3 < cov.sum() / (ink > 0.35).sum() < 3  # pixels, not canvas units
    bad = outlines[0].contours[0].copy()
    bad[1, 1] = np.nan  # what the pen does with it, it still does: refuse it
    with pytest.raises(ValueError):
        _through_the_pen(Outline([bad]), (128, 0, 0, -128, 0, 128), 128, 128)
    with pytest.raises(ValueError):
        rasterize(Outline([bad]))
