"""Outlines right as outlines: for network, refined and adaptive output, on held-out faces,
the share of clean glyphs (glyphvec.geometry.structure, on the outline as written: font
units rounded to integers), the share of the source's corners (turn > 30°) within 0.5 px of
an on-curve point, Chamfer px and IoU (the metric), and the time per font.

    python bench/clean.py FONT... [--max-error 0.25] [--markdown OUT.md] [--model M]
                          [--outputs network,--no-refine,refined,adaptive] [--problems]
                          [--shifts 1|3|5]

--problems lists each glyph that is not clean on stderr: output, face, letter, and what
structure.problems() says about it.

Held-out faces: fonts kept outside the training corpus, e.g. Debian's fonts-lato,
fonts-open-sans, fonts-roboto-unhinted, ... (`apt-get download` + `dpkg-deb -x`; the list
used is in docs/accuracy.md).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from glyphvec.apps.predict import SHIFTS, Predictor  # noqa: E402
from glyphvec.apps.refine import polishes, refined  # noqa: E402
from glyphvec.apps.vectorize import written_outline  # noqa: E402
from glyphvec.constants import RES  # noqa: E402
from glyphvec.errors import GlyphvecError  # noqa: E402
from glyphvec.geometry.fitting import sample_contour  # noqa: E402
from glyphvec.apps.evaluate import as_written  # noqa: E402
from glyphvec.geometry.metrics import chamfer_px, iou  # noqa: E402
from glyphvec.geometry.structure import problems  # noqa: E402
from glyphvec.inputs.canvas import sample_letters  # noqa: E402
from glyphvec.inputs.fonts import FontSource  # noqa: E402


def corners_hit(truth, cs, tol_px: float = 0.5) -> tuple[int, int]:
    """(corners of ``truth`` within ``tol_px`` of an on-curve point of ``cs``, corners)."""
    on = cs.points[:, 0]
    hit = total = 0
    for c in truth.contours:
        ct = sample_contour(c)
        pts = ct.pts[ct.corner]
        total += len(pts)
        if len(pts):
            d = np.linalg.norm(pts[:, None] - on[None], axis=-1).min(1) * RES
            hit += int((d <= tol_px).sum())
    return hit, total


def main() -> None:
    try:
        run()
    except GlyphvecError as e:  # a model or font that cannot be read: one line
        sys.exit(f"bench/clean.py: {e}")


def run() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("fonts", nargs="+", type=Path)
    ap.add_argument("--max-error", type=float, default=0.25)
    ap.add_argument("--markdown", type=Path)
    ap.add_argument("--model", default=None, help="weights file (default: the shipped model)")
    ap.add_argument("--outputs", default="network,--no-refine,refined,adaptive",
                    help="which rows, comma-separated (network alone is the fastest)")
    ap.add_argument("--problems", action="store_true",
                    help="list each glyph that is not clean (output, face, letter, why)")
    ap.add_argument("--shifts", type=int, default=1, choices=sorted(SHIFTS),
                    help="the network on the picture moved by whole pixels, averaged "
                         "(vectorize --shifts)")
    args = ap.parse_args()
    pred = Predictor(args.model, "cpu", shifts=args.shifts)
    # "network": the model's curves, folds straightened (what `glyphvec eval --no-refine`
    # scores); "--no-refine": what `vectorize --no-refine` writes (a glyph that is still
    # not clean fitted to its outline without the polish); a polish starts beneath a local
    # correction, as vectorize's does
    modes = {"network": (0, None, True), "--no-refine": (0, None, False),
             "refined": (None, None, False), "adaptive": (None, args.max_error, False)}
    wanted = args.outputs.split(",")
    if any(w not in modes for w in wanted):
        ap.error(f"--outputs: a comma-separated list of {', '.join(modes)}")
    modes = {m: modes[m] for m in wanted}
    acc = {m: {"clean": 0, "n": 0, "hit": 0, "corners": 0, "ch": [], "iou": [], "t": []}
           for m in modes}
    for f in args.fonts:
        S, _ = sample_letters(FontSource(f), pred.alphabet)
        for m, (steps, me, raw) in modes.items():
            t0 = time.perf_counter()
            cur = pred.curves([s.raster for s in S], [s.char for s in S],
                              [s.transform for s in S], not polishes(steps))
            out = refined(cur, [s.outline for s in S], steps, me, network_only=raw)
            a = acc[m]
            a["t"].append(time.perf_counter() - t0)
            for s, cs in zip(S, out):
                a["n"] += 1
                why = problems(written_outline(cs))
                a["clean"] += not why
                if why and args.problems:
                    print(f"{m}: {f.name} {s.char}: {'; '.join(why)}", file=sys.stderr)
                h, c = corners_hit(s.outline, cs)
                a["hit"] += h
                a["corners"] += c
                a["ch"].append(chamfer_px(s.outline, cs.outline()))
                a["iou"].append(iou(s.outline, as_written(cs.outline())))
        print(f"{f.name}: done", file=sys.stderr)
    first = next(iter(acc.values()))
    lines = [f"{len(args.fonts)} faces, {first['n']} glyphs; adaptive: --max-error "
             f"{args.max_error}", "",
             "| output | clean glyphs | corners on a point (≤ 0.5 px) | Chamfer px | IoU | "
             "s per font |", "| --- | --- | --- | --- | --- | --- |"]
    for m, a in acc.items():
        lines.append(f"| {m} | {100 * a['clean'] / a['n']:.1f} % | "
                     f"{100 * a['hit'] / max(a['corners'], 1):.1f} % | {np.mean(a['ch']):.3f} | "
                     f"{np.mean(a['iou']):.4f} | {np.mean(a['t']):.2f} |")
    text = "\n".join(lines)
    print(text)
    if args.markdown:
        args.markdown.write_text(text + "\n")


if __name__ == "__main__":
    main()
