"""Tiny fonts built with fontTools' FontBuilder: box, quadratic, CFF, composite, TTC,
variable; plus real installed fonts where present (tests using them skip otherwise)."""
from __future__ import annotations

import math
from pathlib import Path

import pytest
from fontTools.fontBuilder import FontBuilder
from fontTools.pens.t2CharStringPen import T2CharStringPen
from fontTools.pens.ttGlyphPen import TTGlyphPen

UPM = 1000


def draw_box(pen, x0, y0, x1, y1):
    """Counter-clockwise (y up) rectangle."""
    pen.moveTo((x0, y0))
    pen.lineTo((x1, y0))
    pen.lineTo((x1, y1))
    pen.lineTo((x0, y1))
    pen.closePath()


def draw_circle_quads(pen, cx, cy, r, n=32, ccw=True):
    """A circle of ``n`` quadratic arcs, control points at the tangent intersections."""
    h = math.pi / n
    sgn = 1 if ccw else -1
    pts = [(cx + r * math.cos(sgn * 2 * h * k), cy + r * math.sin(sgn * 2 * h * k))
           for k in range(n)]
    rc = r / math.cos(h)
    ctrl = [(cx + rc * math.cos(sgn * (2 * h * k + h)), cy + rc * math.sin(sgn * (2 * h * k + h)))
            for k in range(n)]
    pen.moveTo(pts[0])
    for k in range(n):
        pen.qCurveTo(ctrl[k], pts[(k + 1) % n])
    pen.closePath()


def draw_D_quadratic(pen):
    """A 'D': straight stem, a bowl of TrueType quadratics with an implied on-curve point,
    and a counter."""
    pen.moveTo((100, 0))
    pen.lineTo((400, 0))
    pen.qCurveTo((700, 0), (700, 350), (700, 700), (400, 700))  # two off-curves: implied pt
    pen.lineTo((100, 700))
    pen.closePath()
    pen.moveTo((220, 120))
    pen.lineTo((220, 580))
    pen.lineTo((400, 580))
    pen.qCurveTo((580, 580), (580, 350), (580, 120), (400, 120))
    pen.closePath()


def _ttf(glyphs: dict, cmap: dict, family="Test", style="Regular", composites=None,
         widths=None):
    """Build a TrueType font. ``glyphs``: name → draw(pen) callable."""
    order = [".notdef"] + [g for g in glyphs if g != ".notdef"] + list(composites or {})
    fb = FontBuilder(UPM, isTTF=True)
    fb.setupGlyphOrder(order)
    fb.setupCharacterMap(cmap)
    tt = {".notdef": TTGlyphPen(None).glyph()}
    for name, fn in glyphs.items():
        pen = TTGlyphPen(None)
        fn(pen)
        tt[name] = pen.glyph()
    for name, comps in (composites or {}).items():
        pen = TTGlyphPen(tt)
        for base, (dx, dy) in comps:
            pen.addComponent(base, (1, 0, 0, 1, dx, dy))
        tt[name] = pen.glyph()
    fb.setupGlyf(tt)
    widths = widths or {}
    glyf = fb.font["glyf"]
    for n in order:
        if glyf[n].numberOfContours:
            glyf[n].recalcBounds(glyf)
    fb.setupHorizontalMetrics({n: (widths.get(n, 800), getattr(glyf[n], "xMin", 0))
                               for n in order})
    fb.setupHorizontalHeader(ascent=800, descent=-200)
    fb.setupNameTable({"familyName": family, "styleName": style})
    fb.setupOS2(sTypoAscender=800, sTypoDescender=-200, usWinAscent=800, usWinDescent=200,
                sxHeight=500, sCapHeight=700)
    fb.setupPost()
    return fb


@pytest.fixture(scope="session")
def fontdir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fonts")


