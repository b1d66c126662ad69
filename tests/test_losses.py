import math

import torch

from glyphvec.model import losses
from glyphvec.geometry.fields import distance_field
from glyphvec.geometry.frame import pixel_grid

RES = 32


def field_of(seg):
    grid = torch.tensor(pixel_grid(RES), dtype=seg.dtype)
    return distance_field(seg, grid)


def test_surface_and_alignment_vanish_on_the_target_only():
    seg = torch.tensor([[[[0.2, 0.3], [0.5, 0.9], [0.8, 0.35]]]], dtype=torch.float64)
    d = field_of(seg)
    # the smoothed delta has width, so identical shapes leave a small floor
    same = losses.surface_loss(d, d, RES).item()
    assert losses.alignment_loss(d, d, RES).item() < 1e-9
    near = field_of(seg + torch.tensor([0.03, 0.0], dtype=torch.float64))
    far = field_of(seg + torch.tensor([0.15, 0.0], dtype=torch.float64))
    s_near = losses.surface_loss(near, d, RES).item()
    s_far = losses.surface_loss(far, d, RES).item()
    assert same < s_near < s_far
    # a perpendicular line: normals disagree
    vert = torch.tensor([[[[0.5, 0.1], [0.5, 0.5], [0.5, 0.9]]]], dtype=torch.float64)
    horiz = torch.tensor([[[[0.1, 0.5], [0.5, 0.5], [0.9, 0.5]]]], dtype=torch.float64)
    assert losses.alignment_loss(field_of(vert), field_of(horiz), RES).item() > 0.3


def test_surface_loss_gradient_moves_curve_to_target():
    target = torch.tensor([[[[0.2, 0.5], [0.5, 0.5], [0.8, 0.5]]]], dtype=torch.float64)
    seg = (target + torch.tensor([0.0, 0.02], dtype=torch.float64)).requires_grad_()
    dt = field_of(target)
    loss = losses.surface_loss(field_of(seg), dt, RES).sum()
    loss.backward()
    assert (seg.grad[..., 1] > 0).all()  # gradient descent moves y down towards 0.5


def test_template_weight_schedule():
    assert losses.template_weight(0) == 10
    assert losses.template_weight(1500) == 10
    assert math.isclose(losses.template_weight(2000), 10 * math.exp(-1))


def test_template_loss_masks_absent_curves():
    p = torch.zeros(1, 3, 2, 2)
    t = torch.ones(1, 3, 2, 2)
    m = torch.tensor([[True, True, False]])
    assert losses.template_loss(p, t, m).item() == 4.0


def test_chamfer_zero_for_identical_and_positive_otherwise():
    seg = torch.tensor([[[[0.2, 0.5], [0.5, 0.5], [0.8, 0.5]]]])
    mask = torch.ones(1, 1, dtype=torch.bool)
    pts = losses.sample_curves(seg, 64)
    assert losses.chamfer_loss(seg, mask, pts).item() < 1e-10
    assert losses.chamfer_loss(seg + 0.1, mask, pts).item() > 0.005


def test_stroke_lift_thickens():
    seg = torch.tensor([[[[0.2, 0.5], [0.5, 0.5], [0.8, 0.5]]]])
    grid = torch.tensor([[0.5, 0.52]])
    d0 = distance_field(seg, grid)
    d1 = distance_field(seg, grid, strokes=torch.tensor([[0.01]]))
    assert torch.allclose(d1, losses.stroke_lift(d0, 0.01))


def test_band_alignment_counts_only_near_the_true_outline():
    seg = torch.tensor([[[[0.2, 0.3], [0.5, 0.9], [0.8, 0.35]]]], dtype=torch.float64)
    d = field_of(seg)
    assert losses.alignment_loss(d, d, RES, "band").item() < 1e-9
    vert = field_of(torch.tensor([[[[0.5, 0.1], [0.5, 0.5], [0.5, 0.9]]]], dtype=torch.float64))
    horiz = field_of(torch.tensor([[[[0.1, 0.5], [0.5, 0.5], [0.9, 0.5]]]],
                                  dtype=torch.float64))
    grid_ = losses.alignment_loss(vert, horiz, RES, "grid").item()
    band = losses.alignment_loss(vert, horiz, RES, "band").item()
    # the band term is the grid term weighted by the truth's occupancy (≤ 1, zero far away)
    assert 0 < band < grid_
    o = losses.occupancy(horiz, RES)
    n_p, n_t = losses.field_normals(vert, RES), losses.field_normals(horiz, RES)
    dot = (n_p * n_t).sum(-1).flatten(1)
    assert math.isclose(band, ((1 - dot * dot) * o).mean().item(), rel_tol=1e-9)
    try:
        losses.alignment_loss(vert, horiz, RES, "everywhere")
    except ValueError as e:
        assert "everywhere" in str(e)
    else:
        raise AssertionError("unknown region accepted")


