"""Test-time refinement: optimise predicted control points against the exact target outline.

Starting from the network's prediction, the control points of all glyphs of a font are
optimised together (one batch) with the surface loss of training (template term off,
strokes at zero).  Topology and curve order are kept, so the correspondence across fonts
that the network gives survives.

The surface loss is ``∫ δ(d_t) d_p² + ∫ δ(d_p) d_t²`` (paper eq. 5): the first integral
runs along the true outline, the second along the predicted curves.  Training evaluates
it on a grid with a smoothed δ of 2 px; here, where we have the true outline itself, we
evaluate it by quadrature on the curves: ``truth_samples`` points per glyph by arc length
on the true outline (distance to the predicted curves by the analytic kernel), and
``curve_samples`` points per predicted curve, weighted by their share of its arc length
(distance to the true outline by the same kernel).  That is the same loss without the
band's blur, with far fewer distance evaluations (512 + 12 per curve points, against 16,384
grid points at 128²), and it reaches curves that have strayed further than the band from
the outline, which on the grid get no gradient (docs/design.md has the comparison).
Optionally the normal-alignment term on the same samples.
"""
from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import torch

from glyphvec.constants import RES
from glyphvec.geometry.curves import CurveSet, segments_from_points
from glyphvec.geometry.fields import closest, distance_field
from glyphvec.geometry.outline import sample_segments


@dataclass
class RefineConfig:
    steps: int = 150  # Adam steps
    lr: float = 6e-3  # canvas units (0.8 px at 128²), decayed linearly to lr/20
    truth_samples: int = 512  # per glyph, by arc length on the true outline
    curve_samples: int = 12  # per predicted curve, uniform in t, weighted by arc length
    power: float = 1.0  # 1: distances (as the metric); 2: squared (the paper's surface loss)
    align_weight: float = 0.0  # 1 − ⟨n_t, n_p⟩² on the samples
    robust_px: float = 0.0  # > 0: distances capped at this many pixels (at 128²), so parts
    # of the target far from every curve (noise, a broken-off piece) and curves far from
    # every part of the target (where ink is missing) pull nothing: repair's setting


def _pad_targets(outlines) -> tuple[torch.Tensor, torch.Tensor]:
    n = max(len(o.segments) for o in outlines)
    seg = np.zeros((len(outlines), n, 3, 2))
    valid = np.zeros((len(outlines), n), bool)
    for i, o in enumerate(outlines):
        k = len(o.segments)
        seg[i, :k] = o.segments
        valid[i, :k] = True
        if k < n:  # padding (masked out by ``valid``): a copy of a real segment
            seg[i, k:] = o.segments[0]
    return torch.tensor(seg), torch.tensor(valid)


def _quad(seg, t):
    """Points and derivatives of segments (..., C, 3, 2) at t (K,) → (..., C, K, 2) each."""
    a, b, c = seg[..., 0, None, :], seg[..., 1, None, :], seg[..., 2, None, :]
    tt = t[:, None]
    p = (1 - tt) ** 2 * a + 2 * (1 - tt) * tt * b + tt ** 2 * c
    dp = 2 * (1 - tt) * (b - a) + 2 * tt * (c - b)
    return p, dp


def _normals_at(seg, idx, t):
    """Unit normals of segments (B, C, 3, 2) at winner idx (B, P) and t (B, P)."""
    bidx = torch.arange(seg.shape[0])[:, None]
    w = seg[bidx, idx]
    tt = t[..., None]
    d = 2 * (1 - tt) * (w[:, :, 1] - w[:, :, 0]) + 2 * tt * (w[:, :, 2] - w[:, :, 1])
    n = torch.stack([-d[..., 1], d[..., 0]], -1)
    return n / n.norm(dim=-1, keepdim=True).clamp(min=1e-9)


