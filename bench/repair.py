"""Repair of damaged glyph images: glyphvec against potrace on the same corrupted rasters.

    python bench/repair.py --data DATA [--split val --faces 10] [--out docs/repair.md]
                           [--sheet docs/repair.png --sheet-letters AGKRS]
                           [--passes N --gap-radius PX --gap-grow PX]   (variants)

Held-out glyphs are rendered on the 128² canvas and corrupted four ways (seeded):
``erase`` (a disk removing ~15% of the ink), ``noise`` (salt and pepper on 6% of pixels),
``blur`` (Gaussian, radius 2 px), ``cut`` (a 5 px background band across the glyph).
Each method sees the corrupted raster in the clean glyph's canvas frame and is scored
against the *clean* outline with the metric of docs/design.md, Metric: glyphvec repair (network,
then robust refinement against the image's edge, ``trace.blur_target``, with the
network's ink put in where the image's is missing, ``trace.fill_gaps``, in passes), the
network alone, and potrace on the thresholded raster.
"""
from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from accuracy import face_args, faces_from, potrace_outline  # noqa: E402
from glyphvec.apps.predict import SHIFTS  # noqa: E402
from glyphvec.inputs.fonts import FontSource  # noqa: E402
from glyphvec.geometry.metrics import score  # noqa: E402
from glyphvec.inputs.canvas import sample_glyph  # noqa: E402
from glyphvec.geometry.structure import problems  # noqa: E402


def corrupt(raster: np.ndarray, kind: str, rng) -> np.ndarray:
    from PIL import Image, ImageFilter
    r = raster.astype(np.float32) / 255
    ys, xs = np.nonzero(r > 0.5)
    if kind == "erase":
        k = rng.integers(len(xs))
        cx, cy = xs[k], ys[k]
        yy, xx = np.mgrid[:r.shape[0], :r.shape[1]]
        d2 = (xx - cx) ** 2 + (yy - cy) ** 2
        ink = r > 0.5
        target = 0.15 * ink.sum()
        for rad in range(2, 64):
            if (ink & (d2 <= rad * rad)).sum() >= target:
                break
        r = np.where(d2 <= rad * rad, 0.0, r)
    elif kind == "noise":
        m = rng.random(r.shape) < 0.06
        r = np.where(m, rng.integers(0, 2, r.shape).astype(np.float32), r)
    elif kind == "blur":
        im = Image.fromarray((r * 255).astype(np.uint8)).filter(ImageFilter.GaussianBlur(2))
        r = np.asarray(im, np.float32) / 255
    elif kind == "cut":
        ang = rng.uniform(0, np.pi)
        yy, xx = np.mgrid[:r.shape[0], :r.shape[1]]
        cx, cy = xs.mean(), ys.mean()
        dist = np.abs((xx - cx) * np.sin(ang) - (yy - cy) * np.cos(ang))
        r = np.where(dist < 2.5, 0.0, r)
    return np.clip(np.round(r * 255), 0, 255).astype(np.uint8)


KINDS = ("clean", "erase", "noise", "blur", "cut")
#: --combined: the issue-18 set, each a sequence of the damages above and below
COMBINED = ("salt-pepper", "erase+salt-pepper", "blur+specks", "cut+noise", "scan")


def damage(raster: np.ndarray, kind: str, rng) -> tuple[np.ndarray, float]:
    """``kind`` of KINDS or COMBINED: a uint8 raster (ink 255) damaged, seeded by ``rng``,
    and the rotation it was given (degrees, counter-clockwise on screen; 0 but for scans)."""
    if kind in KINDS:
        return corrupt(raster, kind, rng), 0.0
    r, angle = raster.copy(), 0.0
    for part in kind.split("+"):
        if part in KINDS:
            r = corrupt(r, part, rng)
        elif part == "salt-pepper":  # 1 % of pixels set to ink, 1 % cleared
            r = r.copy()
            r[rng.random(r.shape) < 0.01] = 255
            r[rng.random(r.shape) < 0.01] = 0
        elif part == "specks":  # 30 specks of 1-3 px
            r = r.copy()
            for _ in range(30):
                y, x = rng.integers(0, r.shape[0] - 3, 2)
                r[y:y + rng.integers(1, 4), x:x + rng.integers(1, 4)] = 255
        elif part == "scan":
            r, angle = _scan(r, rng)
        else:
            raise ValueError(part)
    return r, angle


def rotated(outline, angle: float):
    """A canvas outline turned as PIL's ``rotate(angle)`` turns the raster (about the
    canvas centre): the truth a rotated scan is scored against."""
    from glyphvec.geometry.outline import Outline
    th = np.radians(angle)
    c, s_ = np.cos(th), np.sin(th)

    def turn(p):
        x, y = p[..., 0] - 0.5, p[..., 1] - 0.5
        return np.stack([0.5 + x * c + y * s_, 0.5 - x * s_ + y * c], -1)
    return Outline([turn(k) for k in outline.contours])


