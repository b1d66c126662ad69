"""Time ``glyphvec repair`` per image and per pass count (docs/benchmarks.md).

Renders letters of an installed font at 256² (default DejaVu Serif A–T), damages every
other one with a Gaussian blur (radius 3) and the rest with an erased disk (radius 30 px,
at a random ink pixel, seeded), then repairs all of them once per ``--passes`` value, with
the letter recognised, the model loaded once. Prints seconds per image.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def make_images(font: str, letters: str, folder: Path, seed: int = 0) -> list[Path]:
    from PIL import Image, ImageDraw, ImageFilter, ImageFont
    f = ImageFont.truetype(font, 200)
    rng = np.random.default_rng(seed)
    paths = []
    for i, c in enumerate(letters):
        im = Image.new("L", (256, 256), 255)
        ImageDraw.Draw(im).text((40, 10), c, font=f, fill=0)
        if i % 2:
            im = im.filter(ImageFilter.GaussianBlur(3))
        else:
            a = np.asarray(im).copy()
            ys, xs = np.nonzero(a < 128)
            k = rng.integers(len(xs))
            yy, xx = np.mgrid[:256, :256]
            a[(yy - ys[k]) ** 2 + (xx - xs[k]) ** 2 < 30 ** 2] = 255
            im = Image.fromarray(a)
        paths.append(folder / f"img{i:02d}.png")  # no letter in the name: recognised
        im.save(paths[-1])
    return paths


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--font", default="/usr/share/fonts/truetype/dejavu/DejaVuSerif.ttf")
    ap.add_argument("--letters", default="ABCDEFGHIJKLMNOPQRST")
    ap.add_argument("--passes", default="1,3,5")
    ap.add_argument("--model", default=None)
    args = ap.parse_args()
    if not Path(args.font).exists():
        sys.exit(f"bench/repair_speed.py: {args.font}: no such font (--font)")
    from glyphvec.apps.repair import repair_image
    from glyphvec.apps.predict import Predictor
    pred = Predictor(args.model, "cpu")
    tmp = Path(tempfile.mkdtemp())
    paths = make_images(args.font, args.letters, tmp)
    repair_image(pred, paths[0], tmp / "warm", None, passes=1)  # first call: lazy imports
    for p in [int(x) for x in args.passes.split(",")]:
        out = tmp / f"out{p}"
        t0 = time.perf_counter()
        for path in paths:
            repair_image(pred, path, out, None, passes=p)
        dt = time.perf_counter() - t0
        print(f"--passes {p}: {dt / len(paths) * 1000:.0f} ms per image "
              f"({len(paths)} images of 256², {dt:.1f} s)")


if __name__ == "__main__":
    main()