class _Adam:
    """Adam (the defaults of ``torch.optim.Adam``, the same arithmetic as its single-tensor
    step) on one tensor.  ``torch.optim`` imports torch's compiler stack on first use, which
    cost a whole ``vectorize`` process 1.1 s here (docs/benchmarks.md)."""

    def __init__(self, p, betas=(0.9, 0.999), eps=1e-8):
        self.p, (self.b1, self.b2), self.eps = p, betas, eps
        self.m = torch.zeros_like(p, memory_format=torch.preserve_format)
        self.v = torch.zeros_like(p, memory_format=torch.preserve_format)
        self.t = 0

    @torch.no_grad()
    def step(self, lr: float) -> None:
        g = self.p.grad
        self.t += 1
        self.m.lerp_(g, 1 - self.b1)
        self.v.mul_(self.b2).addcmul_(g, g.conj(), value=1 - self.b2)
        step_size = lr / (1 - self.b1 ** self.t)
        denom = (self.v.sqrt() / ((1 - self.b2 ** self.t) ** 0.5)).add_(self.eps)
        self.p.addcdiv_(self.m, denom, value=-step_size)


def refine_points(points, nxt, mask, outlines, cfg: RefineConfig | None = None,
                  return_loss: bool = False, proj=None, snapshots=()):
    """Core: ``points`` (B, C, 2, 2), ``nxt``/``mask`` (B, C) → refined points (numpy),
    and with ``return_loss`` the last step's loss per sample (canvas units).

    ``proj`` (B, C, 2, 2, 2): after every step each point is put back on the affine set
    through its starting position that the projection spans (a fixed corner, a straight
    edge's line).  ``snapshots``: steps after which the points are recorded; then a list of
    (step, points) is returned as well (last)."""
    cfg = cfg or RefineConfig()
    dt = torch.float64
    p = torch.tensor(points, dtype=dt, requires_grad=True)
    nxt_t, mask_t = torch.as_tensor(nxt), torch.as_tensor(mask)
    if cfg.steps <= 0:
        return (p.detach().numpy(), None) if return_loss else p.detach().numpy()
    tseg, tvalid = _pad_targets(outlines)
    truth = torch.tensor(np.stack([sample_segments(o.segments, cfg.truth_samples)
                                   for o in outlines]), dtype=dt)  # (B, T, 2)
    truth_n = None
    if cfg.align_weight:
        i_, t_ = closest(tseg, truth, valid=tvalid)
        truth_n = _normals_at(tseg, i_, t_)
    K = cfg.curve_samples
    tk = (torch.arange(K, dtype=dt) + 0.5) / K
    opt = _Adam(p)
    B, C = mask_t.shape
    anchor = p.detach().clone()
    proj_t = torch.as_tensor(np.asarray(proj), dtype=dt) if proj is not None else None
    shots = []
    m = mask_t.to(dt)
    for step in range(cfg.steps):
        lr = cfg.lr * (1.0 - 0.95 * step / max(cfg.steps - 1, 1))
        seg = segments_from_points(p, nxt_t)  # (B, C, 3, 2)
        # truth → curves: distance from true-outline samples to the predicted curves
        d_tp = distance_field(seg, truth, valid=mask_t)  # (B, T)
        # curves → truth: samples on each predicted curve, weighted by arc length
        cp, dcp = _quad(seg, tk)  # (B, C, K, 2)
        with torch.no_grad():
            w = dcp.norm(dim=-1) * m[:, :, None]
            w = w / w.sum((1, 2), keepdim=True).clamp(min=1e-12)
        d_pt = distance_field(tseg, cp.reshape(B, C * K, 2), valid=tvalid).reshape(B, C, K)
        if cfg.robust_px > 0:
            cap = cfg.robust_px / RES
            d_tp, d_pt = torch.clamp(d_tp, max=cap), torch.clamp(d_pt, max=cap)
        if cfg.power == 2:
            loss = (d_tp ** 2).mean(1) + (w * d_pt ** 2).sum((1, 2))
        else:
            loss = d_tp.mean(1) + (w * d_pt).sum((1, 2))
        if cfg.align_weight:
            with torch.no_grad():
                ip, tp = closest(seg, truth, valid=mask_t)
            n_p = _normals_at(seg, ip, tp)  # differentiable through seg
            dot = (n_p * truth_n).sum(-1)
            loss = loss + cfg.align_weight * (1 - dot * dot).mean(1)
        p.grad = None
        loss.sum().backward()
        last = loss.detach()
        with torch.no_grad():
            p.grad[~mask_t] = 0
        opt.step(lr)
        if proj_t is not None:
            with torch.no_grad():
                p.copy_(anchor + torch.einsum("bcpij,bcpj->bcpi", proj_t, p - anchor))
        if step + 1 in snapshots:
            shots.append((step + 1, p.detach().numpy().copy()))
    out = (p.detach().numpy(), last.numpy()) if return_loss else p.detach().numpy()
    if snapshots:
        return (*out, shots) if return_loss else (out, shots)
    return out


