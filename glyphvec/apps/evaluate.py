"""``glyphvec eval``: the docs/design.md, Metric metric over fonts, per glyph, per font, mean."""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from glyphvec.errors import GlyphvecError
from glyphvec.inputs.fonts import FontSource
from glyphvec.geometry.metrics import score
from glyphvec.inputs.canvas import sample_letters


def _ufo_outlines(path: Path) -> dict[str, object]:
    """Outlines of a UFO's glyphs by character, in font units, as quadratic Outlines."""
    import ufoLib2
    from fontTools.pens.cu2quPen import Cu2QuPen
    from glyphvec.geometry.outline import QuadSegmentPen
    font = ufoLib2.Font.open(path, validate=True)
    out = {}
    for g in font:
        for u in g.unicodes:
            pen = QuadSegmentPen()
            g.draw(Cu2QuPen(pen, max_err=font.info.unitsPerEm / 1000 if font.info.unitsPerEm
                            else 1.0, all_quadratic=True))
            out[chr(u)] = pen.outline()
    return out


def as_written(outline):
    """A predicted outline as ``vectorize`` writes it: each contour turned by its nesting
    (:func:`glyphvec.output.export.orient`), so that the nonzero fill IoU is taken of is
    the file's.  Refinement may add a loop (a hollow letter's inner line) running the same
    way as the loop around it; unturned, it would fill what the file leaves empty."""
    from glyphvec.output.export import orient
    return orient(outline, y_up=False)  # the canvas is y-down; the fill is the same


def evaluate(items, model=None, against=None, letters=None, device="auto", log=print,
             refine_steps: int | None = None, max_error: float | None = None,
             shifts: int = 1) -> dict:
    """``items``: (path, face index, location, class).  Returns per-glyph/font/mean scores.
    ``shifts``: the network run on each picture moved by whole pixels and its curves
    averaged (:data:`glyphvec.apps.predict.SHIFTS`)."""
    pred = None
    ufo = _ufo_outlines(Path(against)) if against else None
    if ufo is None:
        from glyphvec.apps.predict import Predictor
        pred = Predictor(model, device, shifts=shifts)
    alphabet = letters or (pred.alphabet if pred else "ABCDEFGHIJKLMNOPQRSTUVWXYZ")
    fonts, failed, failed_fonts, per_letter = [], [], [], {}
    t_pred = t_refine = 0.0
    n_curves = 0
    n_pred = 0
    for path, fi, loc, cls in items:
        try:
            src = FontSource(path, fi, loc or None)
        except GlyphvecError as e:
            failed.append(str(e))
            failed_fonts.append(str(e))
            log(f"glyphvec: error: {e}")
            continue
        samples, errors = sample_letters(
            src, [ch for ch in alphabet if pred is None or pred.has(ch)], report_missing=False)
        for e in errors:
            failed.append(str(e))
            log(f"glyphvec: warning: {e}")
        if not samples:
            e = GlyphvecError("no glyph of the requested letters to score", path)
            failed.append(str(e))
            failed_fonts.append(str(e))
            log(f"glyphvec: error: {e}")
            continue
        if pred is not None:
            from glyphvec.apps.refine import polishes, refined
            t0 = time.perf_counter()
            curves = pred.curves([s.raster for s in samples], [s.char for s in samples],
                                 [s.transform for s in samples], not polishes(refine_steps))
            t_pred += time.perf_counter() - t0
            n_pred += len(samples)
            t0 = time.perf_counter()
            curves = refined(curves, [s.outline for s in samples], refine_steps, max_error,
                             network_only=True)
            t_refine += time.perf_counter() - t0
            outs = [as_written(cs.outline("canvas")) for cs in curves]
            n_curves += sum(cs.topology.n_curves for cs in curves)
        else:
            outs = []
            keep = []
            for s in samples:
                if s.char in ufo:
                    outs.append(ufo[s.char].transformed(s.transform))
                    keep.append(s)
            samples = keep
        glyphs = {}
        for s, o in zip(samples, outs):
            sc = score(s.outline, o)
            glyphs[s.char] = sc
            per_letter.setdefault(s.char, []).append(sc)
        fonts.append({"file": str(path), "face": fi, "location": loc, "class": cls,
                      "family": src.info.family, "style": src.info.style, "glyphs": glyphs,
                      "chamfer_px": float(np.mean([g["chamfer_px"] for g in glyphs.values()])),
                      "iou": float(np.mean([g["iou"] for g in glyphs.values()]))})
        log(f"{path}: Chamfer {fonts[-1]['chamfer_px']:.3f} px, IoU {fonts[-1]['iou']:.4f}")
    allg = [g for f in fonts for g in f["glyphs"].values()]
    return {
        "fonts": fonts, "failed": failed, "failed_fonts": failed_fonts,
        "mean": {"chamfer_px": float(np.mean([g["chamfer_px"] for g in allg])) if allg else None,
                 "iou": float(np.mean([g["iou"] for g in allg])) if allg else None,
                 "glyphs": len(allg), "fonts": len(fonts)},
        "per_letter": {ch: {"chamfer_px": float(np.mean([g["chamfer_px"] for g in v])),
                            "iou": float(np.mean([g["iou"] for g in v])), "n": len(v)}
                       for ch, v in sorted(per_letter.items())},
        "ms_per_glyph": (1000 * t_pred / n_pred) if n_pred else None,
        "refine_s_per_font": (t_refine / len(fonts)) if n_pred and fonts and refine_steps != 0
        else None,
        "refine_steps": refine_steps,
        "shifts": shifts,
        "curves_per_glyph": (n_curves / n_pred) if n_pred else None,
    }


