"""A separable Gaussian blur of a stack of images (torch): the damage augmentation's blur and
the deconvolution of a blurred glyph image (:mod:`glyphvec.geometry.trace`) share it."""
from __future__ import annotations

import math

import torch
import torch.nn.functional as F


def gaussian(x: torch.Tensor, sigmas, radius: int | None = None) -> torch.Tensor:
    """A stack ``x`` (S, H, W), image k blurred by a Gaussian of ``sigmas[k]`` pixels
    (edges repeat; kernel ``radius``, default 3.5 of the largest sigma): one separable
    grouped convolution for the whole stack."""
    sig = torch.as_tensor(sigmas, dtype=x.dtype)
    R = radius if radius is not None else max(int(math.ceil(3.5 * float(sig.max()))), 1)
    k = torch.arange(-R, R + 1).to(x.dtype)
    g = torch.exp(-k[None] ** 2 / (2 * sig[:, None] ** 2))
    g = g / g.sum(1, keepdim=True)  # (S, 2R + 1)
    S = x.shape[0]
    y = F.conv2d(F.pad(x[None], (R, R, 0, 0), mode="replicate"), g[:, None, None, :], groups=S)
    y = F.conv2d(F.pad(y, (0, 0, R, R), mode="replicate"), g[:, None, :, None], groups=S)
    return y[0]
