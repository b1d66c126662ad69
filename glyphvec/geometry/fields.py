"""Analytic distance from grid points to quadratic Bézier curves, in torch.

For a curve ``γ(t) = (1-t)²a + 2(1-t)t b + t²c`` and a point ``p``, the closest parameter
solves (paper, Prop. 2) ``k3 t³ + k2 t² + k1 t + k0 = 0`` with ``A = b - a``,
``B = c - 2b + a``, ``m = a - p`` and ``k3 = <B,B>``, ``k2 = 3<A,B>``,
``k1 = 2<A,A> + <m,B>``, ``k0 = <m,A>``.

The solver takes all real roots of that cubic (trigonometric branch when there are three,
Cardano when there is one), plus the root of its linear part ``-k0/k1`` (which is the
exact answer for straight and near-straight curves, where the cubic is ill-conditioned),
polishes each with two clamped Newton steps, and adds both endpoints ``t = 0, 1``.  The
distance is the minimum over these candidates, each a real point of the curve, so an
imperfect root can only over-estimate, never under-estimate; tests compare against a dense
float64 oracle.  No epsilon is added inside a square root.

Backward pass (envelope theorem): the closest point minimises ``|γ(t) - p|`` over ``t`` and
over curves, so the gradient w.r.t. control points only needs the winning curve and its
``t``: the solver runs without autograd, and the distance is re-evaluated with autograd at
``(winner, t)`` only.  This gives the exact gradient almost everywhere at a fraction of the
cost of differentiating through the root solver (``naive_distance`` keeps that version as
the benchmark baseline).

``distance_field`` is the one entry point.  Its solver runs, by default, as a compiled CPU
loop with exact culling (numba, ``_kernel_numba``) on CPU tensors, and fused with
``torch.compile`` (Triton) on CUDA; the same mathematics in eager torch, chunked to bound
memory, is the pure-torch fallback that tests compare against.  ``GLYPHVEC_KERNEL=eager``
forces the fallback (``numba``/``compiled`` force those).
"""
from __future__ import annotations

import math
import os

import torch

from glyphvec.errors import GlyphvecError
from glyphvec.constants import RES

_TWO_PI_3 = 2.0 * math.pi / 3.0


def set_threads(n: int) -> None:
    """Use ``n`` threads in torch and in the numba kernel.

    Worker processes (``--jobs``, DDP ranks on one CPU) must call this: numba's pool
    otherwise starts one thread per core in every process, and two processes on two cores
    then run many times slower than one (measured: docs/training.md, threads per process).
    """
    torch.set_num_threads(n)
    try:
        import numba
    except ImportError:
        return
    numba.set_num_threads(max(1, min(n, numba.config.NUMBA_NUM_THREADS)))


def _candidates_d2(ax, ay, bx, by, cx, cy, px, py):
    """Squared distance and its parameter for every (curve, point) pair: elementwise on
    broadcast tensors.  Returns ``(d2, t)``."""
    Ax, Ay = bx - ax, by - ay
    Bx, By = cx - 2.0 * bx + ax, cy - 2.0 * by + ay
    mx, my = ax - px, ay - py
    k3 = Bx * Bx + By * By
    k2 = 3.0 * (Ax * Bx + Ay * By)
    k1 = 2.0 * (Ax * Ax + Ay * Ay) + (mx * Bx + my * By)
    k0 = mx * Ax + my * Ay

    # cubic roots on the monic form (safe denominators; bad roots are only candidates)
    ok3 = k3 > 1e-12
    inv3 = 1.0 / torch.where(ok3, k3, torch.ones_like(k3))
    b_ = k2 * inv3
    c_ = k1 * inv3
    d_ = k0 * inv3
    shift = b_ / 3.0
    p = c_ - b_ * shift
    q = (2.0 * b_ * b_ - 9.0 * c_) * b_ / 27.0 + d_
    disc = 0.25 * q * q + (p * p * p) / 27.0
    # one real root (disc > 0): Cardano
    sq = torch.sqrt(torch.clamp(disc, min=0.0))
    u = -0.5 * q + sq
    v = -0.5 * q - sq
    cu = torch.sign(u) * torch.abs(u).pow(1.0 / 3.0)
    cv = torch.sign(v) * torch.abs(v).pow(1.0 / 3.0)
    r_card = cu + cv - shift
    # three real roots (disc <= 0, p < 0): trigonometric
    pn = torch.clamp(p, max=-1e-30)
    rr = torch.sqrt(-pn / 3.0)
    arg = torch.clamp((1.5 * q / pn) * torch.sqrt(-3.0 / pn), -1.0, 1.0)
    phi = torch.acos(arg) / 3.0
    three = disc <= 0
    r0 = torch.where(three, 2.0 * rr * torch.cos(phi) - shift, r_card)
    r1 = torch.where(three, 2.0 * rr * torch.cos(phi - _TWO_PI_3) - shift, r_card)
    r2 = torch.where(three, 2.0 * rr * torch.cos(phi - 2.0 * _TWO_PI_3) - shift, r_card)
    # linear part: exact for straight curves (k3 = k2 = 0)
    rl = -k0 / torch.where(k1 > 1e-30, k1, torch.full_like(k1, 1e-30))

    def polish(t):
        t = torch.clamp(torch.nan_to_num(t, nan=0.5), 0.0, 1.0)
        for _ in range(2):
            f = ((k3 * t + k2) * t + k1) * t + k0
            fp = (3.0 * k3 * t + 2.0 * k2) * t + k1
            step = torch.where(fp > 1e-20, f / torch.where(fp > 1e-20, fp, torch.ones_like(fp)),
                               torch.zeros_like(fp))
            t = torch.clamp(t - step, 0.0, 1.0)
        return t

    def d2_at(t):
        ex = mx + t * (2.0 * Ax + t * Bx)
        ey = my + t * (2.0 * Ay + t * By)
        return ex * ex + ey * ey

    best_t = torch.zeros_like(k0)
    best = mx * mx + my * my  # t = 0
    for t in (torch.ones_like(k0), polish(r0), polish(r1), polish(r2), polish(rl)):
        d = d2_at(t)
        better = d < best
        best = torch.where(better, d, best)
        best_t = torch.where(better, t, best_t)
    return best, best_t


