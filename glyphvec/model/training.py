"""Self-supervised training: ``glyphvec train --data DATA/ --out RUN/``.

Runs unchanged under ``torchrun --nproc_per_node=N`` (DDP; gloo on CPU, nccl on CUDA;
rank 0 does all I/O; each rank takes every N-th sample of the same permutation).

RUN/ holds ``model.safetensors`` (weights + config metadata), ``resume.pt`` (optimizer,
step, RNG and data position: plain tensors and numbers, loaded with
``torch.load(weights_only=True)``), ``log.csv``, ``loss.png`` and ``config.json``.  Both
checkpoint files are written atomically every ``ckpt_every`` steps and at exit;
``--resume`` continues with the same data order and the same template-weight schedule,
because the step is in the checkpoint.
"""
from __future__ import annotations

import json
import math
import os
import sys
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch

from glyphvec.model import losses
from glyphvec.model.augment import damage
from glyphvec.model.dataset import GlyphData
from glyphvec.geometry.fields import distance_field
from glyphvec.geometry.frame import pixel_grid
from glyphvec.errors import GlyphvecError
from glyphvec.files import atomic_write_text
from glyphvec.model.checkpoint import prepare_run_dir, save_checkpoint, start_or_resume
from glyphvec.model.loop import Sampler, Schedule, mix_seed, run_loop
from glyphvec.model.network import GlyphNet, ModelConfig, n_params, pick_device


@dataclass
class TrainConfig:
    data: str = ""
    out: str = ""
    steps: int = 20000  # optimisation steps
    batch: int = 32  # per process
    lr: float = 1e-4  # Adam
    loss: str = "df"  # "df" (distance fields, the paper's), "chamfer" (baseline) or "both"
    surface: bool = True
    alignment: bool = True
    align_weight: float = 0.01
    align_region: str = "grid"  # "grid" (the paper's whole grid) or "band" (near the outline)
    classify_weight: float = 0.01  # letter classifier cross-entropy (separate parameters)
    template_alpha: float = 10.0
    template_hold: int = 1500
    template_decay: float = 500.0
    ckpt_every: int = 500
    val_every: int = 1000
    val_samples: int = 512
    seed: int = 0
    device: str = "auto"
    threads: int = 0  # torch threads (0: torch's default)
    time_limit_min: float = 0.0  # stop (with a checkpoint) after this many minutes; 0: none
    lr_schedule: str = "constant"  # "constant" (the paper) or "cosine" (to lr/20 at `steps`)
    lr_from: int = 0  # the step where the cosine starts at `lr` (a fine-tune of a resumed run)
    damage: float = 0.0  # fraction of input rasters damaged (augment.damage); target stays clean
    damage_mix: float = 0.0  # of those, the fraction given a second damage on top
    # the network's arithmetic: "fp32", or "bf16" (autocast of the network's forward and
    # backward, channels-last tensors: bf16 matrix tiles (AMX) on a CPU that has them; the
    # weights, the optimizer and the loss stay fp32), or "auto": bf16 where it is measured
    # to win, fp32 elsewhere (`resolved_precision`). docs/benchmarks.md, training speed
    precision: str = "auto"
    distill: str = ""  # a self-distillation set of the dataset (glyphvec dataset distill)
    distill_weight: float = 1.0  # weight of the point loss to its targets (canvas units²)
    order_weight: float = 0.0  # with a local correction: weight of the loss on points it
    # moves back past their neighbours (losses.order_loss, px²); 0: none
    fold_weight: float = 0.0  # weight of the loss on curves whose control point lies
    # behind their start or past their end along the chord (losses.fold_loss, px²); 0: none
    iou_weight: float = 0.0  # weight of 1 − IoU of the curves' fill with the clean input
    # raster's coverage (losses.fill_iou, per glyph: the metric's IoU made smooth); 0: none
    thin_repeat: int = 1  # each epoch draws the glyphs of thin faces (a face's median stroke
    # under `thin_px` pixels of the raster, GlyphData.face_stroke_px) this many times; 1: once
    thin_px: float = 4.0
    thin_hollow: float = 0.0  # with thin_repeat: a thin face whose stroke reads more than
    # this many times wider with the rasters' holes filled (GlyphData.face_hollow_ratio) is
    # hollow, inline or ruled, not thin, and is drawn once; 0: every thin face repeated
    class_repeat: dict = field(default_factory=dict)  # {face class: K}: each epoch draws
    # the glyphs of faces of that class (faces.json's, GlyphData.face_class) K times, on top
    # of `thin_repeat` (a thin face of such a class K × thin_repeat times); {}: none
    compile: bool = False  # torch.compile the network (a one-off compile of ~40 s here)
    init: str = ""  # a new run starts from this model file's weights (network.grow_from)
    init_sha256: str = ""  # ... recorded by the run: which file it was
    freeze_first: bool = False  # hold the network fixed (as --init gave it) and train only
    # what sits on it: a second pass of its own, or the local correction
    model: ModelConfig = field(default_factory=ModelConfig)

    def to_dict(self) -> dict:
        """The settings as a run records them (config.json, the weights' metadata): no
        machine paths.  The dataset is named by its folder; the run folder is where the file
        lies (a resume takes both from its command line)."""
        d = asdict(self)
        d["data"] = Path(self.data).name
        d["init"] = Path(self.init).name if self.init else ""
        del d["out"]
        d["model"] = json.loads(self.model.to_json())
        return d


