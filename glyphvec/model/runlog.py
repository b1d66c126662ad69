"""A run's log: ``RUN/log.csv`` (one row per 10 steps and per validation) and its plot
``RUN/loss.png``; the predictor's and the classifier's runs share the columns."""
from __future__ import annotations

import csv
import math
from pathlib import Path

from glyphvec.files import atomic_path, atomic_write_text


LOG_FIELDS = ["step", "time_s", "loss", "surface", "alignment", "chamfer", "template",
              "template_w", "classify", "accuracy", "val_loss", "val_surface", "val_alignment",
              "val_chamfer", "val_chamfer_px", "val_accuracy", "distill", "order", "iou_loss",
              "val_iou", "fold"]


def append_log(run: Path, row: dict):
    """One row; a log begun with fewer columns (an older run, resumed) keeps its own."""
    path = run / "log.csv"
    new = not path.exists()
    fields = LOG_FIELDS
    if not new:
        with open(path, newline="") as f:
            fields = next(csv.reader(f), None) or LOG_FIELDS
    with open(path, "a", newline="") as f:
        w = csv.DictWriter(f, fields, extrasaction="ignore")
        if new:
            w.writeheader()
        w.writerow(row)


def plot_log(run: Path):
    """loss.png: training loss (log scale) and validation Chamfer px against step."""
    from PIL import Image, ImageDraw
    path = run / "log.csv"
    if not path.exists():
        return
    rows = list(csv.DictReader(open(path)))
    W, H, m = 900, 420, 50
    img = Image.new("RGB", (W, H), "white")
    d = ImageDraw.Draw(img)

    def series(key):
        return [(float(r["step"]), float(r[key])) for r in rows if r.get(key) not in ("", None)]
    tr = [(s, math.log10(max(v, 1e-12))) for s, v in series("loss")]
    va = series("val_chamfer_px")
    if not tr:
        return
    smax = max(s for s, _ in tr) or 1
    for k, (pts, col, label) in enumerate(((tr, (30, 90, 200), "log10 train loss"),
                                          (va, (200, 60, 30), "val Chamfer px"))):
        if len(pts) < 1:
            continue
        lo, hi = min(v for _, v in pts), max(v for _, v in pts)
        hi = hi if hi > lo else lo + 1
        xy = [(m + (s / smax) * (W - 2 * m), H - m - (v - lo) / (hi - lo) * (H - 2 * m))
              for s, v in pts]
        if len(xy) > 1:
            d.line(xy, fill=col, width=2)
        d.text((m + k * 300, 10), f"{label}: {pts[-1][1]:.4g} ({lo:.3g}..{hi:.3g})", fill=col)
    d.rectangle([m, m, W - m, H - m], outline=(180, 180, 180))
    d.text((m, H - m + 8), f"step 0 .. {int(smax)}", fill=(0, 0, 0))
    with atomic_path(run / "loss.png", ".png") as tmp:
        img.save(tmp, format="PNG")


def logged_time(run: Path) -> float:
    """The last ``time_s`` in ``RUN/log.csv`` (0 without one): where a resumed run's clock
    goes on from, so that ``time_s`` is the run's training time over all its sessions."""
    path = run / "log.csv"
    if not path.exists():
        return 0.0
    last = 0.0
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            try:
                last = float(row["time_s"])
            except (KeyError, TypeError, ValueError):
                pass
    return last


def truncate_log(run: Path, step: int) -> None:
    """Drop log rows past the checkpoint (written after it, before a kill)."""
    path = run / "log.csv"
    if not path.exists():
        return
    lines = path.read_text().splitlines(keepends=True)
    keep = lines[:1] + [ln for ln in lines[1:] if int(ln.split(",", 1)[0]) <= step]
    if len(keep) != len(lines):
        atomic_write_text(path, "".join(keep))
