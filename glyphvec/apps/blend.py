"""``glyphvec blend``: a variable font from any fonts.

Every font's glyph of a letter comes out of refinement with the template's curves in the
template's order (:func:`glyphvec.apps.refine.refine_compatible`), so the fonts' outputs are
interpolation-compatible masters, however unrelated the fonts are.  The first font is the
default master; each other font is the far end of an axis of its own:

- axis ``B001``, ``B002``, ... (custom tags), named "to <family style>", from 0 (the first
  font) to 100 (that font), default 0; named instances at 25, 50 and 75 on each axis;
- every master in the first font's units per em (outlines and advances of the others
  scaled), with the first font's vertical metrics; start points and directions as the
  template's (outer contours counter-clockwise in the UFOs, clockwise in the TTF);
- straight curves are written as quadratics with their control point on the chord (never
  as lines: ``export.drawing(compatible=True)``), so that every master has the same points;
- ``--max-error PX`` splits a curve in every master where any master needs it.

Written: ``OUT/<name>.designspace``, ``OUT/<name>-masters/<stem>.ufo`` (one per font) and
``OUT/<name>-VF.ttf`` (fontTools' varLib from TrueType masters built in memory by
``output.fontfile.build_font``; the UFOs by ``output.export.build_ufo``).  Everything
is built before anything is written, and every file is written under a temporary name.
"""
from __future__ import annotations

import io
import re
from dataclasses import replace
from pathlib import Path

import numpy as np

from glyphvec.errors import GlyphError, GlyphvecError
from glyphvec.geometry.outline import Outline

#: where each named instance sits on its axis (0: the first font, 100: the other)
INSTANCE_STOPS = (25, 50, 75)


def axis_tag(i: int) -> str:
    """The tag of the axis towards the ``i``-th other font (1-based): B001, B002, ..."""
    return f"B{i:03d}"


def _oriented(outline: Outline, reverse: list[bool]) -> Outline:
    """The outline with the contours flagged in ``reverse`` reversed (start point kept)."""
    from glyphvec.output.export import reverse_contour
    return Outline([reverse_contour(c) if r else c for c, r in zip(outline.contours, reverse)])


def _directions(outline: Outline) -> list[bool]:
    """Which contours :func:`glyphvec.output.export.orient` would reverse."""
    from glyphvec.output.export import orient
    got = orient(outline, y_up=True)
    return [not np.array_equal(a, b) for a, b in zip(outline.contours, got.contours)]


def _name(paths: list[Path], infos) -> str:
    raw = "-".join(re.sub(r"[^A-Za-z0-9]", "", (i.family or p.stem))[:16] or "Font"
                   for p, i in zip(paths, infos))
    return raw[:60] + "-Blend"


#: a joint is smooth where, in every master, its handles turn by less than this (sine)
SMOOTH_SIN = 0.1


def smooth_joints(css: list) -> list:
    """The masters' curves of one letter with every joint that is smooth in all of them
    (handles within ``SMOOTH_SIN`` of a straight line through the on-curve point, pointing
    on) made exactly smooth, at the same ratio between its handles in every master: an
    on-curve point moved onto its handles' line, so that no instance between the masters
    has a kink there (``fontTools.varLib.interpolatable``'s kink check).  A letter that
    this would make unclean is left as it was."""
    from glyphvec.geometry.curves import CurveSet
    from glyphvec.geometry.structure import problems
    topo = css[0].topology
    pts = np.stack([cs.points for cs in css])  # (M, C, 2, 2)
    starts = np.r_[0, np.cumsum(topo.loop_sizes)[:-1]]
    prev = np.concatenate([np.roll(np.arange(s, s + n), 1)
                           for s, n in zip(starts, topo.loop_sizes)])
    p, cp, cn = pts[:, :, 0], pts[:, prev, 1], pts[:, :, 1]
    d0, d1 = p - cp, cn - p
    l0, l1 = np.linalg.norm(d0, axis=-1), np.linalg.norm(d1, axis=-1)
    ok = (l0 > 1e-9) & (l1 > 1e-9)
    cross = d0[..., 0] * d1[..., 1] - d0[..., 1] * d1[..., 0]
    dot = (d0 * d1).sum(-1)
    sin = np.where(ok, np.abs(cross) / np.maximum(l0 * l1, 1e-18), 1.0)
    smooth = np.all(ok & (sin < SMOOTH_SIN) & (dot > 0), axis=0)  # (C,)
    if not smooth.any():
        return css
    r = (l0 / np.maximum(l0 + l1, 1e-18)).mean(0)  # one ratio for all masters
    new = pts.copy()
    moved = cp + r[None, :, None] * (cn - cp)
    new[:, smooth, 0] = moved[:, smooth]
    out = [CurveSet(new[m], cs.topology, cs.strokes, cs.transform, cs.character, cs.template,
                    cs.origin) for m, cs in enumerate(css)]
    if any(problems(cs.outline()) for cs in out):
        return css
    return out