# The settings the shipped predictor was trained with up to step 38,000 (docs/model-card.md),
# for `glyphvec train --recipe shipped`: training fields, then the model's.  The run itself
# changed --steps and --damage on its way (warm restarts), and from step 38,000 on it was
# fine-tuned with --loss both on decays of their own (--lr-from; the last one's settings are
# runs/film-v2/config.json), so a single run with these settings is the recipe, not a copy
# of the shipped run.
SHIPPED_RECIPE = {
    "train": dict(lr=3e-4, lr_schedule="cosine", alignment=False, template_hold=100,
                  template_decay=100.0, damage=0.5, damage_mix=0.5),
    "model": dict(condition="film", widths=(48, 96, 160, 224), blocks=(1, 2, 2, 1)),
}


def lr_at(cfg: TrainConfig, step: int) -> float:
    """Learning rate at ``step``: constant, or cosine from ``lr`` at step ``lr_from`` down
    to ``lr/20`` at ``steps`` (``lr`` before ``lr_from``)."""
    if cfg.lr_schedule == "constant":
        return cfg.lr
    if cfg.lr_schedule != "cosine":
        raise GlyphvecError(f"lr schedule {cfg.lr_schedule!r}: 'constant' or 'cosine'")
    f = min(max(step - cfg.lr_from, 0) / max(cfg.steps - cfg.lr_from, 1), 1.0)
    return cfg.lr * (0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * f)))


class Batches(Sampler):
    """:class:`Sampler` over a dataset, collated into training batches."""

    def __init__(self, data: GlyphData, batch: int, seed: int, rank: int = 0, world: int = 1,
                 pool: np.ndarray | None = None):
        super().__init__(len(data), batch, seed, rank, world, pool)
        self.data = data

    def next(self):
        return collate([self.data.get(int(i)) for i in super().next()])


def thin_rows(data: GlyphData, below_px: float, hollow: float = 0.0) -> np.ndarray:
    """Per row, whether its face is thin: its stroke (:meth:`GlyphData.face_stroke_px`)
    under ``below_px``, and, with ``hollow`` > 0, its hollow ratio
    (:meth:`GlyphData.face_hollow_ratio`) at most ``hollow``: an outline or ruled face's
    rings and rules read thin, but its letters are not drawn with thin strokes."""
    width = data.face_stroke_px()
    thin = width < below_px
    if hollow > 0 and thin.any():
        thin &= data.face_hollow_ratio(where=thin, plain=width) <= hollow
    return thin


def thin_pool(data: GlyphData, repeat: int, below_px: float,
              hollow: float = 0.0) -> tuple[np.ndarray | None, int]:
    """The rows an epoch draws when thin faces' glyphs (:func:`thin_rows`) are drawn
    ``repeat`` times, and how many rows are thin; (None, 0) with ``repeat`` 1."""
    pool, _, n_thin = draw_pool(data, repeat, below_px, {}, hollow)
    return pool, n_thin


