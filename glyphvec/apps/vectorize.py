"""``glyphvec vectorize``: fonts and images in, SVG/UFO/JSON/preview out.

For a font ``X.ttf``: ``OUT/X.ufo``, ``OUT/X/svg/<L>.svg``, ``OUT/X/curves.json`` and
``OUT/X/preview.png``.  For an image ``A.png``: ``OUT/A.svg`` and ``OUT/A.json`` in the
image's own pixel coordinates.  Every file is written under a temporary name and renamed.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from glyphvec.errors import GlyphvecError
from glyphvec.geometry.structure import problems
from glyphvec.apps.query import recognised_letter
from glyphvec.apps.refine import polishes, refined
from glyphvec.output.export import (build_ufo, char_file, glyph_svg, image_document,
                                     safe_stem, write_json, write_svg, write_ufo)
from glyphvec.constants import FONT_SUFFIXES, IMAGE_SUFFIXES
from glyphvec.inputs.fonts import FontSource
from glyphvec.inputs.images import load_image
from glyphvec.inputs.canvas import sample_letters


#: What ``--format`` may name, and its default.
FORMATS = ("svg", "ufo", "json", "ttf", "otf")
DEFAULT_FORMATS = ("svg", "ufo", "json")


def vectorize_font(pred, path: Path, out: Path, letters: str, force: bool,
                   font_number: int = 0, location=None, log=print,
                   refine_steps: int | None = None, max_error: float | None = None,
                   formats=DEFAULT_FORMATS) -> dict:
    """Vectorise one font; returns {"glyphs": n, "failed": [messages]}."""
    src = FontSource(path, font_number, location)
    stem = safe_stem(path.stem if not font_number else f"{path.stem}-{font_number}")
    ufo_path, folder = out / f"{stem}.ufo", out / stem
    fonts_out = {f: out / f"{stem}.{f}" for f in ("ttf", "otf") if f in formats}
    for p in [ufo_path, folder, *fonts_out.values()]:
        if not force and p.exists():
            raise GlyphvecError(f"output {p} exists (use --force to overwrite)", path)
    samples, errors = sample_letters(src, [ch for ch in letters if pred.has(ch)])
    failed = [str(e) for e in errors]
    if not samples:
        raise GlyphvecError("no glyph of the requested letters could be vectorised", path)
    curves = pred.curves([s.raster for s in samples], [s.char for s in samples],
                         [s.transform for s in samples], not polishes(refine_steps))
    curves = refined(curves, [s.outline for s in samples], refine_steps, max_error)
    info = src.info
    written = [_written(cs) for cs in curves]
    glyphs = [(s.char, o, s.advance) for s, (o, _) in zip(samples, written)]
    failed += _structure_warnings(path, [(s.char, bad) for s, (_, bad) in
                                         zip(samples, written)])
    if "ufo" in formats:
        write_ufo(build_ufo(glyphs, info), ufo_path, overwrite=force)
    if fonts_out:
        from glyphvec.output.fontfile import write_font
        for fmt, p in fonts_out.items():
            write_font(p, glyphs, info, fmt)
    if "svg" in formats:
        for (ch, outline, adv) in glyphs:
            write_svg(folder / "svg" / f"{char_file(ch)}.svg", glyph_svg(outline, info, adv))
    doc = {"format": "glyphvec-curves/1", "font": str(path), "family": info.family,
           "style": info.style, "units_per_em": info.units_per_em, **pred.identity(),
           "glyphs": [dict(cs.to_json(), advance=s.advance) for s, cs in zip(samples, curves)]}
    if "json" in formats:
        write_json(folder / "curves.json", doc)
    from glyphvec.output.preview import tile_sheet
    tile_sheet(curves, folder / "preview.png", tile=160, cols=min(8, len(curves)),
               labels=[s.char for s in samples], rasters=[s.raster for s in samples])
    return {"glyphs": len(samples), "failed": failed}


def letter_for_image(path: Path, letter: str | None) -> str | None:
    """``--letter``, else a one-character file name (``A.png``), else None (recognise)."""
    if letter:
        return letter
    if len(path.stem) == 1:
        return path.stem
    return None


def vectorize_image(pred, path: Path, out: Path, letter: str | None, force: bool,
                    invert=None, refine_steps: int | None = None,
                    max_error: float | None = None, formats=DEFAULT_FORMATS) -> dict:
    ch = letter_for_image(path, letter)
    if ch is not None and not pred.has(ch):
        raise GlyphvecError(f"the model has no template for {ch!r}", path)
    svg_path, json_path = out / f"{safe_stem(path.stem)}.svg", out / f"{safe_stem(path.stem)}.json"
    if not force and (svg_path.exists() or json_path.exists()):
        raise GlyphvecError(f"output {svg_path} exists (use --force to overwrite)", path)
    s = load_image(path, invert=invert)
    confidence = None
    if ch is None:  # neither --letter nor a one-letter file name: the classifier decides
        ch, confidence = recognised_letter(pred, s.ink, path)
    from glyphvec.geometry.fitting import straighten_folds
    # the image's edge is what the curves are fitted to; --no-refine fits only a glyph
    # whose curves fold, as for a font, and needs the edge (seconds for a blurred
    # picture) only then
    target = _image_edge(s) if polishes(refine_steps) or max_error else None
    polish = polishes(refine_steps) and bool(target.contours)
    cs = pred.curves([s.ink], [ch], [s.transform], not polish)[0]
    if target is None and (straighten_folds(cs) is not cs or problems(cs.outline())):
        target = _image_edge(s)
    if target is not None and target.contours:
        cs = refined([cs], [target], refine_steps, max_error)[0]
    outline = cs.outline("source")  # image pixels, y down
    notes = _structure_warnings(path, [(cs.character, problems(outline))])
    if "svg" in formats:
        write_svg(svg_path, glyph_svg(outline, image_size=s.size))
    if "json" in formats:
        write_json(json_path, image_document(path, s.size, s.inverted, confidence,
                                             pred.identity(), cs, s.dropped))
    r = {"glyphs": 1, "failed": notes}
    if confidence is not None:
        r["note"] = f"{path}: recognised {ch!r} (confidence {confidence:.2f}); --letter overrides"
    return r


def _image_edge(s):
    """The contour of a loaded image's edge (``trace.blur_target``: a blurred image
    deconvolved first), in its canvas frame."""
    from glyphvec.geometry.trace import blur_target, iso_outline
    edge, level = blur_target(s.full)
    return iso_outline(edge, s.transform, level)


def written_outline(cs):
    """A font glyph's outline as vectorize writes it (:func:`_written`)."""
    return _written(cs)[0]


