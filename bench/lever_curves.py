"""Validation Chamfer px against training time for paired runs (docs/training.md, levers):

    python bench/lever_curves.py RUN... -o docs/levers.png [--labels a,b,...]

Each RUN is a `glyphvec train` folder (its log.csv); the curves share the axes.
"""
from __future__ import annotations

import argparse
import csv
from pathlib import Path

COLOURS = [(30, 90, 200), (200, 60, 30), (40, 150, 60), (150, 60, 170), (120, 120, 120),
           (230, 150, 0), (0, 170, 190), (20, 20, 20), (210, 0, 120)]


def main() -> None:
    from PIL import Image, ImageDraw
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("-o", "--out", type=Path, required=True)
    ap.add_argument("--labels", default=None)
    args = ap.parse_args()
    labels = args.labels.split(",") if args.labels else [r.name for r in args.runs]
    series = []
    for run in args.runs:
        rows = list(csv.DictReader(open(run / "log.csv")))
        series.append([(float(r["time_s"]) / 60, float(r["val_chamfer_px"])) for r in rows
                       if r.get("val_chamfer_px") not in ("", None)])
    W, H, m = 900, 460, 60
    img = Image.new("RGB", (W, H), "white")
    d = ImageDraw.Draw(img)
    tmax = max(t for s in series for t, _ in s) or 1
    vmax = max(v for s in series for _, v in s)
    vmin = min(v for s in series for _, v in s)
    vmin, vmax = max(0.0, vmin - 0.5), vmax + 0.5
    for k, (pts, lab) in enumerate(zip(series, labels)):
        col = COLOURS[k % len(COLOURS)]
        xy = [(m + t / tmax * (W - 2 * m), H - m - (v - vmin) / (vmax - vmin) * (H - 2 * m))
              for t, v in pts]
        if len(xy) > 1:
            d.line(xy, fill=col, width=2)
        for x, y in xy:
            d.ellipse([x - 3, y - 3, x + 3, y + 3], fill=col)
        d.text((W // 2, m + 10 + 16 * k), f"{lab}: {pts[-1][1]:.3f} px at {pts[-1][0]:.1f} min",
               fill=col)
    d.rectangle([m, m, W - m, H - m], outline=(180, 180, 180))
    d.text((m, H - m + 8), f"training time 0 .. {tmax:.1f} min", fill=(0, 0, 0))
    d.text((m, 20), f"validation Chamfer px ({vmin:.1f} .. {vmax:.1f})", fill=(0, 0, 0))
    img.save(args.out)


if __name__ == "__main__":
    main()