def draw_pool(data: GlyphData, thin_repeat: int, thin_px: float, class_repeat: dict,
              thin_hollow: float = 0.0) -> tuple[np.ndarray | None, np.ndarray, int]:
    """The rows an epoch draws, how many times each row is in it, and how many rows are of
    thin faces: a thin face's glyphs (:func:`thin_rows`) ``thin_repeat`` times, a face of
    class ``c`` ``class_repeat[c]`` times, the two multiplied.  The pool is every row once,
    then the rows drawn at least twice, then those drawn at least three times, ...: with
    thin faces alone, the pool ``--thin-repeat`` has always drawn from.  The pool is None
    when every row is drawn once."""
    if thin_repeat < 1:
        raise GlyphvecError(f"thin repeat {thin_repeat}: 1 or more")
    counts = np.ones(len(data), dtype=np.int64)
    n_thin = 0
    if thin_repeat > 1:
        thin = thin_rows(data, thin_px, thin_hollow)
        counts[thin] *= thin_repeat
        n_thin = int(thin.sum())
    if class_repeat:
        cls = data.face_class()
        for name, k in sorted(class_repeat.items()):
            if int(k) != k or k < 1:
                raise GlyphvecError(f"class repeat {name}={k}: a whole number, 1 or more")
            if not (cls == name).any():
                have = ", ".join(sorted({c or '""' for c in cls}))
                raise GlyphvecError(f"no training glyphs of class {name!r} (the data has "
                                    f"{have})", data.path)
            counts[cls == name] *= int(k)
    if counts.max() == 1:
        return None, counts, n_thin
    pool = np.concatenate([np.arange(len(data))] + [np.nonzero(counts >= j)[0]
                                                    for j in range(2, counts.max() + 1)])
    return pool, counts, n_thin


def collate(items: list[dict]) -> dict:
    out = {
        "image": torch.from_numpy(np.stack([it["raster"] for it in items])[:, None]).float() / 255,
        "field": torch.from_numpy(np.stack([it["field"] for it in items]).astype(np.float32)),
        "points": torch.from_numpy(np.stack([it["points"] for it in items]).astype(np.float32)),
        "letter": torch.from_numpy(np.stack([it["letter"] for it in items]).astype(np.int64)),
    }
    if "target" in items[0]:
        out["target"] = torch.from_numpy(np.stack([it["target"] for it in items]))
        out["target_valid"] = torch.tensor([it["target_valid"] for it in items])
    return out


PRECISIONS = ("auto", "fp32", "bf16")


def _has_amx() -> bool:
    """Whether this CPU has AMX tiles (torch's own CPU probe; False where torch lacks it)."""
    probe = getattr(torch.cpu, "_is_amx_tile_supported", None)
    try:
        return bool(probe()) if probe else False
    except RuntimeError:
        return False


def resolved_precision(precision: str, device) -> str:
    """The arithmetic a run's step uses: ``precision`` itself, or for "auto" bf16 on a CPU
    with AMX tiles (Sapphire Rapids: a whole step 1.8× fp32's) or a CUDA GPU with bf16, and
    fp32 elsewhere: a CPU without them (AVX2 only, an AMD EPYC here) emulates bf16, 5× slower
    than fp32 (docs/benchmarks.md).  A CPU with AVX512-BF16 but no AMX is not measured: fp32."""
    if precision not in PRECISIONS:
        raise GlyphvecError(f"precision {precision!r}: one of {', '.join(PRECISIONS)}")
    if precision != "auto":
        return precision
    if device.type == "cuda":
        return "bf16" if torch.cuda.is_bf16_supported() else "fp32"
    return "bf16" if device.type == "cpu" and _has_amx() else "fp32"


def prepare_model(model, cfg: TrainConfig):
    """The module the training step calls: ``model`` in channels-last memory for bf16, and
    compiled with ``cfg.compile``.  Weights stay ``model``'s own (fp32).  ``cfg.precision``
    is resolved ("fp32" or "bf16", not "auto": ``resolved_precision``)."""
    if cfg.precision not in ("fp32", "bf16"):
        raise GlyphvecError(f"precision {cfg.precision!r}: fp32 or bf16 (resolved)")
    if cfg.precision == "bf16":
        model.to(memory_format=torch.channels_last)
    return torch.compile(model) if cfg.compile else model