#: A glyph whose refined loss (≈ the two directional mean distances, canvas units) is above
#: this is refined again from its template, and the better of the two kept.
RETRY_LOSS = 0.75 / RES


def refine(curves: list[CurveSet], outlines, cfg: RefineConfig | None = None,
           templates: list[np.ndarray] | None = None) -> list[CurveSet]:
    """Refine ``curves`` (canvas units) against the glyphs' true ``outlines`` (canvas).

    With ``templates`` (each glyph's template points), a glyph that ends in a poor local
    minimum (a tangled loop: loss above ``RETRY_LOSS``) is refined once more from its
    template placed on the glyph's box, and the result with the lower loss is kept."""
    cfg = cfg or RefineConfig()
    if not curves or cfg.steps <= 0:
        return curves
    if templates is not None:
        pts, nxt, mask = _pack(curves)
        out, loss = refine_points(pts, nxt, mask, outlines, cfg, return_loss=True)
        bad = [i for i in range(len(curves)) if loss[i] > RETRY_LOSS]
        if bad:
            tp = np.full_like(pts[bad], 0.5)
            for j, i in enumerate(bad):
                n = curves[i].topology.n_curves
                tp[j, :n] = _on_box(np.asarray(templates[i], np.float64).reshape(n, 2, 2),
                                    outlines[i])
            out2, loss2 = refine_points(tp, nxt[bad], mask[bad], [outlines[i] for i in bad],
                                        cfg, return_loss=True)
            for j, i in enumerate(bad):
                if loss2[j] < loss[i]:
                    out[i] = out2[j]
        return [CurveSet(out[i, :cs.topology.n_curves], cs.topology, None, cs.transform,
                         cs.character, cs.template, cs.origin) for i, cs in enumerate(curves)]
    pts, nxt, mask = _pack(curves)
    out = refine_points(pts, nxt, mask, outlines, cfg)
    return [CurveSet(out[i, :cs.topology.n_curves], cs.topology, None, cs.transform,
                     cs.character, cs.template, cs.origin) for i, cs in enumerate(curves)]


def _pack(curves: list[CurveSet]):
    """Padded (B, C_max, 2, 2) points, next index and mask of a list of curve sets."""
    c_max = max(cs.topology.n_curves for cs in curves)
    B = len(curves)
    pts = np.full((B, c_max, 2, 2), 0.5)
    nxt = np.zeros((B, c_max), np.int64)
    mask = np.zeros((B, c_max), bool)
    for i, cs in enumerate(curves):
        n = cs.topology.n_curves
        pts[i, :n] = cs.points
        nxt[i], mask[i] = cs.topology.padded(c_max)
    return pts, nxt, mask


