"""Test-time refinement: optimise predicted control points against the exact target field.

Starting from the network's prediction, the control points of all glyphs of a font are
optimised together (one batch) with the training losses (surface + 0.01·alignment;
template term off, strokes at zero).  Topology and curve order are kept, so the
correspondence across fonts that the network gives survives.  Coarse to fine: most steps
on a 64² grid, the last on 128².
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from . import losses
from .curves import CurveSet, segments_from_points
from .fields import distance_field, outline_field
from .frame import pixel_grid


@dataclass
class RefineConfig:
    steps: int = 40  # total optimisation steps
    fine_steps: int = 10  # of which on the fine grid
    coarse_res: int = 64
    fine_res: int = 128
    lr: float = 2e-3  # Adam, canvas units
    align_weight: float = 0.01


def refine(curves: list[CurveSet], outlines, cfg: RefineConfig | None = None) -> list[CurveSet]:
    """Refine ``curves`` (canvas units) against the glyphs' true ``outlines`` (canvas)."""
    cfg = cfg or RefineConfig()
    if not curves or cfg.steps <= 0:
        return curves
    c_max = max(cs.topology.n_curves for cs in curves)
    B = len(curves)
    pts = np.full((B, c_max, 2, 2), 0.5)
    nxt = np.zeros((B, c_max), np.int64)
    mask = np.zeros((B, c_max), bool)
    for i, cs in enumerate(curves):
        n = cs.topology.n_curves
        pts[i, :n] = cs.points
        nx, m = cs.topology.padded(c_max)
        nxt[i], mask[i] = nx, m
    p = torch.tensor(pts, dtype=torch.float32, requires_grad=True)
    nxt_t, mask_t = torch.tensor(nxt), torch.tensor(mask)
    opt = torch.optim.Adam([p], lr=cfg.lr)
    plan = [(cfg.coarse_res, cfg.steps - cfg.fine_steps), (cfg.fine_res, cfg.fine_steps)]
    for res, n_steps in plan:
        if n_steps <= 0:
            continue
        grid = torch.tensor(pixel_grid(res))
        target = torch.stack([outline_field(o.segments, res).reshape(-1) / res
                              for o in outlines]).float()
        for _ in range(n_steps):
            seg = segments_from_points(p, nxt_t)
            d = distance_field(seg, grid, valid=mask_t)
            loss = (losses.surface_loss(d, target, res)
                    + cfg.align_weight * losses.alignment_loss(d, target, res)).sum()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            with torch.no_grad():
                p.grad[~mask_t] = 0
            opt.step()
    out = p.detach().numpy().astype(np.float64)
    return [CurveSet(out[i, :cs.topology.n_curves], cs.topology, None, cs.transform,
                     cs.character, cs.template) for i, cs in enumerate(curves)]
