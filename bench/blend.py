"""Variable fonts blended from unrelated fonts (`glyphvec blend`), over pairs of faces:

- instances: each glyph of the variable font at 25, 50 and 75 % of the axis (fontTools'
  instancer), clean by the project's check (geometry/structure.py: simple contours, no
  crossing, no curve doubling back) and with every contour wound as in the first master
  (no winding flip);
- fontTools.varLib.interpolatable's problems on the master UFOs (the target: none);
- the masters' Chamfer px and IoU against their sources (canvas, the metric), and the
  time per pair (the whole blend: network, compatible refinement, UFOs, designspace, TTF).

    python bench/blend.py FONT... --pairs 20 [--max-error PX] [--markdown OUT.md] [--sheet PNG]

Pairs: every pair of the fonts given (first with second, ...), in order, up to --pairs.
"""
from __future__ import annotations

import argparse
import itertools
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from glyphvec.apps.blend import INSTANCE_STOPS, axis_tag, blend_fonts  # noqa: E402
from glyphvec.apps.predict import Predictor  # noqa: E402
from glyphvec.errors import GlyphvecError  # noqa: E402
from glyphvec.geometry.metrics import chamfer_px, iou  # noqa: E402
from glyphvec.geometry.outline import Outline, QuadSegmentPen  # noqa: E402
from glyphvec.geometry.structure import problems  # noqa: E402
from glyphvec.inputs.canvas import sample_letters  # noqa: E402
from glyphvec.inputs.fonts import FontSource  # noqa: E402


def glyph_outline(font, name: str) -> Outline:
    """A TTFont's glyph as an Outline (font units)."""
    pen = QuadSegmentPen()
    font.getGlyphSet()[name].draw(pen)
    return pen.outline()


