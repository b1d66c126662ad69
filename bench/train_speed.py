"""Training speed on this machine: glyphs per second of a whole training step (a batch from
the dataset, the network, the loss, the optimizer: `glyphvec.model.training.make_train_step`,
exactly what `glyphvec train` runs) of the shipped configuration (the network of the
default model as its metadata gives it, with the `conv4` classifier that trains beside the
predictor; batch 32, the distance-field surface loss without the alignment term, as
docs/model-card.md),
for fp32 eager, bf16 (autocast + channels-last) eager, and both compiled, in one run,
each after warm-up.

    python bench/train_speed.py [--data DATASET] [--steps 20] [--no-compile] [--json]
    python bench/train_speed.py --levers [--threads 1]   # bf16 eager, issue 19's models

Without --data, a small dataset is built first from the DejaVu fonts (`glyphvec dataset
build`, 64² fields as the shipped model's) in a temporary folder.  --json prints one line:
a list of {"precision": "fp32"|"bf16", "compiled": bool, "glyphs_per_s": float}.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import torch  # noqa: E402

from glyphvec.geometry.frame import pixel_grid  # noqa: E402
from glyphvec.model.dataset import GlyphData  # noqa: E402
from glyphvec.model.network import GlyphNet, ModelConfig  # noqa: E402
from glyphvec.model.training import (Batches, TrainConfig, make_train_step,  # noqa: E402
                                     prepare_model)


def dataset(path: str | None) -> Path:
    if path:
        return Path(path)
    from click.testing import CliRunner
    from glyphvec.cli import main
    fonts = Path("/usr/share/fonts/truetype/dejavu")
    if not fonts.is_dir():
        raise SystemExit("no --data, and no DejaVu fonts to build one from")
    out = Path(tempfile.mkdtemp()) / "ds"
    r = CliRunner().invoke(main, ["-q", "dataset", "build", str(fonts), "-o", str(out),
                                  "--field-res", "64"])
    if r.exit_code:
        raise SystemExit(r.output)
    return out


#: the model options measured as issue 19's levers (docs/training.md), by label
LEVERS = {
    "one-hot (ModelConfig's defaults; the default model until 2026-12-17)": {},
    "(b) --pool keypoints": {"pool": "keypoints"},
    "(c) --condition film": {"condition": "film"},
    "(e) --width 48,96,192,256 --blocks 1,2,2,1": {"widths": (48, 96, 192, 256),
                                                   "blocks": (1, 2, 2, 1)},
    "(c)+(e)": {"condition": "film", "widths": (48, 96, 192, 256), "blocks": (1, 2, 2, 1)},
    "(c)+(e) narrower: 48,96,160,224": {"condition": "film", "widths": (48, 96, 160, 224),
                                        "blocks": (1, 2, 2, 1)},
    "(d) --passes 2": {"passes": 2},
}


def shipped_options() -> dict:
    """The shipped predictor's network options, from the default model's metadata; the
    classifier is the `conv4` one that trains beside it (the shipped file's own is trained
    alone, by `glyphvec train-classifier`)."""
    import dataclasses

    from glyphvec.apps.predict import DEFAULT_MODEL
    from glyphvec.model.network import load_weights
    d = dataclasses.asdict(load_weights(DEFAULT_MODEL).cfg)
    del d["alphabet"]
    d.update(classifier=True, classifier_arch="conv4")
    return d


def measure(data: GlyphData, precision: str, compiled: bool, steps: int, warm: int,
            model: dict | None = None, label: str = "") -> float:
    torch.manual_seed(0)
    cfg = TrainConfig(alignment=False, precision=precision, compile=compiled,
                      model=ModelConfig(alphabet=data.alphabet, **(model or {})))
    res = int(data.meta["field_res"])
    grid = torch.tensor(pixel_grid(res))
    model = GlyphNet(cfg.model)
    model.train()
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    batches = Batches(data, cfg.batch, cfg.seed)
    step = make_train_step(cfg, prepare_model(model, cfg), opt, batches, grid, res, "cpu")
    t0 = time.perf_counter()
    for s in range(warm):
        step(s)
    t_warm = time.perf_counter() - t0
    t0 = time.perf_counter()
    for s in range(warm, warm + steps):
        step(s)
    dt = time.perf_counter() - t0
    print(f"{label or precision} {'compiled' if compiled else 'eager'}: warm-up {t_warm:.1f} s, "
          f"{1000 * dt / steps:.0f} ms a step", file=sys.stderr)
    return cfg.batch * steps / dt


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default=None)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--warm", type=int, default=3)
    ap.add_argument("--no-compile", action="store_true")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--levers", action="store_true",
                    help="ms a step of each lever model (bf16, eager) instead")
    ap.add_argument("--threads", type=int, default=0, help="torch threads (0: default)")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    data = GlyphData(dataset(args.data), "train")
    if args.levers:
        print("| model | ms a step (batch 32, bf16) |\n| --- | --- |")
        for label, kw in LEVERS.items():
            gps = measure(data, "bf16", False, args.steps, args.warm, kw, label)
            print(f"| {label} | {1000 * 32 / gps:.0f} |")
        return
    rows = []
    shipped = shipped_options()
    for compiled in (False,) if args.no_compile else (False, True):
        for precision in ("fp32", "bf16"):
            gps = measure(data, precision, compiled, args.steps,
                          args.warm + (2 if compiled else 0), shipped)
            rows.append({"precision": precision, "compiled": compiled,
                         "glyphs_per_s": round(gps, 1)})
    if args.json:
        print(json.dumps(rows))
    else:
        print("| precision | compiled | glyphs/s |\n| --- | --- | --- |")
        for r in rows:
            print(f"| {r['precision']} | {r['compiled']} | {r['glyphs_per_s']} |")


if __name__ == "__main__":
    main()
