"""Exact neighbour search time on a synthetic index of N glyphs of one letter.

    python bench/search.py [--n 100000]
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from glyphvec.apps.library import Library  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=100000)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    lib = Library()
    for k in range(0, args.n, 1000):
        lib.add({"file": f"f{k}", "face_index": 0, "size": 0, "mtime": 0}, ["A"] * 1000,
                list(rng.random((1000, 19, 2, 2))), 92)
    lib.flush()
    q = rng.random((19, 2, 2))
    lib.search("A", q, 7)
    t = []
    for _ in range(20):
        t0 = time.perf_counter()
        lib.search("A", q, 7)
        t.append(time.perf_counter() - t0)
    print(f"{args.n} glyphs: {1000 * float(np.median(t)):.1f} ms per query (median of 20)")


if __name__ == "__main__":
    main()
