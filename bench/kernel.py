"""Time forward+backward of the training loss (surface + 0.01 alignment) on this machine.

    python bench/kernel.py --json

Batch 32 of 23-curve glyphs (the 'B' template, 15+4+4 curves, jittered as a network's
early predictions are) against the exact target field of the template itself, on 64² and
128² grids; the same for the naive broadcast baseline (all candidates materialised,
autograd through the root solver).  Medians of repeated runs; the first (compile) run is
excluded.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import torch  # noqa: E402

from glyphvec.geometry import fields  # noqa: E402
from glyphvec.model import losses  # noqa: E402
from glyphvec.geometry.curves import segments_from_points  # noqa: E402
from glyphvec.geometry.frame import pixel_grid  # noqa: E402
from glyphvec.model.templates import letter_templates  # noqa: E402


def make_batch(batch: int, jitter: float, seed: int = 0):
    t = letter_templates()["B"]
    pts = torch.tensor(t.curves.points, dtype=torch.float32)
    nxt = torch.tensor(t.topology.next_index())
    g = torch.Generator().manual_seed(seed)
    p = pts[None].repeat(batch, 1, 1, 1) + jitter * torch.randn(batch, *pts.shape, generator=g)
    return p.clamp(0, 1), nxt[None].repeat(batch, 1), pts, nxt


def loss_step(points, nxt, d_true, grid, res, dist):
    points = points.detach().requires_grad_()
    seg = segments_from_points(points, nxt)
    d = dist(seg, grid)
    loss = (losses.surface_loss(d, d_true, res) + 0.01 * losses.alignment_loss(d, d_true, res)).mean()
    loss.backward()
    return points.grad


def timeit(fn, reps: int) -> float:
    fn()  # warm-up (compilation, caches)
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        ts.append((time.perf_counter() - t0) * 1000)
    return statistics.median(ts)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--reps", type=int, default=7)
    ap.add_argument("--naive-reps", type=int, default=2)
    ap.add_argument("--grids", default="64,128")
    ap.add_argument("--jitter", type=float, default=0.02)
    args = ap.parse_args()
    out = []
    points, nxt, tpts, tnxt = make_batch(args.batch, args.jitter)
    for res in (int(r) for r in args.grids.split(",")):
        grid = torch.tensor(pixel_grid(res))
        tseg = segments_from_points(tpts[None], tnxt[None])
        d_true = fields.distance_field(tseg, grid).expand(args.batch, -1).contiguous()
        ours = timeit(lambda: loss_step(points, nxt, d_true, grid, res, fields.distance_field),
                      args.reps)
        naive = timeit(lambda: loss_step(points, nxt, d_true, grid, res, fields.naive_distance),
                       args.naive_reps)
        row = {"grid": res, "batch": args.batch, "curves": int(points.shape[1]),
               "ms": round(ours, 1), "naive_ms": round(naive, 1),
               "threads": torch.get_num_threads()}
        out.append(row)
        if not args.json:
            print(row, flush=True)
    if args.json:
        print(json.dumps(out))


if __name__ == "__main__":
    main()