def _solve_min(seg, strokes, valid, grid):
    """For each (batch, point): the winning curve and its t.

    ``seg`` (B, C, 3, 2), ``strokes`` (B, C), ``valid`` (B, C) bool, ``grid`` (P, 2) or
    (B, P, 2).  Returns ``idx`` (B, P) long and ``t`` (B, P).  Curves are compared by
    lifted distance ``max(d - s, 0)``; ties go to the smaller raw distance.
    """
    s = seg[:, :, None]  # (B, C, 1, 3, 2)
    g = grid[:, None] if grid.dim() == 3 else grid[None, None]
    px = g[..., 0]
    py = g[..., 1]
    d2, t = _candidates_d2(s[..., 0, 0], s[..., 0, 1], s[..., 1, 0], s[..., 1, 1],
                           s[..., 2, 0], s[..., 2, 1], px, py)  # (B, C, P)
    score = torch.sqrt(d2) - strokes[:, :, None]
    score = torch.where(valid[:, :, None], score, torch.full_like(score, float("inf")))
    idx = torch.argmin(score, dim=1)  # (B, P)
    tw = torch.gather(t, 1, idx[:, None]).squeeze(1)
    return idx, tw


_compiled = None


def _solver():
    """The fused solver, or None where torch.compile is unavailable here."""
    global _compiled
    if os.environ.get("GLYPHVEC_KERNEL", "auto") == "eager":
        return None
    if _compiled is None:
        try:
            _compiled = torch.compile(_solve_min, dynamic=True, fullgraph=True)
        except Exception:  # pragma: no cover - no compiler backend
            _compiled = False
    return _compiled or None


