"""Training the letter classifier on its own: ``glyphvec train-classifier``.

The classifier trained beside the predictor (``conv4``) saw each glyph exactly as stored and
stopped improving early (docs/training.md).  This run trains a larger residual
classifier (:class:`glyphvec.model.network.ResClassifier`) with augmentation that mimics what users
feed the recognition step (other stroke weights, slants, proportions, small offsets, blur,
noise, missing blobs), with only the classifier's parameters optimised: the predictor of
the ``--init`` model is copied unchanged, so RUN/model.safetensors is that model with a new
classifier.  ``glyphvec model combine`` puts the classifier on another predictor.

Checkpoints, resume (exact: the augmentation of step s is drawn from a generator seeded by
``(seed, s)``), the CSV log and the time limit are the shared loop's
(:mod:`glyphvec.model.loop`), as for ``glyphvec train``.
"""
from __future__ import annotations

import json
import math
import sys
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from glyphvec.errors import GlyphvecError
from glyphvec.files import atomic_write_text, sha256_file
from glyphvec.model.checkpoint import prepare_run_dir, save_checkpoint, start_or_resume
from glyphvec.model.dataset import GlyphData
from glyphvec.model.loop import Sampler, Schedule, mix_seed, run_loop
from glyphvec.model.network import GlyphNet, load_weights

SIDE = 64  # the classifiers' working resolution


@dataclass
class ClassifierTrainConfig:
    data: str
    out: str
    init: str  # the model whose predictor is kept
    arch: str = "res"
    steps: int = 6000
    batch: int = 128
    lr: float = 2e-3
    weight_decay: float = 5e-4
    label_smoothing: float = 0.1
    warmup: int = 200
    augment: bool = True
    ckpt_every: int = 500
    val_every: int = 1000
    seed: int = 0
    threads: int = 0
    time_limit_min: float = 0.0

    def to_dict(self) -> dict:
        """As a run records it (config.json): no machine paths.  The dataset by its folder's
        name, the --init model by its file name and SHA-256 (a resume finds it again from
        that, or is given --init); the run folder is where the file lies."""
        d = asdict(self)
        d["data"] = Path(self.data).name
        del d["out"]
        d["init"] = Path(self.init).name
        d["init_sha256"] = sha256_file(Path(self.init)) if Path(self.init).is_file() else None
        return d


