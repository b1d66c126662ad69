"""What the network makes of whole faces, and how many contours their letters have against
the letter templates' loops (docs/training.md, what limits the one pass):

    python bench/face_sheet.py FONT... -o docs/worst-faces.png [--letters ABGKMRSW]
                               [--model M] [--tile 80]

One row per face: for each of ``--letters`` the 128² input and, beside it, the network's
one-pass curves (filled grey, curves drawn over).  Prints per face, over A–Z: the mean
number of contours of the source outline, the mean number of loops of the letters'
templates (what one pass can give), and the glyphs with more contours than loops.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from glyphvec.apps.predict import Predictor  # noqa: E402
from glyphvec.errors import GlyphvecError  # noqa: E402
from glyphvec.inputs.canvas import sample_letters  # noqa: E402
from glyphvec.inputs.fonts import FontSource  # noqa: E402

AZ = "ABCDEFGHIJKLMNOPQRSTUVWXYZ"


def contour_counts(samples, topologies) -> tuple[float, float, int]:
    """(mean source contours, mean template loops, glyphs with more contours than loops)."""
    src = np.array([len(s.outline.contours) for s in samples])
    tpl = np.array([topologies[s.char].n_loops for s in samples])
    return float(src.mean()), float(tpl.mean()), int((src > tpl).sum())


def main() -> None:
    from PIL import Image, ImageDraw
    from glyphvec.output.preview import paste_input_and_curves
    ap = argparse.ArgumentParser()
    ap.add_argument("fonts", nargs="+", type=Path)
    ap.add_argument("-o", "--out", type=Path, required=True)
    ap.add_argument("--letters", default="ABGKMRSW")
    ap.add_argument("--model", default=None)
    ap.add_argument("--tile", type=int, default=80)
    args = ap.parse_args()
    try:
        pred = Predictor(args.model)
    except GlyphvecError as e:
        sys.exit(f"bench/face_sheet.py: {e}")
    t, head, left = args.tile, 16, 150
    im = Image.new("RGB", (left + 2 * t * len(args.letters), head + t * len(args.fonts)),
                   "white")
    d = ImageDraw.Draw(im)
    d.text((4, 2), "per letter: input | one-pass curves", fill=(0, 0, 0))
    print("| face | contours per glyph (source) | loops per glyph (templates) "
          "| glyphs with more contours than loops |\n| --- | --- | --- | --- |")
    for row, path in enumerate(args.fonts):
        try:
            samples, _ = sample_letters(FontSource(path), AZ, report_missing=False)
        except GlyphvecError as e:  # nothing is written before the sheet is whole
            sys.exit(f"bench/face_sheet.py: {e}")
        if not samples:
            sys.exit(f"bench/face_sheet.py: {path}: no glyph of A-Z to show")
        src, tpl, more = contour_counts(samples, pred.topologies)
        print(f"| {path.name} | {src:.2f} | {tpl:.2f} | {more} of {len(samples)} |")
        shown = [s for s in samples if s.char in args.letters]
        curves = pred.curves([s.raster for s in shown], [s.char for s in shown],
                             [s.transform for s in shown])
        y = head + row * t
        d.text((4, y + t // 2 - 6), path.stem[:22], fill=(0, 0, 0))
        for s, cs in zip(shown, curves):
            x = left + 2 * t * args.letters.index(s.char)
            paste_input_and_curves(im, d, s.raster, cs, x, y, t, points=False)
            d.line([(x, y), (x, y + t)], fill=(200, 200, 200))
    im.quantize(64).save(args.out, optimize=True)  # a sheet of few colours: small file
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
