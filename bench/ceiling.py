"""How close one pass could come with the letters' template loops (docs/training.md, issue
19, what limits the one pass):

    python bench/ceiling.py --split val --data DIR --class sans-serif --limit 60 \
        [--model M] [--steps 150] [--json OUT.json]
    python bench/ceiling.py FONT... [--json OUT.json]

One pass can only draw a letter's template loops.  For each glyph this takes the network's
one-pass curves (as ``glyphvec eval --no-refine`` scores them) and refines them against the
exact outline with the topology kept: no loop added or dropped, as the network must
(:func:`glyphvec.apps.refine.refine`, the surface loss, ``--steps`` Adam steps), then
untangled as one pass is.  That is a one pass as precise as refinement makes the same loops:
not a bound (a local optimum, from the network's start), but what the loops allow there.

Prints per face: the source outline's contours per glyph against the templates' loops, the
area of one pass's fill against the source's (coverage at 128², the mean of the glyphs'
ratios: above 1, drawn too heavy), one pass and the loops refined (px / IoU), then the
means over glyphs of each, of the faces whose glyphs have more contours than loops, and of
the others.  ``--json`` writes the refined loops' scores in ``glyphvec eval --json``'s
form, for ``bench/target_gap.py`` and ``bench/compare_eval.py``.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from glyphvec.errors import GlyphvecError  # noqa: E402


def face_scores(pred, src, steps: int) -> list[dict]:
    """Per glyph of ``src``: contours, loops, and the one pass's and the kept loops'
    refined scores."""
    from glyphvec.apps.evaluate import as_written
    from glyphvec.apps.refine import RefineConfig, refine, refined
    from glyphvec.geometry.fitting import untangled
    from glyphvec.geometry.metrics import score
    from glyphvec.geometry.raster import coverage
    from glyphvec.inputs.canvas import sample_letters
    samples, _ = sample_letters(src, [ch for ch in pred.alphabet if pred.has(ch)],
                                report_missing=False)
    if not samples:
        return []
    outlines = [s.outline for s in samples]
    curves = pred.curves([s.raster for s in samples], [s.char for s in samples],
                         [s.transform for s in samples], True)
    one = refined(curves, outlines, 0, network_only=True)
    kept = [untangled(cs) for cs in refine(curves, outlines, RefineConfig(steps=steps))]
    rows = []
    for s, a, b in zip(samples, one, kept):
        written = as_written(a.outline("canvas"))
        rows.append({"char": s.char, "contours": len(s.outline.contours),
                     "loops": a.topology.n_loops,
                     "area": float(coverage(written).sum() / coverage(s.outline).sum()),
                     "one": score(s.outline, written),
                     "kept": score(s.outline, as_written(b.outline("canvas")))})
    return rows


def summary(faces: list[tuple[str, list[dict]]]) -> str:
    def mean(rows, kind):
        px = np.mean([r[kind]["chamfer_px"] for r in rows])
        iou = np.mean([r[kind]["iou"] for r in rows])
        return f"{px:.3f} / {iou:.4f}"
    lines = ["| face | contours / loops per glyph | one pass's fill area / the source's | "
             "one pass, px / IoU | loops refined, px / IoU |",
             "| --- | --- | --- | --- | --- |"]
    extra, plain = [], []
    for name, rows in faces:
        c = np.mean([r["contours"] for r in rows])
        lo = np.mean([r["loops"] for r in rows])
        (extra if c > lo else plain).extend(rows)
        area = np.mean([r["area"] for r in rows])
        lines.append(f"| {name} | {c:.2f} / {lo:.2f} | {area:.3f} | {mean(rows, 'one')} | "
                     f"{mean(rows, 'kept')} |")
    every = [r for _, rows in faces for r in rows]
    lines.append("")
    lines.append("| glyphs | n | one pass | loops refined |")
    lines.append("| --- | --- | --- | --- |")
    for label, rows in (("all", every), ("faces with more contours than loops", extra),
                        ("the other faces", plain)):
        if rows:
            lines.append(f"| {label} | {len(rows)} | {mean(rows, 'one')} | {mean(rows, 'kept')} |")
    return "\n".join(lines)


def main() -> None:
    from glyphvec.apps.evaluate import split_faces, spread
    from glyphvec.apps.predict import Predictor
    from glyphvec.inputs.fonts import FontSource
    ap = argparse.ArgumentParser()
    ap.add_argument("fonts", nargs="*", type=Path)
    ap.add_argument("--split", choices=["val", "train"])
    ap.add_argument("--data", type=Path)
    ap.add_argument("--class", dest="cls")
    ap.add_argument("--limit", type=int)
    ap.add_argument("--model", type=Path)
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    items = [(f, 0, None, None) for f in args.fonts]
    if args.split:
        if not args.data:
            sys.exit("bench/ceiling.py: --split needs --data")
        items += split_faces(args.data, args.split, args.cls)
    items = spread(items, args.limit)
    if not items:
        sys.exit("bench/ceiling.py: give fonts, or --split with --data")
    try:
        pred = Predictor(args.model, "cpu")
    except GlyphvecError as e:
        sys.exit(f"bench/ceiling.py: {e}")
    scored = []  # ((file, face, location, class), rows) of each face with glyphs
    for item in items:
        path, fi, loc, _ = item
        try:
            rows = face_scores(pred, FontSource(path, fi, loc or None), args.steps)
        except GlyphvecError as e:
            print(f"bench/ceiling.py: {e}", file=sys.stderr)
            continue
        if rows:
            scored.append((item, rows))
            print(f"{path}: one pass {np.mean([r['one']['iou'] for r in rows]):.4f}, "
                  f"loops refined {np.mean([r['kept']['iou'] for r in rows]):.4f}", flush=True)
    if not scored:
        sys.exit("bench/ceiling.py: no face could be scored")
    print(summary([(Path(item[0]).name, rows) for item, rows in scored]))
    if args.json:
        from glyphvec.files import atomic_write_text
        fonts = [{"file": str(p), "face": fi, "location": loc, "class": cls,
                  "glyphs": {r["char"]: r["kept"] for r in rows}}
                 for (p, fi, loc, cls), rows in scored]
        kept = [r["kept"] for _, rows in scored for r in rows]
        try:
            atomic_write_text(args.json, json.dumps({
                "fonts": fonts, "failed": [],
                "mean": {"chamfer_px": float(np.mean([g["chamfer_px"] for g in kept])),
                         "iou": float(np.mean([g["iou"] for g in kept])),
                         "glyphs": len(kept), "fonts": len(fonts)}}))
        except OSError as e:
            sys.exit(f"bench/ceiling.py: {args.json}: cannot write ({e.strerror})")

if __name__ == "__main__":
    main()
