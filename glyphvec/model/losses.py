"""Training losses on distance fields (paper §4).

All fields here are unsigned distances in canvas units (the unit square), on a square grid
of ``res``² pixel centres, shaped ``(B, res*res)`` or ``(B, res, res)``.
"""
from __future__ import annotations

import math

import torch

from glyphvec.geometry.fields import distance_field

#: Surface band: γ = 2 pixels of the loss grid (the paper: "twice the diameter of a voxel").
BAND_PX = 2.0


def smootherstep(x):
    """``6x⁵ − 15x⁴ + 10x³`` on ``clamp(x, 0, 1)`` (Ebert et al.)."""
    x = torch.clamp(x, 0.0, 1.0)
    return x * x * x * (x * (6.0 * x - 15.0) + 10.0)


def occupancy(d, res: int, band_px: float = BAND_PX):
    """Smooth indicator of the curve: ``o = smootherstep(1 − d²/γ²)``, ``γ = band_px/res``.

    It is 1 on the curve and 0 beyond γ: the smoothed Dirac δ{ker d²} of the paper.
    """
    g2 = (band_px / res) ** 2
    return smootherstep(1.0 - d * d / g2)


def surface_loss(d_pred, d_true, res: int, band_px: float = BAND_PX):
    """``mean_x [ o_t(x)·d_p(x)² + o_p(x)·d_t(x)² ]`` over the grid.

    The discrete surface loss (paper eq. 5, 9): where the true outline is, the predicted
    squared distance must vanish, and vice versa: a grid version of the symmetric
    variational Chamfer distance.
    """
    o_t = occupancy(d_true, res, band_px)
    o_p = occupancy(d_pred, res, band_px)
    return (o_t * d_pred * d_pred + o_p * d_true * d_true).flatten(1).mean(1)


def field_normals(d, res: int, eps: float = 1e-12):
    """Unit gradient of a field by central differences (one-sided at the border).

    ``d``: (B, res, res) in canvas units; returns (B, res, res, 2) as (x, y) components.
    The gradient is divided by the grid step first, so it has magnitude ≈ 1 and ``eps``
    (in squared units of that) never mutes it near the outline.
    """
    d = d.reshape(d.shape[0], res, res)
    h = 1.0 / res
    gx = torch.empty_like(d)
    gy = torch.empty_like(d)
    gx[:, :, 1:-1] = (d[:, :, 2:] - d[:, :, :-2]) / (2 * h)
    gx[:, :, 0] = (d[:, :, 1] - d[:, :, 0]) / h
    gx[:, :, -1] = (d[:, :, -1] - d[:, :, -2]) / h
    gy[:, 1:-1] = (d[:, 2:] - d[:, :-2]) / (2 * h)
    gy[:, 0] = (d[:, 1] - d[:, 0]) / h
    gy[:, -1] = (d[:, -1] - d[:, -2]) / h
    n = torch.sqrt(gx * gx + gy * gy + eps)
    return torch.stack([gx / n, gy / n], -1)


def alignment_loss(d_pred, d_true, res: int, region: str = "grid",
                   band_px: float = BAND_PX):
    """``mean_x [ w(x)·(1 − ⟨n_t(x), n_p(x)⟩²) ]`` with ``n = ∇d/|∇d|`` by central
    differences.

    Sign-free (squared dot product): the normal alignment term of the paper (eq. 7).
    ``region="grid"``: ``w = 1`` everywhere, as the paper writes it.  ``region="band"``:
    ``w = o_t``, the true outline's occupancy (the surface term's band), so only normals
    near the outline count; far from both shapes the two fields' gradients point to
    different nearest parts for reasons that have nothing to do with the outline, and there
    the whole-grid term is large, noisy and slows learning (docs/training.md).
    """
    n_p = field_normals(d_pred, res)
    n_t = field_normals(d_true, res)
    dot = (n_p * n_t).sum(-1)
    mis = (1.0 - dot * dot).flatten(1)
    if region == "band":
        mis = mis * occupancy(d_true.flatten(1), res, band_px)
    elif region != "grid":
        raise ValueError(f"alignment region {region!r}: 'grid' or 'band'")
    return mis.mean(1)


def template_weight(step: int, alpha: float = 10.0, hold: int = 1500, decay: float = 500.0):
    """``alpha · exp(−max(step − hold, 0) / decay)``: the reference code's schedule.

    ``step`` is the optimisation step, kept in checkpoints so resuming keeps the schedule.
    """
    return alpha * math.exp(-max(step - hold, 0) / decay)


