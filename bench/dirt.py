"""Repair of pictures with dirt, through the image reader as a user meets it: each capital
of a font rendered at 128², written as a PNG (clean, and with 1 % of pixels set to ink and
1 % cleared: salt and pepper), run through `glyphvec repair`'s own function, and its curves
(the JSON's image-pixel points) scored against the glyph's exact outline (Chamfer px).

    python bench/dirt.py FONT... [--seed 0]
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from glyphvec.apps.predict import Predictor  # noqa: E402
from glyphvec.apps.repair import repair_image  # noqa: E402
from glyphvec.constants import RES  # noqa: E402
from glyphvec.geometry.metrics import chamfer_px  # noqa: E402
from images import loops_of  # noqa: E402
from glyphvec.inputs.canvas import sample_letters  # noqa: E402
from glyphvec.inputs.fonts import FontSource  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("fonts", nargs="+", type=Path)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    pred = Predictor()
    rng = np.random.default_rng(args.seed)
    print("| face | input | mean Chamfer px | median | worst three |")
    print("| --- | --- | --- | --- | --- |")
    for f in args.fonts:
        S, _ = sample_letters(FontSource(f), pred.alphabet)
        res = {"clean": [], "salt and pepper 1 %": []}
        with tempfile.TemporaryDirectory() as d:
            d = Path(d)
            for s in S:
                for kind in res:
                    r = s.raster.copy()
                    if kind != "clean":
                        r[rng.random(r.shape) < 0.01] = 255
                        r[rng.random(r.shape) < 0.01] = 0
                    p = d / f"{s.char}.png"
                    Image.fromarray(255 - r).save(p)
                    out = d / ("c" if kind == "clean" else "n")
                    repair_image(pred, p, out, s.char, force=True)
                    g = json.loads((out / f"{s.char}.json").read_text())["glyphs"][0]
                    res[kind].append(chamfer_px(s.outline, loops_of(g, RES)))
        for kind, v in res.items():
            v = np.array(v)
            worst = sorted(zip(v, [s.char for s in S]))[-3:]
            print(f"| {f.stem} | {kind} | {v.mean():.3f} | {np.median(v):.3f} | "
                  + ", ".join(f"{c} {e:.2f}" for e, c in worst) + " |")


if __name__ == "__main__":
    main()
