"""Interpolation (``glyphvec interpolate``): a straight path in curve space between two
glyphs of one topology, drawn as frames, with the nearest real glyph of an index per step."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from glyphvec.errors import GlyphvecError


def interpolate_points(a: np.ndarray, b: np.ndarray, steps: int) -> list[np.ndarray]:
    """``steps`` evenly spaced points of the straight path from ``a`` to ``b`` (both ends)."""
    ts = np.linspace(0.0, 1.0, max(steps, 2))
    return [(1 - t) * a + t * b for t in ts]


def frame_curves(pred, qa, qb, steps: int) -> tuple[list[np.ndarray], list]:
    """The straight path from ``qa``'s curves to ``qb``'s: the network's points at each
    step (what the index is searched along) and the curves drawn there.  Two fonts' frames
    run between their refined, compatible curves (clean ends, each curve on the part of
    the letter it stands for in both: :func:`glyphvec.apps.refine.refine_compatible`);
    otherwise between the network's; curves that double back are straightened, and a frame
    that still folds is fitted to the region it fills (:func:`_unfolded`)."""
    from glyphvec.apps.query import curves_of
    from glyphvec.geometry.curves import CurveSet
    from glyphvec.geometry.fitting import straighten_folds
    ca, cb = curves_of(pred, qa), curves_of(pred, qb)
    frames = interpolate_points(ca.points, cb.points, steps)
    drawn, td = frames, pred.topologies[qa.char]
    if qa.outline is not None and qb.outline is not None and qa.char == qb.char:
        from glyphvec.apps.refine import refine_compatible
        from glyphvec.geometry.fitting import IncompatibleError
        try:
            (ra,), (rb,) = refine_compatible([[ca], [cb]], [[qa.outline], [qb.outline]])
            drawn, td = interpolate_points(ra.points, rb.points, steps), ra.topology
        except IncompatibleError:
            pass  # a letter drawn in pieces in one font: the network's curves
    return frames, [_unfolded(straighten_folds(CurveSet(p, td))) for p in drawn]


#: pieces of a frame's filled region smaller than this (px² at 128²) are slivers of a fold
SLIVER_PX2 = 8.0


def _unfolded(cs):
    """A frame whose curves fold or cross (two fonts' blend can fold a curve where their
    pieces lie far apart): fitted by correspondence, without the polish, to the region it
    fills (overlaps removed, slivers dropped); kept as it is where that is not clean
    either."""
    from glyphvec.apps.refine import fit_unclean
    from glyphvec.constants import RES
    from glyphvec.geometry.outline import Outline
    from glyphvec.geometry.structure import problems
    from glyphvec.inputs.fonts import remove_overlaps_to_quads
    o = cs.outline()
    if not problems(o):
        return cs
    filled = remove_overlaps_to_quads(o.draw, 1.0)
    areas = filled.signed_areas()
    filled = Outline([c for c, a in zip(filled.contours, areas) if abs(a) * RES ** 2 >= SLIVER_PX2])
    cand = fit_unclean([cs], [filled])[0]
    return cand if not problems(cand.outline()) else cs


def write_interpolation(pred, lib, qa, qb, steps: int, out: Path, force: bool = False,
                        echo=print) -> tuple[int, Path]:
    """``steps`` frames of the straight path from query ``qa``'s curves to ``qb``'s (one
    topology): ``OUT/frame_NN.svg`` and ``OUT/strip.png``, with the nearest glyph of the index
    ``lib`` per step (``echo``-ed, and drawn under the strip).  Returns (frames, strip)."""
    from glyphvec.inputs.canvas import sample_glyph
    from glyphvec.output.export import glyph_svg, write_svg
    from glyphvec.output.preview import filled_strip
    frames, drawn = frame_curves(pred, qa, qb, steps)
    names = [out / f"frame_{i:02d}.svg" for i in range(len(frames))] + [out / "strip.png"]
    if not force and any(p.exists() for p in names):
        raise GlyphvecError("holds frames already (use --force to overwrite)", out)
    from glyphvec.geometry.structure import problems
    outlines, rasters, labels = [], [], []
    for i, p in enumerate(frames):
        o = drawn[i].outline()
        bad = problems(o)
        if bad:
            echo(f"glyphvec: warning: {names[i]}: outline is not clean ({'; '.join(bad)})")
        write_svg(names[i], glyph_svg(o.transformed(_canvas_px()), image_size=(512, 512)))
        outlines.append(o)
        ch = qa.char if i < len(frames) / 2 else qb.char
        hit = lib.search(ch, p, 1)
        if hit:
            info = lib.describe(hit[0][0])
            echo(f"step {i}: nearest {info['family']} {info['style']} {ch} "
                 f"({hit[0][1]:.4f})  {info['file']}")
            try:
                from glyphvec.inputs.fonts import FontSource
                rasters.append(sample_glyph(FontSource(info["file"], info["face_index"])
                                            .glyph(ch)).raster)
            except Exception:
                rasters.append(None)
            labels.append(f"{info['family']}"[:24])
        else:
            rasters.append(None)
            labels.append("")
    filled_strip(outlines, names[-1], labels=labels, rasters=rasters)
    return len(frames), names[-1]


def _canvas_px():
    from glyphvec.geometry.frame import Transform
    return Transform(512.0, 512.0, 0.0, 0.0)
