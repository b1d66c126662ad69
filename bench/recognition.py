"""Letter recognition accuracy of a model's classifier on a dataset split.

    python bench/recognition.py --data DATA [--split val] [--model M]

Every glyph of the split (held-out families for ``val``), rasters as stored in the
dataset; prints overall accuracy, accuracy per face class of the corpus manifest
(``decorative`` holds pictographic and ornamental faces), the accuracy on A–Z *letters*:
every glyph but those of the held-out faces listed in ``bench/not-letters.tsv``, whose A–Z
code points hold no Latin letters (syllabograms, hieroglyphs, tiles; checked by eye,
picture in docs/applications.md), the faces with most errors, the worst letters and the
most common confusions.
"""
from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True)
    ap.add_argument("--split", default="val")
    ap.add_argument("--model", default=None)
    ap.add_argument("--batch", type=int, default=256)
    args = ap.parse_args()
    from glyphvec.model.dataset import GlyphData
    from glyphvec.apps.predict import Predictor
    data = GlyphData(Path(args.data), args.split)
    pred = Predictor(args.model, "cpu")
    truth, guess, cls, face = [], [], [], []
    for lo in range(0, len(data), args.batch):
        items = [data.get(i) for i in range(lo, min(lo + args.batch, len(data)))]
        res = pred.recognise([it["raster"] for it in items])
        truth += [data.alphabet[int(it["letter"])] for it in items]
        guess += [c for c, _ in res]
        cls += [data.faces[int(it["face"])].get("cls") or "unlisted (PyPI)" for it in items]
        face += [int(it["face"]) for it in items]
    truth, guess, cls, face = np.array(truth), np.array(guess), np.array(cls), np.array(face)
    acc = float((truth == guess).mean())
    hit = truth == guess
    per = {c: float((guess[truth == c] == c).mean()) for c in sorted(set(truth))}
    worst = sorted(per.items(), key=lambda kv: kv[1])[:5]
    conf = Counter((t, g) for t, g in zip(truth, guess) if t != g).most_common(5)
    print(f"Command: `python bench/recognition.py {' '.join(sys.argv[1:])}`\n")
    print(f"{len(truth)} glyphs of split {args.split}: accuracy **{100 * acc:.2f}%**; "
          f"worst letters: " + ", ".join(f"{c} {100 * a:.1f}%" for c, a in worst)
          + "; most common confusions: " + ", ".join(f"{t}→{g} ×{n}" for (t, g), n in conf))
    print("\n| face class | glyphs | accuracy |\n| --- | --- | --- |")
    for c in sorted(set(cls)):
        print(f"| {c} | {int((cls == c).sum())} | {100 * hit[cls == c].mean():.2f}% |")
    listed = {line.split("\t")[0] for line in
              (Path(__file__).parent / "not-letters.tsv").read_text().splitlines()[1:] if line}
    letters = np.array([Path(data.faces[f]["file"]).name not in listed for f in face])
    print(f"| A–Z letters (not the {len(set(face[~letters].tolist()))} faces of "
          f"bench/not-letters.tsv) | {int(letters.sum())} | {100 * hit[letters].mean():.2f}% |")
    text = cls != "decorative"
    print(f"| all but decorative | {int(text.sum())} | {100 * hit[text].mean():.2f}% |")
    errors = Counter(face[~hit].tolist())
    print(f"\nFaces with the most errors ({len(errors)} faces have any; "
          f"{int((~hit).sum())} errors in all):\n")
    print("| face | class | errors / glyphs |\n| --- | --- | --- |")
    for f, n in errors.most_common(12):
        info = data.faces[f]
        name = f"{info.get('family', '?')} {info.get('style', '')}".strip()
        print(f"| {name} ({Path(info['file']).name}) | {info.get('cls') or 'PyPI'} | "
              f"{n} / {int((face == f).sum())} |")


if __name__ == "__main__":
    main()
