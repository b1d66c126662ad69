"""Two `bench/repair.py --json` results of the same glyphs and damage, per condition
(docs/repair.md):

    python bench/compare_repair.py BASE.json CAND.json [--method "glyphvec repair"]
                                   [--by 0.005] [--drop 3]

Per condition: the mean of each, the mean difference, glyphs better / worse by more than
``--by`` px, the mean difference without the ``--drop`` glyphs that got most worse, and
those glyphs.  Rows are matched by face, letter and condition.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from compare_eval import read  # noqa: E402


def compare(base: list[dict], cand: list[dict], method: str = "glyphvec repair",
            by: float = 0.005, drop: int = 3) -> dict[str, dict]:
    a = {(r["face"], r["letter"], r["condition"]): r[method] for r in base}
    out: dict[str, dict] = {}
    for cond in dict.fromkeys(r["condition"] for r in cand):
        rows = sorted((r[method] - a[k], k, a[k], r[method]) for r in cand
                      if r["condition"] == cond
                      and (k := (r["face"], r["letter"], r["condition"])) in a)
        d = np.array([x[0] for x in rows])
        out[cond] = {"n": len(d), "base": float(np.mean([x[2] for x in rows])),
                     "cand": float(np.mean([x[3] for x in rows])), "diff": float(d.mean()),
                     "better": int((d < -by).sum()), "worse": int((d > by).sum()),
                     "diff_kept": float(d[:len(d) - drop].mean()) if len(d) > drop else float("nan"),
                     "most_worse": [(k[0], k[1], x, y) for _, k, x, y in rows[::-1][:drop]]}
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("base", type=Path)
    ap.add_argument("cand", type=Path)
    ap.add_argument("--method", default="glyphvec repair")
    ap.add_argument("--by", type=float, default=0.005)
    ap.add_argument("--drop", type=int, default=3)
    args = ap.parse_args()
    try:
        r = compare(read(args.base), read(args.cand), args.method, args.by, args.drop)
    except (KeyError, TypeError) as e:
        sys.exit(f"bench/compare_repair.py: {args.base} or {args.cand}: not the JSON of "
                 f"`bench/repair.py --json` with --method {args.method!r} (no {e})")
    print(f"{args.method}, mean Chamfer px: {args.base} → {args.cand}\n")
    print(f"| condition | glyphs | mean | difference | better / worse by > {args.by} px "
          f"| difference without the {args.drop} most worse | most worse |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for cond, c in r.items():
        worst = ", ".join(f"{Path(f).stem} {ch} {x:.3f} → {y:.3f}" for f, ch, x, y in c["most_worse"])
        print(f"| {cond} | {c['n']} | {c['base']:.3f} → {c['cand']:.3f} | {c['diff']:+.4f} "
              f"| {c['better']} / {c['worse']} | {c['diff_kept']:+.4f} | {worst} |")


if __name__ == "__main__":
    main()
