"""Throughput and peak memory of the batch commands on a large font collection.

    python bench/scale.py CORPUS_DIR [--faces 1000] [--jobs 2] [--what index,vectorize,dataset]

Picks ``--faces`` font files evenly spaced over the sorted list under CORPUS_DIR (symlinks
in a temporary folder), runs each command as a subprocess and samples the resident memory
of its whole process tree (parent and workers, from /proc) every 0.2 s. Prints a markdown
table for docs/benchmarks.md: faces, wall time, faces/s, peak RSS (sum over the tree).
``vectorize`` runs with ``--no-refine --format json`` (the batch machinery, not refinement,
whose cost is measured in docs/accuracy.md).
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from glyphvec.inputs.fonts import find_fonts  # noqa: E402


def tree_rss(pid: int) -> int:
    """Resident bytes of a process and all its descendants."""
    total, todo = 0, [pid]
    while todo:
        p = todo.pop()
        try:
            for line in open(f"/proc/{p}/status"):
                if line.startswith("VmRSS:"):
                    total += int(line.split()[1]) * 1024
            for t in Path(f"/proc/{p}/task").iterdir():
                kids = (t / "children").read_text().split()
                todo.extend(int(k) for k in kids)
        except (FileNotFoundError, ProcessLookupError, PermissionError):
            continue
    return total


def measure(cmd: list[str]) -> tuple[float, int, int]:
    t0 = time.time()
    # stderr to a file, not a pipe: a pipe nobody reads fills up and blocks the command
    with tempfile.TemporaryFile("w+") as log:
        p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=log, text=True)
        peak = 0
        while p.poll() is None:
            peak = max(peak, tree_rss(p.pid))
            time.sleep(0.2)
        log.seek(0)
        err = log.read()
    if p.returncode not in (0, 1):
        sys.exit(f"{' '.join(cmd)} failed:\n{err[-2000:]}")
    return time.time() - t0, peak, p.returncode


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("corpus")
    ap.add_argument("--faces", type=int, default=1000)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--what", default="index,vectorize")
    args = ap.parse_args()
    files = [f for f in find_fonts([args.corpus]) if f.suffix.lower() not in (".ttc", ".otc")]
    step = max(len(files) / args.faces, 1)
    pick = [files[int(i * step)] for i in range(min(args.faces, len(files)))]
    tmp = Path(tempfile.mkdtemp(prefix="glyphvec-scale-"))
    src = tmp / "fonts"
    src.mkdir()
    for i, f in enumerate(pick):
        (src / f"{i:05d}-{f.name}").symlink_to(f.resolve())
    rows = []
    for what in args.what.split(","):
        if what == "index":
            cmd = ["glyphvec", "-q", "index", str(src), "-o", str(tmp / "lib.gvidx"),
                   "--jobs", str(args.jobs)]
        elif what == "dataset":
            cmd = ["glyphvec", "-q", "dataset", "build", str(src), "-o", str(tmp / "ds"),
                   "--jobs", str(args.jobs)]
        else:
            cmd = ["glyphvec", "-q", "vectorize", str(src), "-o", str(tmp / "out"),
                   "--no-refine", "--format", "json", "--jobs", str(args.jobs)]
        wall, peak, rc = measure(cmd)
        rows.append((what, len(pick), wall, peak, rc))
    print(f"Command: `python bench/scale.py {' '.join(sys.argv[1:])}`\n")
    print("| command | faces | wall s | faces/s | peak RSS (tree) | exit |")
    print("| --- | --- | --- | --- | --- | --- |")
    for what, n, wall, peak, rc in rows:
        print(f"| {what} --jobs {args.jobs} | {n} | {wall:.0f} | {n / wall:.1f} | "
              f"{peak / 2**20:.0f} MiB | {rc} |")


if __name__ == "__main__":
    main()
