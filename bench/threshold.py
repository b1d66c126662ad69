"""The confidence below which a recognised letter is refused (docs/repair.md): the
classifier on held-out faces' capitals (the letters the model has) and on their lowercase
letters and digits that do not look like a capital (characters it has not: a b d e f g h i
j k m n p q r t y and 2–9), each rendered on the canvas as an image input is.  For each
threshold: recall (capitals accepted and right) and precision (accepted and right among
all accepted).

    python bench/threshold.py FONT...
"""
from __future__ import annotations

import argparse
import string
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from glyphvec.apps.predict import Predictor  # noqa: E402
from glyphvec.inputs.canvas import sample_letters  # noqa: E402
from glyphvec.inputs.fonts import FontSource  # noqa: E402

OTHERS = "abdefghijkmnpqrty23456789"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("fonts", nargs="+", type=Path)
    args = ap.parse_args()
    pred = Predictor()
    pos, neg = [], []  # (confidence, right)
    for f in args.fonts:
        src = FontSource(f)
        caps, _ = sample_letters(src, string.ascii_uppercase, report_missing=False)
        for s, (ch, conf) in zip(caps, pred.recognise([s.raster for s in caps])):
            pos.append((conf, ch == s.char))
        other, _ = sample_letters(src, OTHERS, report_missing=False)
        for s, (ch, conf) in zip(other, pred.recognise([s.raster for s in other])):
            neg.append((conf, False))
    pos, neg = np.array(pos), np.array(neg)
    print(f"{len(args.fonts)} faces: {len(pos)} capitals, {len(neg)} other characters; "
          f"capitals recognised right at any confidence: {pos[:, 1].mean():.3f}")
    print("| threshold | recall (capitals accepted and right) | precision (right among "
          "accepted) | other characters accepted |")
    print("| --- | --- | --- | --- |")
    for t in (0.0, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9):
        acc_p = pos[:, 0] >= t
        acc_n = neg[:, 0] >= t
        right = (acc_p & (pos[:, 1] > 0)).sum()
        accepted = acc_p.sum() + acc_n.sum()
        print(f"| {t:.1f} | {right / len(pos):.3f} | {right / max(accepted, 1):.3f} | "
              f"{acc_n.mean():.3f} |")


if __name__ == "__main__":
    main()