def _scan(raster: np.ndarray, rng) -> np.ndarray:
    """A synthetic scan: a rotation of up to 3°, a light blur, uneven light on grey paper,
    dust, JPEG at quality 70; levels brought back to ink 0..255 as the reader does."""
    import io
    from PIL import Image, ImageFilter
    angle = float(rng.uniform(-3, 3))
    im = Image.fromarray(raster).rotate(angle, resample=Image.BICUBIC)
    im = im.filter(ImageFilter.GaussianBlur(float(rng.uniform(0.4, 1.0))))
    r = np.asarray(im, np.float32) / 255
    yy, xx = np.mgrid[:r.shape[0], :r.shape[1]] / r.shape[0]
    paper = 0.12 + 0.18 * (xx * rng.uniform(0, 1) + yy * rng.uniform(0, 1)) / 2
    r = paper + r * (0.9 - paper)
    for _ in range(12):  # dust
        y, x = rng.integers(0, r.shape[0] - 2, 2)
        r[y:y + 2, x:x + 2] = max(r[y, x], float(rng.uniform(0.5, 0.9)))
    buf = io.BytesIO()
    Image.fromarray((255 - r * 255).astype(np.uint8)).save(buf, format="JPEG", quality=70)
    from glyphvec.inputs.images import glyph_ink, normalise_ink
    ink = 1 - np.asarray(Image.open(io.BytesIO(buf.getvalue())), np.float32) / 255
    ink, _ = glyph_ink(normalise_ink(ink))
    return np.round(np.clip(ink, 0, 1) * 255).astype(np.uint8), angle


