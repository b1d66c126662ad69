"""The network's forward pass of model files, alternated (docs/benchmarks.md):

    python bench/forward.py MODEL... --font FONT [--rounds 6] [--passes 5] [--threads 1]
                            [--whole-input]

The font's A–Z rasters are one batch; each round runs every model ``--passes`` times in
turn, after one warm-up pass each; prints each model's ms per glyph, the median of the
rounds and their range.  The letter classifier is not run (``classify=False``).
``--whole-input``: also each model with a local correction as it was computed before its
first layer was split by what the inputs are sampled for (``GlyphNet.local_reference``).
"""
from __future__ import annotations

import argparse
import copy
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("models", nargs="+", type=Path)
    ap.add_argument("--font", type=Path, required=True)
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--passes", type=int, default=5)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--whole-input", action="store_true",
                    help="also each model with the correction's first layer on its whole input")
    args = ap.parse_args()
    import torch
    from glyphvec.errors import GlyphvecError
    from glyphvec.inputs.canvas import sample_letters
    from glyphvec.inputs.fonts import FontSource
    from glyphvec.model.network import load_weights
    torch.set_num_threads(args.threads)
    try:
        models = [load_weights(m).eval() for m in args.models]
        names = [str(m) for m in args.models]
        if args.whole_input:
            for path, model in zip(args.models, list(models)):
                m = copy.deepcopy(model)
                m.local_reference = True
                models.append(m)
                names.append(f"{path} (first layer on the whole input)")
        alphabet = models[0].cfg.alphabet
        samples, _ = sample_letters(FontSource(args.font), alphabet)
    except GlyphvecError as e:  # a model or font that cannot be read: one line
        sys.exit(f"bench/forward.py: {e}")
    x = torch.from_numpy(np.stack([s.raster for s in samples]).astype(np.float32) / 255)[:, None]
    letters = torch.tensor([alphabet.index(s.char) for s in samples])
    ms = [[] for _ in models]
    with torch.inference_mode():
        for m in models:
            m(x, letters, classify=False)
        for _ in range(args.rounds):
            for k, m in enumerate(models):
                t0 = time.perf_counter()
                for _ in range(args.passes):
                    m(x, letters, classify=False)
                ms[k].append((time.perf_counter() - t0) / args.passes / len(samples) * 1e3)
    for path, r in zip(names, ms):
        print(f"{path}: median {statistics.median(r):.2f} ms per glyph "
              f"({min(r):.2f}–{max(r):.2f}), {len(samples)} glyphs a batch, "
              f"{args.threads} thread(s)")


if __name__ == "__main__":
    main()
