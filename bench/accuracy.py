"""Accuracy against potrace, on the same glyphs and the same metric as ``glyphvec eval``.

    python bench/accuracy.py FONT... [--data DATA --split val --class sans-serif --faces 20]
                             [--tolerances 0.5,0.25] [--out docs/accuracy.md]

Methods, in one process: glyphvec network only, refined (default steps), adaptive at each
``--tolerances`` PX; potrace 1.16 (the Debian package, as a subprocess) on the thresholded
128² raster and on a 4× upsampled grey raster (bicubic, thresholded by potrace at 0.5).
Per method: mean Chamfer px and IoU (docs/design.md, Metric), segments per glyph (potrace: its
cubic and straight segments; glyphvec: quadratic curves), ms per glyph (glyphvec: model
loaded, per font batch / glyphs; potrace: subprocess wall time, start-up included).
Writes the markdown table and ``docs/accuracy.png`` (error against segments per glyph).
"""
from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from glyphvec.inputs.fonts import FontSource  # noqa: E402
from glyphvec.apps.evaluate import as_written  # noqa: E402
from glyphvec.geometry.metrics import score  # noqa: E402
from glyphvec.geometry.outline import QuadSegmentPen  # noqa: E402
from glyphvec.inputs.canvas import sample_glyph  # noqa: E402


def potrace_outline(ink: np.ndarray, upsample: int, tmp: Path):
    """potrace on ``ink`` (R, R) uint8 (255 = ink): (Outline in canvas units, segments)."""
    from fontTools.pens.cu2quPen import Cu2QuPen
    from fontTools.pens.recordingPen import RecordingPen
    from fontTools.pens.transformPen import TransformPen
    from fontTools.svgLib.path import parse_path
    from PIL import Image
    img = Image.fromarray(255 - ink)  # potrace traces black
    if upsample > 1:
        img = img.resize((ink.shape[1] * upsample, ink.shape[0] * upsample),
                         Image.Resampling.BICUBIC)
        src = tmp / "in.pgm"
    else:
        img = img.point(lambda v: 255 if v >= 128 else 0).convert("1")
        src = tmp / "in.pbm"
    img.save(src)
    out = tmp / "out.svg"
    subprocess.run(["potrace", "-b", "svg", "-k", "0.5", "--flat", "-o", str(out), str(src)],
                   check=True, capture_output=True)
    svg = out.read_text()
    m = re.search(r'translate\(([-\d.]+),([-\d.]+)\) scale\(([-\d.]+),([-\d.]+)\)', svg)
    tx, ty, sx, sy = (float(v) for v in m.groups())
    size = ink.shape[0] * upsample
    paths = re.findall(r'<path d="([^"]+)"', svg)
    pen = QuadSegmentPen()
    canvas = TransformPen(Cu2QuPen(pen, max_err=1e-4, all_quadratic=True),
                          (sx / size, 0, 0, sy / size, tx / size, ty / size))
    n_seg = 0
    for d in paths:
        rec = RecordingPen()
        parse_path(d, rec)
        n_seg += sum(op in ("lineTo", "curveTo", "qCurveTo") for op, _ in rec.value)
        rec.replay(canvas)
    return pen.outline(), n_seg


def faces_from(args):
    items = [(Path(f), 0, None) for f in args.fonts]
    if args.data:
        faces = json.loads((Path(args.data) / "faces.json").read_text())["faces"]
        dups = set(json.loads((Path(args.data) / "index.json").read_text())
                   .get("duplicate_faces", []))
        sel = [(Path(f["file"]), f["face_index"], f["location"] or None)
               for k, f in enumerate(faces) if f["split"] == args.split and k not in dups
               and (not args.cls or f["cls"] == args.cls)]
        if args.faces and len(sel) > args.faces:
            sel = [sel[int(i)] for i in np.linspace(0, len(sel) - 1, args.faces)]
        items += sel
    return items


def face_args(faces: int) -> argparse.ArgumentParser:
    """The options that pick the glyphs (what ``faces_from`` reads), shared by the benches."""
    ap = argparse.ArgumentParser()
    ap.add_argument("fonts", nargs="*")
    ap.add_argument("--data")
    ap.add_argument("--split", default="val")
    ap.add_argument("--class", dest="cls", default="sans-serif")
    ap.add_argument("--faces", type=int, default=faces)
    ap.add_argument("--model", default=None)
    return ap