def sheet(shown, out: Path, name: str, tile: int = 128) -> None:
    """Rows: corruptions; per letter, the damaged raster and the repaired glyph."""
    from PIL import Image, ImageDraw
    from glyphvec.output.preview import paste_input_and_curves
    kinds = list(dict.fromkeys(k for k, *_ in shown))
    chars = list(dict.fromkeys(c for _, c, *_ in shown))
    head, left = 18, 48
    im = Image.new("RGB", (left + 2 * tile * len(chars), head + tile * len(kinds)), "white")
    d = ImageDraw.Draw(im)
    d.text((4, 3), f"{name}: damaged input | glyphvec repair", fill=(0, 0, 0))
    for kind, ch, r, cs, _ in shown:
        y = head + kinds.index(kind) * tile
        x = left + 2 * tile * chars.index(ch)
        paste_input_and_curves(im, d, r, cs, x, y, tile, points=False)
        d.line([(x, y), (x, y + tile)], fill=(200, 200, 200))
    for i, kind in enumerate(kinds):
        d.text((4, head + i * tile + tile // 2 - 6), kind, fill=(0, 0, 0))
    im.save(out)


def main():
    ap = face_args(10)
    ap.add_argument("--out", default=None,
                    help="also write the table to this file (e.g. docs/repair.md); it is "
                         "printed either way")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sheet", default=None,
                    help="PNG: the first face's --sheet-letters, each corruption (rows), the "
                         "damaged input beside glyphvec's repair (filled, with its curves)")
    ap.add_argument("--sheet-letters", default="AGKRS")
    ap.add_argument("--passes", type=int, default=None, help="default: glyphvec repair's")
    ap.add_argument("--local-passes", default=None,
                    help="repair.REPAIR_LOCAL_PASSES: the passes (0 the first) whose prior "
                         "takes a local correction, e.g. 0,4; 'none'")
    ap.add_argument("--gap-radius", type=float, default=None,
                    help="trace.GAP_RADIUS_PX (px at 128²; 1000: never fill from the prior)")
    ap.add_argument("--gap-grow", type=float, default=None, help="trace.GAP_GROW_PX")
    ap.add_argument("--json", default=None,
                    help="also write every glyph's errors: face, letter, condition, px of "
                         "each method (to find the glyphs behind a mean)")
    ap.add_argument("--combined", action="store_true",
                    help="the combined corruptions and the synthetic scans instead "
                         "(salt-pepper, erase+salt-pepper, blur+specks, cut+noise, scan)")
    ap.add_argument("--shifts", type=int, default=1, choices=sorted(SHIFTS),
                    help="the network on the picture moved by whole pixels, averaged "
                         "(vectorize --shifts)")
    args = ap.parse_args()
    for f in (args.out, args.json, args.sheet):  # refused before the run, not after it
        if f is not None and not os.access(Path(f).resolve().parent, os.W_OK):
            ap.error(f"cannot write {f}: its folder does not exist or is not writable")
    kinds = ("clean",) + COMBINED if args.combined else KINDS
    from glyphvec.apps import repair as apps
    from glyphvec.geometry import trace
    from glyphvec.apps.predict import Predictor
    if args.gap_radius is not None:
        trace.GAP_RADIUS_PX = args.gap_radius
    if args.gap_grow is not None:
        trace.GAP_GROW_PX = args.gap_grow
    passes = apps.REPAIR_PASSES if args.passes is None else args.passes
    if args.local_passes is not None:
        try:
            apps.REPAIR_LOCAL_PASSES = frozenset(
                () if args.local_passes == "none" else map(int, args.local_passes.split(",")))
        except ValueError:
            ap.error(f"--local-passes {args.local_passes!r}: pass numbers like 0,4, or 'none'")
    pred = Predictor(args.model, "cpu", shifts=args.shifts)
    rng = np.random.default_rng(args.seed)
    methods = ("glyphvec repair", "glyphvec network only", "potrace")
    err = {(m, k): [] for m in methods for k in kinds}
    clean = {k: [] for k in kinds}  # glyphvec repair: outline clean (geometry/structure.py)
    tmp = Path(tempfile.mkdtemp())
    t0 = time.time()
    items = faces_from(args)
    shown = []  # (kind, char, damaged raster, repaired curves) of the first face
    rows = []  # one per glyph and condition, for --json
    for n, (path, fi, loc) in enumerate(items):
        try:
            src = FontSource(path, fi, loc)
            S = [sample_glyph(src.glyph(c)) for c in pred.alphabet if src.has(c)]
        except Exception as e:
            print(f"{path}: skipped ({e})", file=sys.stderr)
            continue
        for kind in kinds:
            D = [(s.raster, 0.0) if kind == "clean" else damage(s.raster, kind, rng) for s in S]
            R = [d[0] for d in D]
            truths = [rotated(s.outline, a) if a else s.outline for s, (_, a) in zip(S, D)]
            tr, ch = [s.transform for s in S], [s.char for s in S]
            rep = apps.repair_batch(pred, R, tr, ch, passes=passes)
            net = pred.curves(R, ch, tr)
            if not shown or shown[0][4] == n:
                shown += [(kind, s.char, r, cs, n) for s, r, cs in zip(S, R, rep)
                          if s.char in args.sheet_letters]
            for s, t, r, cs, cs0 in zip(S, truths, R, rep, net):
                err[("glyphvec repair", kind)].append(score(t, cs.outline())["chamfer_px"])
                clean[kind].append(not problems(cs.outline()))
                err[("glyphvec network only", kind)].append(
                    score(t, cs0.outline())["chamfer_px"])
                o, _ = potrace_outline(r, 1, tmp)
                err[("potrace", kind)].append(score(t, o)["chamfer_px"]
                                              if o.contours else float("nan"))
                rows.append({"face": path.name, "letter": s.char, "condition": kind,
                             **{m: None if np.isnan(err[(m, kind)][-1]) else err[(m, kind)][-1]
                                for m in methods}})
        print(f"[{n + 1}/{len(items)}] {path.name}", file=sys.stderr)
    cmd = "python bench/repair.py " + " ".join(sys.argv[1:])
    lines = ["# Repair: damaged glyph images", "", f"Command: `{cmd}`", "",
             f"{len(err[('potrace', 'clean')])} glyphs × {len(kinds)} conditions, "
             f"{time.time() - t0:.0f} s on this project's 2-core CPU. Mean Chamfer px against "
             "the clean outline (docs/design.md, Metric); potrace: glyphs where it found no contour are "
             "left out of its mean.", "",
             "| method | " + " | ".join(kinds) + " | worst corrupted / clean |",
             "| --- |" + " --- |" * (len(kinds) + 1)]
    for stat in ("mean", "median"):
        f = np.nanmean if stat == "mean" else np.nanmedian
        for m in methods:
            v = [float(f(err[(m, k)])) for k in kinds]
            lines.append(f"| {m} ({stat}) | " + " | ".join(f"{x:.3f}" for x in v)
                         + f" | {max(v[1:]) / v[0]:.2f} |")
    lines.append("| glyphvec repair: clean outlines | " + " | ".join(
        f"{100 * np.mean(clean[k]):.1f} %" for k in kinds) + " | |")
    if args.out:
        Path(args.out).write_text("\n".join(lines) + "\n")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=0) + "\n")
    if args.sheet and shown:
        sheet(shown, Path(args.sheet), f"{items[shown[0][4]][0].name}")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