def _on_box(points: np.ndarray, outline) -> np.ndarray:
    """Template points moved and scaled so their box is the outline's box."""
    flat = points.reshape(-1, 2)
    lo, hi = flat.min(0), flat.max(0)
    x0, y0, x1, y1 = outline.bounds()
    s = np.array([x1 - x0, y1 - y0]) / np.maximum(hi - lo, 1e-9)
    return ((flat - lo) * s + [x0, y0]).reshape(points.shape)


def curve_errors(cs: CurveSet, truth, res: int = RES, samples: int = 32,
                 truth_samples: int = 2000) -> tuple[np.ndarray, np.ndarray]:
    """Per curve: its local error in pixels at ``res`` and the ``t`` where it is worst.

    The local error of a curve is the largest of (a) the distance from its own samples to
    the true outline and (b) the distance from the true-outline samples whose closest curve
    it is: (a) catches a curve that strays, (b) a curve that cuts a corner."""
    seg = torch.tensor(cs.segments)[None]
    tseg = torch.tensor(truth.segments)[None]
    tk = torch.linspace(0, 1, samples, dtype=torch.float64)
    pts, _ = _quad(seg, tk)  # (1, C, K, 2)
    C = seg.shape[1]
    d_pt = distance_field(tseg, pts.reshape(1, -1, 2))[0].reshape(C, samples).numpy() * res
    err = d_pt.max(1)
    worst = tk.numpy()[d_pt.argmax(1)]
    ts = torch.tensor(sample_segments(truth.segments, truth_samples))
    idx, tt = closest(seg, ts)
    d_tp = distance_field(seg, ts)[0].numpy() * res
    idx, tt = idx[0].numpy(), tt[0].numpy()
    for c in range(C):
        sel = idx == c
        if sel.any():
            j = np.argmax(np.where(sel, d_tp, -1.0))
            if d_tp[j] > err[c]:
                err[c], worst[c] = d_tp[j], tt[j]
    return err, worst


