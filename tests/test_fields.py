import math

import numpy as np
import pytest
import torch

from glyphvec.geometry import fields
from glyphvec.inputs.fonts import FontSource
from glyphvec.geometry.frame import pixel_grid
from glyphvec.inputs.canvas import sample_glyph

RES = 128


def oracle(seg: torch.Tensor, grid: torch.Tensor) -> torch.Tensor:
    """Dense float64 sampling, then a second dense pass around the best sample."""
    s = seg.double()
    grid = grid.double()

    def pts_at(t):  # t: (..., ) → (..., C, 2)
        t = t[..., None, None]
        return (1 - t) ** 2 * s[:, 0] + 2 * (1 - t) * t * s[:, 1] + t ** 2 * s[:, 2]

    n = 4001
    t = torch.linspace(0, 1, n, dtype=torch.float64)
    pts = pts_at(t)  # (n, C, 2)
    d = torch.cdist(grid, pts.reshape(-1, 2))  # (P, n*C)
    best = d.argmin(1)
    ti = best // s.shape[0]
    lo = (t[ti] - 1.0 / (n - 1)).clamp(0, 1)
    hi = (t[ti] + 1.0 / (n - 1)).clamp(0, 1)
    fine = lo[:, None] + (hi - lo)[:, None] * torch.linspace(0, 1, 2001, dtype=torch.float64)
    out = torch.full((grid.shape[0],), float("inf"), dtype=torch.float64)
    for c in range(s.shape[0]):
        tt = fine[..., None, None]
        pc = (1 - tt) ** 2 * s[c, 0] + 2 * (1 - tt) * tt * s[c, 1] + tt ** 2 * s[c, 2]
        dc = (pc[..., 0, :] - grid[:, None]).norm(dim=-1).min(1).values
        out = torch.minimum(out, dc)
    # the fine pass only refines around the winner; the coarse value bounds everything else
    return torch.minimum(out, d.min(1).values)


def degenerate_curves():
    return torch.tensor([
        [[0.1, 0.1], [0.3, 0.3], [0.5, 0.5]],      # straight, control at the midpoint
        [[0.2, 0.8], [0.9, 0.8], [0.4, 0.8]],      # collinear control beyond the end
        [[0.5, 0.5], [0.5, 0.5], [0.5, 0.5]],      # zero length
        [[0.1, 0.9], [0.1, 0.9], [0.7, 0.2]],      # control on the start point
        [[0.3, 0.3], [0.3001, 0.5], [0.3002, 0.7]],  # nearly straight
        [[0.2, 0.2], [0.8, 0.5], [0.2, 0.8]],      # sharp turn back
    ], dtype=torch.float64)


@pytest.mark.parametrize("backend", ["eager", "numba"])
def test_kernel_against_oracle(backend):
    torch.manual_seed(0)
    grid = torch.tensor(pixel_grid(RES), dtype=torch.float64)[::7]
    curves = torch.cat([degenerate_curves(), torch.rand(10, 3, 2, dtype=torch.float64)])
    for k in range(len(curves)):
        seg = curves[k: k + 1]
        o = oracle(seg, grid)
        for dt in (torch.float32, torch.float64):
            d = fields.distance_field(seg[None].to(dt), grid.to(dt), backend=backend)[0]
            err = ((d.double() - o).abs().max() * RES).item()
            assert err < 1e-3, (k, dt, err)


def test_backends_agree_with_strokes_and_masks():
    torch.manual_seed(1)
    grid = torch.tensor(pixel_grid(48))
    seg = torch.rand(4, 23, 3, 2)
    strokes = torch.rand(4, 23) * 0.02
    valid = torch.rand(4, 23) > 0.3
    a = fields.distance_field(seg, grid, strokes, valid, backend="eager")
    b = fields.distance_field(seg, grid, strokes, valid, backend="numba")
    n = fields.naive_distance(seg, grid, strokes, valid)
    assert torch.allclose(a, b, atol=1e-6)
    assert torch.allclose(a, n, atol=1e-6)
    # masked curves do not count
    only = fields.distance_field(seg[:, :1], grid, backend="eager")
    mask1 = torch.zeros(4, 23, dtype=torch.bool)
    mask1[:, 0] = True
    assert torch.allclose(fields.distance_field(seg, grid, valid=mask1), only, atol=1e-6)