def instances_clean(outlines: list[Outline], stops=INSTANCE_STOPS) -> bool:
    """Whether one letter's masters (compatible outlines in font units, the first the
    default) give clean instances, exact and on the integer grid, at ``stops`` (percent)
    of each axis from the first master to another: no curve doubling back, no contour
    folding or crossing (:func:`glyphvec.geometry.structure.problems`), every contour wound as in
    the first master."""
    from glyphvec.geometry.structure import problems
    base = outlines[0].rounded()
    wind = np.sign(base.signed_areas())
    for other in outlines[1:]:
        other = other.rounded()
        for stop in stops:
            t = stop / 100.0
            # as fontTools' instancer computes them, default + t · delta, and as a static
            # instance stores them: rounded half up
            exact = [a + t * (b - a) for a, b in zip(base.contours, other.contours)]
            for o in (Outline(exact), Outline([np.floor(c + 0.5) for c in exact])):
                if problems(o) or np.any(np.sign(o.signed_areas()) != wind):
                    return False
    return True


def blend_masters(pred, paths: list[Path], letters: str | None, max_error: float | None = None,
                  refine_steps: int | None = None):
    """The masters: per font, its info and [(char, outline in the first font's units,
    advance)], every letter compatible across fonts; ``letters`` None: those every font
    has.  Errors name the font and letter."""
    from glyphvec.apps.refine import LAST_RESORT_PX, polishes, refine_compatible
    from glyphvec.geometry.fitting import IncompatibleError
    from glyphvec.inputs.canvas import sample_letters
    from glyphvec.inputs.fonts import FontSource
    if len(paths) < 2:
        raise GlyphvecError("blend needs at least two fonts", paths[0] if paths else "")
    srcs = [FontSource(p) for p in paths]
    if letters is None:  # the letters every font has
        letters = [ch for ch in pred.alphabet if all(src.has(ch) for src in srcs)]
        if not letters:
            raise GlyphvecError("the fonts have no letter of the model's in common", paths[0])
    letters = [ch for ch in letters if pred.has(ch)]
    if not letters:
        raise GlyphvecError("none of the letters has a template in the model", paths[0])
    samples = []
    for p, src in zip(paths, srcs):
        got, errors = sample_letters(src, letters)
        if errors:
            e = errors[0]
            raise GlyphError(f"{e.message}: every font of a blend needs every letter (choose "
                             f"them with --letters)", p, e.glyph)
        samples.append(got)
    curves = [pred.curves([s.raster for s in S], [s.char for s in S],
                          [s.transform for s in S], not polishes(refine_steps)) for S in samples]
    try:
        refined = refine_compatible(curves, [[s.outline for s in S] for S in samples],
                                    refine_steps, max_error)
    except IncompatibleError as e:
        raise GlyphError(f"cannot be made compatible with the other masters: {e} (leave the "
                         f"letter out with --letters)",
                         paths[e.master], letters[e.letter]) from None
    upm = int(srcs[0].info.units_per_em)
    scale = [upm / float(src.info.units_per_em) for src in srcs]

    def written(css_j):  # one letter's masters, smoothed, in the first font's units
        css_j = smooth_joints(css_j)
        return css_j, [Outline([c * k for c in cs.outline("source").contours])
                       for cs, k in zip(css_j, scale)]
    glyph_outlines = []
    for j in range(len(letters)):
        css_j, outs = written([css[j] for css in refined])
        if not instances_clean(outs):
            # the masters' curves are compatible but some instance between them folds (a
            # serif's spur carried by one curve that a sans draws straight): the letter is
            # fitted again with curves split alike in all masters, finer until it is clean
            for px in LAST_RESORT_PX:
                if max_error and px >= max_error:
                    continue
                got = refine_compatible([[curves[m][j]] for m in range(len(srcs))],
                                        [[S[j].outline] for S in samples], refine_steps, px)
                cand = written([g[0] for g in got])
                if instances_clean(cand[1]):
                    css_j, outs = cand
                    break
        for m, cs in enumerate(css_j):
            refined[m][j] = cs
        glyph_outlines.append(outs)
    masters = []
    for m, (src, S) in enumerate(zip(srcs, samples)):
        glyphs = [(s.char, glyph_outlines[j][m], s.advance * scale[m])
                  for j, s in enumerate(S)]
        masters.append((src.info, glyphs))
    # one direction per contour for all masters: the first font's (orient by geometry),
    # so that no master's contour is reversed against the others'
    ref = masters[0][1]
    flips = [_directions(o) for _, o, _ in ref]
    masters = [(info, [(ch, _oriented(o, f), a) for (ch, o, a), f in zip(gl, flips)])
               for info, gl in masters]
    return masters