def lr_at(cfg: ClassifierTrainConfig, step: int) -> float:
    """Linear warm-up (``warmup`` steps, at most a tenth of the run), then cosine to zero
    at ``steps``."""
    warm = min(cfg.warmup, cfg.steps // 10)
    if step < warm:
        return cfg.lr * (step + 1) / warm
    f = min((step - warm) / max(cfg.steps - warm, 1), 1.0)
    return cfg.lr * 0.5 * (1 + math.cos(math.pi * f))


def load_split(data: GlyphData) -> tuple[np.ndarray, np.ndarray]:
    """All rasters of a split pooled to 64² (uint8, N×64×64) and their letters (N,), read
    shard by shard, in the split's order."""
    rows = data.rows
    shard_of = np.searchsorted(data.offsets, rows, side="right") - 1
    rasters, letters, order = [], [], []
    for k in np.unique(shard_of):
        sel = np.nonzero(shard_of == k)[0]
        local = rows[sel] - data.offsets[k]
        sh = data.shards[k]
        r = np.asarray(sh["raster"][local])
        f = r.shape[-1] // SIDE
        r = r.reshape(len(r), SIDE, f, SIDE, f).mean((2, 4))
        rasters.append(np.rint(r).astype(np.uint8))
        letters.append(np.asarray(sh["letter"][local]).astype(np.int64))
        order.append(sel)
    if not order:
        return np.zeros((0, SIDE, SIDE), np.uint8), np.zeros(0, np.int64)
    inv = np.argsort(np.concatenate(order))
    return np.concatenate(rasters)[inv], np.concatenate(letters)[inv]


def augment(x: torch.Tensor, gen: torch.Generator) -> torch.Tensor:
    """Random affine (scale 0.85–1.1 per axis, rotation ±6°, shear ±0.2, shift ±2 px),
    then, each with probability 0.2–0.25: thicker or thinner strokes (3×3 max/min),
    blur, salt-and-pepper noise, a missing blob.  ``x`` (B, 1, 64, 64) in [0, 1]."""
    B = x.shape[0]

    def u(lo, hi, n=B):
        return lo + (hi - lo) * torch.rand(n, generator=gen)
    sx, sy = u(0.85, 1.1), u(0.85, 1.1)
    rot, shear = u(-6, 6) * math.pi / 180, u(-0.2, 0.2)
    tx, ty = u(-2, 2) * 2 / SIDE, u(-2, 2) * 2 / SIDE
    c, s = torch.cos(rot), torch.sin(rot)
    # output → input sampling matrix: R · Shear · diag(1/sx, 1/sy)
    a = torch.stack([torch.stack([c / sx, (c * shear - s) / sy, tx], -1),
                     torch.stack([s / sx, (s * shear + c) / sy, ty], -1)], 1)
    grid = F.affine_grid(a, list(x.shape), align_corners=False)
    x = F.grid_sample(x, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
    pick = torch.rand(5, B, generator=gen)
    thick = pick[0] < 0.25
    thin = (pick[0] >= 0.25) & (pick[0] < 0.45)
    dil = F.max_pool2d(x, 3, 1, 1)
    ero = -F.max_pool2d(-x, 3, 1, 1)
    x = torch.where(thick[:, None, None, None], dil, torch.where(thin[:, None, None, None],
                                                                  ero, x))
    blur = pick[1] < 0.2
    x = torch.where(blur[:, None, None, None], F.avg_pool2d(x, 3, 1, 1,
                                                            count_include_pad=False), x)
    noise = pick[2] < 0.2
    flip = torch.rand(x.shape, generator=gen) < 0.02
    salt = torch.rand(x.shape, generator=gen) < 0.5
    noisy = torch.where(flip, salt.to(x.dtype), x)
    x = torch.where(noise[:, None, None, None], noisy, x)
    erase = pick[3] < 0.2
    if erase.any():
        yy, xx = torch.meshgrid(torch.arange(SIDE), torch.arange(SIDE), indexing="ij")
        cx, cy, r = u(16, 48), u(16, 48), u(4, 9)
        blob = ((xx[None] - cx[:, None, None]) ** 2 + (yy[None] - cy[:, None, None]) ** 2
                < r[:, None, None] ** 2)[:, None]
        x = torch.where(erase[:, None, None, None] & blob, torch.zeros_like(x), x)
    return x.clamp(0, 1)


@torch.no_grad()
def accuracy(body, rasters: np.ndarray, letters: np.ndarray, batch: int = 512) -> float:
    """Top-1 accuracy of a classifier body on 64² uint8 rasters."""
    if len(rasters) == 0:
        return float("nan")
    was = body.training
    body.eval()
    hit = 0
    for lo in range(0, len(rasters), batch):
        x = torch.from_numpy(rasters[lo: lo + batch]).float()[:, None] / 255
        hit += int((body(x).argmax(1).numpy() == letters[lo: lo + batch]).sum())
    body.train(was)
    return hit / len(rasters)


def build_model(cfg: ClassifierTrainConfig):
    """The --init model with a fresh classifier of ``cfg.arch``; all else frozen."""
    if not Path(cfg.init).is_file():
        raise GlyphvecError("the --init model is not there (on --resume, pass --init with "
                            "where its file is now)", cfg.init)
    init = load_weights(cfg.init)
    mc = replace(init.cfg, classifier=True, classifier_arch=cfg.arch)
    model = GlyphNet(mc)
    keep = {k: v for k, v in init.state_dict().items() if not k.startswith("classifier.")}
    missing, unexpected = model.load_state_dict(keep, strict=False)
    assert not unexpected and all(k.startswith("classifier.") for k in missing)
    for name, p in model.named_parameters():
        p.requires_grad_(name.startswith("classifier."))
    return model


def resumed_init(saved: dict, default: Path) -> str:
    """The --init model of a classifier run resumed without --init: the shipped default
    model when the run started from a file with its SHA-256, else an error that asks for
    --init (the run records the file's name and hash, not where it lay)."""
    name, digest = saved.get("init"), saved.get("init_sha256")
    if digest is not None and default.is_file() and sha256_file(default) == digest:
        return str(default)
    if name and Path(name).is_absolute() and Path(name).is_file():
        return name  # a run recorded before config.json dropped machine paths
    raise GlyphvecError(f"the run started from the --init model {Path(str(name)).name} "
                        "(not the default model); pass --init with where that file is now")


def train_classifier(cfg: ClassifierTrainConfig, resume: bool = False,
                     progress: bool = True) -> dict:
    if cfg.threads:
        from glyphvec.geometry.fields import set_threads
        set_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    run = Path(cfg.out)
    data = GlyphData(Path(cfg.data), "train")
    if len(data) == 0:
        raise GlyphvecError("no training glyphs", cfg.data)
    model = build_model(cfg)
    if data.alphabet != model.cfg.alphabet:
        raise GlyphvecError(f"dataset alphabet {data.alphabet!r} differs from the model's "
                            f"{model.cfg.alphabet!r}", cfg.data)
    if int(data.meta["res"]) != model.cfg.res:
        raise GlyphvecError(f"rasters of {data.meta['res']}², the model takes "
                            f"{model.cfg.res}²", cfg.data)
    body = model.classifier.body if hasattr(model.classifier, "body") else None
    if body is None:
        raise GlyphvecError(f"classifier {cfg.arch!r} cannot be trained on its own; use 'res'")
    params = [p for p in model.parameters() if p.requires_grad]
    opt = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=cfg.weight_decay)
    tr_x, tr_y = load_split(data)
    va_x, va_y = load_split(GlyphData(Path(cfg.data), "val"))
    sampler = Sampler(len(tr_x), min(cfg.batch, len(tr_x)), cfg.seed)
    prepare_run_dir(run)  # only once the inputs are known to be good
    step, best = start_or_resume(run, resume, model, opt, sampler, "cpu")
    atomic_write_text(run / "config.json", json.dumps(cfg.to_dict(), indent=1))
    print(f"glyphvec train-classifier: {len(tr_x)} train / {len(va_x)} val glyphs, "
          f"{sum(p.numel() for p in params)} parameters trained, from step {step}",
          file=sys.stderr, flush=True)
    model.eval()  # the frozen predictor stays in eval mode; only the classifier trains
    model.classifier.train()

    def train_step(step: int) -> dict:
        for g in opt.param_groups:
            g["lr"] = lr_at(cfg, step)
        idx = sampler.next()
        x = torch.from_numpy(tr_x[idx]).float()[:, None] / 255
        y = torch.from_numpy(tr_y[idx])
        if cfg.augment:
            x = augment(x, torch.Generator().manual_seed(mix_seed(cfg.seed, step)))
        logits = body(x)
        loss = F.cross_entropy(logits, y, label_smoothing=cfg.label_smoothing)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        return {"loss": loss.item(), "classify": loss.item(),
                "accuracy": (logits.argmax(1) == y).float().mean().item()}

    def validation(step: int, best: dict) -> tuple[dict, str | None]:
        acc = accuracy(body, va_x, va_y)
        best["last_val_accuracy"] = acc
        return {"val_accuracy": acc}, f"step {step}: val accuracy {acc:.4f}"

    return run_loop(run, Schedule(cfg.steps, cfg.val_every, cfg.ckpt_every,
                                  cfg.time_limit_min), step, best,
                    train_step=train_step, validate=validation,
                    checkpoint=lambda s, b: save_checkpoint(run, model, opt, s, sampler, cfg, b),
                    desc="train-classifier", progress=progress)


