"""The applications of the paper on top of the curve representation: queries, neighbours,
interpolation, style/structure mixing and repair (``glyphvec neighbors``, ``interpolate``,
``mix``, ``repair``)."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from glyphvec.geometry.curves import CurveSet
from glyphvec.errors import GlyphvecError
from glyphvec.inputs.fonts import FONT_SUFFIXES, FontSource
from glyphvec.inputs.images import load_image
from glyphvec.geometry.outline import Outline
from glyphvec.inputs.canvas import sample_glyph
from glyphvec.geometry.trace import blur_target, despeckle, fill_gaps, iso_outline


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
        ch, conf = pred.recognise([img.ink])[0]
        if log:
            log(f"{path}: recognised {ch!r} (confidence {conf:.2f}); --letter overrides")
    if not pred.has(ch):
        raise GlyphvecError(f"the model has no template for {ch!r}", path)
    return Query(ch, img.raster, img.transform, path.name, None, 0.0, None, conf, img)


def curves_of(pred, q: Query) -> CurveSet:
    return pred.curves([q.raster], [q.char], [q.transform])[0]


def interpolate_points(a: np.ndarray, b: np.ndarray, steps: int) -> list[np.ndarray]:
    """``steps`` evenly spaced points of the straight path from ``a`` to ``b`` (both ends)."""
    ts = np.linspace(0.0, 1.0, max(steps, 2))
    return [(1 - t) * a + t * b for t in ts]


def _samples(points: np.ndarray, topology, k: int = 16) -> np.ndarray:
    from glyphvec.geometry.outline import eval_quad
    cs = CurveSet(points, topology)
    t = np.tile(np.linspace(0, 1, k, endpoint=False), (len(cs.segments), 1))
    return eval_quad(cs.segments, t).reshape(-1, 2)


def warp_outline(outline: Outline, src_pts: np.ndarray, dst_pts: np.ndarray, topology,
                 eps: float = 1e-6) -> Outline:
    """Move every point of ``outline`` (canvas) by the inverse-squared-distance-weighted
    displacement of corresponding samples on the curves ``src_pts`` → ``dst_pts``
    (DESIGN.md §4: the paper's style/structure mixing)."""
    a = _samples(src_pts, topology)
    b = _samples(dst_pts, topology)
    disp = b - a

    def move(p):
        w = 1.0 / (((p[:, None, :] - a[None]) ** 2).sum(-1) + eps)
        return p + (w @ disp) / w.sum(1, keepdims=True)
    contours = []
    for c in outline.contours:
        flat = move(c.reshape(-1, 2)).reshape(c.shape)
        contours.append(flat)
    return Outline(contours)


def mix_glyphs(pred, style: Path, structure: Path, ch: str, out: Path, force: bool = False,
               grid=()) -> list[Path]:
    """Style × structure: STYLE's real outline of ``ch`` warped from STYLE's curves onto
    STRUCTURE's.  Writes ``OUT/mix-<ch>.svg``, ``OUT/mix-<ch>.ufo`` (one glyph, STYLE's
    units and metrics) and, with ``grid`` fonts, ``OUT/mix-<ch>-grid.png``."""
    from glyphvec.output.export import build_ufo, glyph_svg, write_svg, write_ufo
    from glyphvec.apps.vectorize import char_file
    stem = f"mix-{char_file(ch)}"
    paths = [out / f"{stem}.svg", out / f"{stem}.ufo"]
    if grid:
        paths.append(out / f"{stem}-grid.png")
    if not force and any(p.exists() for p in paths):
        raise GlyphvecError(f"output {paths[0]} exists (use --force to overwrite)", out)
    qs = load_query(pred, str(style), ch)
    if qs.outline is None:
        raise GlyphvecError("--style must be a font: its real outline is what is warped",
                            style)
    qt = load_query(pred, str(structure), ch)
    warped = mix_outline(pred, qs, qt)
    src_units = warped.transformed(qs.transform.inverse())
    info = qs.font.info
    write_svg(paths[0], glyph_svg(src_units, info, qs.advance))
    write_ufo(build_ufo([(ch, src_units, qs.advance)], info, " mix"), paths[1], overwrite=force)
    if grid:
        fonts = [load_query(pred, str(f), ch) for f in grid]
        for f, q in zip(grid, fonts):
            if q.outline is None:
                raise GlyphvecError("--grid takes fonts", f)
        n = len(fonts)
        from PIL import Image
        tile = 128
        sheet = Image.new("L", ((n + 1) * tile, (n + 1) * tile), 255)
        from glyphvec.geometry.raster import rasterize
        for i, a in enumerate(fonts):  # row: style, column: structure
            sheet.paste(Image.fromarray(255 - a.raster).resize((tile, tile)), (0, (i + 1) * tile))
            sheet.paste(Image.fromarray(255 - a.raster).resize((tile, tile)), ((i + 1) * tile, 0))
            for j, b in enumerate(fonts):
                o = a.outline if i == j else mix_outline(pred, a, b)
                sheet.paste(Image.fromarray(255 - rasterize(o, tile)),
                            ((j + 1) * tile, (i + 1) * tile))
        from glyphvec.files import atomic_path
        with atomic_path(paths[2], ".png") as tmp:
            sheet.save(tmp, format="PNG")
    return paths


def mix_outline(pred, style_q: Query, structure_q: Query, refine_steps: int | None = None):
    """STYLE's outline (canvas) warped by the displacement STYLE curves → STRUCTURE curves.

    Both curve sets are refined against their own outlines first, so that each curve sits
    on the part of the letter it stands for in both fonts."""
    from glyphvec.apps.vectorize import refined
    a, b = pred.curves([style_q.raster, structure_q.raster], [style_q.char] * 2,
                       [style_q.transform, structure_q.transform])
    targets = [style_q.outline, structure_q.outline]
    if all(t is not None for t in targets):
        a, b = refined([a, b], targets, refine_steps, pred=pred)
    return warp_outline(style_q.outline, a.points, b.points, a.topology)


#: Repair's refinement: robust (distances capped at 2 px), so the curves settle on the ink
#: that is there and keep the network's prior where it is missing or noisy.
REPAIR_STEPS = 100
REPAIR_ROBUST_PX = 2.0
REPAIR_SPECK_PX2 = 6.0  # contours smaller than this (px² at 128²) are noise, not glyph
#: passes of network + refinement; each pass after the first shows the network the image
#: with the last pass's curves filled in, so that where ink is missing its prior comes
#: from a whole letter, and each refines against the image with that pass's prediction
#: put in where ink is missing (:func:`~glyphvec.trace.fill_gaps`; docs/repair.md)
REPAIR_PASSES = 5
#: the passes before the last refine this share of the steps: they only make the next
#: pass's picture and fill, and the bench measured no loss from it (docs/repair.md)
REPAIR_MID_SHARE = 0.25


def repair_curves(pred, raster, transform, ch, full=None, steps: int = REPAIR_STEPS,
                  robust_px: float = REPAIR_ROBUST_PX, passes: int = REPAIR_PASSES) -> CurveSet:
    """The network's curves for a damaged raster, refined robustly against its edge
    (:func:`blur_target`; ``full``: the source image ink, else the raster itself)."""
    return repair_batch(pred, [raster], [transform], [ch], [full], steps, robust_px,
                        passes)[0]


def repair_batch(pred, rasters, transforms, chars, fulls=None, steps: int = REPAIR_STEPS,
                 robust_px: float = REPAIR_ROBUST_PX,
                 passes: int = REPAIR_PASSES) -> list[CurveSet]:
    """``repair_curves`` for many glyphs in one batch (each pass: one network call, one
    refinement of all)."""
    from glyphvec.geometry.frame import Transform
    from glyphvec.geometry.raster import coverage_on
    from glyphvec.apps.refine import RefineConfig, refine
    # the prior sees a despeckled copy (salt-and-pepper noise misleads the network: 4.1 px
    # from the outline against 1.1 clean, docs/repair.md); refinement fits the image itself
    seen = [despeckle(r) for r in rasters]
    curves = pred.curves(seen, chars, transforms)
    if steps <= 0:
        return curves
    edges = []  # per glyph: the edge image, its level, its frame, its pixels per 128² pixel
    for k, (raster, transform) in enumerate(zip(rasters, transforms)):
        full = fulls[k] if fulls is not None else None
        if full is None:
            ink = np.asarray(raster, np.float32) / (
                255.0 if np.asarray(raster).dtype == np.uint8 else 1.0)
            transform = Transform(1.0 / ink.shape[1], 1.0 / ink.shape[0], 0, 0)
        else:
            ink = np.asarray(full, np.float32)
        edge, level = blur_target(ink)
        edges.append((edge, level, transform, 1.0 / (128 * abs(transform.sx))))

    plain = {}  # per glyph: the contour of its edge image as it is

    def target(k: int, cs: CurveSet):
        edge, level, transform, px = edges[k]
        filled = fill_gaps(edge, level, coverage_on(cs.outline(), transform, *edge.shape), px)
        if filled is edge and k in plain:  # no gap: the contour as before
            return plain[k]
        o = iso_outline(filled, transform, level, min_area=REPAIR_SPECK_PX2 / 128 ** 2)
        if filled is edge:
            plain[k] = o
        return o

    passes = max(passes, 1)
    last = RefineConfig(steps=steps, robust_px=robust_px)
    mid = RefineConfig(steps=max(1, round(steps * REPAIR_MID_SHARE)), robust_px=robust_px)
    todo = [k for k, e in enumerate(edges) if (e[0] >= e[1]).any()]  # else: the network's
    for n in range(passes if todo else 0):
        if n:  # the image with the last pass's curves filled in: a prior from a whole letter
            filled = [_filled(seen[k], curves[k]) for k in todo]
            for k, cs in zip(todo, pred.curves(filled, [chars[k] for k in todo],
                                               [transforms[k] for k in todo])):
                curves[k] = cs
        targets = {k: target(k, curves[k]) for k in todo}
        ok = [k for k in todo if targets[k].contours]  # specks only: the network's
        cfg = last if n == passes - 1 else mid
        for k, cs in zip(ok, refine([curves[k] for k in ok], [targets[k] for k in ok], cfg)):
            curves[k] = cs
    return curves


def _filled(seen: np.ndarray, cs: CurveSet) -> np.ndarray:
    """The network's (despeckled) view of a raster with the area of ``cs`` inked in."""
    from glyphvec.geometry.raster import rasterize
    r = np.asarray(seen)
    ink = rasterize(cs.outline(), r.shape[0])
    return np.maximum(r, ink if r.dtype == np.uint8 else ink.astype(r.dtype) / 255)


def repair_image(pred, path: Path, out: Path, letter: str | None, force: bool = False,
                 log=None, steps: int = REPAIR_STEPS, passes: int = REPAIR_PASSES,
                 stem: str | None = None) -> dict:
    """A damaged glyph image → curves from the learned prior, refined robustly so that
    noise and gaps are not traced (``steps=0``: the network alone).

    Writes ``OUT/<stem>.svg`` and ``OUT/<stem>.json`` in the image's pixel coordinates and
    ``OUT/<stem>.compare.png`` (the input beside the repaired glyph); ``stem`` defaults to
    the image's own."""
    from glyphvec.output.export import glyph_svg, write_json, write_svg
    path = Path(path)
    stem = stem or path.stem
    names = [out / f"{stem}.svg", out / f"{stem}.json", out / f"{stem}.compare.png"]
    if not force and any(p.exists() for p in names):
        raise GlyphvecError(f"output {names[0]} exists (use --force to overwrite)", path)
    q = load_query(pred, str(path), letter, log=log)
    img = q.image
    cs = repair_curves(pred, q.raster, q.transform, q.char, img.full, steps, passes=passes)
    outline = cs.outline("source")
    write_svg(names[0], glyph_svg(outline, image_size=img.size))
    d = cs.to_json()
    d["pixels"] = d.pop("source")
    write_json(names[1], {"format": "glyphvec-curves/1", "image": str(path),
                          "size": list(img.size), "inverted": img.inverted,
                          "recognised": q.recognised, **pred.identity(), "glyphs": [d]})
    _compare(img.raster, cs, names[2])
    return {"letter": q.char, "recognised": q.recognised}


def _compare(raster, cs: CurveSet, out: Path, tile: int = 256) -> None:
    from PIL import Image, ImageDraw
    from glyphvec.files import atomic_path
    from glyphvec.output.preview import paste_input_and_curves
    im = Image.new("RGB", (2 * tile, tile + 18), "white")
    d = ImageDraw.Draw(im)
    paste_input_and_curves(im, d, raster, cs, 0, 0, tile)
    d.text((4, tile + 3), "input", fill=(0, 0, 0))
    d.text((tile + 4, tile + 3), f"repaired {cs.character}", fill=(0, 0, 0))
    with atomic_path(out, ".png") as tmp:
        im.save(tmp, format="PNG")