def template_loss(points, template_points, mask):
    """``mean over existing points of |p − p_template|²`` per sample.

    ``points``, ``template_points``: (B, C, 2, 2) curve start and control points;
    ``mask``: (B, C) curves that exist.  Multiply by ``template_weight(step)``.
    """
    sq = ((points - template_points) ** 2).sum(-1).sum(-1)  # (B, C)
    m = mask.to(sq.dtype)
    return (sq * m).sum(1) / m.sum(1).clamp(min=1)


def order_loss(points, beneath, nxt, mask, res: int):
    """How far a correction moves points back past their neighbours (px², a mean over the
    valid points): for each point and the next along its contour, the backward part of
    their offset along the direction the points beneath it (``beneath``, held fixed) had
    (its length, up to a pixel).
    Two points that swap places make a small loop of the contour, a fold a filled render
    does not show; the distance losses barely see it."""
    from glyphvec.model.network import neighbour_index, _take
    B, C = nxt.shape
    q = points.reshape(B, 2 * C, 2)
    p = beneath.detach().reshape(B, 2 * C, 2)
    _, after = neighbour_index(nxt)
    dp = _take(p, after) - p
    u = dp / dp.norm(dim=-1, keepdim=True).clamp_min(1.0 / res)  # two points within a
    # pixel of each other beneath have no direction to keep: their weight falls with it
    back = torch.relu(-((_take(q, after) - q) * u).sum(-1)) * res
    valid = mask.repeat_interleave(2, 1).to(back.dtype)
    return (back.square() * valid).sum() / valid.sum().clamp(min=1)


def run_back_px(segments, res: int):
    """(..., 3, 2) quadratics → (...) how far each control point lies behind its curve's
    start or past its end along the chord, px (0 where it projects onto the chord).  A
    chord under a pixel has a weak direction, and the distance is scaled down with it."""
    a, b, c = segments[..., 0, :], segments[..., 1, :], segments[..., 2, :]
    ch = c - a
    u = ch / ch.norm(dim=-1, keepdim=True).clamp_min(1.0 / res)
    return (torch.relu(-((b - a) * u).sum(-1)) + torch.relu(-((c - b) * u).sum(-1))) * res


def fold_loss(segments, mask, res: int):
    """How far each curve's control point lies behind its start or past its end along its
    chord (:func:`run_back_px`, squared: px², a mean over the curves that exist).  Such a
    quadratic runs back along itself: a fold of the outline
    (:func:`glyphvec.geometry.structure.doubled_back`) or, with its control point off the
    chord's line, a loop that crosses its neighbour.  The network's own curves do so on
    about one curve in ten of held-out faces, the same curves refined against the exact
    outline almost never (docs/training.md, thirty-first session): a loss that the
    accurate fit does not pay."""
    back = run_back_px(segments, res)
    m = mask.to(back.dtype)
    return (back.square() * m).sum() / m.sum().clamp(min=1)


def sample_curves(segments, n_per_curve: int = 64):
    """Points at uniform parameter steps on each curve, (B, C*n, 2): the Chamfer baseline's
    sampling (uniform in t, not in arc length, as the paper criticises)."""
    t = torch.linspace(0, 1, n_per_curve, dtype=segments.dtype, device=segments.device)
    t = t[None, None, :, None]
    a, b, c = segments[:, :, None, 0], segments[:, :, None, 1], segments[:, :, None, 2]
    pts = (1 - t) ** 2 * a + 2 * (1 - t) * t * b + t * t * c
    return pts.flatten(1, 2)


def chamfer_loss(segments, mask, target_points, n_per_curve: int = 64):
    """Chamfer baseline: ``mean_x min_y |x−y|² + mean_y min_x |x−y|²``.

    ``x`` sampled uniformly in t on the predicted curves that exist (``mask``), ``y``
    sampled on the true outline (``target_points`` (B, M, 2)).
    """
    x = sample_curves(segments, n_per_curve)  # (B, N, 2)
    keep = mask[:, :, None].expand(-1, -1, n_per_curve).flatten(1)  # (B, N)
    d2 = torch.cdist(x, target_points) ** 2  # (B, N, M)
    big = torch.finfo(d2.dtype).max
    d2m = torch.where(keep[:, :, None], d2, torch.full_like(d2, big))
    x_to_y = d2.min(2).values
    x_to_y = (x_to_y * keep).sum(1) / keep.sum(1).clamp(min=1)
    y_to_x = d2m.min(1).values.mean(1)
    return x_to_y + y_to_x