def main():
    ap = face_args(20)
    ap.add_argument("--tolerances", default="0.5,0.25")
    ap.add_argument("--out", default="docs/accuracy.md")
    args = ap.parse_args()
    if not shutil.which("potrace"):
        sys.exit("bench/accuracy.py: potrace is not installed (apt-get install potrace)")
    from glyphvec.apps.predict import Predictor
    from glyphvec.apps.refine import refined
    pred = Predictor(args.model, "cpu")
    tols = [float(t) for t in args.tolerances.split(",") if t]
    methods = ["network", "refined"] + [f"adaptive {t:g} px" for t in tols] + [
        "potrace 128² threshold", "potrace 4× grey"]
    acc = {m: {"chamfer": [], "iou": [], "segs": [], "s": 0.0} for m in methods}
    tmp = Path(tempfile.mkdtemp())
    items = faces_from(args)
    t_start = time.time()
    for k, (path, fi, loc) in enumerate(items):
        try:
            src = FontSource(path, fi, loc)
            S = [sample_glyph(src.glyph(c)) for c in pred.alphabet if src.has(c)]
        except Exception as e:  # a broken face is reported, the others go on
            print(f"{path}: skipped ({e})", file=sys.stderr)
            continue
        if not S:
            continue
        t0 = time.perf_counter()
        net = pred.curves([s.raster for s in S], [s.char for s in S], [s.transform for s in S])
        t_net = time.perf_counter() - t0
        runs = {"network": (net, t_net)}
        start = net
        if pred.model.cfg.local:  # a polish starts beneath the correction, as vectorize's
            t0 = time.perf_counter()
            start = pred.curves([s.raster for s in S], [s.char for s in S],
                                [s.transform for s in S], False)
            t_net = time.perf_counter() - t0
        t0 = time.perf_counter()
        runs["refined"] = (refined(start, [s.outline for s in S], None), t_net +
                           time.perf_counter() - t0)
        for t in tols:
            t0 = time.perf_counter()
            ad = refined(start, [s.outline for s in S], None, t)
            runs[f"adaptive {t:g} px"] = (ad, t_net + time.perf_counter() - t0)
        for m, (curves, secs) in runs.items():
            for s, cs in zip(S, curves):
                sc = score(s.outline, as_written(cs.outline()))
                acc[m]["chamfer"].append(sc["chamfer_px"])
                acc[m]["iou"].append(sc["iou"])
                acc[m]["segs"].append(cs.topology.n_curves)
            acc[m]["s"] += secs
        for m, up in (("potrace 128² threshold", 1), ("potrace 4× grey", 4)):
            for s in S:
                t0 = time.perf_counter()
                o, n = potrace_outline(s.raster, up, tmp)
                acc[m]["s"] += time.perf_counter() - t0
                sc = score(s.outline, o)
                acc[m]["chamfer"].append(sc["chamfer_px"])
                acc[m]["iou"].append(sc["iou"])
                acc[m]["segs"].append(n)
        print(f"[{k + 1}/{len(items)}] {path.name}: refined "
              f"{np.mean(acc['refined']['chamfer']):.3f} px so far", file=sys.stderr)
    n = len(acc["network"]["chamfer"])
    rows = []
    for m in methods:
        a = acc[m]
        rows.append((m, float(np.mean(a["chamfer"])), float(np.median(a["chamfer"])),
                     float(np.mean(a["iou"])), float(np.mean(a["segs"])),
                     1000 * a["s"] / max(len(a["chamfer"]), 1)))
    cmd = "python bench/accuracy.py " + " ".join(sys.argv[1:])
    lines = ["# Accuracy: glyphvec against potrace", "",
             f"Command: `{cmd}`", "",
             f"{n} glyphs from {len(items)} faces; metric of docs/design.md, Metric at 128²; "
             f"{time.time() - t_start:.0f} s in all. Machine: this project's 2-core CPU.", "",
             "| method | Chamfer px (mean) | median | IoU | segments / glyph | ms / glyph |",
             "| --- | --- | --- | --- | --- | --- |"]
    for m, c, med, i, sg, ms in rows:
        lines.append(f"| {m} | {c:.3f} | {med:.3f} | {i:.4f} | {sg:.1f} | {ms:.1f} |")
    out = Path(args.out)
    out.write_text("\n".join(lines) + "\n\n![error against segments](accuracy.png)\n")
    plot(rows, out.with_suffix(".png"))
    print("\n".join(lines))


def plot(rows, path):
    """Mean Chamfer against segments per glyph; numbered points, legend on the right."""
    from PIL import Image, ImageDraw
    W, H, m, legend = 980, 420, 60, 330
    img = Image.new("RGB", (W, H), "white")
    d = ImageDraw.Draw(img)
    xs = [r[4] for r in rows]
    ys = [r[1] for r in rows]
    x1, y1 = max(xs) * 1.1, max(ys) * 1.1
    pw = W - legend - 2 * m

    def at(x, y):
        return m + x / x1 * pw, H - m - y / y1 * (H - 2 * m)
    d.rectangle([m, m, m + pw, H - m], outline=(160, 160, 160))
    for k, r in enumerate(rows, 1):
        x, y = at(r[4], r[1])
        col = (200, 60, 30) if r[0].startswith("potrace") else (30, 90, 200)
        d.ellipse([x - 4, y - 4, x + 4, y + 4], fill=col)
        d.text((x + 6, y - 12), str(k), fill=col)
        label = f"{k}  {r[0]}: {r[1]:.3f} px, {r[4]:.1f} segments".replace(
            "²", "^2").replace("×", "x")
        d.text((m + pw + 20, m + 18 * (k - 1)), label, fill=col)
    d.text((m, H - m + 10), f"segments per glyph (0 .. {x1:.0f})", fill=(0, 0, 0))
    d.text((m, 20), f"mean Chamfer px (0 .. {y1:.2f}), held-out glyphs at 128^2",
           fill=(0, 0, 0))
    img.save(path)


if __name__ == "__main__":
    main()
