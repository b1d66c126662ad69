"""The one training loop, shared by the predictor (:mod:`glyphvec.model.training`) and the
letter classifier (:mod:`glyphvec.model.classifier`): deterministic batches, the time limit,
clean stops between steps, the CSV log, validation and checkpoints.

A run supplies what differs — one optimisation step, its validation, how it checkpoints —
as functions; the loop owns the order of events, which is what makes a resumed run repeat
exactly what an uninterrupted one does.
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from glyphvec.model.runlog import append_log, logged_time, plot_log
from glyphvec.model.signals import StopSignals

#: mixes a run's seed with a counter (an epoch, a step) into one generator seed
SEED_STRIDE = 1000003


def mix_seed(seed: int, k: int) -> int:
    """The generator seed for counter ``k`` of a run seeded ``seed`` (data order per epoch,
    damage and augmentation per step): reproducible, so a resumed run draws the same."""
    return seed * SEED_STRIDE + k


class Sampler:
    """Deterministic batches of indices into N items: epoch e uses permutation(seed, e)
    (this process's share of it under DDP); the position is (epoch, pos)."""

    def __init__(self, n: int, batch: int, seed: int, rank: int = 0, world: int = 1,
                 pool: np.ndarray | None = None):
        """``pool``: the item indices an epoch draws, some more than once (an item drawn
        K times an epoch is K entries); None: each of the ``n`` items once."""
        self.pool = None if pool is None else np.asarray(pool, dtype=np.int64)
        if self.pool is not None and len(self.pool) and not (
                0 <= self.pool.min() and self.pool.max() < n):
            raise ValueError(f"pool indices outside 0..{n - 1}")
        self.n = n if self.pool is None else len(self.pool)
        self.batch, self.seed = batch, seed
        self.rank, self.world = rank, world
        self.epoch, self.pos = 0, 0
        self._perm = None

    def _permutation(self):
        if self._perm is None or self._perm[0] != self.epoch:
            g = torch.Generator().manual_seed(mix_seed(self.seed, self.epoch))
            p = torch.randperm(self.n, generator=g).numpy()[self.rank::self.world]
            if self.pool is not None:
                p = self.pool[p]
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


@dataclass
class Schedule:
    """When the loop stops, validates and checkpoints (fields of both runs' configs)."""
    steps: int
    val_every: int
    ckpt_every: int
    time_limit_min: float = 0.0


def run_loop(run: Path, when: Schedule, step: int, best: dict, *,
             train_step: Callable[[int], dict],
             validate: Callable[[int, dict], tuple[dict, str | None]],
             checkpoint: Callable[[int, dict], None],
             desc: str, progress: bool = True, main: bool = True) -> dict:
    """Train from ``step`` to ``when.steps``.

    ``train_step(step)`` takes one optimisation step and returns its logged terms (with
    ``loss``); ``validate(step, best)`` returns held-out metrics and a line to print (or
    ``({}, None)``), updating ``best``; ``checkpoint(step, best)`` writes the checkpoint.
    Every 10 steps, at each validation and at a stop a row goes to ``RUN/log.csv``; every
    ``ckpt_every`` steps and at the end, a checkpoint and ``RUN/loss.png``; a row's
    ``time_s`` goes on from the log's last one on a resume: the run's training time over
    all its sessions.  SIGTERM or a first Ctrl-C stop after the step being taken (the
    checkpoint is then exact); the time limit stops between steps.  ``main``: this process
    does the I/O (rank 0 under DDP).
    Returns ``{"step", "wall_s", **best}``."""
    from tqdm import tqdm
    bar = tqdm(total=when.steps, initial=step, desc=desc, unit="step", file=sys.stderr,
               disable=not progress or not main, dynamic_ncols=True)
    t0 = time.time()
    before = logged_time(run) if step > 0 and main else 0.0
    stop = StopSignals()
    row, logged = None, step  # the last step's row, and the last step with a row in the log
    try:
        while step < when.steps and not stop.now:
            if when.time_limit_min and time.time() - t0 > 60 * when.time_limit_min:
                if main:
                    tqdm.write(f"time limit of {when.time_limit_min:g} min reached at step "
                               f"{step}; --resume continues", file=sys.stderr)
                break
            terms = train_step(step)
            step += 1
            bar.update(1)
            if not main:
                continue
            bar.set_postfix(loss=f"{terms['loss']:.4g}")
            row = {"step": step, "time_s": round(before + time.time() - t0, 2), **terms}
            validated = False
            if step % when.val_every == 0 or step == when.steps:
                metrics, line = validate(step, best)
                row.update(metrics)
                if line:
                    tqdm.write(line, file=sys.stderr)
                    validated = True
            if step % 10 == 0 or validated:
                append_log(run, row)
                logged = step
            if step % when.ckpt_every == 0:
                checkpoint(step, best)
                plot_log(run)
        # reached only between steps (a second Ctrl-C or an error leaves the last
        # checkpoint as it is: the state may be half-way through a step)
        if main:
            if row is not None and logged < step:  # a stop between the log's rows: the
                append_log(run, row)  # last step's row, so a resume's clock goes on from it
            checkpoint(step, best)
            plot_log(run)
    finally:
        bar.close()
        stop.restore()
    return {"step": step, "wall_s": time.time() - t0, **best}