def test_fold_loss_counts_control_points_behind_a_curves_ends_only():
    """Zero for curves whose control point projects onto their chord (straight or bowed,
    whatever the bulge); the squared distance in px a control point lies behind the start
    or past the end along the chord otherwise; absent curves count for nothing; its
    gradient moves the control point back over the chord."""
    seg = torch.tensor([[[[0.2, 0.5], [0.4, 0.5], [0.6, 0.5]],     # straight
                         [[0.6, 0.5], [0.3, 0.9], [0.2, 0.5]],     # bowed, control inside
                         [[0.1, 0.1], [0.9, 0.9], [0.5, 0.1]]]],   # absent, folded
                       dtype=torch.float64)
    mask = torch.tensor([[True, True, False]])
    assert losses.fold_loss(seg, mask, 128).item() == 0
    back = seg.clone()
    # 3 px behind curve 0's start
    back[0, 0, 1] = torch.tensor([0.2 - 3 / 128, 0.6], dtype=torch.float64)
    f = losses.fold_loss(back, mask, 128)
    assert math.isclose(f.item(), 3.0 ** 2 / 2, rel_tol=1e-9)  # one of 2 curves
    past = seg.clone()
    # 2 px past curve 1's end (its chord runs from x = 0.6 to 0.2)
    past[0, 1, 1] = torch.tensor([0.2 - 2 / 128, 0.8], dtype=torch.float64)
    assert math.isclose(losses.fold_loss(past, mask, 128).item(), 2.0 ** 2 / 2, rel_tol=1e-9)
    junk = back.clone()
    junk[0, 2, 1] = torch.tensor([5.0, 5.0])
    assert torch.equal(losses.fold_loss(junk, mask, 128), f)
    x = back.clone().requires_grad_(True)
    losses.fold_loss(x, mask, 128).backward()
    assert x.grad[0, 0, 1, 0].item() < 0  # descent moves it forward, onto the chord
    assert x.grad[0, 2].abs().sum() == 0


def test_order_loss_is_a_swap_of_neighbours_not_a_shift():
    """Zero when the correction keeps the points beneath, or moves them all alike; grows
    with how far a point is moved back past the next along its contour; absent curves and
    points beneath within a pixel of each other count for nothing."""
    beneath = torch.tensor([[[[0.2, 0.5], [0.4, 0.5]], [[0.6, 0.5], [0.4, 0.7]],
                             [[0.9, 0.9], [0.9, 0.9]]]])  # 2 curves of a loop, 1 absent
    nxt = torch.tensor([[1, 0, 2]])
    mask = torch.tensor([[True, True, False]])
    assert losses.order_loss(beneath, beneath, nxt, mask, 128).item() == 0
    assert losses.order_loss(beneath + 0.05, beneath, nxt, mask, 128).item() < 1e-9
    swapped = beneath.clone()
    swapped[0, 0, 1, 0] = 0.64  # curve 0's control point 3 px beyond curve 1's start (0.6)
    o = losses.order_loss(swapped, beneath, nxt, mask, 128)
    assert math.isclose(o.item(), (0.04 * 128) ** 2 / 4, rel_tol=1e-4)  # one of 4 points
    far = swapped.clone()
    far[0, 0, 1, 0] = 0.7
    assert losses.order_loss(far, beneath, nxt, mask, 128) > o
    junk = swapped.clone()
    junk[0, 2] = 0.1  # the absent curve
    assert torch.equal(losses.order_loss(junk, beneath, nxt, mask, 128), o)
    near = beneath.clone()
    near[0, 1, 0, 0] = 0.4 + 0.2 / 128  # curve 1's start 0.2 px after curve 0's control
    moved = near.clone()
    moved[0, 1, 0, 0] = 0.4 - 0.8 / 128  # ... now 0.8 px before it: 0.2 of the weight
    assert math.isclose(losses.order_loss(moved, near, nxt, mask, 128).item(),
                        (0.8 * 0.2) ** 2 / 4, rel_tol=1e-3)
    p = swapped.clone().requires_grad_(True)
    losses.order_loss(p, beneath, nxt, mask, 128).backward()
    assert p.grad[0, 0, 1, 0] > 0 and p.grad[0, 1, 0, 0] < 0  # pushed back apart


