"""Fonts in: glyph outlines as the visible boundary, in quadratic segments, font units.

Formats: TTF, OTF (CFF and CFF2), TTC/OTC (``font_number``), WOFF/WOFF2, variable fonts
(default instance, or ``location={"wght": 700}`` in user space) through fontTools; Type 1
(``.pfb``/``.pfa``) through ``fontTools.t1Lib``.  Where fontTools cannot read a file or a
glyph that FreeType can (some Type 1 and damaged TrueType files), FreeType's own outline
decomposition (``Outline.decompose``) is the fallback.

Per glyph, in this order (each a pen in the chain, see docs/design.md, The data path):

1. look the character up in the cmap by code point (Type 1 has no cmap: FreeType's
   Unicode charmap, which it synthesises for Type 1, gives the glyph);
2. draw it with composites decomposed (``DecomposingRecordingPen``; a missing component
   is an error, not a silently lighter glyph);
3. remove overlaps with skia-pathops so the outline is what a renderer shows;
4. cubics → quadratics with ``Cu2QuPen`` at 1/1000 em;
5. split quadratic runs so every implied on-curve point is explicit (``QuadSegmentPen``).
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

from glyphvec.constants import FONT_SUFFIXES
from glyphvec.errors import FontError, GlyphError, GlyphvecError
from glyphvec.geometry.outline import Outline, QuadSegmentPen

# fontTools warns, on stderr and without the file's name, when a 'head' table's creation or
# modification time is out of range (Lato's are, among widely used fonts); glyphvec reads
# neither time, so the warning is noise on every run over such a font
logging.getLogger("fontTools.ttLib.tables._h_e_a_d").setLevel(logging.ERROR)

#: cu2qu tolerance, as a fraction of the em (issue: ≤ 1/1000 em).
CU2QU_TOLERANCE_EM = 1.0 / 1000

TYPE1_SUFFIXES = (".pfb", ".pfa")


@dataclass
class FontInfo:
    """What exports copy from the source font."""
    path: str
    face_index: int = 0
    family: str = ""
    style: str = ""
    units_per_em: int = 1000
    ascender: float = 800
    descender: float = -200
    x_height: float | None = None
    cap_height: float | None = None
    location: dict = field(default_factory=dict)
    backend: str = "fonttools"

    @property
    def name(self) -> str:
        return f"{self.family} {self.style}".strip()


@dataclass
class Glyph:
    char: str
    name: str
    outline: Outline  # font units, y up, overlaps removed, quadratic segments
    advance: float


def parse_location(text: str | None) -> dict[str, float]:
    """``"wght=700,wdth=100"`` → ``{"wght": 700.0, "wdth": 100.0}``."""
    if not text:
        return {}
    loc = {}
    for part in text.split(","):
        if not part.strip():
            continue
        tag, sep, val = part.partition("=")
        tag = tag.strip()
        if not sep or not tag or len(tag) > 4:
            raise GlyphvecError(f"bad location {part!r}: expected TAG=VALUE, e.g. wght=700")
        try:
            loc[tag] = float(val)
        except ValueError:
            raise GlyphvecError(f"bad location {part!r}: {val!r} is not a number") from None
    return loc


def remove_overlaps_to_quads(draw, upm: float) -> Outline:
    """Run a drawing callable through pathops (overlap removal, non-zero winding: what a
    renderer fills) and cu2qu (within 1/1000 of ``upm``)."""
    import pathops
    from fontTools.pens.cu2quPen import Cu2QuPen

    path = pathops.Path()
    draw(path.getPen())
    try:
        path.simplify(fix_winding=True, keep_starting_points=True)
    except pathops.PathOpsError:
        # skia gives up on a few degenerate inputs; keep the outline as drawn
        path = pathops.Path()
        draw(path.getPen())
    qpen = QuadSegmentPen()
    path.draw(Cu2QuPen(qpen, max_err=CU2QU_TOLERANCE_EM * upm, reverse_direction=False,
                       all_quadratic=True))
    return qpen.outline()


class _FreeTypeFace:
    """FreeType view of a face: charmap for Type 1, and the outline fallback."""

    def __init__(self, path: Path, index: int):
        import freetype
        self.ft = freetype
        try:
            self.face = freetype.Face(str(path), index=index)
        except Exception as e:  # freetype.FT_Exception and ctypes errors
            raise FontError(f"FreeType cannot open it either ({e})", path) from None
        try:
            self.face.select_charmap(freetype.FT_ENCODING_UNICODE)
        except Exception:
            pass

    def gid(self, code: int) -> int:
        return self.face.get_char_index(code)

    def glyph_name(self, gid: int) -> str:
        try:
            n = self.face.get_glyph_name(gid)
            return n.decode("latin-1") if isinstance(n, bytes) else str(n)
        except Exception:
            return f"gid{gid}"

    def has_outlines(self) -> bool:
        return bool(self.face.face_flags & self.ft.FT_FACE_FLAG_SCALABLE)

    def draw(self, gid: int, pen) -> float:
        ft = self.ft
        flags = ft.FT_LOAD_NO_SCALE | ft.FT_LOAD_NO_HINTING | ft.FT_LOAD_NO_BITMAP
        self.face.load_glyph(gid, flags)
        slot = self.face.glyph
        if slot.format != ft.FT_GLYPH_FORMAT_OUTLINE:
            raise ValueError("glyph has no outline")
        state = {"open": False}

        def move_to(a, ctx):
            if state["open"]:
                pen.closePath()
            pen.moveTo((a.x, a.y))
            state["open"] = True

        def line_to(a, ctx):
            pen.lineTo((a.x, a.y))

        def conic_to(a, b, ctx):
            pen.qCurveTo((a.x, a.y), (b.x, b.y))

        def cubic_to(a, b, c, ctx):
            pen.curveTo((a.x, a.y), (b.x, b.y), (c.x, c.y))

        slot.outline.decompose(None, move_to=move_to, line_to=line_to, conic_to=conic_to,
                               cubic_to=cubic_to)
        if state["open"]:
            pen.closePath()
        return float(slot.advance.x)


class FontSource:
    """One face of a font file, ready to hand out glyphs by character."""

    def __init__(self, path, font_number: int = 0, location: dict | None = None):
        self.path = Path(path)
        self.font_number = int(font_number)
        self.location = dict(location or {})
        self._ft: _FreeTypeFace | None = None
        self._glyphset = None
        self._cmap: dict[int, str] = {}
        if not self.path.exists():
            raise FontError("no such file", self.path)
        if self.path.is_dir():
            raise FontError("is a directory, not a font file", self.path)
        if self.path.stat().st_size == 0:
            raise FontError("empty file", self.path)
        try:
            if self.path.suffix.lower() in TYPE1_SUFFIXES:
                self._open_type1()
            else:
                self._open_sfnt()
        except FontError:
            raise
        except Exception as e:
            first = f"{type(e).__name__}: {e}".splitlines()[0][:200]
            if self.location:
                raise FontError(f"cannot read font ({first})", self.path) from None
            self._open_freetype(first)

    # -- opening ------------------------------------------------------------------
    def _open_sfnt(self):
        from fontTools.ttLib import TTFont, TTLibError
        try:
            font = TTFont(str(self.path), fontNumber=self.font_number, lazy=True)
        except TTLibError as e:
            if "specify a font number" in str(e) or "fontNumber" in str(e):
                raise FontError(f"font collection: --font-number out of range ({e})",
                                self.path) from None
            raise
        self.tt = font
        tags = set(font.keys())
        if not ({"glyf", "CFF ", "CFF2"} & tags):
            if {"EBDT", "CBDT", "sbix", "bdat"} & tags:
                raise FontError("bitmap-only font: it has no outlines to vectorise", self.path)
            raise FontError("font has no outline table (glyf, CFF or CFF2)", self.path)
        if "cmap" not in tags:
            raise FontError("font has no cmap table: characters cannot be found", self.path)
        cmap = font.getBestCmap()
        if cmap is None:
            raise FontError("font has no Unicode cmap subtable", self.path)
        self._cmap = dict(cmap)
        if self.location:
            axes = {a.axisTag: a for a in font["fvar"].axes} if "fvar" in font else {}
            if not axes:
                raise FontError("--location given but the font is not variable", self.path)
            for tag, val in self.location.items():
                if tag not in axes:
                    raise FontError(f"font has no axis {tag!r} (axes: {', '.join(axes)})",
                                    self.path)
                a = axes[tag]
                if not (a.minValue <= val <= a.maxValue):
                    raise FontError(f"{tag}={val:g} is outside the axis range "
                                    f"{a.minValue:g}..{a.maxValue:g}", self.path)
            self._glyphset = font.getGlyphSet(location=self.location)
        else:
            self._glyphset = font.getGlyphSet()
        head = font["head"]
        upm = int(head.unitsPerEm)
        name = font["name"] if "name" in tags else None
        family = (name.getBestFamilyName() if name else None) or self.path.stem
        style = (name.getBestSubFamilyName() if name else None) or "Regular"
        asc, desc = 0.8 * upm, -0.2 * upm
        xh = ch = None
        if "OS/2" in tags:
            os2 = font["OS/2"]
            asc, desc = os2.sTypoAscender, os2.sTypoDescender
            xh = getattr(os2, "sxHeight", None) or None
            ch = getattr(os2, "sCapHeight", None) or None
        elif "hhea" in tags:
            asc, desc = font["hhea"].ascent, font["hhea"].descent
        self.info = FontInfo(str(self.path), self.font_number, family, style, upm, asc, desc,
                             xh, ch, dict(self.location), "fonttools")
        self._draw = self._draw_fonttools

    def _open_type1(self):
        from fontTools.t1Lib import T1Font
        t1 = T1Font(str(self.path))
        t1.parse()
        self._glyphset = t1.getGlyphSet()
        self._ft = _FreeTypeFace(self.path, 0)
        face = self._ft.face
        fm = t1.font.get("FontMatrix", [0.001])
        upm = int(round(1.0 / fm[0])) if fm and fm[0] else 1000
        info = t1.font.get("FontInfo", {})
        family = info.get("FamilyName") or _dec(face.family_name) or self.path.stem
        style = _dec(face.style_name) or info.get("Weight") or "Regular"
        self.info = FontInfo(str(self.path), 0, family, style, upm, float(face.ascender),
                             float(face.descender), None, None, {}, "fonttools-t1")
        self._cmap = self._cmap_from_freetype()
        self._draw = self._draw_fonttools

    def _open_freetype(self, why: str):
        ft = _FreeTypeFace(self.path, self.font_number)
        if not ft.has_outlines():
            raise FontError("bitmap-only font: it has no outlines to vectorise", self.path)
        self._ft = ft
        face = ft.face
        self.info = FontInfo(str(self.path), self.font_number,
                             _dec(face.family_name) or self.path.stem,
                             _dec(face.style_name) or "Regular", int(face.units_per_EM),
                             float(face.ascender), float(face.descender), None, None, {},
                             "freetype")
        self.fallback_reason = why
        self._cmap = self._cmap_from_freetype()
        self._draw = None

    def _cmap_from_freetype(self) -> dict[int, str | int]:
        face = self._ft.face
        out = {}
        code, gid = face.get_first_char()
        while gid:
            out[code] = gid
            code, gid = face.get_next_char(code, gid)
        return out

    # -- glyphs -------------------------------------------------------------------
    def characters(self) -> set[str]:
        return {chr(c) for c in self._cmap if 0 <= c < 0x110000}

    def has(self, char: str) -> bool:
        return ord(char) in self._cmap

    def glyph(self, char: str) -> Glyph:
        code = ord(char)
        if code not in self._cmap:
            raise GlyphError("character is not in the font's cmap", self.path, char)
        ref = self._cmap[code]
        upm = self.info.units_per_em
        try:
            if self._draw is not None and isinstance(ref, str):
                name, adv, outline = self._draw(ref, upm)
            elif self._draw is not None:  # Type 1: FreeType gid → glyph name → fontTools
                name = self._ft.glyph_name(ref)
                name, adv, outline = self._draw(name, upm)
            else:
                name, adv, outline = self._draw_freetype(ref, upm)
        except GlyphError:
            raise
        except Exception as e:
            # fontTools could not draw this glyph (damaged data): try FreeType's reading
            try:
                gid = ref if isinstance(ref, int) else self._gid_for(code)
                name, adv, outline = self._draw_freetype(gid, upm)
            except Exception:
                msg = f"{type(e).__name__}: {e}".splitlines()[0][:200]
                raise GlyphError(f"cannot read outline ({msg})", self.path, char) from None
        if outline.is_empty():
            raise GlyphError("empty outline (nothing to vectorise)", self.path, char)
        b = outline.bounds()
        if not all(math.isfinite(v) for v in b) or (b[2] - b[0]) <= 0 and (b[3] - b[1]) <= 0:
            raise GlyphError("degenerate outline (zero-size bounding box)", self.path, char)
        return Glyph(char, name, outline, adv)

    def _gid_for(self, code: int) -> int:
        if self._ft is None:
            self._ft = _FreeTypeFace(self.path, self.font_number)
        gid = self._ft.gid(code)
        if not gid:
            raise ValueError("FreeType does not map the character")
        return gid

    def _draw_fonttools(self, name: str, upm: float):
        from fontTools.pens.recordingPen import DecomposingRecordingPen
        from fontTools.pens.basePen import MissingComponentError
        if name not in self._glyphset:
            raise GlyphError(f"cmap points at missing glyph {name!r}", self.path)
        g = self._glyphset[name]
        rec = DecomposingRecordingPen(self._glyphset, skipMissingComponents=False)
        try:
            g.draw(rec)
        except MissingComponentError as e:
            raise GlyphError(f"composite refers to missing component {e}", self.path) from None
        outline = remove_overlaps_to_quads(rec.replay, upm)
        return name, float(getattr(g, "width", 0) or 0), outline

    def _draw_freetype(self, gid: int, upm: float):
        from fontTools.pens.recordingPen import RecordingPen
        if self._ft is None:
            self._ft = _FreeTypeFace(self.path, self.font_number)
        rec = RecordingPen()
        adv = self._ft.draw(gid, rec)
        return self._ft.glyph_name(gid), adv, remove_overlaps_to_quads(rec.replay, upm)


def _dec(v) -> str:
    if v is None:
        return ""
    return v.decode("utf-8", "replace") if isinstance(v, bytes) else str(v)


def count_faces(path) -> int:
    """Number of faces in a file (TTC/OTC may hold several)."""
    path = Path(path)
    if path.suffix.lower() in (".ttc", ".otc"):
        from fontTools.ttLib import TTCollection
        try:
            with open(path, "rb") as f:
                return len(TTCollection(f, lazy=True).fonts)
        except Exception:
            return 1
    return 1


def find_fonts(paths) -> list[Path]:
    """Font files among ``paths`` (files are kept as given, folders walked, sorted)."""
    out: list[Path] = []
    for p in paths:
        p = Path(p)
        if p.is_dir():
            out.extend(sorted(q for q in p.rglob("*")
                              if q.is_file() and q.suffix.lower() in FONT_SUFFIXES))
        else:
            out.append(p)
    return out
