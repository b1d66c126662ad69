"""Font files out: a TTF (quadratic ``glyf``) or OTF (``CFF``) from vectorised glyphs.

Built with fontTools' FontBuilder: ``.notdef`` (an empty box), cmap, hmtx from the source
advance widths, and head/hhea/OS/2/name/post from the source's metrics and names.
Contour direction follows each format's convention: clockwise outer contours in TrueType,
counter-clockwise in CFF (``export.orient`` fixes it by geometry first).  Timestamps come
from ``SOURCE_DATE_EPOCH`` when it is set, so the bytes are reproducible.
"""
from __future__ import annotations

import io
import re

from glyphvec.output.export import _glyph_name, drawing
from glyphvec.inputs.fonts import FontInfo
from glyphvec.geometry.outline import Outline


def _ps_name(info: FontInfo) -> str:
    name = re.sub(r"[^A-Za-z0-9-]", "", f"{info.family or 'Untitled'}-{info.style or 'Regular'}")
    return (name or "Untitled-Regular")[:63]


def _notdef(pen, upm: int, advance: int):
    m = max(upm // 20, 1)
    top = int(upm * 0.7)
    pen.moveTo((m, 0))
    pen.lineTo((m, top))
    pen.lineTo((advance - m, top))
    pen.lineTo((advance - m, 0))
    pen.closePath()
    pen.moveTo((2 * m, m))
    pen.lineTo((advance - 2 * m, m))
    pen.lineTo((advance - 2 * m, top - m))
    pen.lineTo((2 * m, top - m))
    pen.closePath()


def build_font(glyphs: list[tuple[str, Outline, float]], info: FontInfo, fmt: str = "ttf",
               version: str = "1.000", compatible: bool = False) -> bytes:
    """The font's bytes from (character, outline in font units, advance) triples
    (``compatible``: see :func:`glyphvec.output.export.drawing`)."""
    from fontTools.fontBuilder import FontBuilder
    from fontTools.misc.timeTools import timestampNow
    from fontTools.pens.boundsPen import ControlBoundsPen
    from fontTools.pens.reverseContourPen import ReverseContourPen
    from fontTools.pens.roundingPen import RoundingPen
    if fmt not in ("ttf", "otf"):
        raise ValueError(f"font format {fmt!r}: 'ttf' or 'otf'")
    upm = int(info.units_per_em)
    ttf = fmt == "ttf"
    fb = FontBuilder(upm, isTTF=ttf)
    used = {".notdef"}
    names, cmap, advances, drawn = [".notdef"], {}, {".notdef": upm // 2}, {}
    for char, outline, advance in glyphs:
        name = _glyph_name(char, used)
        names.append(name)
        cmap[ord(char)] = name
        advances[name] = int(round(advance)) if advance else int(upm * 0.6)
        drawn[name] = drawing(outline, compatible)
    fb.setupGlyphOrder(names)
    fb.setupCharacterMap(cmap)
    if ttf:
        from fontTools.pens.ttGlyphPen import TTGlyphPen
        out = {}
        for name in names:
            pen = TTGlyphPen(None)
            if name == ".notdef":
                _notdef(pen, upm, advances[name])
            else:  # TrueType winds outer contours clockwise: reverse the PostScript order
                drawn[name](RoundingPen(ReverseContourPen(pen)))
            out[name] = pen.glyph()
        fb.setupGlyf(out)
    else:
        from fontTools.pens.t2CharStringPen import T2CharStringPen
        out = {}
        for name in names:
            pen = T2CharStringPen(advances[name], None)
            if name == ".notdef":
                _notdef(ReverseContourPen(pen), upm, advances[name])
            else:
                drawn[name](RoundingPen(pen))
            out[name] = pen.getCharString()
        ps = _ps_name(info)
        fb.setupCFF(ps, {"FullName": info.name or ps, "FamilyName": info.family or "Untitled",
                         "Weight": info.style or "Regular"}, out, {})
    metrics = {}
    for name in names:
        lsb = 0
        if name in drawn:
            bp = ControlBoundsPen(None)
            drawn[name](RoundingPen(bp))
            lsb = int(bp.bounds[0]) if bp.bounds else 0
        metrics[name] = (advances[name], lsb)
    fb.setupHorizontalMetrics(metrics)
    asc, desc = int(round(info.ascender)), int(round(info.descender))
    fb.setupHorizontalHeader(ascent=asc, descent=desc)
    fam, sty = info.family or "Untitled", info.style or "Regular"
    fb.setupNameTable({"familyName": fam, "styleName": sty,
                       "uniqueFontIdentifier": f"glyphvec: {fam} {sty}",
                       "fullName": f"{fam} {sty}", "psName": _ps_name(info),
                       "version": f"Version {version}"})
    os2 = dict(sTypoAscender=asc, sTypoDescender=desc, sTypoLineGap=0,
               usWinAscent=max(asc, 0), usWinDescent=max(-desc, 0))
    if info.x_height:
        os2["sxHeight"] = int(info.x_height)
    if info.cap_height:
        os2["sCapHeight"] = int(info.cap_height)
    fb.setupOS2(**os2)
    fb.setupPost()
    now = timestampNow()
    fb.updateHead(created=now, modified=now)
    buf = io.BytesIO()
    fb.save(buf)
    return buf.getvalue()


def write_font(path, glyphs, info: FontInfo, fmt: str) -> None:
    from glyphvec.files import atomic_write_bytes
    atomic_write_bytes(path, build_font(glyphs, info, fmt))