def _square_loop(x0, y0, x1, y1, reverse=False):
    """A closed loop of 4 straight quadratics (control points at the middles), (C, 3, 2)."""
    corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    if reverse:
        corners = corners[::-1]
    segs = []
    for i in range(4):
        a, c = torch.tensor(corners[i]), torch.tensor(corners[(i + 1) % 4])
        segs.append(torch.stack([a, (a + c) / 2, c]))
    return torch.stack(segs).double()


def _fill(R, x0, y0, x1, y1):
    """A raster (1, 1, R, R), row = y, with ones on the pixels of [x0, x1) × [y0, y1)."""
    f = torch.zeros(1, 1, R, R)
    f[0, 0, int(y0 * R):int(y1 * R), int(x0 * R):int(x1 * R)] = 1
    return f


def test_fill_iou_is_the_areas_overlap_whatever_the_loops_direction():
    """The IoU of a loop's fill with a raster, from integrals along the loop: a square
    against the raster of its left half is ½, of itself 1, either way round; a counter
    (the inner loop the other way) takes its area out of the fill."""
    mask = torch.ones(1, 4, dtype=torch.bool)
    for rev in (False, True):
        sq = _square_loop(0.25, 0.25, 0.75, 0.75, rev)[None]
        half = losses.fill_iou(sq, mask, _fill(128, 0.25, 0.25, 0.5, 0.75))
        assert math.isclose(half.item(), 0.5, abs_tol=5e-3)
        whole = losses.fill_iou(sq, mask, _fill(128, 0.25, 0.25, 0.75, 0.75))
        assert math.isclose(whole.item(), 1.0, abs_tol=5e-3)
        away = losses.fill_iou(sq, mask, _fill(128, 0.0, 0.0, 0.2, 0.2))
        assert away.item() < 1e-6
    ring = torch.cat([_square_loop(0.25, 0.25, 0.75, 0.75),
                      _square_loop(0.375, 0.375, 0.625, 0.625, reverse=True)])[None]
    ring_fill = _fill(128, 0.25, 0.25, 0.75, 0.75)
    ring_fill[0, 0, 48:80, 48:80] = 0
    two = torch.ones(1, 8, dtype=torch.bool)
    assert math.isclose(losses.fill_iou(ring, two, ring_fill).item(), 1.0, abs_tol=5e-3)
    # filled where the counter is: the ring is 3/4 of the square
    assert math.isclose(losses.fill_iou(ring, two, _fill(128, 0.25, 0.25, 0.75, 0.75)).item(),
                        0.75, abs_tol=5e-3)
    # the counter's curves absent: the outer loop alone, against the ring's raster
    outer = torch.tensor([[True] * 4 + [False] * 4])
    assert math.isclose(losses.fill_iou(ring, outer, ring_fill).item(), 0.75, abs_tol=5e-3)


def test_fill_iou_moves_the_outline_to_the_rasters_edge():
    """Its gradient pushes a loop drawn inside the raster's fill outwards and one drawn
    around it inwards, and it is the metric's IoU on a glyph's pixels (coverage ≥ ½)."""
    mask = torch.ones(1, 4, dtype=torch.bool)
    fill = _fill(128, 0.25, 0.25, 0.75, 0.75)
    for lo, hi, out in ((0.3, 0.7, True), (0.2, 0.8, False)):
        corners = torch.tensor([[lo, lo], [hi, lo], [hi, hi], [lo, hi]],
                               dtype=torch.float64, requires_grad=True)
        nxt = corners.roll(-1, 0)  # a curve ends where the next starts, as the network's do
        sq = torch.stack([corners, (corners + nxt) / 2, nxt], 1)[None]
        (1 - losses.fill_iou(sq, mask, fill)).sum().backward()
        step = -corners.grad  # where gradient descent moves each corner
        radial = ((corners.detach() - 0.5) * step).sum(-1)
        assert bool((radial > 0).all()) == out and bool((radial < 0).all()) != out
    from glyphvec.geometry.metrics import iou
    from glyphvec.geometry.outline import Outline
    from glyphvec.geometry.raster import coverage
    sq = _square_loop(0.2, 0.3, 0.7, 0.8)
    truth = Outline([_square_loop(0.25, 0.25, 0.75, 0.75).numpy()])
    pred = Outline([sq.numpy()])
    cov = torch.tensor(coverage(truth, 128), dtype=torch.float32)[None, None]
    smooth = losses.fill_iou(sq[None], mask, cov).item()
    assert math.isclose(smooth, iou(truth, pred), abs_tol=0.01)
