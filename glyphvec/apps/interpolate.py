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


def write_interpolation(pred, lib, qa, qb, steps: int, out: Path, force: bool = False,
                        echo=print) -> tuple[int, Path]:
    """``steps`` frames of the straight path from query ``qa``'s curves to ``qb``'s (one
    topology): ``OUT/frame_NN.svg`` and ``OUT/strip.png``, with the nearest glyph of the index
    ``lib`` per step (``echo``-ed, and drawn under the strip).  Returns (frames, strip)."""
    from glyphvec.apps.query import curves_of
    from glyphvec.geometry.curves import CurveSet
    from glyphvec.geometry.fitting import straighten_folds
    from glyphvec.inputs.canvas import sample_glyph
    from glyphvec.output.export import glyph_svg, write_svg
    from glyphvec.output.preview import filled_strip
    ta = pred.topologies[qa.char]
    pa, pb = curves_of(pred, qa).points, curves_of(pred, qb).points
    frames = interpolate_points(pa, pb, steps)
    names = [out / f"frame_{i:02d}.svg" for i in range(len(frames))] + [out / "strip.png"]
    if not force and any(p.exists() for p in names):
        raise GlyphvecError("holds frames already (use --force to overwrite)", out)
    outlines, rasters, labels = [], [], []
    for i, p in enumerate(frames):
        cs = straighten_folds(CurveSet(p, ta))  # a blend of two clean sets, unfolded
        o = cs.outline()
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
    filled_strip(outlines, names[-1], labels=labels, rasters=rasters)
    return len(frames), names[-1]


def _canvas_px():
    from glyphvec.geometry.frame import Transform
    return Transform(512.0, 512.0, 0.0, 0.0)