def _written(cs):
    """A font glyph's outline as vectorize writes it: in font units on the font's own grid
    (integers), as a font editor and a compiler want, unless rounding would make a clean
    outline unclean (two curves closer than a unit), where it keeps its fractions; and
    what is wrong with it as an outline (:mod:`glyphvec.geometry.structure`: [] when it
    is clean)."""
    exact = cs.outline("source")
    grid = exact.rounded()
    bad = problems(grid)
    if not bad:
        return grid, bad
    bad_exact = problems(exact)
    return (exact, bad_exact) if not bad_exact else (grid, bad)


def _structure_warnings(path, glyphs) -> list[str]:
    """One message per glyph (character, its problems) whose outline, as written, is not
    clean (a fold, a contour crossing itself or another); [] when all are."""
    return [str(GlyphvecError(f"outline is not clean ({'; '.join(bad)})", path, ch))
            for ch, bad in glyphs if bad]


def classify_inputs(paths) -> list[tuple[str, Path]]:
    """('font' | 'image', path) for every input; folders contribute their fonts and images."""
    out = []
    for p in paths:
        p = Path(p)
        if p.is_dir():
            for q in sorted(p.rglob("*")):
                if q.suffix.lower() in FONT_SUFFIXES:
                    out.append(("font", q))
                elif q.suffix.lower() in IMAGE_SUFFIXES:
                    out.append(("image", q))
        elif p.suffix.lower() in IMAGE_SUFFIXES:
            out.append(("image", p))
        else:
            out.append(("font", p))
    return out


@dataclass(frozen=True)
class VectorizeOptions:
    """What ``glyphvec vectorize`` was asked for, the same for every input of a batch."""
    out: Path
    letters: str | None = None  # characters of a font (None: all the model has)
    letter: str | None = None  # the letter of an image input (None: recognised)
    model: Path | None = None  # None: the shipped model
    device: str = "auto"
    font_number: int = 0
    location: dict | None = None  # a variable font's instance
    invert: bool | None = None  # image polarity (None: detected)
    force: bool = False
    refine_steps: int | None = None  # None: the default; 0: the network's curves
    max_error: float | None = None  # px at 128²: split curves until each is within it
    formats: tuple = DEFAULT_FORMATS
    shifts: int = 1  # the network run on the picture moved by whole pixels (predict.SHIFTS)


def _one(pred, o: VectorizeOptions, item):
    kind, path = item
    try:
        if kind == "font":
            r = vectorize_font(pred, path, Path(o.out), o.letters or pred.alphabet, o.force,
                               o.font_number, o.location or None,
                               refine_steps=o.refine_steps, max_error=o.max_error,
                               formats=o.formats)
        else:
            r = vectorize_image(pred, path, Path(o.out), o.letter, o.force, o.invert,
                                refine_steps=o.refine_steps, max_error=o.max_error,
                                formats=o.formats)
        return path, r, None
    except GlyphvecError as e:
        return path, None, str(e)


def run_batch(items, opts: VectorizeOptions, jobs: int = 1):
    """Yield (path, result, error) for every input; a failure does not stop the others.

    The model is loaded once per process (before any input is read, so a missing model
    is one error, not one per input)."""
    from glyphvec.apps.predict import Predictor
    from glyphvec.apps.workers import map_inputs
    pred = Predictor(opts.model, opts.device, shifts=opts.shifts)
    yield from map_inputs(_one, items, pred, opts.model, opts.device, opts, jobs)