def areas(o: Outline) -> np.ndarray:
    return np.sign(np.array(o.signed_areas()))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("fonts", nargs="+", type=Path)
    ap.add_argument("--pairs", type=int, default=20)
    ap.add_argument("--max-error", type=float, default=None)
    ap.add_argument("--letters", default=None)
    ap.add_argument("--markdown", type=Path)
    ap.add_argument("--sheet", type=Path, help="PNG: the first pair's instances")
    ap.add_argument("--sheet-letters", default="AEGKMRSW")
    args = ap.parse_args()
    import ufoLib2
    from fontTools.ttLib import TTFont
    from fontTools.varLib import instancer, interpolatable
    pred = Predictor()
    letters = args.letters or pred.alphabet
    pairs = list(itertools.combinations(args.fonts, 2))[:args.pairs]
    n_inst = clean_inst = flips = 0
    n_probs, probs_seen, ch, io_, times, bad, failed = 0, [], [], [], [], [], []
    sheet_rows = None
    work = Path(tempfile.mkdtemp())
    for n, (a, b) in enumerate(pairs):
        out = work / f"pair{n}"
        t0 = time.perf_counter()
        try:
            r = blend_fonts(pred, [a, b], out, letters, args.max_error, name=f"pair{n}")
        except GlyphvecError as e:
            failed.append(str(e))
            print(f"[{n + 1}/{len(pairs)}] {e}", file=sys.stderr)
            continue
        times.append(time.perf_counter() - t0)
        ufos = [ufoLib2.Font.open(p) for p in r["masters"]]
        pr = interpolatable.test(ufos, names=["a", "b"]) or {}
        for g, ps in pr.items():
            n_probs += len(ps)
            probs_seen += [f"{a.stem}/{b.stem} {g}: {p['type']}" for p in ps]
        vf = TTFont(r["variable_font"])
        cmap = vf.getBestCmap()
        masters = [TTFont(r["variable_font"]) for _ in range(2)]
        ends = [instancer.instantiateVariableFont(m, {axis_tag(1): v}) for m, v in
                zip(masters, (0, 100))]
        # the masters against their sources (canvas units of each source)
        upm0 = FontSource(a).info.units_per_em
        for k, (path, end) in enumerate(zip((a, b), ends)):
            src = FontSource(path)
            scale = src.info.units_per_em / upm0
            S, _ = sample_letters(src, letters)
            for s in S:
                o = glyph_outline(end, cmap[ord(s.char)])
                o = Outline([c * scale for c in o.contours]).transformed(s.transform)
                ch.append(chamfer_px(s.outline, o))
                io_.append(iou(s.outline, o))
        ref = {c: areas(glyph_outline(ends[0], g)) for c, g in cmap.items()}
        rows = []
        for stop in INSTANCE_STOPS:
            inst = instancer.instantiateVariableFont(TTFont(r["variable_font"]),
                                                     {axis_tag(1): stop})
            row = []
            for c, g in sorted(cmap.items()):
                o = glyph_outline(inst, g)
                n_inst += 1
                ok = not problems(o)
                flip = len(areas(o)) != len(ref[c]) or bool(np.any(areas(o) != ref[c]))
                flips += flip
                clean_inst += ok and not flip
                if not ok or flip:
                    bad.append(f"{a.stem}/{b.stem} {chr(c)} at {stop}")
                row.append((chr(c), o))
            rows.append(row)
        if sheet_rows is None:
            sheet_rows = (a, b, ends, rows, cmap)
        print(f"[{n + 1}/{len(pairs)}] {a.stem} / {b.stem}: {times[-1]:.1f} s, "
              f"{sum(len(v) for v in pr.values())} interpolatable problems", file=sys.stderr)
    cmd = "python bench/blend.py " + " ".join(
        str(x) if not isinstance(x, Path) else x.name for x in sys.argv[1:])
    lines = [f"Command: `{cmd}`", "",
             f"{len(pairs)} pairs, {n_inst} instances (each glyph at "
             f"{', '.join(str(s) for s in INSTANCE_STOPS)} % of the axis)"
             + (f", --max-error {args.max_error}" if args.max_error else ""), "",
             "| clean instances | winding flips | interpolatable problems | masters' Chamfer px "
             "| masters' IoU | s per pair |", "| --- | --- | --- | --- | --- | --- |",
             f"| {100 * clean_inst / max(n_inst, 1):.1f} % | {flips} | {n_probs} | "
             f"{np.mean(ch):.3f} | {np.mean(io_):.4f} | {np.mean(times):.1f} |"]
    if failed:
        lines += ["", f"{len(failed)} pair(s) not blended: " + "; ".join(failed)]
    if probs_seen:
        lines += ["", "interpolatable: " + "; ".join(probs_seen[:30])]
    if bad:
        lines += ["", "unclean instances: " + "; ".join(bad[:30])]
    text = "\n".join(lines)
    print(text)
    if args.markdown:
        args.markdown.write_text(text + "\n")
    if args.sheet and sheet_rows:
        _sheet(sheet_rows, args.sheet, args.sheet_letters)


def _sheet(rows_info, path: Path, letters: str, tile: int = 96) -> None:
    """Rows: the letters; columns: master a, the instances, master b (filled)."""
    from PIL import Image, ImageDraw
    from fontTools.pens.freetypePen import FreeTypePen
    from fontTools.pens.transformPen import TransformPen
    a, b, ends, rows, cmap = rows_info
    inv = {chr(c): g for c, g in cmap.items()}
    letters = [c for c in letters if c in inv]
    cols = 2 + len(rows)
    head = 18
    im = Image.new("L", (cols * tile, head + len(letters) * tile), 255)
    d = ImageDraw.Draw(im)
    d.text((4, 3), f"{a.stem} -> {b.stem}: master, 25 %, 50 %, 75 %, master", fill=0)
    upm = ends[0]["head"].unitsPerEm
    for i, ch in enumerate(letters):
        outs = [glyph_outline(ends[0], inv[ch])] + \
               [dict(r)[ch] for r in rows] + [glyph_outline(ends[1], inv[ch])]
        for j, o in enumerate(outs):
            pen = FreeTypePen(None)
            s = tile / (1.4 * upm)
            o.draw(TransformPen(pen, (s, 0, 0, s, tile * 0.15, tile * 0.3)))
            arr = pen.array(width=tile, height=tile, contain=False)
            img = Image.fromarray((255 - np.clip(arr * 255, 0, 255)).astype(np.uint8))
            im.paste(img, (j * tile, head + i * tile))
    im.save(path)


if __name__ == "__main__":
    main()
