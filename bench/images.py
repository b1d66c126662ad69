"""`glyphvec vectorize IMAGE` as a user meets it, scored against the fonts' exact outlines:
each capital of each font drawn as a black-on-white PNG (the glyph centred, its longer side
80 % of the picture, as the model's canvas places it), in the kinds of picture listed
below, run through the command's own function (`vectorize_image`, the letter given by the
file name), and the JSON's image-pixel curves scored against the glyph's outline drawn on
the same picture:

    python bench/images.py FONT... [--model M] [--kinds 128,400,400-blur,64]
                           [--no-refine] [--refine-steps N] [--json]

Kinds: ``N`` a picture N pixels square (128 is the model's own canvas; 64 is a small
picture the reader scales up); ``N-blur`` the same blurred by a Gaussian of σ = N/128
pixels (one canvas pixel, a soft scan).  Chamfer is in pixels of the 128² canvas
(:func:`glyphvec.geometry.metrics.chamfer_px` on both outlines in the picture's [0, 1]
frame), so the figures compare with `glyphvec eval`'s; IoU and clean (no fold, no
crossing: :func:`glyphvec.geometry.structure.problems`) as there.  Prints a markdown row per
kind (mean px, IoU, % clean, s per glyph) and with ``--json`` one line of them.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image, ImageFilter

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from glyphvec.apps.predict import SHIFTS, Predictor  # noqa: E402
from glyphvec.apps.vectorize import vectorize_image  # noqa: E402
from glyphvec.errors import GlyphvecError  # noqa: E402
from glyphvec.geometry.metrics import chamfer_px, iou  # noqa: E402
from glyphvec.geometry.outline import Outline  # noqa: E402
from glyphvec.geometry.structure import problems  # noqa: E402
from glyphvec.inputs.canvas import sample_letters  # noqa: E402
from glyphvec.inputs.fonts import FontSource  # noqa: E402

AZ = "ABCDEFGHIJKLMNOPQRSTUVWXYZ"


def parse_kind(kind: str) -> tuple[int, bool]:
    """'400' → (400, False); '400-blur' → (400, True)."""
    size, _, blur = kind.partition("-")
    if not size.isdigit() or int(size) < 16 or blur not in ("", "blur"):
        raise ValueError(f"not a kind of picture: {kind!r} (N or N-blur, N ≥ 16)")
    return int(size), bool(blur)


def picture(sample, blur: bool) -> Image.Image:
    """A sample drawn at its own resolution as a black-on-white picture, blurred by one
    canvas pixel when ``blur``."""
    img = Image.fromarray(255 - sample.raster)
    if blur:
        img = img.filter(ImageFilter.GaussianBlur(sample.raster.shape[0] / 128))
    return img


def loops_of(glyph: dict, size: int) -> Outline:
    """The JSON's image-pixel loops, as an outline in the picture's [0, 1] frame."""
    loops = []
    for lp in glyph["pixels"]:
        pts = np.array(lp, dtype=float).reshape(-1, 2, 2) / size
        loops.append(np.stack([pts[:, 0], pts[:, 1], np.roll(pts[:, 0], -1, 0)], 1))
    return Outline(loops)


def run(pred, fonts, kinds, refine_steps, letters=AZ) -> list[dict]:
    rows = []
    for kind in kinds:
        size, blur = parse_kind(kind)
        px, ious, clean, secs = [], [], [], 0.0
        for f in fonts:
            samples, _ = sample_letters(FontSource(f), letters, res=size)
            with tempfile.TemporaryDirectory() as d:
                d = Path(d)
                for s in samples:
                    p = d / f"{s.char}.png"
                    picture(s, blur).save(p)
                    t = time.perf_counter()
                    try:
                        vectorize_image(pred, p, d / "out", s.char, force=True,
                                        refine_steps=refine_steps, formats=("json",))
                    except GlyphvecError as e:  # counted as a failure, the others go on
                        print(f"bench/images.py: {f}: {s.char}: {e}", file=sys.stderr)
                        continue
                    secs += time.perf_counter() - t
                    doc = json.loads((d / "out" / f"{s.char}.json").read_text())
                    got = loops_of(doc["glyphs"][0], size)
                    px.append(chamfer_px(s.outline, got))
                    ious.append(iou(s.outline, got))
                    clean.append(not problems(got))
        n = len(px)
        rows.append({"kind": kind, "glyphs": n, "px": float(np.mean(px)) if n else None,
                     "iou": float(np.mean(ious)) if n else None,
                     "clean": float(np.mean(clean)) if n else None,
                     "s_per_glyph": secs / n if n else None})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("fonts", nargs="+", type=Path)
    ap.add_argument("--model", type=Path, default=None)
    ap.add_argument("--kinds", default="128,400,400-blur,64")
    ap.add_argument("--no-refine", action="store_true", help="what --no-refine writes")
    ap.add_argument("--refine-steps", type=int, default=None)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--shifts", type=int, default=1, choices=sorted(SHIFTS),
                    help="the network on the picture moved by whole pixels, averaged "
                         "(vectorize --shifts)")
    args = ap.parse_args()
    kinds = args.kinds.split(",")
    try:
        for k in kinds:
            parse_kind(k)
    except ValueError as e:
        ap.error(str(e))
    steps = 0 if args.no_refine else args.refine_steps
    try:
        pred = Predictor(args.model, shifts=args.shifts)
        rows = run(pred, args.fonts, kinds, steps)
    except GlyphvecError as e:  # a font or model that cannot be read: one line
        sys.exit(f"bench/images.py: {e}")
    if args.json:
        print(json.dumps(rows))
        return
    print("| picture | glyphs | Chamfer px | IoU | clean | s per glyph |")
    print("| --- | --- | --- | --- | --- | --- |")
    for r in rows:
        if not r["glyphs"]:
            print(f"| {r['kind']} | 0 | – | – | – | – |")
            continue
        print(f"| {r['kind']} | {r['glyphs']} | {r['px']:.3f} | {r['iou']:.4f} | "
              f"{100 * r['clean']:.1f} % | {r['s_per_glyph']:.2f} |")


if __name__ == "__main__":
    main()
