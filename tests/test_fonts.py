import numpy as np
import pytest

from glyphvec.errors import GlyphvecError
from fontTools.pens.areaPen import AreaPen

from conftest import real_fonts
from glyphvec.errors import FontError, GlyphError
from glyphvec.inputs.fonts import FontSource, parse_location
from glyphvec.geometry.outline import Outline


def area(outline: Outline) -> float:
    pen = AreaPen()
    outline.draw(pen)
    return pen.value


def test_box_outline_exact(box_font):
    src = FontSource(box_font)
    g = src.glyph("A")
    assert g.advance == 800
    assert g.outline.bounds() == (100, 0, 700, 700)
    assert area(g.outline) == pytest.approx(600 * 700)
    assert src.info.family == "Test" and src.info.units_per_em == 1000
    assert src.info.ascender == 800 and src.info.descender == -200


def test_lookup_is_by_code_point_not_name(box_font):
    # 'I' is mapped in the cmap to the glyph named 'A'
    g = FontSource(box_font).glyph("I")
    assert g.name == "A"
    assert g.outline.bounds() == (100, 0, 700, 700)


def test_overlaps_removed(box_font):
    g = FontSource(box_font).glyph("B")
    assert len(g.outline.contours) == 1  # union of the two boxes
    assert area(g.outline) == pytest.approx(400 * 700 + 300 * 300)


def test_quadratic_runs_split_and_implied_points_explicit(quad_font):
    g = FontSource(quad_font).glyph("D")
    segs = g.outline.segments
    assert segs.shape[1:] == (3, 2)
    # implied on-curve points between the off-curves (700,0), (700,350), (700,700)
    ends = {tuple(float(v) for v in np.round(s[2], 6)) for s in segs}
    assert (700.0, 175.0) in ends and (700.0, 525.0) in ends
    # every segment's control point is a real off-curve point or a line midpoint
    assert len(g.outline.contours) == 2


def test_composite_decomposed(quad_font):
    src = FontSource(quad_font)
    d, o = src.glyph("D"), src.glyph("O")
    assert o.outline.bounds()[2] == pytest.approx(d.outline.bounds()[2] + 50)
    assert area(o.outline) > area(d.outline)


def test_missing_component_is_a_glyph_error(missing_component_font):
    with pytest.raises(GlyphError, match="missing|cannot read outline"):
        FontSource(missing_component_font).glyph("Q")


def test_cff_cubics_become_quadratics_within_tolerance(cff_font):
    g = FontSource(cff_font).glyph("O")
    assert len(g.outline.contours) == 2
    pts = g.outline.sample(4000)
    r = np.linalg.norm(pts - [450, 350], axis=1)
    # cubic circle approximation error (~0.03%) + cu2qu (<= 1 unit at 1/1000 em)
    near_outer = r[r > 275]
    near_inner = r[r <= 275]
    assert np.abs(near_outer - 350).max() < 1.5
    assert np.abs(near_inner - 200).max() < 1.5


def test_ttc_font_number(ttc_font):
    a = FontSource(ttc_font, font_number=0)
    b = FontSource(ttc_font, font_number=1)
    assert a.has("A") and not a.has("D")
    assert b.has("D")
    with pytest.raises(FontError):
        FontSource(ttc_font, font_number=5)


def test_variable_default_and_location(variable_font):
    assert FontSource(variable_font).glyph("A").outline.bounds()[2] == pytest.approx(700)
    bold = FontSource(variable_font, location={"wght": 700}).glyph("A")
    assert bold.outline.bounds()[2] == pytest.approx(900)
    mid = FontSource(variable_font, location=parse_location("wght=550")).glyph("A")
    assert mid.outline.bounds()[2] == pytest.approx(800)
    with pytest.raises(FontError, match="axis"):
        FontSource(variable_font, location={"wdth": 100})
    with pytest.raises(FontError, match="outside"):
        FontSource(variable_font, location={"wght": 1000})


def test_woff2(woff2_font):
    assert FontSource(woff2_font).glyph("A").outline.bounds() == (100, 0, 700, 700)


