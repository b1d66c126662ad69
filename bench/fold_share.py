"""How often a model's own curves run back along themselves, beside the same curves refined
against the exact outline: the share of curves whose control point projects behind the
curve's start or past its end along its chord (what `glyphvec train --fold-weight`
penalises, glyphvec.model.losses.fold_loss), by more than 0.05 px and by more than 1 px at
128², and the mean of that distance.

    python bench/fold_share.py FONT... [--model M]

Only glyphs whose topology the refinement keeps are counted, so that curve k is the same
curve in both rows.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from glyphvec.apps.predict import Predictor  # noqa: E402
from glyphvec.apps.refine import refined  # noqa: E402
from glyphvec.constants import RES  # noqa: E402
from glyphvec.errors import GlyphvecError  # noqa: E402
from glyphvec.inputs.canvas import sample_letters  # noqa: E402
from glyphvec.inputs.fonts import FontSource  # noqa: E402
from glyphvec.model.losses import run_back_px  # noqa: E402


def backward_px(seg: np.ndarray) -> np.ndarray:
    """(N, 3, 2) quadratics on the canvas → (N,) how far each control point lies behind
    the start or past the end along the chord, px: losses.run_back_px, what
    losses.fold_loss squares."""
    return run_back_px(torch.from_numpy(np.asarray(seg, dtype=np.float64)), RES).numpy()


def summary(rows: dict[str, np.ndarray]) -> str:
    lines = ["| curves | count | behind an end > 0.05 px | > 1 px | mean px |",
             "| --- | --- | --- | --- | --- |"]
    for name, v in rows.items():
        lines.append(f"| {name} | {len(v)} | {int((v > 0.05).sum())} | {int((v > 1).sum())} | "
                     f"{v.mean() if len(v) else 0:.3f} |")
    return "\n".join(lines)


def run() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("fonts", nargs="+", type=Path)
    ap.add_argument("--model", default=None, help="weights file (default: the shipped model)")
    args = ap.parse_args()
    pred = Predictor(args.model, "cpu")
    got: dict[str, list] = {"network": [], "refined": []}
    for f in args.fonts:
        S, _ = sample_letters(FontSource(f), pred.alphabet)
        cur = pred.curves([s.raster for s in S], [s.char for s in S],
                          [s.transform for s in S], True)
        ref = refined(cur, [s.outline for s in S], None)
        for a, b in zip(cur, ref):
            if a.topology.loop_sizes == b.topology.loop_sizes:
                got["network"].append(backward_px(a.segments))
                got["refined"].append(backward_px(b.segments))
        print(f"{f.name}: done", file=sys.stderr)
    print(summary({k: np.concatenate(v) if v else np.zeros(0) for k, v in got.items()}))


def main() -> None:
    try:
        run()
    except GlyphvecError as e:  # a model or font that cannot be read: one line
        sys.exit(f"bench/fold_share.py: {e}")


if __name__ == "__main__":
    main()