def forward(net, image, letter, precision: str = "fp32", classify=None) -> dict:
    """The network's outputs, in fp32 whatever ``precision`` ran it: with "bf16", under
    ``torch.autocast`` (bf16 convolutions and matrix products, fp32 where autocast keeps
    it), the input channels-last."""
    if precision != "bf16":
        return net(image, letter, classify=classify)
    with torch.autocast(device_type=image.device.type, dtype=torch.bfloat16):
        out = net(image.contiguous(memory_format=torch.channels_last), letter,
                  classify=classify)
    return _to_fp32(out)


def _to_fp32(out: dict) -> dict:
    return {k: _to_fp32(v) if isinstance(v, dict) else
            v.float() if torch.is_tensor(v) and v.is_floating_point() else v
            for k, v in out.items()}


def make_train_step(cfg: TrainConfig, net, opt, batches, grid, res: int, device,
                    rank: int = 0, world: int = 1):
    """One optimisation step (data, network, loss, optimizer) as training runs it; returns
    a function of the step number giving the loss terms."""
    def train_step(step: int) -> dict:
        if cfg.lr_schedule == "cosine":
            for g in opt.param_groups:
                g["lr"] = lr_at(cfg, step)
        b = batches.next()
        if cfg.iou_weight:  # the fill the curves must match is the clean glyph's
            b["clean"] = b["image"]
        if cfg.damage > 0:  # seeded by the step: a resumed run damages the same way
            gen = torch.Generator().manual_seed(mix_seed(cfg.seed, step) * world + rank)
            b["image"] = damage(b["image"], gen, cfg.damage, cfg.damage_mix)
        b = {k: v.to(device) for k, v in b.items()}
        out = forward(net, b["image"], b["letter"], cfg.precision)
        loss, terms = compute_loss(out, b, cfg, step, grid, res)
        if "first" in out and not cfg.freeze_first:  # two passes: the first is scored too
            first, _ = compute_loss(out["first"], b, cfg, step, grid, res)
            loss = loss + first
            terms["loss"] += first.item()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        return terms
    return train_step


# -- the loss ----------------------------------------------------------------------------
def compute_loss(out: dict, batch: dict, cfg: TrainConfig, step: int, grid: torch.Tensor,
                 res: int) -> tuple[torch.Tensor, dict]:
    """Total loss and its terms (floats) for one batch."""
    B = batch["field"].shape[0]
    terms = {}
    total = torch.zeros((), device=grid.device)
    d_true = batch["field"].reshape(B, -1)
    if cfg.loss in ("chamfer", "both"):
        ch = losses.chamfer_loss(out["segments"], out["mask"], batch["points"]).mean()
        terms["chamfer"] = ch.item()
        total = total + ch
    if cfg.loss in ("df", "both"):
        d_pred = distance_field(out["segments"], grid, strokes=out["strokes"],
                                valid=out["mask"])
        if cfg.surface:
            s = losses.surface_loss(d_pred, d_true, res).mean()
            terms["surface"] = s.item()
            total = total + s
        if cfg.alignment:
            a = losses.alignment_loss(d_pred, d_true, res, cfg.align_region).mean()
            terms["alignment"] = a.item()
            total = total + cfg.align_weight * a
    if cfg.distill and "target" in batch:  # self-distillation: points to refined targets
        m = out["mask"] & batch["target_valid"][:, None]
        d2 = ((out["points"] - batch["target"]) ** 2).sum((-1, -2))
        p = (d2 * m).sum() / m.sum().clamp(min=1)
        terms["distill"] = p.item()
        total = total + cfg.distill_weight * p
    if cfg.order_weight and "beneath" in out:
        o = losses.order_loss(out["points"], out["beneath"], out["next"], out["mask"], res)
        terms["order"] = o.item()
        total = total + cfg.order_weight * o
    if cfg.fold_weight:
        f = losses.fold_loss(out["segments"], out["mask"], res)
        terms["fold"] = f.item()
        total = total + cfg.fold_weight * f
    if cfg.iou_weight:
        u = (1.0 - losses.fill_iou(out["segments"], out["mask"],
                                   batch.get("clean", batch["image"]))).mean()
        terms["iou_loss"] = u.item()
        total = total + cfg.iou_weight * u
    w = losses.template_weight(step, cfg.template_alpha, cfg.template_hold, cfg.template_decay)
    t = losses.template_loss(out["points"], out["template"], out["mask"]).mean()
    terms["template"] = t.item()
    terms["template_w"] = w
    total = total + w * t
    if "letter_logits" in out:  # the classifier's parameters are its own: weight is cosmetic
        ce = torch.nn.functional.cross_entropy(out["letter_logits"], batch["letter"])
        terms["classify"] = ce.item()
        terms["accuracy"] = (out["letter_logits"].argmax(1) == batch["letter"]).float().mean().item()
        total = total + cfg.classify_weight * ce
    terms["loss"] = total.item()
    return total, terms


