"""The paper's ablations at one training budget: full model, --no-surface, --no-alignment,
--templates simple, --loss chamfer; then each scored on held-out sans-serif faces.

    python bench/ablations.py --data DATA --runs RUNS_DIR --steps 4000 --faces 60

Runs one after another (each resumable: a finished run is skipped, an interrupted one is
resumed), then writes ``docs/ablations.md`` with the command, steps, wall time and
Chamfer/IoU of every variant.  Every run uses the same steps, batch, lr and seed.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

#: Every variant: the default model's schedule (docs/training.md), no letter classifier.
COMMON = ["--template-hold", "100", "--template-decay", "100", "--lr-schedule", "cosine",
          "--no-classifier"]
VARIANTS = {
    "full": [],
    "no-surface": ["--no-surface"],
    "no-alignment": ["--no-alignment"],
    "simple-templates": ["--templates", "simple"],
    "chamfer": ["--loss", "chamfer"],
}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True)
    ap.add_argument("--runs", required=True)
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--lr", default="3e-4")
    ap.add_argument("--faces", type=int, default=60)
    ap.add_argument("--only", default=None, help="Comma-separated variants.")
    ap.add_argument("--threads", type=int, default=0, help="Per training run (0: default).")
    ap.add_argument("--out", default="docs/ablations.md")
    args = ap.parse_args()
    runs = Path(args.runs)
    names = args.only.split(",") if args.only else list(VARIANTS)
    rows = []
    for name in names:
        run = runs / name
        cmd = ["glyphvec", "-q", "train", "--data", args.data, "--out", str(run), "--steps",
               str(args.steps), "--lr", args.lr, "--val-every", str(args.steps),
               *COMMON, *VARIANTS[name]]
        if args.threads:
            cmd += ["--threads", str(args.threads)]
        done = False
        if (run / "resume.pt").exists():
            import torch
            st = torch.load(run / "resume.pt", map_location="cpu", weights_only=True)
            done = st["step"] >= args.steps
            cmd.append("--resume")
        t0 = time.time()
        if not done:
            print(" ".join(cmd), file=sys.stderr, flush=True)
            subprocess.run(cmd, check=True)
        wall = time.time() - t0
        res_file = run / "eval-val-sans.json"
        res_file.unlink(missing_ok=True)
        r = subprocess.run(["glyphvec", "-q", "eval", "--model", str(run / "model.safetensors"),
                            "--split", "val", "--data", args.data, "--class", "sans-serif",
                            "--limit", str(args.faces), "--no-refine", "--json", str(res_file)],
                           stdout=subprocess.DEVNULL)
        # exit 1 with the JSON written: a listed face had nothing to score (named on stderr)
        if r.returncode not in (0, 1) or not res_file.exists():
            sys.exit(f"bench/ablations.py: eval of {run} failed (exit {r.returncode})")
        m = json.loads(res_file.read_text())["mean"]
        rows.append((name, " ".join(VARIANTS[name]) or "(none)", m, wall if not done else None))
    lines = ["# Ablations", "",
             f"Same budget for every variant: {args.steps} steps, batch 32, Adam lr {args.lr}, "
             f"seed 0, `{' '.join(COMMON)}`, on `{args.data}`; scored with `glyphvec eval --split val --class "
             f"sans-serif --limit {args.faces}` (held-out families, one forward pass).", "",
             f"Command: `python bench/ablations.py --data {args.data} --runs {args.runs} "
             f"--steps {args.steps} --faces {args.faces}"
             + (f" --threads {args.threads}" if args.threads else "") + "`", "",
             "| variant | flags | Chamfer px | IoU | glyphs | training wall s |",
             "| --- | --- | --- | --- | --- | --- |"]
    for name, flags, m, wall in rows:
        lines.append(f"| {name} | `{flags}` | {m['chamfer_px']:.3f} | {m['iou']:.4f} | "
                     f"{m['glyphs']} | {f'{wall:.0f}' if wall is not None else 'earlier run'} |")
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
