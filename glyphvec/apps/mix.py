"""Style × structure mixing (``glyphvec mix``): one font's real outline warped from its own
curves onto another font's curves of the same letter (the paper's mixing: each outline point
moves by the inverse-squared-distance-weighted displacement of corresponding curve samples).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from glyphvec.apps.query import Query, load_query
from glyphvec.apps.refine import polishes, refined
from glyphvec.errors import GlyphvecError
from glyphvec.geometry.curves import CurveSet
from glyphvec.geometry.outline import Outline


def _samples(points: np.ndarray, topology, k: int = 16) -> np.ndarray:
    from glyphvec.geometry.outline import eval_quad
    cs = CurveSet(points, topology)
    t = np.tile(np.linspace(0, 1, k, endpoint=False), (len(cs.segments), 1))
    return eval_quad(cs.segments, t).reshape(-1, 2)


def warp_outline(outline: Outline, src_pts: np.ndarray, dst_pts: np.ndarray, topology,
                 eps: float = 1e-6) -> Outline:
    """Move every point of ``outline`` (canvas) by the inverse-squared-distance-weighted
    displacement of corresponding samples on the curves ``src_pts`` → ``dst_pts``
    (the paper's style/structure mixing)."""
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
               grid=(), log=None) -> list[Path]:
    """Style × structure: STYLE's real outline of ``ch`` warped from STYLE's curves onto
    STRUCTURE's.  Writes ``OUT/mix-<ch>.svg``, ``OUT/mix-<ch>.ufo`` (one glyph, STYLE's
    units and metrics) and, with ``grid`` fonts, ``OUT/mix-<ch>-grid.png``."""
    from glyphvec.output.export import build_ufo, char_file, glyph_svg, write_svg, write_ufo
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
    warped, share = mix_outline(pred, qs, qt, with_share=True)
    if share < 1.0 and log:
        log(f"glyphvec: warning: {style}: {ch}: the whole warp onto {structure.name} folds the "
            f"outline; {100 * share:.0f} % of it is applied")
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


#: the shares of the warp tried, largest first, where the whole warp would fold STYLE's
#: outline or make its contours cross (0: STYLE's outline as it is)
MIX_SHARES = (1.0, 0.8, 0.6, 0.4, 0.2, 0.0)


def mix_outline(pred, style_q: Query, structure_q: Query, refine_steps: int | None = None,
                with_share: bool = False):
    """STYLE's outline (canvas) warped by the displacement STYLE curves → STRUCTURE curves.

    Both curve sets are refined against their own outlines first, so that each curve sits
    on the part of the letter it stands for in both fonts; where refinement gives them
    different topologies (a letter drawn in more pieces in one font), the network's curves
    (the template's, one to one) are used.  The outline must stay clean
    (:mod:`glyphvec.geometry.structure`): where the whole displacement would fold it, the
    largest share of it in ``MIX_SHARES`` that does not is applied.  ``with_share``: also
    return that share."""
    from glyphvec.geometry.structure import problems
    targets = [style_q.outline, structure_q.outline]
    outlined = all(t is not None for t in targets)
    a, b = pred.curves([style_q.raster, structure_q.raster], [style_q.char] * 2,
                       [style_q.transform, structure_q.transform],
                       not (outlined and polishes(refine_steps)))
    if outlined:
        ra, rb = refined([a, b], targets, refine_steps)
        if ra.topology == rb.topology:
            a, b = ra, rb
    for share in MIX_SHARES:
        out = warp_outline(style_q.outline, a.points, a.points + share * (b.points - a.points),
                           a.topology)
        written = out.transformed(style_q.transform.inverse()).rounded()  # as the UFO has it
        if not problems(out) and not problems(written):
            break
    return (out, share) if with_share else out
