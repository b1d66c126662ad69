"""A glyph to work on, for the applications (neighbours, interpolation, mixing, repair): an
image (its letter given, named by the file, or recognised) or a font's letter
(``font.ttf:A``), placed on the canvas, and the network's curves for it."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from glyphvec.geometry.curves import CurveSet
from glyphvec.errors import GlyphvecError
from glyphvec.constants import FONT_SUFFIXES
from glyphvec.inputs.fonts import FontSource
from glyphvec.inputs.images import load_image
from glyphvec.geometry.outline import Outline
from glyphvec.inputs.canvas import sample_glyph


@dataclass
class Query:
    char: str
    raster: np.ndarray  # (128, 128) ink
    transform: object  # source (font units or image pixels) → canvas
    label: str
    outline: Outline | None = None  # canvas units: the font's outline (fonts only)
    advance: float = 0.0
    font: FontSource | None = None
    recognised: float | None = None  # classifier confidence when the letter was guessed
    image: object = None  # the ImageSample (images only)


def parse_spec(spec: str, letter: str | None) -> tuple[Path, str | None]:
    """``font.ttf:A`` → (font.ttf, 'A'); anything else → (path, --letter)."""
    p = Path(spec)
    if not p.exists() and ":" in spec:
        head, _, tail = spec.rpartition(":")
        if len(tail) == 1 and Path(head).exists():
            return Path(head), tail
    return p, letter


#: A letter recognised with less confidence than this is refused (``--letter`` decides):
#: chosen on held-out faces' capitals against their other characters (bench/threshold.py,
#: docs/repair.md: recall 0.954, precision 0.703 where no threshold gives 0.499)
RECOGNISE_MIN = 0.8


def recognised_letter(pred, ink, path) -> tuple[str, float]:
    """The letter the classifier sees in ``ink`` and its confidence; a
    :class:`GlyphvecError` asking for ``--letter`` when it is not sure: the glyph may be a
    character the model does not have (its letters: ``pred.alphabet``)."""
    ch, conf = pred.recognise([ink])[0]
    if conf < RECOGNISE_MIN:
        raise GlyphvecError(
            f"not recognised as a letter the model has (best guess {ch!r} at confidence "
            f"{conf:.2f}, below {RECOGNISE_MIN:.2f}; the model has "
            f"{pred.alphabet[0]}-{pred.alphabet[-1]}): give the letter with --letter", path)
    return ch, conf


def load_query(pred, spec: str, letter: str | None = None, font_number: int = 0,
               log=None) -> Query:
    """A glyph to work on: an image (letter from --letter, a one-character file name, or
    recognised by the model) or a font with a letter (``--letter`` or ``font.ttf:A``)."""
    path, ch = parse_spec(spec, letter)
    if not path.exists():
        raise GlyphvecError("no such file", path)
    if path.suffix.lower() in FONT_SUFFIXES:
        if not ch:
            raise GlyphvecError("a font query needs a letter: --letter A or FONT:A", path)
        src = FontSource(path, font_number)
        if not src.has(ch):
            raise GlyphvecError("character is not in the font's cmap", path, ch)
        s = sample_glyph(src.glyph(ch))
        if not pred.has(ch):
            raise GlyphvecError(f"the model has no template for {ch!r}", path)
        return Query(ch, s.raster, s.transform, f"{src.info.name} {ch}", s.outline, s.advance,
                     src)
    img = load_image(path)
    conf = None
    if not ch and len(path.stem) == 1 and pred.has(path.stem):
        ch = path.stem
    if not ch:
        ch, conf = recognised_letter(pred, img.ink, path)
        if log:
            log(f"{path}: recognised {ch!r} (confidence {conf:.2f}); --letter overrides")
    if not pred.has(ch):
        raise GlyphvecError(f"the model has no template for {ch!r}", path)
    return Query(ch, img.raster, img.transform, path.name, None, 0.0, None, conf, img)


def curves_of(pred, q: Query) -> CurveSet:
    return pred.curves([q.raster], [q.char], [q.transform])[0]


