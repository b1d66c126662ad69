"""Repair (``glyphvec repair``): curves for a noisy, broken or partly missing glyph image from
the learned prior, refined robustly against the ink that is there (docs/repair.md)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from glyphvec.constants import RES
from glyphvec.apps.query import load_query
from glyphvec.errors import GlyphvecError
from glyphvec.geometry.curves import CurveSet
from glyphvec.geometry.fitting import straighten_folds
from glyphvec.geometry.structure import problems
from glyphvec.geometry.trace import blur_target, despeckle, fill_gaps, iso_outline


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


#: the passes (0 the first) whose prior takes the model's local correction, for a model
#: with one (``ModelConfig.local``); the others take the network beneath it.  None: each
#: pass refines, and with the correction in every pass `repair` was worse (erase +
#: salt-pepper 0.327 → 0.417 px), with it in the first pass alone no better (every
#: condition within 0.006 px); without refinement (``steps=0``) the prior is the
#: correction's (docs/repair.md)
REPAIR_LOCAL_PASSES: frozenset[int] = frozenset()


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
    if fulls is None:
        fulls = [None] * len(rasters)
    # a raster given without its source image: its specks and dust told from the glyph as
    # an image's are when it is read (`glyph_ink`), else refinement may fit each as a loop;
    # the raster is already the glyph's frame, so a piece of it an erasure cut far off stays
    rasters = [r if f is not None else _glyph_only(r) for r, f in zip(rasters, fulls)]
    # the prior sees a despeckled copy (salt-and-pepper noise misleads the network,
    # docs/repair.md); refinement fits the image itself
    seen = [despeckle(r) for r in rasters]
    curves = pred.curves(seen, chars, transforms, steps <= 0 or 0 in REPAIR_LOCAL_PASSES)
    if steps <= 0:
        return [straighten_folds(cs) for cs in curves]
    edges = []  # per glyph: the edge image, its level, its frame, its pixels per 128² pixel
    for k, (raster, transform) in enumerate(zip(rasters, transforms)):
        full = fulls[k]
        if full is None:
            ink = np.asarray(raster, np.float32) / (
                255.0 if np.asarray(raster).dtype == np.uint8 else 1.0)
            transform = Transform(1.0 / ink.shape[1], 1.0 / ink.shape[0], 0, 0)
        else:
            ink = np.asarray(full, np.float32)
        edge, level = blur_target(ink)
        edges.append((edge, level, transform, 1.0 / (RES * abs(transform.sx))))

    plain = {}  # per glyph: the contour of its edge image as it is

    def target(k: int, cs: CurveSet):
        edge, level, transform, px = edges[k]
        filled = fill_gaps(edge, level, coverage_on(cs.outline(), transform, *edge.shape), px)
        if filled is edge and k in plain:  # no gap: the contour as before
            return plain[k]
        o = iso_outline(filled, transform, level, min_area=REPAIR_SPECK_PX2 / RES ** 2)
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
                                               [transforms[k] for k in todo],
                                               n in REPAIR_LOCAL_PASSES)):
                curves[k] = cs
        targets = {k: target(k, curves[k]) for k in todo}
        ok = [k for k in todo if targets[k].contours]  # specks only: the network's
        cfg = last if n == passes - 1 else mid
        for k, cs in zip(ok, refine([curves[k] for k in ok], [targets[k] for k in ok], cfg)):
            curves[k] = cs
    curves = [straighten_folds(cs) for cs in curves]  # no curve doubling back
    # a glyph whose curves still fold or cross: fitted by correspondence to its target (the
    # image's contour with the gaps filled from the prior), as `vectorize --no-refine` does
    from glyphvec.apps.refine import fit_unclean
    from glyphvec.geometry.structure import problems
    unclean = [k for k in todo if problems(curves[k].outline())]
    for k, cs in zip(unclean, fit_unclean([curves[k] for k in unclean],
                                          [target(k, curves[k]) for k in unclean])):
        curves[k] = cs
    return curves


def _glyph_only(raster) -> np.ndarray:
    """A raster (uint8, or ink in [0, 1]) with its specks cleared (ink components under
    ``SPECK_SHARE`` of the glyph's, at any distance from it:
    :func:`~glyphvec.inputs.images.glyph_ink`), in the type it came in."""
    from glyphvec.inputs.images import glyph_ink
    a = np.asarray(raster)
    u8 = a.dtype == np.uint8
    ink, _ = glyph_ink(a.astype(np.float32) / 255 if u8 else a.astype(np.float32),
                       near=float("inf"))
    if u8:
        return np.clip(np.rint(ink * 255), 0, 255).astype(np.uint8)
    return ink.astype(a.dtype, copy=False)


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
    from glyphvec.output.export import glyph_svg, image_document, write_json, write_svg
    path = Path(path)
    stem = stem or path.stem
    names = [out / f"{stem}.svg", out / f"{stem}.json", out / f"{stem}.compare.png"]
    if not force and any(p.exists() for p in names):
        raise GlyphvecError(f"output {names[0]} exists (use --force to overwrite)", path)
    q = load_query(pred, str(path), letter, log=log)
    img = q.image
    cs = repair_curves(pred, q.raster, q.transform, q.char, img.full, steps, passes=passes)
    bad = problems(cs.outline("source"))
    if bad and log:
        log(f"glyphvec: warning: {GlyphvecError('outline is not clean (' + '; '.join(bad) + ')', path, q.char)}")
    outline = cs.outline("source")
    write_svg(names[0], glyph_svg(outline, image_size=img.size))
    write_json(names[1], image_document(path, img.size, img.inverted, q.recognised,
                                        pred.identity(), cs, img.dropped))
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