@pytest.fixture(scope="session")
def box_font(fontdir) -> Path:
    """'A' = a 600x700 box; 'B' = two overlapping boxes; 'C' = a circle of quadratics;
    'E' = empty glyph; 'I' is mapped to glyph 'A'."""
    glyphs = {
        "A": lambda p: draw_box(p, 100, 0, 700, 700),
        "B": lambda p: (draw_box(p, 100, 0, 500, 700), draw_box(p, 300, 200, 800, 500)),
        "C": lambda p: draw_circle_quads(p, 450, 350, 350),
        "E": lambda p: None,
    }
    fb = _ttf(glyphs, {ord("A"): "A", ord("B"): "B", ord("C"): "C", ord("E"): "E",
                       ord("I"): "A"}, widths={"A": 800, "B": 900, "C": 900})
    path = fontdir / "Box-Regular.ttf"
    fb.save(str(path))
    return path


@pytest.fixture(scope="session")
def quad_font(fontdir) -> Path:
    """A 'D' of TrueType quadratics (implied on-curve points) and a composite 'O' made of
    'D' components; 'Q' refers to a missing component."""
    fb = _ttf({"D": draw_D_quadratic}, {ord("D"): "D", ord("O"): "O"},
              composites={"O": [("D", (0, 0)), ("D", (50, 0))]})
    path = fontdir / "Quad-Regular.ttf"
    fb.save(str(path))
    return path


@pytest.fixture(scope="session")
def missing_component_font(fontdir) -> Path:
    """'Q' is a composite whose component's glyph id is past the end of the font."""
    from fontTools.ttLib import TTFont
    fb = _ttf({"D": draw_D_quadratic}, {ord("D"): "D", ord("Q"): "Q"},
              composites={"Q": [("D", (0, 0))]})
    path = fontdir / "Missing-Regular.ttf"
    fb.save(str(path))
    data = bytearray(path.read_bytes())
    # patch the component's glyph index (2 bytes after its flags) to 999
    f = TTFont(str(path))
    off = f.reader.tables["glyf"].offset + f["loca"][f.getGlyphID("Q")]
    data[off + 10 + 2: off + 10 + 4] = (999).to_bytes(2, "big")
    path.write_bytes(bytes(data))
    return path


@pytest.fixture(scope="session")
def cff_font(fontdir) -> Path:
    """A CFF (cubic) font: 'O' a cubic circle with a counter, 'A' a box."""
    fb = FontBuilder(UPM, isTTF=False)
    order = [".notdef", "A", "O"]
    fb.setupGlyphOrder(order)
    fb.setupCharacterMap({ord("A"): "A", ord("O"): "O"})
    cs = {}
    for name in order:
        pen = T2CharStringPen(600, None)
        if name == "A":
            draw_box(pen, 100, 0, 700, 700)
        elif name == "O":
            k = 0.5523
            for (cx, cy, r, ccw) in ((450, 350, 350, True), (450, 350, 200, False)):
                pts = [(cx + r, cy), (cx, cy + r), (cx - r, cy), (cx, cy - r)]
                if not ccw:
                    pts = pts[::-1]
                pen.moveTo(pts[0])
                for i in range(4):
                    a, b = pts[i], pts[(i + 1) % 4]
                    ta = (a[0] - cx, a[1] - cy)
                    tb = (b[0] - cx, b[1] - cy)
                    s = 1 if ccw else -1
                    c1 = (a[0] - s * k * ta[1], a[1] + s * k * ta[0])
                    c2 = (b[0] + s * k * tb[1], b[1] - s * k * tb[0])
                    pen.curveTo(c1, c2, b)
                pen.closePath()
        cs[name] = pen.getCharString()
    fb.setupCFF("TestCFF-Regular", {"FullName": "Test CFF"}, cs, {})
    fb.setupHorizontalMetrics({n: (800, 0) for n in order})
    fb.setupHorizontalHeader(ascent=800, descent=-200)
    fb.setupNameTable({"familyName": "TestCFF", "styleName": "Regular"})
    fb.setupOS2(sTypoAscender=800, sTypoDescender=-200)
    fb.setupPost()
    path = fontdir / "TestCFF-Regular.otf"
    fb.save(str(path))
    return path


