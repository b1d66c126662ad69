"""Damage for training inputs: what scans and generated glyph images do to a clean raster.

The predictor can be trained with ``glyphvec train --damage P``: a fraction P of the input
rasters get one of these (the target distance field stays the clean outline's), so that
the network learns to put curves where the letter is, not where the damaged ink is. That
is the prior ``glyphvec repair`` relies on.  ``--damage-mix Q`` gives a fraction Q of the
damaged images a second damage on top (noise on an erasure, dust on a blur), as real
scans and the combined corruptions of ``bench/repair.py --combined`` have.
"""
from __future__ import annotations

import math

import torch

from glyphvec.geometry.blur import gaussian

#: the kinds of damage, picked uniformly for a damaged image
KINDS = ("erase", "cut", "noise", "blur")
#: the kinds a second damage is picked from (``damage(..., mix=Q)``): those and specks
SECOND = KINDS + ("specks",)


def _uniform(lo, hi, n, gen):
    return lo + (hi - lo) * torch.rand(n, generator=gen)


def erase_blobs(x: torch.Tensor, gen: torch.Generator, lo: float = 0.06,
                hi: float = 0.18) -> torch.Tensor:
    """A disk of background at a random point of the ink, radius ``lo``–``hi`` of the
    side (at 128² about 8–23 px; on a regular-weight letter some 5–25 % of its ink)."""
    B, _, H, W = x.shape
    ink = (x[:, 0] > 0.5).reshape(B, -1).float()
    # a random ink pixel per image (the centre when the image has no ink)
    pick = torch.multinomial(ink + (ink.sum(1, keepdim=True) == 0).float(), 1,
                             generator=gen)[:, 0]
    cy, cx = (pick // W).float(), (pick % W).float()
    r = _uniform(lo, hi, B, gen) * W
    yy, xx = torch.meshgrid(torch.arange(H), torch.arange(W), indexing="ij")
    disk = ((xx[None] - cx[:, None, None]) ** 2 + (yy[None] - cy[:, None, None]) ** 2
            <= r[:, None, None] ** 2)
    return x.masked_fill(disk[:, None], 0.0)


def cut_bands(x: torch.Tensor, gen: torch.Generator, lo: float = 0.01,
              hi: float = 0.03) -> torch.Tensor:
    """A straight band of background (half-width ``lo``–``hi`` of the side) at a random
    angle through the ink's centre."""
    B, _, H, W = x.shape
    ink = (x[:, 0] > 0.5).float()
    yy, xx = torch.meshgrid(torch.arange(H).float(), torch.arange(W).float(), indexing="ij")
    n = ink.sum((1, 2))
    # the ink's centre (the canvas centre when there is no ink)
    cx = torch.where(n > 0, (ink * xx).sum((1, 2)) / n.clamp(min=1), torch.tensor(W / 2))
    cy = torch.where(n > 0, (ink * yy).sum((1, 2)) / n.clamp(min=1), torch.tensor(H / 2))
    ang = _uniform(0, torch.pi, B, gen)
    half = _uniform(lo, hi, B, gen) * W
    dist = ((xx[None] - cx[:, None, None]) * torch.sin(ang)[:, None, None]
            - (yy[None] - cy[:, None, None]) * torch.cos(ang)[:, None, None]).abs()
    return x.masked_fill((dist < half[:, None, None])[:, None], 0.0)


def salt_and_pepper(x: torch.Tensor, gen: torch.Generator, lo: float = 0.01,
                    hi: float = 0.08) -> torch.Tensor:
    """A random ``lo``–``hi`` of the pixels set to ink or background at random."""
    rate = _uniform(lo, hi, x.shape[0], gen)[:, None, None, None]
    flip = torch.rand(x.shape, generator=gen) < rate
    salt = (torch.rand(x.shape, generator=gen) < 0.5).to(x.dtype)
    return torch.where(flip, salt, x)


def blur(x: torch.Tensor, gen: torch.Generator, lo: float = 0.004,
         hi: float = 0.02) -> torch.Tensor:
    """A Gaussian blur, sigma ``lo``–``hi`` of the side (0.5–2.6 px at 128²)."""
    W = x.shape[-1]
    sigma = _uniform(lo, hi, x.shape[0], gen) * W
    return gaussian(x[:, 0], sigma, int(math.ceil(3 * hi * W)))[:, None]


def specks(x: torch.Tensor, gen: torch.Generator, n: int = 30, lo: int = 1,
           hi: int = 3) -> torch.Tensor:
    """``n`` squares of ink, ``lo``–``hi`` px a side, anywhere on the canvas (dust)."""
    B, _, H, W = x.shape
    y0 = torch.randint(0, H - hi, (B, n), generator=gen)
    x0 = torch.randint(0, W - hi, (B, n), generator=gen)
    side = torch.randint(lo, hi + 1, (B, n), generator=gen)
    ink = torch.zeros(B, H, W, dtype=torch.bool)
    b = torch.arange(B)[:, None].expand(B, n)
    for dy in range(hi):  # the squares pixel by pixel of the largest side: hi² index writes
        for dx in range(hi):
            m = (dy < side) & (dx < side)
            ink[b[m], y0[m] + dy, x0[m] + dx] = True
    return x.masked_fill(ink[:, None], 1.0)


_FUNCS = {"erase": erase_blobs, "cut": cut_bands, "noise": salt_and_pepper, "blur": blur,
          "specks": specks}


def _one_of(x, gen, kinds, sel):
    """Each image where ``sel`` holds gets one of ``kinds`` (picked uniformly)."""
    kind = torch.randint(len(kinds), (x.shape[0],), generator=gen)
    out = x
    for k, name in enumerate(kinds):
        # every function draws its random numbers for the whole batch, so the stream does
        # not depend on which images were picked (resume stays exact either way)
        y = _FUNCS[name](x, gen)
        out = torch.where((sel & (kind == k))[:, None, None, None], y, out)
    return out


def damage(x: torch.Tensor, gen: torch.Generator, p: float, mix: float = 0.0) -> torch.Tensor:
    """Each image of ``x`` (B, 1, H, W) in [0, 1] gets, with probability ``p``, one kind of
    :data:`KINDS` (picked uniformly); the others are returned unchanged.  With ``mix`` > 0
    a damaged image gets, with probability ``mix``, a second one of :data:`SECOND` on top
    (an erasure with noise, a blur with dust: what scans do); ``mix`` 0 draws the same
    random numbers as before it existed."""
    if p <= 0:
        return x
    B = x.shape[0]
    hit = torch.rand(B, generator=gen) < p
    out = _one_of(x, gen, KINDS, hit)
    if mix > 0:
        again = hit & (torch.rand(B, generator=gen) < mix)
        out = _one_of(out.clamp(0, 1), gen, SECOND, again)
    return out.clamp(0, 1)
