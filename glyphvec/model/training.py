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

import csv
import hashlib
import json
import math
import os
import signal
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch

from glyphvec.model import losses
from glyphvec.model.augment import damage
from glyphvec.model.dataset import GlyphData
from glyphvec.geometry.fields import distance_field
from glyphvec.geometry.frame import pixel_grid
from glyphvec.model.network import GlyphNet, ModelConfig, n_params


@dataclass
class TrainConfig:
    data: str = ""
    out: str = ""
    steps: int = 20000  # optimisation steps
    batch: int = 32  # per process
    lr: float = 1e-4  # Adam
    loss: str = "df"  # "df" (distance fields, the paper's) or "chamfer" (baseline)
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
    damage: float = 0.0  # fraction of input rasters damaged (augment.damage); target stays clean
    model: ModelConfig = field(default_factory=ModelConfig)

    def to_dict(self) -> dict:
        """The settings as a run records them (config.json, the weights' metadata): no
        machine paths.  The dataset is named by its folder; the run folder is where the file
        lies (a resume takes both from its command line)."""
        d = asdict(self)
        d["data"] = Path(self.data).name
        del d["out"]
        d["model"] = json.loads(self.model.to_json())
        return d


def lr_at(cfg: TrainConfig, step: int) -> float:
    """Learning rate at ``step``: constant, or cosine from ``lr`` down to ``lr/20``."""
    if cfg.lr_schedule == "constant":
        return cfg.lr
    if cfg.lr_schedule != "cosine":
        raise ValueError(f"lr schedule {cfg.lr_schedule!r}: 'constant' or 'cosine'")
    f = min(step / max(cfg.steps, 1), 1.0)
    return cfg.lr * (0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * f)))