@torch.no_grad()
def validate(model, data: GlyphData, cfg: TrainConfig, grid, res, device, step) -> dict:
    """Mean loss terms and an approximate Chamfer error (px at 128²) on held-out families."""
    from glyphvec.geometry.metrics import chamfer_to_samples_px
    model.eval()
    n = min(cfg.val_samples, len(data))
    if n == 0:
        model.train()
        return {}
    idx = np.linspace(0, len(data) - 1, n).astype(int)
    sums: dict[str, float] = {}
    cham, fill = [], []
    for lo in range(0, n, 64):
        b = collate([data.get(int(i)) for i in idx[lo: lo + 64]])
        b = {k: v.to(device) for k, v in b.items()}
        out = model(b["image"], b["letter"], classify=True)
        _, terms = compute_loss(out, b, cfg, step, grid, res)
        for k, v in terms.items():
            sums[k] = sums.get(k, 0.0) + v * len(b["letter"])
        fill.extend(losses.fill_iou(out["segments"], out["mask"], b["image"]).tolist())
        segs = out["segments"].cpu().numpy()
        mask = out["mask"].cpu().numpy()
        for j in range(len(segs)):
            cham.append(chamfer_to_samples_px(b["points"][j].cpu(), segs[j][mask[j]]))
    model.train()
    res_ = {f"val_{k}": v / n for k, v in sums.items()}
    res_["val_chamfer_px"] = float(np.mean(cham))
    res_["val_iou"] = float(np.mean(fill))  # the fill's IoU with the raster (losses.fill_iou)
    return res_


def start_from(model: GlyphNet, cfg: TrainConfig) -> list[str]:
    """``model`` given the weights of the model file ``cfg.init`` (grown where the model
    has more parts: :func:`glyphvec.model.network.grow_from`); records the file's sha256 in
    ``cfg``.  Returns what was not copied as it was."""
    from glyphvec.files import sha256_file
    from glyphvec.model.network import grow_from, load_weights
    source = load_weights(cfg.init)
    try:
        notes = grow_from(model, source)
    except GlyphvecError as e:
        raise GlyphvecError(f"cannot start from it: {e.message}", cfg.init) from None
    cfg.init_sha256 = sha256_file(cfg.init)
    return notes


