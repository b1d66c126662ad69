"""Validation Chamfer px against training time for paired runs (docs/training.md, levers):

    python bench/lever_curves.py RUN... -o docs/levers.png [--labels a,b,...] [--from-step S]
        [--margin PX]

Each RUN is a `glyphvec train` folder (its log.csv); the curves share the axes.  Time is
the training time the log adds up, where a row's ``time_s`` below the row before it is a
resumed session's clock starting again (logs written before 2026-12-17's seventh session).
``--from-step S``: a fine-tune of step S, drawn from its row at S (time 0 there).
"""
from __future__ import annotations

import argparse
import csv
from pathlib import Path

COLOURS = [(30, 90, 200), (200, 60, 30), (40, 150, 60), (150, 60, 170), (120, 120, 120),
           (230, 150, 0), (0, 170, 190), (20, 20, 20), (210, 0, 120)]


def elapsed(rows: list[dict], from_step: int = 0) -> list[float | None]:
    """Training time (s) at each log row since the row at ``from_step`` (None before it),
    over sessions whose clocks each started at 0."""
    out, total, last = [], None, 0.0
    for r in rows:
        t = float(r["time_s"])
        if total is not None:
            total += t - last if t >= last else t
        elif int(r["step"]) >= from_step:
            total = 0.0 if from_step else t
        last = t
        out.append(total)
    return out


def main() -> None:
    from PIL import Image, ImageDraw
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("-o", "--out", type=Path, required=True)
    ap.add_argument("--labels", default=None)
    ap.add_argument("--from-step", type=int, default=0)
    ap.add_argument("--margin", type=float, default=0.5,
                    help="px above and below the curves (small for runs that differ little)")
    args = ap.parse_args()
    labels = args.labels.split(",") if args.labels else [r.name for r in args.runs]
    series = []
    for run in args.runs:
        rows = list(csv.DictReader(open(run / "log.csv")))
        series.append([(t / 60, float(r["val_chamfer_px"]))
                       for r, t in zip(rows, elapsed(rows, args.from_step))
                       if t is not None and r.get("val_chamfer_px") not in ("", None)])
    W, H, m = 900, 460, 60
    img = Image.new("RGB", (W, H), "white")
    d = ImageDraw.Draw(img)
    tmax = max(t for s in series for t, _ in s) or 1
    vmax = max(v for s in series for _, v in s)
    vmin = min(v for s in series for _, v in s)
    vmin, vmax = max(0.0, vmin - args.margin), vmax + args.margin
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
    digits = 1 if args.margin >= 0.1 else 3
    d.text((m, 20), f"validation Chamfer px ({vmin:.{digits}f} .. {vmax:.{digits}f})",
           fill=(0, 0, 0))
    img.save(args.out)


if __name__ == "__main__":
    main()