def adaptive(curves: list[CurveSet], outlines, max_error_px: float,
             cfg: RefineConfig | None = None, max_curves: int = 96,
             rounds: int = 6, templates=None) -> list[CurveSet]:
    """Refine, then split every curve whose local error exceeds ``max_error_px`` at its
    worst point and refine again, until all curves are within it, a glyph reaches
    ``max_curves`` curves, or ``rounds`` rounds are done."""
    cfg = cfg or RefineConfig()
    again = RefineConfig(**{**cfg.__dict__, "steps": max(cfg.steps // 2, 1)})
    cur = refine(curves, outlines, cfg, templates)
    for _ in range(rounds):
        todo = []
        for i, (cs, o) in enumerate(zip(cur, outlines)):
            err, worst = curve_errors(cs, o)
            bad = [c for c in np.argsort(-err) if err[c] > max_error_px]
            room = max_curves - cs.topology.n_curves
            bad = bad[:max(room, 0)]
            if bad:
                cur[i] = cs.split({int(c): float(np.clip(worst[c], 0.2, 0.8)) for c in bad})
                todo.append(i)
        if not todo:
            break
        done = refine([cur[i] for i in todo], [outlines[i] for i in todo], again)
        for i, cs in zip(todo, done):
            cur[i] = cs
    return cur


#: The polish after the fit by correspondence (:func:`refine_clean`): fewer and smaller
#: steps than from the network's curves, which are far from the outline; the state kept is
#: the last of these snapshots whose outline is clean.
POLISH_STEPS = 60
POLISH_LR = 3e-3
POLISH_SNAPSHOTS = 4
#: a glyph whose fit is not clean either (contours closer than the fit's error, as in a
#: hairline face) is fitted again with curves split until each is within this (px)
LAST_RESORT_PX = (0.5, 0.25, 0.1)


def _each(fn, *args) -> list:
    """``fn`` over the glyphs, on two threads where there are cores for them: the fit's
    compiled parts release the GIL (glyphvec/geometry/_fitting_numba.py)."""
    n = len(args[0])
    if n < 2 or (os.cpu_count() or 1) < 2 or torch.get_num_threads() < 2:
        return [fn(*a) for a in zip(*args)]
    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(2) as ex:
        return list(ex.map(fn, *args))


def _polish_clean(fitted: list[CurveSet], projs: list[np.ndarray], outlines, steps: int
                  ) -> tuple[list[CurveSet], list[int]]:
    """The fitted curves polished by the surface loss with ``projs`` holding corners and
    straight edges, each glyph keeping the last recorded state that is clean; also the
    indices of the glyphs not even the fit of which is clean."""
    from glyphvec.geometry.structure import problems
    shots = []
    if steps > 0 and fitted:
        pts, nxt, mask = _pack(fitted)
        proj = np.broadcast_to(np.eye(2), pts.shape[:3] + (2, 2)).copy()
        for i, pr in enumerate(projs):
            proj[i, :len(pr)] = pr
        every = max(1, steps // POLISH_SNAPSHOTS)
        marks = {min(steps, every * k) for k in range(1, POLISH_SNAPSHOTS + 1)} | {steps}
        _, shots = refine_points(pts, nxt, mask, outlines,
                                 RefineConfig(steps=steps, lr=POLISH_LR), proj=proj,
                                 snapshots=tuple(sorted(marks)))
    out, unclean = [], []
    for i, cs in enumerate(fitted):
        keep = cs
        for _, snap in reversed(shots):
            cand = CurveSet(snap[i, :cs.topology.n_curves], cs.topology, None, cs.transform,
                            cs.character, cs.template, cs.origin)
            if not problems(cand.outline()):
                keep = cand
                break
        else:
            if problems(keep.outline()):
                unclean.append(i)
        out.append(keep)
    return out, unclean


def refine_clean(curves: list[CurveSet], outlines, steps: int = POLISH_STEPS,
                 max_error: float | None = None, max_curves: int = 96) -> list[CurveSet]:
    """Refinement that keeps the outline right (docs/accuracy.md, structure): the curves
    fitted to their outlines by correspondence (:func:`glyphvec.geometry.fitting.fit_constrained`: the
    on-curve points in order along the outline, on its corners, straight edges straight;
    with ``max_error``, split until each is within it), then polished by the surface
    loss with corners and straight edges held.  The polish is recorded at a few steps and
    each glyph keeps the last recorded state that :mod:`glyphvec.geometry.structure` finds
    clean (the fit itself when none is).

    A glyph whose contours and the template's loops are not one to one keeps the outline's
    pieces: loops are dropped or added (:func:`glyphvec.geometry.fitting.fit_constrained`).
    """
    from glyphvec.geometry.fitting import fit_constrained
    from glyphvec.geometry.structure import problems
    if not curves:
        return curves
    done = _each(lambda cs, o: fit_constrained(cs, o, max_error, max_curves), curves, outlines)
    out, unclean = _polish_clean([d[0] for d in done], [d[1] for d in done], outlines, steps)
    for i in unclean:  # not even the fit: more curves where it is worst
        for px in LAST_RESORT_PX:
            if max_error and px >= max_error:
                continue
            cand = fit_constrained(curves[i], outlines[i], px, max_curves)[0]
            if not problems(cand.outline()):
                out[i] = cand
                break
    return out


def fit_unclean(curves: list[CurveSet], targets, max_curves: int = 96) -> list[CurveSet]:
    """The curves, with each glyph that folds or crosses (:mod:`glyphvec.geometry.structure`)
    and has a target fitted to it by correspondence without the polish (:func:`refine_clean`
    with no steps): what ``--no-refine``, repair and interpolation write where the
    network's or the blend's curves are not clean."""
    from glyphvec.geometry.structure import problems
    out = list(curves)
    bad = [i for i, cs in enumerate(out)
           if targets[i] is not None and targets[i].contours and problems(cs.outline())]
    for i, cs in zip(bad, refine_clean([out[i] for i in bad], [targets[i] for i in bad], 0,
                                       None, max_curves)):
        out[i] = cs
    return out


def refine_compatible(curves: list[list[CurveSet]], outlines: list[list], steps: int | None = None,
                      max_error: float | None = None, max_curves: int = 96
                      ) -> list[list[CurveSet]]:
    """:func:`refine_clean` of the same letters in several masters (``curves[m][j]``: master
    ``m``, letter ``j``) so that each letter has the same topology and curve order in every
    master (:func:`glyphvec.geometry.fitting.fit_compatible`: with ``max_error``, a curve is
    split in all masters where any needs it).  A letter that is not clean in some master
    even as fitted is fitted again in all of them with curves split until each is within
    ``LAST_RESORT_PX``.  Raises :class:`~glyphvec.geometry.fitting.IncompatibleError` (its
    ``letter`` set to ``j``) where a master's contours do not stand for the loops."""
    from glyphvec.geometry.fitting import IncompatibleError, fit_compatible
    from glyphvec.geometry.structure import problems
    steps = POLISH_STEPS if steps is None else steps
    n_m, n_l = len(curves), len(curves[0]) if curves else 0

    def fit(j, px):
        try:
            return fit_compatible([curves[m][j] for m in range(n_m)],
                                  [outlines[m][j] for m in range(n_m)], px, max_curves)
        except IncompatibleError as e:
            e.letter = j
            raise
    done = [fit(j, max_error) for j in range(n_l)]
    out, bad = [], set()
    for m in range(n_m):
        got, unclean = _polish_clean([done[j][m][0] for j in range(n_l)],
                                     [done[j][m][1] for j in range(n_l)], outlines[m], steps)
        out.append(got)
        bad |= set(unclean)
    for j in sorted(bad):
        for px in LAST_RESORT_PX:
            if max_error and px >= max_error:
                continue
            cand = [cs for cs, _ in fit(j, px)]
            if not any(problems(cs.outline()) for cs in cand):
                for m in range(n_m):
                    out[m][j] = cand[m]
                break
    return out


def polishes(steps: int | None) -> bool:
    """Whether :func:`refined` (or :func:`refine_compatible`) with ``steps`` moves the
    curves by gradient steps against their targets (the default, ``None``, does). Then they
    start from the network beneath a model's local correction: from there the polish ends
    where it did without the correction, while from the first correction's points it ended
    0.0013 px worse on the corpus' held-out sans-serif faces (docs/training.md). Without the
    polish the output is the network's own points, and those are the correction's."""
    return (POLISH_STEPS if steps is None else steps) > 0


def refined(curves, targets, steps: int | None, max_error: float | None = None,
            max_curves: int = 96, network_only: bool = False):
    """The curves refined against their targets (canvas outlines) so that they stay right
    as outlines (:func:`refine_clean`); ``None``: the default polish.  With ``max_error``
    (pixels at 128²), curves are split until each is within it.

    ``steps=0`` (``--no-refine``): the network's curves, with curves that double back made
    straight (:func:`glyphvec.geometry.fitting.straighten_folds`); a glyph whose curves
    still fold or cross (:mod:`glyphvec.geometry.structure`) is fitted to its target by
    correspondence, without the polish (:func:`refine_clean` with no steps), so that what
    is written is clean.  ``network_only``: not even that (the network's one-pass figure,
    ``glyphvec eval --no-refine``), but the small loops and hooks that remain taken out
    (:func:`glyphvec.geometry.fitting.untangled`)."""
    steps = POLISH_STEPS if steps is None else steps
    if steps <= 0 and not max_error:
        from glyphvec.geometry.fitting import straighten_folds, untangled
        if network_only:
            return [untangled(cs) for cs in curves]
        return fit_unclean([straighten_folds(cs) for cs in curves], targets, max_curves)
    return refine_clean(curves, targets, steps, max_error, max_curves)