def pick_device(name: str = "auto") -> torch.device:
    """``auto``: CUDA when available, else CPU; ``cpu``/``cuda``/``cuda:1`` force it."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    dev = torch.device(name)
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"--device {name}: CUDA is not available on this machine")
    return dev


# -- data --------------------------------------------------------------------------------
class Sampler:
    """Deterministic batches of indices into N items: epoch e uses permutation(seed, e)
    (this process's share of it under DDP); the position is (epoch, pos)."""

    def __init__(self, n: int, batch: int, seed: int, rank: int = 0, world: int = 1):
        self.n, self.batch, self.seed = n, batch, seed
        self.rank, self.world = rank, world
        self.epoch, self.pos = 0, 0
        self._perm = None

    def _permutation(self):
        if self._perm is None or self._perm[0] != self.epoch:
            g = torch.Generator().manual_seed(self.seed * 1000003 + self.epoch)
            p = torch.randperm(self.n, generator=g).numpy()[self.rank::self.world]
            self._perm = (self.epoch, p)
        return self._perm[1]

    def next(self) -> np.ndarray:
        perm = self._permutation()
        if self.pos + self.batch > len(perm):
            self.epoch, self.pos = self.epoch + 1, 0
            perm = self._permutation()
        idx = perm[self.pos: self.pos + self.batch]
        self.pos += self.batch
        return idx

    def state(self) -> dict:
        return {"epoch": self.epoch, "pos": self.pos}

    def load_state(self, s: dict):
        self.epoch, self.pos = int(s["epoch"]), int(s["pos"])


class Batches(Sampler):
    """:class:`Sampler` over a dataset, collated into training batches."""

    def __init__(self, data: GlyphData, batch: int, seed: int, rank: int = 0, world: int = 1):
        super().__init__(len(data), batch, seed, rank, world)
        self.data = data

    def next(self):
        return collate([self.data.get(int(i)) for i in super().next()])


def collate(items: list[dict]) -> dict:
    return {
        "image": torch.from_numpy(np.stack([it["raster"] for it in items])[:, None]).float() / 255,
        "field": torch.from_numpy(np.stack([it["field"] for it in items]).astype(np.float32)),
        "points": torch.from_numpy(np.stack([it["points"] for it in items]).astype(np.float32)),
        "letter": torch.from_numpy(np.stack([it["letter"] for it in items]).astype(np.int64)),
    }


# -- the loss ----------------------------------------------------------------------------
def compute_loss(out: dict, batch: dict, cfg: TrainConfig, step: int, grid: torch.Tensor,
                 res: int) -> tuple[torch.Tensor, dict]:
    """Total loss and its terms (floats) for one batch."""
    B = batch["field"].shape[0]
    terms = {}
    total = torch.zeros((), device=grid.device)
    d_true = batch["field"].reshape(B, -1)
    if cfg.loss == "chamfer":
        ch = losses.chamfer_loss(out["segments"], out["mask"], batch["points"]).mean()
        terms["chamfer"] = ch.item()
        total = total + ch
    else:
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
    from glyphvec.geometry.outline import sample_segments
    model.eval()
    n = min(cfg.val_samples, len(data))
    if n == 0:
        model.train()
        return {}
    idx = np.linspace(0, len(data) - 1, n).astype(int)
    sums: dict[str, float] = {}
    cham = []
    for lo in range(0, n, 64):
        b = collate([data.get(int(i)) for i in idx[lo: lo + 64]])
        b = {k: v.to(device) for k, v in b.items()}
        out = model(b["image"], b["letter"], classify=True)
        _, terms = compute_loss(out, b, cfg, step, grid, res)
        for k, v in terms.items():
            sums[k] = sums.get(k, 0.0) + v * len(b["letter"])
        segs = out["segments"].cpu().numpy()
        mask = out["mask"].cpu().numpy()
        for j in range(len(segs)):
            truth = b["points"][j].cpu().double()
            s = torch.tensor(segs[j][mask[j]], dtype=torch.float64)[None]
            t2p = distance_field(s, truth)[0].mean().item()
            ps = torch.tensor(sample_segments(segs[j][mask[j]], 512))
            p2t = _dist_to_polyline(ps, truth).mean().item()
            cham.append((t2p + p2t) * 128)
    model.train()
    res_ = {f"val_{k}": v / n for k, v in sums.items()}
    res_["val_chamfer_px"] = float(np.mean(cham))
    return res_


def _dist_to_polyline(p: torch.Tensor, pts: torch.Tensor) -> torch.Tensor:
    """Distance from points to the polyline through outline samples (contour jumps cut)."""
    a, b = pts[:-1], pts[1:]
    L = (b - a).norm(dim=1)
    keep = L < 4 * L.median()
    a, b = a[keep], b[keep]
    ab = b - a
    t = ((p[:, None] - a[None]) * ab[None]).sum(-1) / (ab * ab).sum(-1).clamp(min=1e-18)
    q = a[None] + t.clamp(0, 1)[..., None] * ab[None]
    return (p[:, None] - q).norm(dim=-1).min(1).values


# -- checkpoints -------------------------------------------------------------------------
def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def save_checkpoint(run: Path, model, opt, step: int, batches: Batches, cfg: TrainConfig,
                    best: dict):
    """``resume.pt`` first (self-contained: weights, optimizer, step, RNG, data position),
    then ``model.safetensors`` (the weights for users).  Each is written atomically, and a
    kill between the two leaves a complete ``resume.pt`` to continue from."""
    from glyphvec.files import atomic_path, atomic_write_bytes
    from glyphvec.model.network import weights_bytes
    m = model.module if hasattr(model, "module") else model
    blob = weights_bytes(m, {"train": cfg.to_dict(), "step": str(step)})
    state = {
        "format": "glyphvec-resume/2",
        "step": step,
        "data": batches.state(),
        "model": {k: v.detach().cpu().clone() for k, v in m.state_dict().items()},
        "optimizer": opt.state_dict(),
        "rng_cpu": torch.get_rng_state(),
        "weights_sha256": hashlib.sha256(blob).hexdigest(),
        "best": best,
    }
    if torch.cuda.is_available():
        state["rng_cuda"] = torch.cuda.get_rng_state_all()
    state["digest"] = _state_digest(state)
    with atomic_path(run / "resume.pt", ".pt") as tmp:
        torch.save(state, tmp)
    atomic_write_bytes(run / "model.safetensors", blob)


def load_checkpoint(run: Path, model, opt, batches: Batches, device) -> tuple[int, dict]:
    from glyphvec.errors import GlyphvecError
    rpath = run / "resume.pt"
    try:
        state = torch.load(rpath, map_location="cpu", weights_only=True)
    except Exception as e:
        raise GlyphvecError(f"damaged or foreign checkpoint, refused ({str(e)[:120]})",
                            rpath) from None
    if not isinstance(state, dict) or "weights_sha256" not in state:
        raise GlyphvecError("not a glyphvec resume state", rpath)
    if "digest" in state and state["digest"] != _state_digest(state):
        raise GlyphvecError("damaged checkpoint (checksum differs), refused", rpath)
    m = model.module if hasattr(model, "module") else model
    wpath = run / "model.safetensors"
    if "model" not in state:  # format 1: the weights live only in model.safetensors
        from safetensors.torch import load_file
        if not wpath.exists() or _sha256(wpath) != state["weights_sha256"]:
            raise GlyphvecError("weights do not match the resume state (checksum differs); "
                                "the checkpoint is damaged", wpath)
        state["model"] = load_file(str(wpath))
    try:
        m.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
    except (RuntimeError, ValueError, KeyError) as e:
        raise GlyphvecError(f"checkpoint does not fit this model ({str(e)[:120]})",
                            rpath) from None
    batches.load_state(state["data"])
    torch.set_rng_state(state["rng_cpu"])
    if "rng_cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["rng_cuda"])
    step = int(state["step"])
    if not wpath.exists() or _sha256(wpath) != state["weights_sha256"]:
        # killed between the two writes, or the weights file was changed: the resume
        # state is complete, so the weights file is rewritten from it
        from glyphvec.files import atomic_write_bytes
        from glyphvec.model.network import weights_bytes
        atomic_write_bytes(wpath, weights_bytes(m, {"step": str(step)}))
    _truncate_log(run, step)
    return step, dict(state.get("best", {}))


def prepare_run_dir(run: Path) -> None:
    """Create a run folder; drop temporaries of a run killed mid-write."""
    run.mkdir(parents=True, exist_ok=True)
    for stale in run.glob(".*.tmp*"):
        if stale.is_file():
            stale.unlink()


def start_or_resume(run: Path, resume: bool, model, opt, sampler, device) -> tuple[int, dict]:
    """Step and best-so-far of a run: from its checkpoint with ``resume``, else (0, {}) —
    refusing to start over a folder that holds a run, or to resume one that holds none."""
    if resume:
        if not (run / "resume.pt").exists():
            raise ValueError(f"{run}: nothing to resume (no resume.pt)")
        return load_checkpoint(run, model, opt, sampler, device)
    if (run / "resume.pt").exists():
        raise ValueError(f"{run}: holds a run already; use --resume to continue it or "
                         f"another --out")
    return 0, {}


def _state_digest(state) -> str:
    """sha256 over every tensor's bytes and every other value of a resume state (all but
    its own ``digest``), in a fixed order: torch.load does not check the zip's CRCs."""
    h = hashlib.sha256()

    def walk(x):
        if isinstance(x, torch.Tensor):
            t = x.detach().cpu().contiguous()
            h.update(f"T{t.dtype}{tuple(t.shape)}".encode())
            h.update(t.reshape(-1).view(torch.uint8).numpy().tobytes() if t.numel() else b"")
        elif isinstance(x, dict):
            for k in sorted(x, key=str):
                if k != "digest":
                    h.update(f"K{k!s}".encode())
                    walk(x[k])
        elif isinstance(x, (list, tuple)):
            h.update(f"L{len(x)}".encode())
            for v in x:
                walk(v)
        else:
            h.update(f"V{x!r}".encode())
    walk(state)
    return h.hexdigest()


def _truncate_log(run: Path, step: int) -> None:
    """Drop log rows past the checkpoint (written after it, before a kill)."""
    path = run / "log.csv"
    if not path.exists():
        return
    lines = path.read_text().splitlines(keepends=True)
    keep = lines[:1] + [ln for ln in lines[1:] if int(ln.split(",", 1)[0]) <= step]
    if len(keep) != len(lines):
        from glyphvec.files import atomic_write_text
        atomic_write_text(path, "".join(keep))


# -- logs --------------------------------------------------------------------------------
LOG_FIELDS = ["step", "time_s", "loss", "surface", "alignment", "chamfer", "template",
              "template_w", "classify", "accuracy", "val_loss", "val_surface", "val_alignment",
              "val_chamfer", "val_chamfer_px", "val_accuracy"]


def append_log(run: Path, row: dict):
    path = run / "log.csv"
    new = not path.exists()
    with open(path, "a", newline="") as f:
        w = csv.DictWriter(f, LOG_FIELDS, extrasaction="ignore")
        if new:
            w.writeheader()
        w.writerow(row)


def plot_log(run: Path):
    """loss.png: training loss (log scale) and validation Chamfer px against step."""
    from PIL import Image, ImageDraw
    from glyphvec.files import atomic_path
    path = run / "log.csv"
    if not path.exists():
        return
    rows = list(csv.DictReader(open(path)))
    W, H, m = 900, 420, 50
    img = Image.new("RGB", (W, H), "white")
    d = ImageDraw.Draw(img)

    def series(key):
        return [(float(r["step"]), float(r[key])) for r in rows if r.get(key) not in ("", None)]
    tr = [(s, math.log10(max(v, 1e-12))) for s, v in series("loss")]
    va = series("val_chamfer_px")
    if not tr:
        return
    smax = max(s for s, _ in tr) or 1
    for k, (pts, col, label) in enumerate(((tr, (30, 90, 200), "log10 train loss"),
                                          (va, (200, 60, 30), "val Chamfer px"))):
        if len(pts) < 1:
            continue
        lo, hi = min(v for _, v in pts), max(v for _, v in pts)
        hi = hi if hi > lo else lo + 1
        xy = [(m + (s / smax) * (W - 2 * m), H - m - (v - lo) / (hi - lo) * (H - 2 * m))
              for s, v in pts]
        if len(xy) > 1:
            d.line(xy, fill=col, width=2)
        d.text((m + k * 300, 10), f"{label}: {pts[-1][1]:.4g} ({lo:.3g}..{hi:.3g})", fill=col)
    d.rectangle([m, m, W - m, H - m], outline=(180, 180, 180))
    d.text((m, H - m + 8), f"step 0 .. {int(smax)}", fill=(0, 0, 0))
    with atomic_path(run / "loss.png", ".png") as tmp:
        img.save(tmp, format="PNG")


# -- main --------------------------------------------------------------------------------
class StopSignals:
    """SIGTERM and a first Ctrl-C ask a training loop to stop after the step it is taking,
    so the checkpoint it then writes is exact; a second Ctrl-C leaves at once (the last
    checkpoint written stays).  A SIGINT that the process was started ignoring (``nohup``,
    a background job) stays ignored.  ``restore()`` puts the previous handlers back."""

    def __init__(self):
        self.now = False
        sigs = [signal.SIGTERM]
        if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:
            sigs.append(signal.SIGINT)
        self._old = {s: signal.signal(s, self._on) for s in sigs}

    def _on(self, signum, frame):
        if signum == signal.SIGINT and self.now:
            raise KeyboardInterrupt
        if signum == signal.SIGINT:
            print("\nstopping after this step (Ctrl-C again to leave now)", file=sys.stderr)
        self.now = True

    def restore(self):
        for s, h in self._old.items():
            signal.signal(s, h)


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
    if cfg.threads:
        from glyphvec.geometry.fields import set_threads
        set_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    run = Path(cfg.out)
    data = GlyphData(Path(cfg.data), "train")
    val = GlyphData(Path(cfg.data), "val")
    if len(data) == 0:
        raise ValueError(f"{cfg.data}: no training glyphs")
    if data.alphabet != cfg.model.alphabet:
        if resume:
            raise ValueError(f"{cfg.data}: dataset alphabet {data.alphabet!r} differs from "
                             f"the run's {cfg.model.alphabet!r}")
        cfg.model = replace(cfg.model, alphabet=data.alphabet)  # the model follows the data
    res = int(data.meta["field_res"])
    grid = torch.tensor(pixel_grid(res), device=device)
    model = GlyphNet(cfg.model).to(device)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    batches = Batches(data, cfg.batch, cfg.seed, rank, world)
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
        from glyphvec.files import atomic_write_text
        atomic_write_text(run / "config.json", json.dumps(cfg.to_dict(), indent=1))
        print(f"glyphvec train: {len(data)} train / {len(val)} val glyphs, "
              f"{n_params(model)} parameters, device {device}, world {world}, "
              f"from step {step}", file=sys.stderr, flush=True)
    from tqdm import tqdm
    bar = tqdm(total=cfg.steps, initial=step, desc="train", unit="step", file=sys.stderr,
               disable=not progress or rank != 0, dynamic_ncols=True)
    t0 = time.time()
    model.train()
    stop = StopSignals()
    try:
        while step < cfg.steps and not stop.now:
            if cfg.time_limit_min and time.time() - t0 > 60 * cfg.time_limit_min:
                if rank == 0:
                    tqdm.write(f"time limit of {cfg.time_limit_min:g} min reached at step "
                               f"{step}; --resume continues", file=sys.stderr)
                break
            if cfg.lr_schedule == "cosine":
                for g in opt.param_groups:
                    g["lr"] = lr_at(cfg, step)
            b = batches.next()
            if cfg.damage > 0:  # seeded by the step: a resumed run damages the same way
                gen = torch.Generator().manual_seed((cfg.seed * 1000003 + step) * world + rank)
                b["image"] = damage(b["image"], gen, cfg.damage)
            b = {k: v.to(device) for k, v in b.items()}
            out = model(b["image"], b["letter"])
            loss, terms = compute_loss(out, b, cfg, step, grid, res)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            step += 1
            bar.update(1)
            if rank == 0:
                bar.set_postfix(loss=f"{terms['loss']:.4g}")
                row = {"step": step, "time_s": round(time.time() - t0, 2), **terms}
                if step % cfg.val_every == 0 or step == cfg.steps:
                    row.update(validate(model.module if world > 1 else model, val, cfg, grid,
                                        res, device, step))
                    if "val_chamfer_px" in row:
                        tqdm.write(f"step {step}: val Chamfer {row['val_chamfer_px']:.3f} px",
                                   file=sys.stderr)
                        best["last_val_chamfer_px"] = row["val_chamfer_px"]
                if step % 10 == 0 or "val_chamfer_px" in row:
                    append_log(run, row)
                if step % cfg.ckpt_every == 0:
                    save_checkpoint(run, model, opt, step, batches, cfg, best)
                    plot_log(run)
        # reached only between steps (a second Ctrl-C or an error leaves the last
        # checkpoint as it is: the state may be half-way through a step)
        if rank == 0:
            save_checkpoint(run, model, opt, step, batches, cfg, best)
            plot_log(run)
    finally:
        bar.close()
        stop.restore()
        if world > 1:
            import torch.distributed as dist
            dist.destroy_process_group()
    return {"step": step, "wall_s": time.time() - t0, **best}