def _chunks(P: int, B: int, C: int, budget: int = 1 << 22):
    step = max(1, budget // max(1, B * C))
    return [(i, min(P, i + step)) for i in range(0, P, step)]


_numba = None


def _numba_solver():
    global _numba
    if os.environ.get("GLYPHVEC_KERNEL", "auto") not in ("auto", "numba"):
        return None
    if _numba is None:
        try:
            from glyphvec.geometry import _kernel_numba
            _numba = _kernel_numba.solve_min
        except Exception:  # pragma: no cover - numba missing or broken
            _numba = False
    return _numba or None


def _closest_numba(fn, seg, strokes, valid, grid):
    B, C = seg.shape[:2]
    P = grid.shape[-2]
    s = seg.detach().to(torch.float64).contiguous().numpy()
    st = strokes.detach().to(torch.float64).contiguous().numpy()
    va = valid.contiguous().numpy()
    g = grid.detach().to(torch.float64)
    g = (g if g.dim() == 3 else g[None]).contiguous().numpy()
    idx = torch.empty(B, P, dtype=torch.int64)
    t = torch.empty(B, P, dtype=torch.float64)
    fn(s, st, va, g, idx.numpy(), t.numpy())
    return idx, t.to(seg.dtype)


def closest(seg, grid, strokes=None, valid=None, backend: str = "auto"):
    """Winning curve index and parameter per point, without autograd (see module doc).

    ``backend``: ``"auto"`` (numba on CPU, torch.compile on CUDA, eager torch otherwise),
    ``"numba"``, ``"compiled"`` or ``"eager"`` (the pure-torch reference).
    """
    B, C = seg.shape[:2]
    strokes = torch.zeros(B, C, dtype=seg.dtype, device=seg.device) if strokes is None \
        else strokes
    valid = torch.ones(B, C, dtype=torch.bool, device=seg.device) if valid is None else valid
    with torch.no_grad():
        seg, strokes = seg.detach(), strokes.detach()
        if backend in ("auto", "numba") and seg.device.type == "cpu":
            fn = _numba_solver()
            if fn is not None:
                return _closest_numba(fn, seg, strokes, valid, grid)
            if backend == "numba":
                raise GlyphvecError("GLYPHVEC_KERNEL=numba: numba is not available here")
        fn = None
        if backend == "compiled" or (backend == "auto" and seg.device.type != "cpu"):
            fn = _solver()
            if fn is None and backend == "compiled":
                raise GlyphvecError("GLYPHVEC_KERNEL=compiled: torch.compile is not available here")
        if fn is not None:
            try:
                return fn(seg, strokes, valid, grid)
            except Exception:
                if backend == "compiled":
                    raise
                globals()["_compiled"] = False
        idx, t = [], []
        for lo, hi in _chunks(grid.shape[-2], B, C):
            i_, t_ = _solve_min(seg, strokes, valid, grid[..., lo:hi, :])
            idx.append(i_)
            t.append(t_)
        return torch.cat(idx, 1), torch.cat(t, 1)


def distance_field(seg, grid, strokes=None, valid=None, backend: str = "auto"):
    """Unsigned distance from each grid point to the union of curves, lifted by strokes.

    ``seg``: (B, C, 3, 2) control points (start, control, end), any units;
    ``grid``: (P, 2) points in the same units, or (B, P, 2) points per sample;
    ``strokes``: (B, C) or None;
    ``valid``: (B, C) bool mask of curves that exist (absent loops are masked).
    Returns (B, P): ``min_c max(|p - γ_c(t_c)| - s_c, 0)``, differentiable w.r.t. ``seg``
    and ``strokes`` (envelope theorem, see module doc).
    """
    B = seg.shape[0]
    idx, t = closest(seg, grid, strokes, valid, backend)
    bidx = torch.arange(B, device=seg.device)[:, None]
    w = seg[bidx, idx]  # (B, P, 3, 2)
    tt = t[..., None]
    pt = (1 - tt) ** 2 * w[:, :, 0] + 2 * (1 - tt) * tt * w[:, :, 1] + tt ** 2 * w[:, :, 2]
    diff = (grid if grid.dim() == 3 else grid[None]) - pt
    d2 = (diff * diff).sum(-1)
    # sqrt has no finite gradient at 0; the floor (1e-12 squared units) changes values by
    # at most 1e-6 units and only where a point lies on a curve.
    d = torch.sqrt(torch.clamp(d2, min=1e-12))
    if strokes is not None:
        d = torch.clamp(d - strokes[bidx, idx], min=0.0)
    return d


def naive_distance(seg, grid, strokes=None, valid=None):
    """Baseline: all candidates materialised, autograd through the root solver."""
    s = seg[:, :, None]
    g = grid[:, None] if grid.dim() == 3 else grid[None, None]
    d2, _ = _candidates_d2(s[..., 0, 0], s[..., 0, 1], s[..., 1, 0], s[..., 1, 1],
                           s[..., 2, 0], s[..., 2, 1], g[..., 0], g[..., 1])
    d = torch.sqrt(torch.clamp(d2, min=1e-12))
    if strokes is not None:
        d = torch.clamp(d - strokes[:, :, None], min=0.0)
    if valid is not None:
        d = torch.where(valid[:, :, None], d, torch.full_like(d, float("inf")))
    return d.min(1).values


def outline_field(segments, res: int = RES, dtype=torch.float32, device=None):
    """Exact unsigned distance field of an outline on the ``res``² pixel-centre grid.

    ``segments``: (N, 3, 2) in canvas units (unit square).  Returns (res, res) in pixels.
    Computed by the same kernel as predictions, in float64 for the target.
    """
    from glyphvec.geometry.frame import pixel_grid
    seg = torch.as_tensor(segments, dtype=torch.float64, device=device)[None]
    grid = torch.as_tensor(pixel_grid(res, dtype="float64"), device=device)
    d = distance_field(seg, grid)[0]
    return (d * res).reshape(res, res).to(dtype)