def _edge_lerp(table, fx, fy):
    """Bilinear lookup of ``table`` (B, H, W) at fractional (column, row) indices
    ``fx``, ``fy`` (B, N), clamped to the table.  Not ``grid_sample`` (network's
    ``_maps_at``): the running sums have their columns at pixel edges and their rows at
    pixel centres, and its gradient at those knots differs from this one, which the
    shipped runs (runs/local-v14) were trained with."""
    B, H, W = table.shape
    fx = fx.clamp(0, W - 1)
    fy = fy.clamp(0, H - 1)
    x0 = fx.detach().floor().clamp(max=W - 2).long()
    y0 = fy.detach().floor().clamp(max=H - 2).long()
    ax, ay = fx - x0, fy - y0
    flat = table.flatten(1)

    def at(yy, xx):
        return flat.gather(1, yy * W + xx)
    top = at(y0, x0) * (1 - ax) + at(y0, x0 + 1) * ax
    bot = at(y0 + 1, x0) * (1 - ax) + at(y0 + 1, x0 + 1) * ax
    return top * (1 - ay) + bot * ay


def fill_iou(segments, mask, fill, n_per_curve: int = 32):
    """IoU of the fill of the curves that exist (``mask``) with a raster ``fill``
    (B, 1, R, R) in [0, 1] (canvas: the unit square, row = y), differentiable in the
    curves, (B,).

    No grid of the curves' fill is made: by Green's theorem the area the loops enclose and
    its overlap with the raster are integrals along the curves (``∮ x dy`` and
    ``∮ X(x, y) dy``, with ``X`` the raster's running sum along x; the same with x and y
    swapped, averaged), summed over chords at ``n_per_curve`` steps of each curve.  The
    loops are closed, so their order does not matter; the sign is the glyph's (outer loops
    one way, counters the other), and an area two loops of the same way both enclose counts
    twice, as no fill rule would (a fold pays for itself).  With ``fill`` the coverage of
    the true outline its gradient moves each piece of outline out where the raster under it
    is more than half covered and in where less, in proportion to 1/area: a pixel of a
    hairline counts as much as the metric counts it, far more than in a distance loss."""
    B, _, R, _ = fill.shape
    f = fill[:, 0].to(segments.dtype)
    zero = torch.zeros_like(f[:, :, :1])
    X = torch.cat([zero, f.cumsum(2)], 2) / R  # (B, R, R+1): ∫₀ˣ fill, x at pixel edges
    Y = torch.cat([zero.transpose(1, 2), f.cumsum(1)], 1) / R  # (B, R+1, R)
    pts = sample_curves(segments, n_per_curve + 1).unflatten(1, (segments.shape[1], -1))
    keep = mask[:, :, None].to(segments.dtype)
    d = (pts[:, :, 1:] - pts[:, :, :-1]) * keep[..., None]  # chords, (B, C, n, 2)
    m = ((pts[:, :, 1:] + pts[:, :, :-1]) / 2).flatten(1, 2)  # their middles, (B, N, 2)
    dx, dy = d[..., 0].flatten(1), d[..., 1].flatten(1)
    area = ((m[..., 0] * dy).sum(1) - (m[..., 1] * dx).sum(1)) / 2
    inter_x = (_edge_lerp(X, m[..., 0] * R, m[..., 1] * R - 0.5) * dy).sum(1)
    inter_y = -(_edge_lerp(Y, m[..., 0] * R - 0.5, m[..., 1] * R) * dx).sum(1)
    sign = torch.where(area.detach() < 0, -1.0, 1.0).to(area.dtype)
    area, inter = area * sign, (inter_x + inter_y) / 2 * sign
    truth = f.flatten(1).sum(1) / (R * R)
    return inter / (area + truth - inter).clamp(min=1e-9)


def predicted_field(segments, mask, grid, strokes=None):
    """Distance field of predicted curves (stroke-lifted), (B, P): see ``fields``."""
    return distance_field(segments, grid, strokes=strokes, valid=mask)


def stroke_lift(d, s):
    """Per-curve stroke thickening: ``d_s = max(d − s, 0)``.

    ``distance_field`` applies it inside its minimum over curves (the paper's "lifting").
    """
    return torch.clamp(d - s, min=0.0)
