"""Writers: SVG (svgwrite), UFO 3 (ufoLib2), JSON curve files.

Each consumes an ``Outline`` (anything with ``draw(pen)`` in source units): a font
glyph's own outline, or a ``CurveSet`` mapped back through its frame.  Contour direction
is fixed here by geometry (docs/design.md, Contracts): in y-up font units, contours at even nesting
depth (outer) run counter-clockwise, odd depth (counters) clockwise.
"""
from __future__ import annotations

import json

import numpy as np

from fontTools.pens.roundingPen import RoundingPen

from glyphvec.inputs.fonts import FontInfo
from glyphvec.files import atomic_dir, atomic_write_text
from glyphvec.geometry.outline import Outline, sample_segments


def _point_in_polygon(pt, poly: np.ndarray) -> bool:
    x, y = pt
    xs, ys = poly[:, 0], poly[:, 1]
    xj, yj = np.roll(xs, 1), np.roll(ys, 1)
    cross = ((ys > y) != (yj > y)) & (x < (xj - xs) * (y - ys) / (yj - ys + 1e-300) + xs)
    return bool(np.count_nonzero(cross) % 2)


def reverse_contour(c: np.ndarray) -> np.ndarray:
    """Reverse a closed contour of (n, 3, 2) segments."""
    return c[::-1, ::-1].copy()


def orient(outline: Outline, y_up: bool = True) -> Outline:
    """Outer contours counter-clockwise, counters clockwise (in a y-up frame)."""
    polys = [sample_segments(c, max(64, 8 * len(c))) for c in outline.contours]
    areas = outline.signed_areas()
    out = []
    for i, c in enumerate(outline.contours):
        probe = c[0, 0]
        depth = sum(1 for j, p in enumerate(polys) if j != i and abs(areas[j]) > abs(areas[i])
                    and _point_in_polygon(probe, p))
        want_ccw = depth % 2 == 0
        if not y_up:
            want_ccw = not want_ccw  # the same visual direction in a y-down frame
        is_ccw = areas[i] > 0
        out.append(c if is_ccw == want_ccw else reverse_contour(c))
    return Outline(out)


# -- SVG ---------------------------------------------------------------------------------
def _ntos(v: float) -> str:
    """A coordinate in SVG: 1/100 unit, no exponent, no "-0"."""
    t = f"{round(float(v), 2):.2f}".rstrip("0").rstrip(".")
    return "0" if t in ("-0", "") else t


def svg_path_d(drawable) -> str:
    from fontTools.pens.svgPathPen import SVGPathPen
    pen = SVGPathPen(None, ntos=_ntos)
    drawable.draw(pen)
    return pen.getCommands()


def glyph_svg(drawable, info: FontInfo | None = None, advance: float | None = None,
              image_size: tuple[int, int] | None = None) -> str:
    """One glyph as an SVG document.

    Font glyphs: in font units with a y-flip (baseline at ``ascender`` from the top, width
    the advance); image glyphs (``image_size``): in the image's own pixel coordinates.
    Filled with the nonzero rule.
    """
    import svgwrite
    d = svg_path_d(drawable)
    if image_size is not None:
        w, h = image_size
        dwg = svgwrite.Drawing(size=(w, h), viewBox=f"0 0 {w} {h}", profile="full")
        dwg.add(dwg.path(d=d or "M0 0", fill="black", fill_rule="nonzero"))
    else:
        asc = float(info.ascender) if info else 800.0
        desc = float(info.descender) if info else -200.0
        w = float(advance) if advance else float(info.units_per_em if info else 1000)
        h = asc - desc
        dwg = svgwrite.Drawing(size=(f"{w:g}", f"{h:g}"), viewBox=f"0 {-asc:g} {w:g} {h:g}",
                               profile="full")
        g = dwg.g(transform="scale(1,-1)")
        g.add(dwg.path(d=d or "M0 0", fill="black", fill_rule="nonzero"))
        dwg.add(g)
    return dwg.tostring() + "\n"


def write_svg(path, text: str) -> None:
    atomic_write_text(path, text)


# -- UFO ---------------------------------------------------------------------------------
def _glyph_name(char: str, used: set) -> str:
    """A production-style glyph name (AGL for ASCII letters, uniXXXX otherwise)."""
    from fontTools import agl
    name = agl.UV2AGL.get(ord(char)) or (f"uni{ord(char):04X}" if ord(char) <= 0xFFFF
                                          else f"u{ord(char):05X}")
    base, k = name, 1
    while name in used:
        name = f"{base}.{k}"
        k += 1
    used.add(name)
    return name


