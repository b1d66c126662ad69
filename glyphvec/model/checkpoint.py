"""A run's checkpoint: ``RUN/resume.pt`` (weights, optimiser, step, RNG, data position, best
so far: plain tensors and numbers, loaded with ``torch.load(weights_only=True)`` and checked
against a digest) and ``RUN/model.safetensors`` (the weights for users, with the run's
settings in the metadata).  Both are written atomically, resume.pt first, so a kill at any
moment leaves a run that resumes exactly.  Shared by the predictor's and the classifier's
training (:mod:`glyphvec.model.loop`)."""
from __future__ import annotations

import hashlib
from pathlib import Path

import torch

from glyphvec.errors import GlyphvecError
from glyphvec.files import atomic_path, atomic_write_bytes, sha256_file
from glyphvec.model.network import weights_bytes
from glyphvec.model.runlog import truncate_log


def save_checkpoint(run: Path, model, opt, step: int, batches, cfg,
                    best: dict):
    """``resume.pt`` first (self-contained: weights, optimizer, step, RNG, data position),
    then ``model.safetensors`` (the weights for users).  Each is written atomically, and a
    kill between the two leaves a complete ``resume.pt`` to continue from."""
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


def load_checkpoint(run: Path, model, opt, batches, device) -> tuple[int, dict]:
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
        if not wpath.exists() or sha256_file(wpath) != state["weights_sha256"]:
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
    if not wpath.exists() or sha256_file(wpath) != state["weights_sha256"]:
        # killed between the two writes, or the weights file was changed: the resume
        # state is complete, so the weights file is rewritten from it
        atomic_write_bytes(wpath, weights_bytes(m, {"step": str(step)}))
    truncate_log(run, step)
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
            raise GlyphvecError("nothing to resume (no resume.pt)", run)
        return load_checkpoint(run, model, opt, sampler, device)
    if (run / "resume.pt").exists():
        raise GlyphvecError("holds a run already; use --resume to continue it or another --out",
                            run)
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


def resumed_settings(out: Path, config_cls, explicit: dict, what: str,
                     check=None) -> tuple[dict, dict]:
    """For a resume: the run's saved ``config.json`` and the ``config_cls`` fields to build
    its config from — the run's own values, except those in ``explicit`` (what the user
    gave again, e.g. more steps or another learning rate).  ``data``, ``out`` and
    ``model`` are left to the caller: a run trains in the --out it is given, wherever the
    folder was first made.  ``check(saved)`` may raise on a bad file."""
    import dataclasses
    import json
    try:
        saved = json.loads((out / "config.json").read_text())
        if check is not None:
            check(saved)
        names = {f.name for f in dataclasses.fields(config_cls)} - {"model", "data", "out"}
        kept = {k: v for k, v in saved.items() if k in names}
    except (ValueError, KeyError, TypeError, AttributeError) as e:
        raise GlyphvecError(f"not a glyphvec {what} ({str(e)[:80]})",
                            out / "config.json") from None
    kept.update(explicit)
    return saved, kept