@pytest.mark.parametrize("backend", ["eager", "numba"])
def test_gradcheck_float64(backend):
    torch.manual_seed(2)
    seg = torch.tensor([[[[0.2, 0.3], [0.5, 0.9], [0.8, 0.35]],
                         [[0.15, 0.75], [0.5, 0.6], [0.85, 0.8]]]], dtype=torch.float64,
                       requires_grad=True)
    strokes = torch.tensor([[0.01, 0.02]], dtype=torch.float64, requires_grad=True)
    grid = torch.tensor([[0.5, 0.45], [0.3, 0.2], [0.9, 0.5], [0.5, 0.95], [0.05, 0.6],
                         [0.6, 0.72]], dtype=torch.float64)
    f = lambda s, w: fields.distance_field(s, grid, strokes=w, backend=backend)  # noqa: E731
    assert torch.autograd.gradcheck(f, (seg, strokes), eps=1e-6, atol=1e-5)


@pytest.mark.parametrize("backend", ["eager", "numba"])
def test_points_per_sample_and_their_gradient(backend):
    """A (B, P, 2) grid gives each sample its own query points (refinement's truth and
    curve samples); the gradient w.r.t. the points is the unit vector away from the curve."""
    torch.manual_seed(4)
    seg = torch.rand(3, 6, 3, 2, dtype=torch.float64)
    valid = torch.rand(3, 6) > 0.2
    valid[:, 0] = True
    pts = torch.rand(3, 50, 2, dtype=torch.float64, requires_grad=True)
    d = fields.distance_field(seg, pts, valid=valid, backend=backend)
    for b in range(3):
        one = fields.distance_field(seg[b:b + 1], pts[b].detach(), valid=valid[b:b + 1],
                                    backend=backend)
        assert torch.allclose(d[b], one[0], atol=1e-9)
    assert torch.allclose(d, fields.naive_distance(seg, pts.detach(), valid=valid), atol=1e-6)
    f = lambda p: fields.distance_field(seg, p, valid=valid, backend=backend)  # noqa: E731
    assert torch.autograd.gradcheck(f, (pts,), eps=1e-7, atol=1e-5)


def test_envelope_gradient_matches_naive_autograd():
    torch.manual_seed(3)
    grid = torch.tensor(pixel_grid(32), dtype=torch.float64)
    seg = torch.rand(2, 5, 3, 2, dtype=torch.float64, requires_grad=True)
    g1, = torch.autograd.grad(fields.distance_field(seg, grid).sum(), seg)
    g2, = torch.autograd.grad(fields.naive_distance(seg, grid).sum(), seg)
    assert torch.allclose(g1, g2, atol=1e-6)


def test_target_field_of_a_square(box_font):
    s = sample_glyph(FontSource(box_font).glyph("A"), res=RES, field=True)
    # the 600x700 box placed on the canvas: height 0.8, width 0.8*6/7, centred
    w = 0.8 * 600 / 700
    x0, x1, y0, y1 = 0.5 - w / 2, 0.5 + w / 2, 0.1, 0.9
    g = pixel_grid(RES, dtype=np.float64)
    x, y = g[:, 0], g[:, 1]
    dx = np.maximum(np.maximum(x0 - x, x - x1), 0)
    dy = np.maximum(np.maximum(y0 - y, y - y1), 0)
    outside = np.hypot(dx, dy)
    inside = np.minimum.reduce([x - x0, x1 - x, y - y0, y1 - y])
    inside_mask = (x > x0) & (x < x1) & (y > y0) & (y < y1)
    exact = np.where(inside_mask, inside, outside) * RES
    assert np.abs(s.field.ravel() - exact).max() < 1e-3


def test_target_field_of_a_circle():
    from conftest import draw_circle_quads
    from glyphvec.geometry.outline import QuadSegmentPen
    from glyphvec.inputs.canvas import place
    pen = QuadSegmentPen()
    draw_circle_quads(pen, 450.0, 350.0, 350.0)  # exact (unrounded) quadratic arcs
    _, oc = place(pen.outline())
    field = fields.outline_field(oc.segments, RES).numpy()
    g = pixel_grid(RES, dtype=np.float64)
    r = 0.4  # the circle's bbox is its diameter: 0.8 of the canvas
    exact = np.abs(np.hypot(g[:, 0] - 0.5, g[:, 1] - 0.5) - r) * RES
    # 32 quadratic arcs deviate from the circle by at most r*((cos h + sec h)/2 - 1)
    h = math.pi / 32
    dev = r * RES * ((math.cos(h) + 1 / math.cos(h)) / 2 - 1)
    assert np.abs(field.ravel() - exact).max() < dev + 1e-3


def test_target_field_of_a_font_circle(box_font):
    # the same circle stored in a TrueType font: integer coordinates, off by <= 0.5 unit
    s = sample_glyph(FontSource(box_font).glyph("C"), res=RES, field=True)
    g = pixel_grid(RES, dtype=np.float64)
    exact = np.abs(np.hypot(g[:, 0] - 0.5, g[:, 1] - 0.5) - 0.4) * RES
    unit_px = 0.8 * RES / 700
    assert np.abs(s.field.ravel() - exact).max() < 0.75 * unit_px