def draw_quadratics(outline: Outline, pen) -> None:
    """Draw ``outline`` with every segment a quadratic (``qCurveTo``), straight ones too,
    its contours as they run: interpolation-compatible masters need the same points in
    every master, and a piece straight in one may be curved in another."""
    for c in outline.contours:
        pen.moveTo(tuple(c[0, 0]))
        for _, p1, p2 in c:
            pen.qCurveTo(tuple(p1), tuple(p2))
        pen.closePath()


def drawing(outline: Outline, compatible: bool = False):
    """How an outline is written: outer contours counter-clockwise and counters clockwise
    (y up), straight segments as lines; ``compatible``: as given, every segment a
    quadratic (:func:`draw_quadratics`)."""
    if compatible:
        return lambda pen: draw_quadratics(outline, pen)
    return orient(outline, y_up=True).draw


def build_ufo(glyphs: list[tuple[str, Outline, float]], info: FontInfo, style_suffix: str = "",
              compatible: bool = False):
    """A ufoLib2 Font from (character, outline in font units, advance) triples
    (``compatible``: see :func:`drawing`)."""
    import ufoLib2
    font = ufoLib2.Font()
    fi = font.info
    fi.familyName = info.family or "Untitled"
    fi.styleName = (info.style or "Regular") + style_suffix
    fi.unitsPerEm = int(info.units_per_em)
    fi.ascender = int(round(info.ascender))
    fi.descender = int(round(info.descender))
    if info.x_height:
        fi.xHeight = int(info.x_height)
    if info.cap_height:
        fi.capHeight = int(info.cap_height)
    used: set = {".notdef"}
    notdef = font.newGlyph(".notdef")
    notdef.width = int(round(info.units_per_em * 0.5))
    order = [".notdef"]
    for char, outline, advance in glyphs:
        name = _glyph_name(char, used)
        g = font.newGlyph(name)
        g.unicodes = [ord(char)]
        g.width = int(round(advance)) if advance else int(info.units_per_em * 0.6)
        # outer contours CCW, counters CW; coordinates rounded to 1/100 unit
        drawing(outline, compatible)(RoundingPen(g.getPen(), roundFunc=_r))
        order.append(name)
    font.glyphOrder = order
    font.lib["public.glyphOrder"] = order
    return font


def _r(v: float):
    """A coordinate as written: rounded to 1/100 unit, an integer where it is one."""
    v = round(float(v), 2)
    return int(v) if v == int(v) else v


def write_ufo(font, path, overwrite: bool = False) -> None:
    """Write a UFO folder atomically (built under a temporary name, then renamed)."""
    with atomic_dir(path, overwrite=overwrite) as tmp:
        font.save(tmp, overwrite=True, validate=True)


# -- JSON --------------------------------------------------------------------------------
def write_json(path, obj) -> None:
    atomic_write_text(path, json.dumps(obj, indent=1, sort_keys=False, ensure_ascii=False)
                      + "\n")



def image_document(image, size, inverted: bool, recognised, model: dict, cs,
                   dropped=None) -> dict:
    """The JSON document of one vectorised image (``vectorize`` and ``repair``): the curves
    ``cs`` with their points in the image's pixels, the image's size and polarity, the
    classifier's confidence when the letter was recognised, ``model`` (its name and hash,
    :meth:`~glyphvec.apps.predict.Predictor.identity`) and ``dropped``, the ink told from
    the glyph before its frame was taken (:func:`glyphvec.inputs.images.glyph_ink`)."""
    d = cs.to_json()
    d["pixels"] = d.pop("source")
    return {"format": "glyphvec-curves/1", "image": str(image), "size": list(size),
            "inverted": inverted, "recognised": recognised, **model,
            "dropped": list(dropped or []), "glyphs": [d]}


# -- file names ----------------------------------------------------------------------
_RESERVED = {"CON", "PRN", "AUX", "NUL", *(f"COM{i}" for i in range(1, 10)),
             *(f"LPT{i}" for i in range(1, 10))}


def safe_stem(stem: str) -> str:
    """An output name from a font's file stem: no path separators or control characters,
    no leading dot, and not a name Windows reserves (``CON``, ``NUL``, ``COM1``...)."""
    out = "".join("_" if (c in '/\\:*?"<>|' or ord(c) < 32) else c for c in stem).strip(" .")
    out = out or "font"
    return f"_{out}" if out.split(".")[0].upper() in _RESERVED else out


def char_file(ch: str) -> str:
    return ch if ch.isascii() and ch.isalnum() else f"U+{ord(ch):04X}"