def test_missing_and_empty_glyphs(box_font):
    src = FontSource(box_font)
    with pytest.raises(GlyphError, match="not in the font's cmap") as e:
        src.glyph("Z")
    assert "Box-Regular.ttf" in str(e.value) and "'Z'" in str(e.value)
    with pytest.raises(GlyphError, match="empty outline"):
        src.glyph("E")


def test_bitmap_only_font(bitmap_font):
    with pytest.raises(FontError, match="bitmap-only|no outline"):
        FontSource(bitmap_font)


def test_garbage_files(tmp_path):
    empty = tmp_path / "empty.ttf"
    empty.write_bytes(b"")
    with pytest.raises(FontError, match="empty file"):
        FontSource(empty)
    junk = tmp_path / "junk.otf"
    junk.write_bytes(bytes(range(256)) * 10)
    with pytest.raises(FontError):
        FontSource(junk)
    with pytest.raises(FontError, match="no such file"):
        FontSource(tmp_path / "nope.ttf")


def test_freetype_fallback_matches_fonttools(quad_font, monkeypatch):
    ref = FontSource(quad_font).glyph("D").outline

    def broken(self):
        raise ValueError("simulated unreadable table")
    monkeypatch.setattr(FontSource, "_open_sfnt", broken)
    src = FontSource(quad_font)
    assert src.info.backend == "freetype"
    g = src.glyph("D")
    assert np.allclose(g.outline.bounds(), ref.bounds())
    assert area(g.outline) == pytest.approx(area(ref), rel=1e-9)
    assert g.advance == 800


def test_parse_location_errors():
    assert parse_location("wght=700,wdth=100") == {"wght": 700.0, "wdth": 100.0}
    with pytest.raises(GlyphvecError):
        parse_location("wght")
    with pytest.raises(GlyphvecError):
        parse_location("wght=bold")


@pytest.mark.parametrize("path", real_fonts((".ttf", ".otf", ".pfb", ".ttc"))[:6] or [None])
def test_installed_fonts_load_all_letters(path):
    if path is None:
        pytest.skip("no installed fonts")
    src = FontSource(path)
    for ch in "AOBgQ":
        if src.has(ch):
            g = src.glyph(ch)
            assert not g.outline.is_empty()
            assert all(np.isfinite(g.outline.bounds()))


def test_installed_type1_font():
    pfbs = real_fonts((".pfb", ".pfa"))
    if not pfbs:
        pytest.skip("no Type 1 font installed")
    src = FontSource(pfbs[0])
    ch = next(c for c in "AHOx" if src.has(c))
    g = src.glyph(ch)
    assert not g.outline.is_empty()


def test_a_font_with_out_of_range_timestamps_reads_without_fonttools_noise(tmp_path, caplog):
    """A 'head' table whose times fontTools finds out of range (Lato's) is read without its
    warning: glyphvec reads neither time, and the warning names no file."""
    import logging
    from fontTools.ttLib import TTFont
    from glyphvec.inputs.fonts import FontSource
    from tests.conftest import _ttf, draw_box
    fb = _ttf({"A": lambda p: draw_box(p, 100, 0, 700, 700)}, {ord("A"): "A"})
    fb.font["head"].created = 1000  # 1904 plus 1000 s: "before 1970" to fontTools
    path = tmp_path / "Old-Regular.ttf"
    fb.font.save(str(path))
    head_log = logging.getLogger("fontTools.ttLib.tables._h_e_a_d")
    with caplog.at_level(logging.WARNING):
        level = head_log.level
        try:  # the font does draw the warning when nothing holds it back
            head_log.setLevel(logging.NOTSET)
            TTFont(str(path))["head"]
        finally:
            head_log.setLevel(level)
        assert any("timestamp" in r.getMessage() for r in caplog.records)
        caplog.clear()
        glyph = FontSource(path).glyph("A")
    assert len(glyph.outline.contours) == 1
    assert not [r for r in caplog.records if "timestamp" in r.getMessage()]