def train(cfg: TrainConfig, resume: bool = False, progress: bool = True) -> dict:
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    local = int(os.environ.get("LOCAL_RANK", "0"))
    device = pick_device(cfg.device)
    if world > 1:
        import torch.distributed as dist
        if device.type == "cuda":
            device = torch.device("cuda", local)
            torch.cuda.set_device(device)
        dist.init_process_group("nccl" if device.type == "cuda" else "gloo")
    # the step's arithmetic, resolved on this machine; config.json keeps what was asked
    # ("auto" follows the machine a resumed run lands on)
    precision = resolved_precision(cfg.precision, device)
    if cfg.threads:
        from glyphvec.geometry.fields import set_threads
        set_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    run = Path(cfg.out)
    data = GlyphData(Path(cfg.data), "train", cfg.distill or None)
    val = GlyphData(Path(cfg.data), "val")
    if len(data) == 0:
        raise GlyphvecError("no training glyphs", cfg.data)
    if data.alphabet != cfg.model.alphabet:
        if resume:
            raise GlyphvecError(f"dataset alphabet {data.alphabet!r} differs from the run's "
                                f"{cfg.model.alphabet!r}", cfg.data)
        cfg.model = replace(cfg.model, alphabet=data.alphabet)  # the model follows the data
    res = int(data.meta["field_res"])
    grid = torch.tensor(pixel_grid(res), device=device)
    model = GlyphNet(cfg.model)
    grown = start_from(model, cfg) if cfg.init and not resume else None
    if cfg.freeze_first:
        model.freeze_first()
    model = model.to(device)
    opt = torch.optim.Adam([p for p in model.parameters() if p.requires_grad], lr=cfg.lr)
    pool, _, n_thin = draw_pool(data, cfg.thin_repeat, cfg.thin_px, cfg.class_repeat,
                                cfg.thin_hollow)
    batches = Batches(data, cfg.batch, cfg.seed, rank, world, pool)
    if rank == 0:  # only once the inputs are known to be good: no empty folder on bad input
        prepare_run_dir(run)
    step, best = start_or_resume(run, resume, model, opt, batches, device)
    if resume:
        for g in opt.param_groups:  # a resumed run may be given another learning rate
            g["lr"] = cfg.lr
    if world > 1:
        from torch.nn.parallel import DistributedDataParallel as DDP
        model = DDP(model, device_ids=[device.index] if device.type == "cuda" else None)
    if rank == 0:
        atomic_write_text(run / "config.json", json.dumps(cfg.to_dict(), indent=1))
        print(f"glyphvec train: {len(data)} train / {len(val)} val glyphs, "
              f"{n_params(model)} parameters, device {device}, world {world}, "
              f"from step {step}", file=sys.stderr, flush=True)
        if cfg.thin_repeat > 1:
            hollow = (f" (not hollow: filled {cfg.thin_hollow:g}× wider at most)"
                      if cfg.thin_hollow > 0 else "")
            print(f"glyphvec train: {n_thin} glyphs of faces with strokes under "
                  f"{cfg.thin_px:g} px{hollow} drawn {cfg.thin_repeat}× an epoch of "
                  f"{batches.n}",
                  file=sys.stderr, flush=True)
        cls = data.face_class() if cfg.class_repeat else None
        for name, k in sorted(cfg.class_repeat.items()):
            n_cls = int((cls == name).sum())
            print(f"glyphvec train: {n_cls} glyphs of {name} faces drawn {k}× an epoch of "
                  f"{batches.n}", file=sys.stderr, flush=True)
        g = max(cfg.steps - step, 0) * cfg.batch * world  # over all processes
        if g:  # a run from step 0 (--init too) starts its seed's order at its beginning
            epochs = g / batches.n  # the draws of an epoch, thin faces' repeats counted
            print(f"glyphvec train: steps {step} to {cfg.steps} draw {g:,} glyphs, "
                  f"{epochs:.2f} epochs, in --seed {cfg.seed}'s order"
                  + (" from its start (another --seed draws other glyphs first)"
                     if step == 0 and epochs < 1 else ""), file=sys.stderr, flush=True)
        if grown is not None:
            print(f"glyphvec train: weights from {cfg.init} (sha256 {cfg.init_sha256[:12]})"
                  + "".join(f"\n  {n}" for n in grown), file=sys.stderr, flush=True)
    model.train()
    step_cfg = replace(cfg, precision=precision)
    if rank == 0:
        print(f"glyphvec train: precision {step_cfg.precision}"
              + (" (auto)" if cfg.precision == "auto" else ""), file=sys.stderr, flush=True)
        if step_cfg.precision == "bf16" and device.type == "cpu" and not _has_amx():
            print("glyphvec train: warning: bf16 on a CPU without AMX is emulated (about 5× "
                  "slower than fp32 on an AVX2 CPU); --precision auto picks fp32 here",
                  file=sys.stderr, flush=True)
    train_step = make_train_step(step_cfg, prepare_model(model, step_cfg), opt, batches,
                                 grid, res, device, rank, world)

    def validation(step: int, best: dict) -> tuple[dict, str | None]:
        metrics = validate(model.module if world > 1 else model, val, cfg, grid, res, device,
                           step)
        if "val_chamfer_px" not in metrics:
            return metrics, None
        best["last_val_chamfer_px"] = metrics["val_chamfer_px"]
        return metrics, f"step {step}: val Chamfer {metrics['val_chamfer_px']:.3f} px"

    try:
        return run_loop(run, Schedule(cfg.steps, cfg.val_every, cfg.ckpt_every,
                                      cfg.time_limit_min), step, best,
                        train_step=train_step, validate=validation,
                        checkpoint=lambda s, b: save_checkpoint(run, model, opt, s, batches,
                                                                cfg, b),
                        desc="train", progress=progress, main=rank == 0)
    finally:
        if world > 1:
            import torch.distributed as dist
            dist.destroy_process_group()