@pytest.fixture(scope="session")
def ttc_font(fontdir, box_font, quad_font) -> Path:
    from fontTools.ttLib import TTCollection, TTFont
    coll = TTCollection()
    coll.fonts = [TTFont(str(box_font)), TTFont(str(quad_font))]
    path = fontdir / "Pair.ttc"
    coll.save(str(path))
    return path


@pytest.fixture(scope="session")
def variable_font(fontdir) -> Path:
    """'A' a box whose right edge moves from x=700 (wght 400) to x=900 (wght 700)."""
    from fontTools.ttLib.tables.TupleVariation import TupleVariation
    fb = _ttf({"A": lambda p: draw_box(p, 100, 0, 700, 700)}, {ord("A"): "A"}, family="Var")
    fb.setupFvar([("wght", 400, 400, 700, "Weight")], [])
    # glyf points of the box: (100,0) (700,0) (700,700) (100,700) + 4 phantom points
    deltas = [(0, 0), (200, 0), (200, 0), (0, 0), (0, 0), (200, 0), (0, 0), (0, 0)]
    fb.setupGvar({"A": [TupleVariation({"wght": (0, 1.0, 1.0)}, deltas)], ".notdef": []})
    path = fontdir / "Var-VF.ttf"
    fb.save(str(path))
    return path


@pytest.fixture(scope="session")
def woff2_font(fontdir, box_font) -> Path:
    from fontTools.ttLib import TTFont
    f = TTFont(str(box_font))
    f.flavor = "woff2"
    path = fontdir / "Box-Regular.woff2"
    f.save(str(path))
    return path


@pytest.fixture(scope="session")
def bitmap_font(fontdir) -> Path:
    """A font with a cmap and an EBDT-style table but no outline table."""
    fb = _ttf({"A": lambda p: draw_box(p, 100, 0, 700, 700)}, {ord("A"): "A"})
    font = fb.font
    del font["glyf"]
    del font["loca"]
    from fontTools.ttLib import newTable
    font["EBLC"] = newTable("EBLC")
    font["EBLC"].version = 2.0
    font["EBLC"].strikes = []
    font["EBDT"] = newTable("EBDT")
    font["EBDT"].version = 2.0
    font["EBDT"].strikeData = []
    path = fontdir / "Bitmap.ttf"
    font.save(str(path))
    return path


REAL_FONT_DIRS = ["/usr/share/fonts", "/usr/local/share/fonts"]


def real_fonts(suffixes=(".ttf", ".otf")) -> list[Path]:
    out = []
    for d in REAL_FONT_DIRS:
        p = Path(d)
        if p.is_dir():
            out.extend(sorted(q for q in p.rglob("*") if q.suffix.lower() in suffixes))
    return out


@pytest.fixture(scope="session")
def dejavu() -> Path:
    for f in real_fonts():
        if f.name == "DejaVuSans.ttf":
            return f
    pytest.skip("DejaVu Sans is not installed")


# -- a tiny dataset and a 2-step model, shared by the training and application tests --------
def cli_run(*args):
    from click.testing import CliRunner
    from glyphvec.cli import main
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def tiny_train(data, out, steps, *extra):
    return cli_run("-q", "train", "--data", data, "--out", out, "--steps", steps, "--batch", 4,
                   "--ckpt-every", 2, "--val-every", 2, "--val-samples", 4, "--width", "8,16",
                   *extra)


TINY_LETTERS = "ABCDO"