def print_table(res: dict) -> None:
    print(f"{'font':50s} {'Chamfer px':>10s} {'IoU':>7s}")
    for f in res["fonts"]:
        name = f"{f['family']} {f['style']}"[:50]
        print(f"{name:50s} {f['chamfer_px']:10.3f} {f['iou']:7.4f}")
    m = res["mean"]
    if m["glyphs"]:
        print(f"{'mean over ' + str(m['glyphs']) + ' glyphs':50s} {m['chamfer_px']:10.3f} "
              f"{m['iou']:7.4f}")


def markdown(res: dict, title: str) -> str:
    """Mean and per-letter tables in markdown."""
    m = res["mean"]
    lines = [f"### {title}", "",
             f"{m['fonts']} faces, {m['glyphs']} glyphs: mean Chamfer "
             f"**{m['chamfer_px']:.3f} px**, mean IoU **{m['iou']:.4f}**"
             + (f"; network {res['ms_per_glyph']:.2f} ms per glyph" if res.get("ms_per_glyph")
                else "")
             + (f"; refinement {res['refine_s_per_font']:.2f} s per font"
                if res.get("refine_s_per_font") else ""), "",
             "| letter | Chamfer px | IoU | glyphs |", "| --- | --- | --- | --- |"]
    for ch, v in res["per_letter"].items():
        lines.append(f"| {ch} | {v['chamfer_px']:.3f} | {v['iou']:.4f} | {v['n']} |")
    return "\n".join(lines) + "\n"


def split_faces(data: Path, split: str, cls: str | None = None) -> list[tuple]:
    """The faces of a dataset's ``split`` ("val" or "train"), of class ``cls`` when given,
    duplicates left out, as ``evaluate`` items (file, face index, location, class)."""
    import json
    faces = json.loads((data / "faces.json").read_text())["faces"]
    index = json.loads((data / "index.json").read_text())
    dups = set(index.get("duplicate_faces", []))
    return [(Path(f["file"]), f["face_index"], f["location"], f["cls"])
            for k, f in enumerate(faces) if f["split"] == split and k not in dups
            and (cls is None or f["cls"] == cls)]


def spread(items: list, limit: int | None) -> list:
    """At most ``limit`` of ``items``, evenly spaced, so that a limit still spans the list."""
    if limit and len(items) > limit:
        return [items[int(i)] for i in np.linspace(0, len(items) - 1, limit)]
    return items
