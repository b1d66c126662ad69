"""The metric of docs/design.md, Metric (what ``glyphvec eval`` reports).

Per glyph, on the canvas (bbox longest side 0.8 × 128 px, centred, placed by the *true*
outline): sample the true outline (overlaps removed) and the predicted contours evenly by
arc length (``N_SAMPLES`` points each); error = mean distance from truth samples to the
predicted curves + mean distance from predicted samples to the true outline, in pixels
(the sum of the two directional means).  Distances to curves are exact (the analytic
kernel), not to sampled points.  Also IoU of the nonzero-filled 128² renders (pixels with
coverage ≥ 0.5).
"""
from __future__ import annotations

import numpy as np
import torch

from glyphvec.constants import RES
from glyphvec.geometry.fields import distance_field
from glyphvec.geometry.outline import Outline, sample_segments
from glyphvec.geometry.raster import coverage

N_SAMPLES = 2000


def _dist_to(segments: np.ndarray, pts: np.ndarray) -> np.ndarray:
    seg = torch.tensor(np.asarray(segments, dtype=np.float64))[None]
    return distance_field(seg, torch.tensor(pts, dtype=torch.float64))[0].numpy()


def chamfer_px(truth: Outline, pred: Outline, n: int = N_SAMPLES, res: int = RES) -> float:
    """Symmetric mean distance in pixels; both outlines in canvas units."""
    ts, ps = truth.segments, pred.segments
    if len(ps) == 0:
        return float("inf")
    a = sample_segments(ts, n)
    b = sample_segments(ps, n)
    return float((_dist_to(ps, a).mean() + _dist_to(ts, b).mean()) * res)


def iou(truth: Outline, pred: Outline, res: int = RES) -> float:
    t = coverage(truth, res) >= 0.5
    p = coverage(pred, res) >= 0.5
    union = np.count_nonzero(t | p)
    return float(np.count_nonzero(t & p) / union) if union else 1.0


def score(truth: Outline, pred: Outline) -> dict:
    return {"chamfer_px": chamfer_px(truth, pred), "iou": iou(truth, pred)}


def chamfer_to_samples_px(truth_points, segments, n: int = 512, res: int = RES) -> float:
    """The metric's Chamfer px when the truth is known only by arc-length samples (a
    dataset's ``points``), as training's validation has it: truth samples to the predicted
    curves, exactly, plus ``n`` samples of the curves to the polyline through the truth
    samples.  An approximation of :func:`chamfer_px`, for tracking a run, not for scores."""
    truth = torch.as_tensor(truth_points).double()
    s = torch.tensor(np.asarray(segments), dtype=torch.float64)[None]
    t2p = distance_field(s, truth)[0].mean().item()
    ps = torch.tensor(sample_segments(np.asarray(segments), n))
    p2t = _dist_to_polyline(ps, truth).mean().item()
    return (t2p + p2t) * res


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
