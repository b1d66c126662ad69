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
