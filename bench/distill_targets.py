"""How far a distill set's targets are from the network's own curves (docs/training.md,
lever (a)):

    python bench/distill_targets.py DATA NAME [--model M] [--rows 64] [--seed 0]

On ``--rows`` kept rows drawn at random: the median distance of each glyph's target points
from the network's points (px at 128²), the network's and the target's outline Chamfer to
the true outline (the dataset's samples), as 10th / 50th / 90th percentiles, and how many
of each are clean outlines (glyphvec.geometry.structure).
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def main() -> None:
    import torch
    from glyphvec.apps.predict import Predictor
    from glyphvec.constants import RES
    from glyphvec.geometry.curves import CurveSet
    from glyphvec.geometry.metrics import chamfer_to_samples_px
    from glyphvec.geometry.structure import problems
    from glyphvec.inputs.canvas import sample_glyph
    from glyphvec.inputs.fonts import FontSource
    from glyphvec.model.dataset import GlyphData
    ap = argparse.ArgumentParser()
    ap.add_argument("data", type=Path)
    ap.add_argument("name")
    ap.add_argument("--model", type=Path, default=None)
    ap.add_argument("--rows", type=int, default=64)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    d = GlyphData(args.data, "train", distill=args.name)
    pred = Predictor(args.model)
    valid = np.nonzero(np.asarray(d.distill[1]))[0]  # global rows with a target
    index = {int(g): i for i, g in enumerate(d.rows)}
    pick = np.random.default_rng(args.seed).choice(valid, min(args.rows, len(valid)),
                                                   replace=False)
    moved, net_err, tgt_err, net_clean, tgt_clean = [], [], [], 0, 0
    for g in pick:
        row = d.get(index[int(g)])
        ch, ref = d.alphabet[int(row["letter"])], d.faces[int(row["face"])]
        s = sample_glyph(FontSource(ref["file"], ref.get("face_index", 0),
                                    ref.get("location") or None).glyph(ch))
        net = pred.curves([s.raster], [ch], [s.transform], False)[0]  # as distill starts
        n = net.topology.n_curves
        tgt = CurveSet(row["target"][:n].astype(np.float64), net.topology)
        truth = torch.tensor(row["points"].astype(np.float32))
        moved.append(np.median(np.linalg.norm(row["target"][:n] - net.points, axis=-1)) * RES)
        net_err.append(chamfer_to_samples_px(truth, net.segments))
        tgt_err.append(chamfer_to_samples_px(truth, tgt.segments))
        net_clean += not problems(net.outline())
        tgt_clean += not problems(tgt.outline())

    def pct(a):
        return " / ".join(f"{v:.2f}" for v in np.percentile(a, [10, 50, 90]))
    k = len(pick)
    print(f"{args.name}: {k} rows")
    print(f"points moved from the network's, px: {pct(moved)}")
    print(f"network's outline to the truth, px: {pct(net_err)}")
    print(f"target's outline to the truth, px:  {pct(tgt_err)}")
    print(f"clean outlines: network {net_clean}/{k}, target {tgt_clean}/{k}")


if __name__ == "__main__":
    main()
