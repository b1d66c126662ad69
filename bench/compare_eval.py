"""Two `glyphvec eval --json` results of the same glyphs, side by side (docs/training.md):

    python bench/compare_eval.py BASE.json CAND.json [--worst 5] [--show 5]

Prints a markdown table: mean Chamfer px / IoU over the glyphs; the median glyph; the share
of glyphs within 0.75 px and of IoU >= 0.95 (issue 19's target, per glyph); the mean without
the ``--worst`` faces of BASE (by its mean Chamfer per face, the same faces left out of
both); faces and glyphs better / worse by Chamfer; then the ``--show`` faces that moved most
each way.  Only glyphs scored in both files are compared; a face is its file, face index
and variable location.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def glyph_table(result: dict) -> dict[tuple, dict[str, tuple[float, float]]]:
    """{face key: {letter: (chamfer px, iou)}} from an eval JSON."""
    out = {}
    for f in result["fonts"]:
        key = (f["file"], f.get("face", 0), json.dumps(f.get("location") or {}, sort_keys=True))
        out[key] = {c: (g["chamfer_px"], g["iou"]) for c, g in f["glyphs"].items()}
    return out


def compare(base: dict, cand: dict, worst: int = 5) -> dict:
    """The figures of the table, over the glyphs both results scored."""
    a, b = glyph_table(base), glyph_table(cand)
    faces = [k for k in a if k in b and set(a[k]) & set(b[k])]
    pairs = {k: sorted(set(a[k]) & set(b[k])) for k in faces}

    def arrays(t, keep):
        v = np.array([t[k][c] for k in keep for c in pairs[k]], dtype=float).reshape(-1, 2)
        return v[:, 0], v[:, 1]

    def face_mean(t, k):
        return float(np.mean([t[k][c][0] for c in pairs[k]]))

    by_base = sorted(faces, key=lambda k: face_mean(a, k), reverse=True)
    kept = by_base[worst:]
    out = {"faces": len(faces), "glyphs": sum(len(p) for p in pairs.values())}
    chamfers = {}
    for name, t in (("base", a), ("cand", b)):
        ch, iou = arrays(t, faces)
        chamfers[name] = ch
        ch_k, iou_k = arrays(t, kept)
        out[name] = {"mean_px": float(ch.mean()), "mean_iou": float(iou.mean()),
                     "median_px": float(np.median(ch)), "median_iou": float(np.median(iou)),
                     "within_075": float(np.mean(ch <= 0.75)),
                     "iou_095": float(np.mean(iou >= 0.95)),
                     "kept_px": float(ch_k.mean()) if len(ch_k) else float("nan"),
                     "kept_iou": float(iou_k.mean()) if len(iou_k) else float("nan")}
    cha, chb = chamfers["base"], chamfers["cand"]
    out["glyphs_better"] = int(np.sum(chb < cha))
    out["glyphs_worse"] = int(np.sum(chb > cha))
    moves = [(face_mean(b, k) - face_mean(a, k), k) for k in faces]
    out["faces_better"] = sum(d < 0 for d, _ in moves)
    out["faces_worse"] = sum(d > 0 for d, _ in moves)
    out["moves"] = sorted(((d, Path(k[0]).name, face_mean(a, k), face_mean(b, k))
                           for d, k in moves))
    out["left_out"] = [Path(k[0]).name for k in by_base[:worst]]
    return out


def read(path: Path):
    """A JSON file, or exit 1 with one line naming it."""
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as e:
        sys.exit(f"bench/{Path(sys.argv[0]).name}: {path}: cannot read a JSON file ({e})")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("base", type=Path)
    ap.add_argument("cand", type=Path)
    ap.add_argument("--worst", type=int, default=5)
    ap.add_argument("--show", type=int, default=5)
    args = ap.parse_args()
    try:
        r = compare(read(args.base), read(args.cand), args.worst)
    except (KeyError, TypeError) as e:
        sys.exit(f"bench/compare_eval.py: {args.base} or {args.cand}: not the JSON of "
                 f"`glyphvec eval --json` (no {e})")
    a, b = r["base"], r["cand"]
    print(f"{r['faces']} faces, {r['glyphs']} glyphs scored in both\n")
    names = ((args.base.name, args.cand.name) if args.base.name != args.cand.name
             else (str(args.base), str(args.cand)))
    print(f"| one pass | {names[0]} | {names[1]} |\n| --- | --- | --- |")
    print(f"| mean px / IoU | {a['mean_px']:.3f} / {a['mean_iou']:.4f} "
          f"| {b['mean_px']:.3f} / {b['mean_iou']:.4f} |")
    print(f"| median glyph px / IoU | {a['median_px']:.3f} / {a['median_iou']:.3f} "
          f"| {b['median_px']:.3f} / {b['median_iou']:.3f} |")
    print(f"| glyphs <= 0.75 px; IoU >= 0.95 | {100 * a['within_075']:.0f} %; "
          f"{100 * a['iou_095']:.0f} % | {100 * b['within_075']:.0f} %; {100 * b['iou_095']:.0f} % |")
    print(f"| without the worst {args.worst} faces of the first | {a['kept_px']:.3f} / "
          f"{a['kept_iou']:.3f} | {b['kept_px']:.3f} / {b['kept_iou']:.3f} |")
    print(f"\nfaces better / worse: {r['faces_better']} / {r['faces_worse']}; glyphs better / "
          f"worse: {r['glyphs_better']} / {r['glyphs_worse']}")
    print("left out as worst: " + ", ".join(r["left_out"]))
    for title, rows in (("most better", r["moves"][:args.show]),
                        ("most worse", r["moves"][::-1][:args.show])):
        print(f"{title}: " + ", ".join(f"{n} {x:.3f} → {y:.3f}" for d, n, x, y in rows
                                       if (d < 0) == (title == "most better") and d != 0))


if __name__ == "__main__":
    main()
