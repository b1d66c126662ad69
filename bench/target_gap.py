"""What the other faces of one `glyphvec eval --json` result would need for a target mean,
if its worst faces stayed as they are (docs/training.md, issue 19):

    python bench/target_gap.py EVAL.json [--px 0.75] [--iou 0.95] [--worst 0,5,6,10] [--by px]

The means are over glyphs, as `glyphvec eval` prints them.  For each k of ``--worst``: the k
worst faces (by their mean Chamfer per face, or with ``--by iou`` their mean IoU) are kept
as they are; a markdown row gives the mean Chamfer and IoU of the other faces' glyphs now,
and the mean those glyphs would need for the mean over all glyphs to reach ``--px`` and
``--iou`` (an IoU above 1 or a Chamfer below 0: out of reach whatever the others do).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from compare_eval import glyph_table, read  # noqa: E402


def gap(result: dict, px: float, iou: float, worst: list[int], by: str = "px") -> list[dict]:
    """One row per k in ``worst``: the faces left as they are, the rest's means now and
    what they would need."""
    table = glyph_table(result)
    faces = [k for k in table if table[k]]
    values = {k: np.array(list(table[k].values()), dtype=float).reshape(-1, 2) for k in faces}
    if by == "px":
        order = sorted(faces, key=lambda k: values[k][:, 0].mean(), reverse=True)
    else:
        order = sorted(faces, key=lambda k: values[k][:, 1].mean())
    every = np.concatenate([values[k] for k in faces])
    n = len(every)
    rows = []
    for k in worst:
        held, rest = order[:k], order[k:]
        if not rest:
            continue
        h = np.concatenate([values[f] for f in held]) if held else np.zeros((0, 2))
        r = np.concatenate([values[f] for f in rest])
        rows.append({"k": k, "held": [Path(f[0]).name for f in held], "glyphs_rest": len(r),
                     "rest_px": float(r[:, 0].mean()), "rest_iou": float(r[:, 1].mean()),
                     "need_px": float((px * n - h[:, 0].sum()) / len(r)),
                     "need_iou": float((iou * n - h[:, 1].sum()) / len(r))})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("result", type=Path)
    ap.add_argument("--px", type=float, default=0.75)
    ap.add_argument("--iou", type=float, default=0.95)
    ap.add_argument("--worst", default="0,5,6,10")
    ap.add_argument("--by", choices=["px", "iou"], default="px")
    args = ap.parse_args()
    try:
        worst = [int(w) for w in args.worst.split(",")]
    except ValueError:
        sys.exit(f"bench/target_gap.py: --worst {args.worst}: whole numbers, comma-separated")
    try:
        rows = gap(read(args.result), args.px, args.iou, worst, args.by)
    except (KeyError, TypeError) as e:
        sys.exit(f"bench/target_gap.py: {args.result}: not the JSON of `glyphvec eval --json` "
                 f"(no {e})")
    print(f"| worst faces kept as they are (by {args.by}) | the other glyphs now, px / IoU "
          f"| they would need for {args.px} px / {args.iou} |\n| --- | --- | --- |")
    for r in rows:
        print(f"| {r['k']} | {r['rest_px']:.3f} / {r['rest_iou']:.4f} "
              f"| ≤ {r['need_px']:.3f} / ≥ {r['need_iou']:.4f} |")
    for r in rows:
        if r["held"]:
            print(f"\n{r['k']} kept: " + ", ".join(r["held"]))


if __name__ == "__main__":
    main()