def blend_fonts(pred, paths: list[Path], out: Path, letters: str | None, max_error: float | None = None,
                force: bool = False, name: str | None = None, refine_steps: int | None = None
                ) -> dict:
    """Write the designspace, master UFOs and variable TTF of ``paths`` (module doc)."""
    from fontTools.designspaceLib import (AxisDescriptor, DesignSpaceDocument,
                                          InstanceDescriptor, SourceDescriptor)
    from fontTools import varLib
    from fontTools.ttLib import TTFont
    from glyphvec.files import atomic_path, atomic_write_bytes
    from glyphvec.output.export import build_ufo, safe_stem, write_ufo
    from glyphvec.output.fontfile import build_font
    masters = blend_masters(pred, paths, letters, max_error, refine_steps)
    infos = [info for info, _ in masters]
    name = safe_stem(name or _name(paths, infos))
    ds_path, vf_path = out / f"{name}.designspace", out / f"{name}-VF.ttf"
    mdir = out / f"{name}-masters"
    stems, used = [], set()
    for i, p in enumerate(paths):
        st = safe_stem(p.stem)
        if st in used:
            st = f"{st}-{i}"
        used.add(st)
        stems.append(st)
    ufo_paths = [mdir / f"{st}.ufo" for st in stems]
    for p in [ds_path, vf_path, *ufo_paths]:
        if not force and p.exists():
            raise GlyphvecError(f"output {p} exists (use --force to overwrite)", paths[0])
    first = infos[0]  # every master in its units, with its vertical metrics
    doc = DesignSpaceDocument()
    for i, info in enumerate(infos[1:], 1):
        ax = AxisDescriptor()
        ax.tag, ax.name = axis_tag(i), f"to {info.name or paths[i].stem}"[:60]
        ax.minimum, ax.default, ax.maximum = 0, 0, 100
        doc.addAxis(ax)
    ufos, ttfs = [], []
    for i, ((info, glyphs), up) in enumerate(zip(masters, ufo_paths)):
        info = replace(info, units_per_em=first.units_per_em, ascender=first.ascender,
                       descender=first.descender, x_height=first.x_height,
                       cap_height=first.cap_height)
        glyphs = [(ch, o.rounded(), a) for ch, o, a in glyphs]  # the integer grid
        ufos.append(build_ufo(glyphs, info, compatible=True))
        ttfs.append(TTFont(io.BytesIO(build_font(glyphs, info, "ttf", compatible=True))))
        src = SourceDescriptor()
        src.path = str(up)
        src.filename = str(up.relative_to(out))
        src.name = f"master.{stems[i]}"
        src.familyName, src.styleName = infos[0].family, info.style
        src.location = {a.name: (100 if k == i else 0) for k, a in enumerate(doc.axes, 1)}
        src.font = ttfs[-1]
        doc.addSource(src)
    fam = infos[0].family or "Untitled"
    for i, info in enumerate(infos[1:], 1):
        for stop in INSTANCE_STOPS:
            inst = InstanceDescriptor()
            inst.familyName = fam
            inst.styleName = f"{info.family or paths[i].stem} {stop}"
            inst.location = {a.name: (stop if k == i else 0) for k, a in enumerate(doc.axes, 1)}
            doc.addInstance(inst)
    try:
        # optimize=False: every point's delta stored, so that every instance is exactly
        # the interpolation instances_clean checked (IUP would infer some points' deltas
        # within half a unit)
        vf, _, _ = varLib.build(doc, exclude=["MVAR"], optimize=False)
    except Exception as e:  # varLib's own errors name the glyph that does not fit
        raise GlyphvecError(f"the masters do not compile into a variable font ({e})",
                            paths[0]) from None
    buf = io.BytesIO()
    vf.save(buf)
    for s in doc.sources:
        s.font = None
    out.mkdir(parents=True, exist_ok=True)
    mdir.mkdir(exist_ok=True)
    for font, up in zip(ufos, ufo_paths):
        write_ufo(font, up, overwrite=force)
    with atomic_path(ds_path, ".designspace") as tmp:
        doc.write(str(tmp))
    atomic_write_bytes(vf_path, buf.getvalue())
    return {"designspace": ds_path, "variable_font": vf_path, "masters": ufo_paths,
            "axes": [(a.tag, a.name) for a in doc.axes], "glyphs": len(masters[0][1])}