@pytest.fixture(scope="session")
def tiny_data(tmp_path_factory, box_font, quad_font, cff_font, variable_font):
    d = tmp_path_factory.mktemp("data") / "ds"
    src = tmp_path_factory.mktemp("src")
    for f in (box_font, quad_font, cff_font, variable_font):
        (src / f.name).write_bytes(f.read_bytes())
    r = cli_run("-q", "dataset", "build", src, "-o", d, "--letters", TINY_LETTERS,
                "--field-res", "32")
    assert r.exit_code == 0, r.output
    return d


def draw_frame(pen, x0, y0, x1, y1, wall):
    """A rectangle's outline ``wall`` units wide: the outer box counter-clockwise, its
    counter clockwise-reversed."""
    draw_box(pen, x0, y0, x1, y1)
    pen.moveTo((x0 + wall, y0 + wall))
    pen.lineTo((x0 + wall, y1 - wall))
    pen.lineTo((x1 - wall, y1 - wall))
    pen.lineTo((x1 - wall, y0 + wall))
    pen.closePath()


#: the letters' sizes (width, height in font units) of the stroke datasets below
FRAME_SIZES = dict(zip(TINY_LETTERS, [(600, 700), (500, 700), (650, 650), (550, 700),
                                      (700, 700)]))


def _faces_dataset(tmp_path_factory, name: str, faces: dict):
    """A dataset built from one font per family of ``faces`` ({family: draw(pen, w, h)}),
    each letter of TINY_LETTERS drawn at its FRAME_SIZES size."""
    src = tmp_path_factory.mktemp(name)
    for family, draw in faces.items():
        glyphs = {ch: (lambda p, w=w, h=h, draw=draw: draw(p, w, h))
                  for ch, (w, h) in FRAME_SIZES.items()}
        fb = _ttf(glyphs, {ord(ch): ch for ch in FRAME_SIZES}, family=family)
        fb.save(str(src / f"{family.replace(' ', '')}.ttf"))
    d = tmp_path_factory.mktemp("data") / name
    r = cli_run("-q", "dataset", "build", src, "-o", d, "--letters", TINY_LETTERS,
                "--field-res", "32")
    assert r.exit_code == 0, r.output
    return d


@pytest.fixture(scope="session")
def stroke_data(tmp_path_factory):
    """A dataset of two training faces whose letters (TINY_LETTERS) are rectangle frames of
    the same sizes: "Thin Frames" with walls 20 units wide, "Bold Frames" 120."""
    return _faces_dataset(tmp_path_factory, "frames", {
        family: (lambda p, w, h, wall=wall: draw_frame(p, 50, 0, 50 + w, h, wall))
        for family, wall in (("Thin Frames", 20), ("Bold Frames", 120))})


@pytest.fixture(scope="session")
def hollow_data(tmp_path_factory):
    """A dataset of two thin training faces, walls 20 units wide: "Thin Frames", whose
    letters are rectangle frames (hollow: the ink a ring round the letter's shape), and
    "Thin Bars", whose letters are three solid bars of the frames' heights."""
    def bars(pen, w, h):
        for x in (50, 50 + (w - 20) // 2, 50 + w - 20):
            draw_box(pen, x, 0, x + 20, h)
    return _faces_dataset(tmp_path_factory, "hollow", {
        "Thin Frames": lambda p, w, h: draw_frame(p, 50, 0, 50 + w, h, 20),
        "Thin Bars": bars})


@pytest.fixture(scope="session")
def tiny_model(tiny_data, tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    assert tiny_train(tiny_data, out, 2).exit_code == 0
    return out / "model.safetensors"




@pytest.fixture(scope="session")
def small_index(tmp_path_factory, box_font, quad_font, cff_font, tiny_model):
    """An index of the box, quad and CFF test fonts made with the tiny model."""
    d = tmp_path_factory.mktemp("idxfonts")
    for f in (box_font, quad_font, cff_font):
        (d / f.name).write_bytes(f.read_bytes())
    idx = d / "lib.gvidx"
    assert cli_run("index", d, "-o", idx, "--model", tiny_model).exit_code == 0
    return idx
