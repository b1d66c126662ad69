"""Small folds taken out of the network's own curves (glyphvec/geometry/untangle.py, through
fitting.untangled): a small loop is cut at its crossing and a hook straightened, the
contour keeps its curves and its order, the rest of the outline stays where it was, and a
large crossing (a wrong shape, not a fold) is left for the checks to report.  Where there
is an outline to fit a folded glyph to (``vectorize --no-refine``) the fit is kept."""
from __future__ import annotations

import numpy as np

from glyphvec.apps.refine import refined
from glyphvec.geometry.curves import CurveSet, Topology, segments_from_points
from glyphvec.geometry.metrics import chamfer_px
from glyphvec.geometry.outline import eval_quad
from glyphvec.geometry.fitting import straighten_folds, untangled
from glyphvec.geometry.structure import cusps, problems
from glyphvec.geometry.untangle import (FOLD_GAP_PX, FOLD_PX, HOOK_PX, MAX_LOOP_PX,
                                        MAX_THIN_LOOP_PX, STUB_PX, _along, crossings,
                                        _turns, cut_folds, cut_loops, fill_change, overshoot,
                                        piece, unhook)


def _straight(points):
    """A closed chain of straight quadratics through ``points`` (canvas units), as a
    CurveSet's (n, 2, 2) start and control points."""
    p = np.asarray(points, float)
    return np.stack([p, 0.5 * (p + np.roll(p, -1, 0))], 1)


def _cs(*contours):
    return CurveSet(np.concatenate(contours), Topology(tuple(len(c) for c in contours)))


#: a box whose right edge makes a small loop (about 9 px long at 128²) before it goes on up
LOOPED = [(0.2, 0.2), (0.8, 0.2), (0.79, 0.48), (0.82, 0.52), (0.82, 0.49), (0.79, 0.53),
          (0.8, 0.8), (0.2, 0.8)]


def test_a_small_loop_is_cut_at_its_crossing_and_the_rest_stays():
    cs = _cs(_straight(LOOPED))
    assert "contour 0 folds or crosses itself" in problems(cs.outline())
    out = untangled(cs)
    assert problems(out.outline()) == []
    assert out.topology == cs.topology and len(out.points) == len(cs.points)
    # the box's corners and the curves away from the loop are where they were
    for k in (0, 1, 6, 7):
        np.testing.assert_array_equal(out.points[k], cs.points[k])
    # the loop's crossing, about (0.808, 0.505), is now an on-curve point
    on = out.points[:, 0]
    assert np.linalg.norm(on - [0.80875, 0.505], axis=1).min() < 1e-6
    # what stays of the two edges the loop joined: each new point lies on one of them
    x = np.array([0.80875, 0.505])
    for q in on[2:6]:
        assert min(_off(q, np.array([0.79, 0.48]), x), _off(q, x, np.array([0.79, 0.53]))) < 1e-9


def _off(q, a, b):
    """Distance of ``q`` from the segment a–b."""
    t = np.clip((q - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
    return float(np.linalg.norm(a + t * (b - a) - q))


def test_a_loop_in_one_contour_leaves_the_others_alone():
    inner = _straight([(0.4, 0.4), (0.4, 0.6), (0.6, 0.6), (0.6, 0.4)])
    cs = _cs(_straight(LOOPED), inner)
    out = untangled(cs)
    assert problems(out.outline()) == []
    np.testing.assert_array_equal(out.points[8:], cs.points[8:])


def test_a_hook_that_turns_back_along_the_next_curve_is_undone():
    # a Q's tail where it meets the bowl, as the network drew it for one held-out face
    q = np.array([[56.85, 92.87, 69.86, 94.95], [71.34, 94.79, 77.00, 100.90],
                  [75.40, 98.21, 78.69, 104.00], [84.26, 113.50, 93.79, 117.13],
                  [92.03, 108.76, 80, 80], [70, 60, 60, 75]]).reshape(-1, 2, 2) / 128
    cs = _cs(q)
    assert problems(cs.outline()) == ["contour 0: doubles back over a neighbour at point 2"]
    assert crossings(cs.segments) == []
    out = untangled(cs)
    assert problems(out.outline()) == []
    np.testing.assert_array_equal(out.points[:, 0], cs.points[:, 0])  # no point moved
    a, b, e = out.segments[1]
    assert abs((e - b) @ (e - a)) < 1e-12  # it meets its end square to its chord
    # its control moved along the chord only, the curve by under 1.5 px (it ran on 0.8)
    move = (out.points[1, 1] - cs.points[1, 1]) * 128
    assert 0.5 < np.linalg.norm(move) < 3.0
    assert abs(move[0] * (e - a)[1] - move[1] * (e - a)[0]) < 1e-9
    changed = np.nonzero(np.any(out.points != cs.points, axis=(1, 2)))[0]
    assert changed.tolist() == [1]


def _flicked(back_px):
    """A box whose right edge, 42 px long, ends at the top right corner heading right: its
    control point ``back_px`` pixels left of the corner, at the corner's height; the top
    edge leaves the corner heading left (an F's crossbar as the network drew it for one
    held-out face, Open Sans)."""
    corner = np.array([0.7, 0.475])
    return _cs(np.array([[[0.2, 0.8], [0.45, 0.8]],
                         [[0.7, 0.8], corner - [back_px / 128, -0.0002]],
                         [corner, [0.45, 0.475]],
                         [[0.2, 0.475], [0.2, 0.6375]]]))


def test_a_flick_at_a_corner_is_made_straight():
    cs = _flicked(0.3)
    assert problems(cs.outline()) == ["contour 0: doubles back over a neighbour at point 2"]
    out = untangled(cs)
    assert problems(out.outline()) == []
    np.testing.assert_array_equal(out.points[:, 0], cs.points[:, 0])  # no point moved
    changed = np.nonzero(np.any(out.points != cs.points, axis=(1, 2)))[0]
    assert changed.tolist() == [1]
    a, b, e = out.segments[1]
    np.testing.assert_allclose(b, 0.5 * (a + e))
    # the curve moved by under half a pixel: it was nearly straight
    was = eval_quad(cs.segments[1:2], np.linspace(0, 1, 201)[None])[0]
    assert np.abs(was[:, 0] - 0.7).max() * 128 < 0.5
    # a control point 3 px from the corner turns the edge there on purpose: left as it is
    far = _flicked(3.0)
    assert problems(far.outline()) == ["contour 0: doubles back over a neighbour at point 2"]
    assert untangled(far) is far


def test_a_long_spike_of_the_letter_is_not_a_hook():
    # a curve that runs 6.7 px on past its end before it comes back, and the next curve
    # leaving that end the way it came: a spike drawn on purpose, left as it is
    spike = np.array([[40, 40, 80, 41], [60, 40, 70, 40.5], [70, 70, 50, 70]],
                     float).reshape(-1, 2, 2) / 128
    seg = _cs(spike).segments
    assert cusps(seg)[1]
    assert unhook(seg) is None
    short = spike.copy()
    short[0, 1] = np.array([62, 40.05]) / 128  # runs on under a pixel: a hook, undone
    assert unhook(_cs(short).segments) is not None


def test_a_long_crossing_is_a_wrong_shape_and_is_left_as_it_is():
    # a figure of eight: the two halves cross in the middle, each far longer than a fold
    eight = _cs(_straight([(0.2, 0.2), (0.8, 0.8), (0.8, 0.2), (0.2, 0.8)]))
    assert any("folds or crosses" in p for p in problems(eight.outline()))
    assert untangled(eight) is eight
    # the same loop as LOOPED's, grown past MAX_LOOP_PX, is not cut either
    big = np.array(LOOPED)
    big[2:6] = [0.8, 0.5] + (big[2:6] - [0.8, 0.5]) * (2.5 * MAX_LOOP_PX / 9)
    cs = _cs(_straight(big))
    assert any("folds or crosses" in p for p in problems(cs.outline()))
    assert untangled(cs) is cs


def _hairpin(width, far=0.98):
    """A box whose right edge runs out to the right as far as ``far`` and back, ``width``
    (canvas units) below the way out, then turns up across it at x ≈ 0.857: a loop
    longer than MAX_LOOP_PX (31 px as drawn) whose ink is a sliver when ``width`` is
    small."""
    return _cs(_straight([(0.2, 0.2), (0.8, 0.2), (0.8, 0.49), (far, 0.49),
                          (far, 0.49 - width), (0.86, 0.49 - width), (0.84, 0.52),
                          (0.8, 0.8), (0.2, 0.8)]))


def test_a_thin_loop_is_a_fold_and_is_cut_up_to_a_length():
    cs = _hairpin(0.002)  # 0.26 px apart, out and back 2 × 16 px from the crossing
    assert 2 * (0.98 - 0.857) * 128 > MAX_LOOP_PX
    assert "contour 0 folds or crosses itself" in problems(cs.outline())
    assert len(crossings(cs.segments)) == 1
    out = untangled(cs)
    assert problems(out.outline()) == []
    assert out.topology == cs.topology
    for k in (0, 1, 2, 7, 8):  # the box and the edge into the loop start where they did
        np.testing.assert_array_equal(out.points[k, 0], cs.points[k, 0])
    # nothing is left past the crossing: the cut took the loop, a sliver of ink
    assert out.points[:, 0, 0].max() < 0.86 and cs.points[:, 0, 0].max() == 0.98
    # its sides 0.9 px apart (0.40 px of ink along it on average): under a pixel, still a
    # fold, cut the same way
    near = _hairpin(0.007)
    assert "contour 0 folds or crosses itself" in problems(near.outline())
    out = untangled(near)
    assert problems(out.outline()) == [] and out.points[:, 0, 0].max() < 0.86
    # the same loop 2.6 px wide holds ink: a piece of the letter, left as it is
    wide = _hairpin(0.02)
    assert any("folds or crosses" in p for p in problems(wide.outline()))
    assert untangled(wide) is wide
    # and as thin but twice MAX_THIN_LOOP_PX long it can trace a part of the letter
    long = _hairpin(0.002, far=0.857 + MAX_THIN_LOOP_PX / 128)
    assert any("folds or crosses" in p for p in problems(long.outline()))
    assert untangled(long) is long


#: a box's ink around a counter (the counter's contours below run the other way)
INKED = [(0.02, 0.02), (0.02, 0.995), (0.995, 0.995), (0.995, 0.02)]


def _spur(ctrl=(1.1, 0.95)):
    """A counter whose bottom edge, at its point 3 (0.5, 0.8), runs on to the right into
    the box's ink and back up over itself (one curve, its control at ``ctrl``) to (0.2,
    0.5): a loop of 68 px, 1.3 px wide, that holds that one point, as the network draws
    Quicksand's and Mukta's Q counters run out into the bowl."""
    c = _straight([(0.2, 0.2), (0.8, 0.2), (0.8, 0.8), (0.5, 0.8), (0.2, 0.5)])
    c[3, 1] = ctrl
    return c


def test_a_counters_corner_run_on_into_the_ink_is_cut_however_long_and_wide():
    cs = _cs(_straight(INKED), _spur())
    assert problems(cs.outline()) == ["contour 1 folds or crosses itself"]
    out = untangled(cs)
    assert problems(out.outline()) == [] and out.topology == cs.topology
    np.testing.assert_array_equal(out.points[:4], cs.points[:4])  # the box stays
    np.testing.assert_array_equal(out.points[4:6], cs.points[4:6])  # and the counter's top
    # the loop is ink with or without it: a filled render cannot show the cut
    assert fill_change(cs.segments[4:], out.segments[4:], [cs.segments[:4]]) < 0.05
    # only a counter's: the same contour, not taken for one, keeps its loop
    spur, box = cs.segments[4:], [cs.segments[:4]]
    assert cut_loops(spur, others=box, counter=True) is not None
    assert cut_loops(spur, others=box) is None
    # where the box runs the other way the loop is paper between two inked sides, which a
    # cut would fill, so it stays
    other = _cs(_straight(INKED[::-1]), _spur())
    assert any("folds or crosses" in p for p in problems(other.outline()))
    assert untangled(other) is other
    # a loop over several points in the ink can trace a part of the letter its crossing
    # hid (Modak's E: the slit of an arm), and is left when neither short nor thin
    wide = _cs(_straight(INKED), _hairpin(0.02).points)
    assert any("folds or crosses" in p for p in problems(wide.outline()))
    assert untangled(wide) is wide


#: contour 0 of a Q as the network drew it for one held-out face (Cabin), pixels at 128²:
#: two small loops where the tail leaves the bowl, the first crossing 0.2 px before the end
#: of curve 4, which then turns back along curve 5
CABIN_Q = np.array([
    [31.4, 24.29, 14.37, 40.51], [15.63, 67.84, 15.22, 77.73], [22.02, 91.59, 31.03, 106.71],
    [46.46, 112.79, 73.84, 116.93], [79.49, 112.79, 83.2, 111.51], [79.23, 112.9, 93.86, 106.68],
    [90.12, 106.89, 105.44, 114.25], [107.7, 108.85, 110.87, 105.31],
    [106.96, 100.91, 102.78, 98.47], [102.58, 97.8, 105.4, 91.74], [108.22, 85.68, 112.3, 76.34],
    [112.85, 67.18, 111.06, 55.84], [109.28, 44.5, 105.0, 25.34], [79.75, 15.04, 74.62, 13.08],
    [64.16, 12.85, 47.22, 11.99]]).reshape(-1, 2, 2) / 128


def test_a_stub_left_where_a_loop_is_cut_goes_and_its_neighbour_meets_the_crossing():
    cs = _cs(CABIN_Q)
    assert problems(cs.outline()) == ["contour 0: doubles back over a neighbour at point 5",
                                      "contour 0 folds or crosses itself"]
    (u1, u2), _ = crossings(cs.segments)
    assert int(u1) == 3 and int(u2) == 4 and (1 - u2 % 1) * np.linalg.norm(
        CABIN_Q[5, 0] - CABIN_Q[4, 0]) * 128 < STUB_PX  # what stays of curve 4: a stub
    out = untangled(cs)
    assert problems(out.outline()) == []
    assert out.topology == cs.topology
    # no curve is left as short as the stub, and point 5 (where it met curve 5) moved
    # to the crossing, less than STUB_PX away
    chord = np.linalg.norm(out.segments[:, 2] - out.segments[:, 0], axis=1) * 128
    assert chord.min() > 1.0
    assert 0 < np.linalg.norm(out.points[5, 0] - cs.points[5, 0]) * 128 < STUB_PX
    # the bowl away from the tail is where it was
    np.testing.assert_array_equal(out.points[7:], cs.points[7:])
    np.testing.assert_array_equal(out.points[:3], cs.points[:3])


def _only_made_straight(cs, k):
    """Untangling ``cs`` leaves it clean with only curve ``k``'s control point moved, to
    its chord's middle."""
    out = untangled(cs)
    assert problems(out.outline()) == []
    moved = np.nonzero(np.any(out.points != cs.points, axis=2))
    assert moved[0].tolist() == [k] and moved[1].tolist() == [1]
    np.testing.assert_allclose(out.points[k, 1], 0.5 * (cs.segments[k, 0] + cs.segments[k, 2]))


#: contour 0 of a Q as the network drew it for TeX Gyre Adventor Bold (issue 19's
#: thirty-fourth session's XJJ, after its loops were cut), pixels at 128²: curve 4, of a
#: 0.35 px chord, turns back against curve 5 at point 5
ADVENTOR_Q = np.array([
    [27.61, 28.1, 10.12, 47.05], [13.19, 71.23, 15.26, 77.88], [17.32, 84.53, 29.79, 106.3],
    [51.0, 111.22, 66.29, 115.08], [77.69, 110.8, 78.49, 110.86], [77.81, 111.13, 84.96, 108.82],
    [87.54, 107.75, 110.64, 115.79], [115.65, 111.37, 115.94, 102.67],
    [112.56, 97.07, 102.24, 96.53], [103.63, 93.98, 106.4, 89.68], [109.17, 85.39, 112.87, 75.43],
    [113.83, 68.89, 112.06, 58.43], [110.3, 47.98, 108.21, 31.21], [81.01, 17.17, 76.07, 16.03],
    [66.84, 14.81, 47.07, 13.1]]).reshape(-1, 2, 2) / 128


def test_a_stub_that_turns_back_at_a_point_is_made_straight():
    cs = _cs(ADVENTOR_Q)
    assert problems(cs.outline()) == ["contour 0: doubles back over a neighbour at point 5"]
    assert np.linalg.norm(ADVENTOR_Q[5, 0] - ADVENTOR_Q[4, 0]) * 128 < STUB_PX
    _only_made_straight(cs, 4)  # the stub


#: contour 0 of an L as XJJ drew it for Mplus 2 Thin, pixels at 128²: curve 7, the foot's
#: end 2.5 px tall, runs a hair past point 8 and arrives heading right, and curve 8 leaves
#: it heading left
MPLUS_L = np.array([
    [31.04, 12.82, 30.66, 20.05], [30.94, 38.88, 30.89, 59.4], [30.87, 81.55, 30.9, 98.02],
    [30.81, 104.03, 30.95, 114.62], [31.25, 115.02, 48.74, 115.07],
    [63.71, 114.97, 68.08, 115.01], [72.46, 115.04, 81.16, 115.01],
    [96.77, 115.05, 96.42, 112.33], [97.26, 112.56, 95.58, 112.15],
    [77.33, 112.41, 57.98, 112.28], [33.76, 112.41, 34.04, 96.98],
    [33.99, 79.82, 34.14, 67.68], [34.15, 41.18, 34.08, 35.52], [34.01, 29.86, 34.15, 13.51],
    [33.87, 12.9, 31.26, 13.08]]).reshape(-1, 2, 2) / 128


def test_a_flick_is_made_straight_where_undoing_its_hook_leaves_the_point_turned_back():
    cs = _cs(MPLUS_L)
    assert problems(cs.outline()) == ["contour 0: doubles back over a neighbour at point 8"]
    _only_made_straight(cs, 7)  # the foot's end


#: contour 0 of a T as XJJ drew it for FreeFarsi Bold Italic, pixels at 128²: curve 2
#: leaves point 2 heading back along curve 1 (the bar's underside) for 1.5 px before it
#: turns, a hook too long for its control point to undo
FREEFARSI_T = np.array([
    [23.23, 12.75, 9.06, 55.33], [20.77, 39.46, 29.97, 19.73], [46.61, 19.08, 41.24, 19.39],
    [54.73, 17.28, 38.53, 78.52], [38.24, 79.98, 30.84, 111.2], [26.48, 109.2, 13.61, 111.01],
    [14.58, 114.93, 27.53, 114.95], [67.91, 115.33, 72.56, 110.51],
    [56.93, 109.08, 56.34, 100.33], [68.0, 61.47, 69.11, 56.6], [78.78, 18.76, 80.81, 16.6],
    [93.7, 20.1, 102.2, 22.97], [102.1, 41.86, 105.14, 55.82], [113.44, 12.15, 108.53, 13.74],
    [89.12, 12.78, 26.22, 13.17]]).reshape(-1, 2, 2) / 128


def test_a_fold_along_the_curve_beside_is_cut_at_its_turn():
    cs = _cs(FREEFARSI_T)
    assert problems(cs.outline()) == ["contour 0: doubles back over a neighbour at point 2"]
    seg = cs.segments
    assert HOOK_PX < overshoot(seg[2], False) * 128 <= FOLD_PX  # too long to unhook
    out = untangled(cs)
    assert problems(out.outline()) == []
    moved = sorted(set(np.nonzero(np.any(out.points != cs.points, axis=2))[0].tolist()))
    assert moved == [1, 2]  # the two curves at the point, nothing else
    new = out.segments
    # point 2 moved back along curve 1 to where the fold turned, by about its length
    along = np.linalg.norm(eval_quad(seg[1:2], np.linspace(0, 1, 513)[None])[0] - new[2, 0],
                           axis=1)
    assert along.min() * 128 <= FOLD_GAP_PX
    assert 1.0 < np.linalg.norm(new[2, 0] - seg[2, 0]) * 128 < 2.0
    # curve 1 is the part of itself up to there: its points lie on the old curve
    on = eval_quad(new[1:2], np.linspace(0, 1, 17)[None])[0]
    old = eval_quad(seg[1:2], np.linspace(0, 1, 2049)[None])[0]
    gap = np.linalg.norm(on[:, None] - old[None], axis=2).min(1)
    assert gap.max() * 128 <= FOLD_GAP_PX
    assert fill_change(seg, new) <= FOLD_PX * FOLD_GAP_PX
    # and only within its limit: this fold is longer than HOOK_PX
    assert cut_folds(seg, max_px=HOOK_PX) is None


#: contour 0 of a W as XJJ drew it for FreeFarsi Bold Italic, pixels at 128²: curve 9
#: leaves point 9 heading back along curve 8 (the top of the right arm) for 1.8 px, and
#: leaves curve 8 before it turns (0.9 px off it there)
FREEFARSI_W = np.array([
    [12.9, 28.57, 19.4, 30.66], [19.42, 51.74, 21.46, 75.65], [23.68, 100.42, 24.73, 101.59],
    [27.84, 99.59, 36.34, 84.71], [59.6, 50.56, 60.83, 62.05], [64.1, 99.3, 67.34, 104.54],
    [71.15, 93.8, 83.08, 73.95], [101.41, 42.89, 107.49, 31.86], [116.36, 28.83, 106.38, 25.31],
    [95.13, 29.62, 112.05, 24.05], [79.07, 72.43, 70.29, 29.95], [83.7, 27.94, 63.57, 26.91],
    [53.69, 28.2, 68.33, 40.7], [38.66, 73.77, 28.11, 18.71], [55.05, 28.1, 10.47, 26.35]
]).reshape(-1, 2, 2) / 128


def test_a_fold_that_leaves_the_curve_beside_before_its_turn_is_cut_where_it_leaves():
    cs = _cs(FREEFARSI_W)
    seg = cs.segments
    assert cusps(seg)[9]
    assert HOOK_PX < overshoot(seg[9], False) * 128 <= FOLD_PX
    tt, along = _along(seg[9], 256)
    turn = eval_quad(seg[9:10], tt[np.argmin(along)][None, None])[0, 0]
    beside = eval_quad(seg[8:9], np.linspace(0, 1, 2049)[None])[0]
    assert np.linalg.norm(beside - turn, axis=1).min() * 128 > FOLD_GAP_PX  # the turn is off it
    pts = cut_folds(seg)
    assert pts is not None
    moved = sorted(set(np.nonzero(np.any(pts != seg[:, :2], axis=2))[0].tolist()))
    assert moved == [8, 9]  # the two curves at the point, nothing else
    new = segments_from_points(pts, (np.arange(len(seg)) + 1) % len(seg))
    assert not cusps(new).any()
    # point 9 moved along curve 8, within FOLD_GAP_PX of it, to a place on the old curve 9
    assert np.linalg.norm(beside - new[9, 0], axis=1).min() * 128 <= FOLD_GAP_PX
    assert 1.0 < np.linalg.norm(new[9, 0] - seg[9, 0]) * 128 < FOLD_PX
    old = eval_quad(seg[9:10], np.linspace(0, 1, 4097)[None])[0]
    on = eval_quad(new[9:10], np.linspace(0, 1, 17)[None])[0]
    assert np.linalg.norm(on[:, None] - old[None], axis=2).min(1).max() * 128 < 1e-6
    assert fill_change(seg, new) <= FOLD_PX * FOLD_GAP_PX
    # the whole glyph (a small loop at curve 14 too) comes out clean
    assert problems(untangled(cs).outline()) == []


#: contour 0 of an L as XJJ drew it for FreeFarsi Bold Italic, pixels at 128²: curve 5
#: leaves point 5 heading back along curve 4 (the foot's underside) for 5.2 px
FREEFARSI_L = np.array([
    [40.93, 16.82, 50.0, 18.12], [50.0, 22.97, 40.61, 59.69], [33.8, 84.34, 29.73, 101.66],
    [26.7, 107.74, 11.73, 110.46], [12.81, 114.68, 16.7, 114.99],
    [55.37, 114.81, 44.34, 114.77], [56.68, 114.69, 71.79, 115.01],
    [99.56, 115.32, 115.63, 81.3], [112.7, 79.63, 99.05, 96.74], [86.31, 105.82, 76.79, 110.85],
    [53.03, 108.73, 56.29, 90.57], [61.68, 71.94, 67.89, 48.3], [71.47, 35.08, 74.06, 23.18],
    [79.65, 18.5, 94.38, 17.82], [92.09, 13.45, 27.51, 11.41]]).reshape(-1, 2, 2) / 128


def test_a_fold_of_a_few_pixels_along_the_curve_beside_is_cut():
    # longer than the 3 px the rule stopped at before the thirty-seventh session
    cs = _cs(FREEFARSI_L)
    seg = cs.segments
    assert problems(cs.outline()) == ["contour 0: doubles back over a neighbour at point 5"]
    assert 3.0 < overshoot(seg[5], False) * 128 <= FOLD_PX
    assert cut_folds(seg, max_px=3.0) is None
    out = untangled(cs)
    assert problems(out.outline()) == []
    moved = sorted(set(np.nonzero(np.any(out.points != cs.points, axis=2))[0].tolist()))
    assert moved == [4, 5]  # the two curves at the point, nothing else
    new = out.segments
    beside = eval_quad(seg[4:5], np.linspace(0, 1, 2049)[None])[0]
    assert np.linalg.norm(beside - new[5, 0], axis=1).min() * 128 <= FOLD_GAP_PX
    assert fill_change(seg, new) <= FOLD_PX * FOLD_GAP_PX


#: contour 0 of an X as XJJ drew it for FreeFarsi Bold Italic, pixels at 128²: curve 4
#: leaves point 4 heading back along curve 3 for 1.3 px, but turns 1.1 px off it, and
#: leaves it before any place where a cut would stop the point turning back
FREEFARSI_X = np.array([
    [37.68, 28.25, 46.76, 48.35], [55.84, 68.45, 44.21, 79.63], [24.87, 97.75, 12.95, 101.03],
    [12.37, 104.08, 19.12, 105.12], [44.14, 104.36, 21.45, 104.06],
    [56.82, 72.93, 75.36, 104.3], [52.8, 103.71, 93.35, 105.86], [94.99, 103.45, 95.64, 102.63],
    [90.04, 98.74, 82.88, 81.55], [73.98, 56.94, 78.66, 52.68], [100.62, 31.45, 107.43, 27.9],
    [116.32, 24.42, 91.65, 21.04], [84.01, 26.4, 102.96, 25.69], [72.59, 51.98, 56.33, 25.49],
    [76.91, 24.17, 20.46, 20.84]]).reshape(-1, 2, 2) / 128


def test_a_hook_that_turns_off_the_curve_beside_is_not_cut():
    seg = _cs(FREEFARSI_X).segments
    assert cusps(seg)[4]
    assert HOOK_PX < overshoot(seg[4], False) * 128 <= FOLD_PX
    assert cut_folds(seg) is None


#: an O as XJJ drew it for a decorative face (Tsextolo), pixels at 128²: both contours
#: cross themselves; once curve 10 is made straight the outline turns back at point 12
#: (a fold of curves 11 and 12), and cutting contour 0's loops leaves as many problems
DECORATIVE_O = (np.array([
    [29.96, 23.42, 18.55, 18.25], [24.75, 105.65, 32.54, 13.28], [22.09, 67.02, 24.16, 116.06],
    [25.84, 87.38, 22.29, 108.18], [32.47, 104.05, 33.58, 116.07], [48.56, 113, 53.44, 116.41],
    [49.65, 114.72, 85.54, 116.74], [91.57, 111.33, 104.24, 110.65],
    [105.01, 75.35, 95.81, 109.49], [106.19, 51.04, 96.88, 58.26], [105.08, 82.52, 104.61, 23.65],
    [105.19, 47.92, 102.87, 20.49], [100.56, 32.02, 102.16, 20.99], [94.46, 19.09, 84.18, 13.24],
    [79.67, 13.39, 30.95, 10.32]]).reshape(-1, 2, 2) / 128, np.array([
    [56.59, 38.35, 87.12, 13.78], [63.6, 60.76, 72.65, 113.21], [61.63, 102.57, 56.49, 61.57],
    [62.66, 102.85, 72.93, 8.32]]).reshape(-1, 2, 2) / 128)


def test_a_fold_cut_does_not_let_through_loop_cuts_that_clear_nothing():
    cs = _cs(*DECORATIVE_O)
    straight = straighten_folds(cs)  # curve 10 made straight
    before = problems(straight.outline())
    assert "contour 0: doubles back over a neighbour at point 12" in before
    out = untangled(cs)
    after = problems(out.outline())
    assert after == [p for p in before if "point 12" not in p]  # the fold cut, only
    moved = sorted(set(np.nonzero(np.any(out.points != straight.points, axis=2))[0].tolist()))
    assert moved == [11, 12]  # the loops' cuts (curves 2, 3, 5, 6, 15, 18) left out


def test_a_clean_glyph_comes_back_as_it_is():
    cs = _cs(_straight([(0.2, 0.2), (0.8, 0.2), (0.8, 0.8), (0.2, 0.8)]))
    assert untangled(cs) is cs


def test_a_piece_of_a_quadratic_is_exactly_that_part_of_it():
    seg = np.array([[0.1, 0.2], [0.9, 0.7], [0.3, 0.95]])
    p = piece(seg, 0.25, 0.6)
    for s in np.linspace(0, 1, 7):
        t = 0.25 + s * 0.35
        want = (1 - t) ** 2 * seg[0] + 2 * (1 - t) * t * seg[1] + t * t * seg[2]
        got = (1 - s) ** 2 * p[0] + 2 * (1 - s) * s * p[1] + s * s * p[2]
        np.testing.assert_allclose(got, want, atol=1e-12)


def test_the_fold_walks_turns_at_once_are_those_of_the_pieces_it_would_cut():
    # _fold_cuts tries a cut only where _turns, all its parameters at once, says the
    # outline would turn by less than FOLD_TURN_DEG: the same cosine as the two pieces'
    # own tangents at the cut, for a fold past a curve's end and one before its start
    rng = np.random.default_rng(3)
    tt = np.linspace(0.0, 1.0, 33)
    for end in (True, False):
        for _ in range(5):
            curve, beside = rng.random((3, 2)), rng.random((3, 2))
            nearest = rng.integers(1, len(tt) - 1, len(tt))
            got = _turns(curve, beside, tt, nearest, end)
            for q in range(1, len(tt) - 1):
                t, u = float(tt[q]), float(tt[nearest[q]])
                kept = piece(curve, 0.0, t) if end else piece(curve, t, 1.0)
                other = piece(beside, u, 1.0) if end else piece(beside, 0.0, u)
                cut = kept[2] if end else kept[0]
                t_in, t_out = ((cut - kept[1], other[1] - cut) if end
                               else (cut - other[1], kept[1] - cut))
                want = t_in @ t_out / (np.linalg.norm(t_in) * np.linalg.norm(t_out))
                assert abs(got[q] - want) < 1e-9


def test_crossings_are_those_of_every_pair_of_edges_in_the_same_order():
    # crossings tests only the edges of curves whose boxes meet: the same crossings as
    # testing every pair of the flattening's edges, found in the same order
    from glyphvec.geometry.structure import FLATTEN, _ring

    def every_pair(seg, k=FLATTEN):
        P = _ring(seg, k)
        N = len(P)
        d = np.roll(P, -1, 0) - P
        found = []
        for i in range(N):
            for j in range(i + 2, N):
                if i == 0 and j == N - 1:
                    continue
                r, s, w = d[i], d[j], P[j] - P[i]
                den = r[0] * s[1] - r[1] * s[0]
                if abs(den) <= 1e-18:
                    continue
                x = (w[0] * s[1] - w[1] * s[0]) / den
                y = (w[0] * r[1] - w[1] * r[0]) / den
                if 0 <= x < 1 and 0 <= y < 1:
                    found.append(((i + x) / k, (j + y) / k))
        return found

    rng = np.random.default_rng(5)
    n_found = 0
    for _ in range(12):
        seg = rng.random((int(rng.integers(3, 9)), 3, 2))
        seg[:, 2] = np.roll(seg[:, 0], -1, 0)
        want = every_pair(seg)
        got = crossings(seg)
        n_found += len(want)
        assert len(got) == len(want)
        np.testing.assert_allclose(np.array(got).reshape(-1, 2), np.array(want).reshape(-1, 2),
                                   atol=1e-12)
    assert n_found > 12  # random chains cross themselves


def test_cusps_of_several_contours_at_once_match_each_contour_alone():
    q = np.array([[56.85, 92.87, 69.86, 94.95], [71.34, 94.79, 77.00, 100.90],
                  [75.40, 98.21, 78.69, 104.00], [84.26, 113.50, 93.79, 117.13],
                  [92.03, 108.76, 80, 80], [70, 60, 60, 75]]).reshape(-1, 2, 2) / 128
    cs = _cs(_straight(LOOPED), q)
    nxt = cs.topology.next_index()
    prev = np.empty_like(nxt)
    prev[nxt] = np.arange(len(nxt))
    whole = cusps(cs.segments, prev)
    alone = np.concatenate([cusps(c) for c in cs.loops()])
    np.testing.assert_array_equal(whole, alone)
    assert whole.sum() == 1


def test_the_network_figure_untangles_a_folded_glyph_and_no_refine_fits_it():
    cs = _cs(_straight(LOOPED))
    box = _cs(_straight([(0.2, 0.2), (0.8, 0.2), (0.8, 0.8), (0.2, 0.8)])).outline()
    net = refined([cs], [box], 0, network_only=True)[0]  # eval --no-refine
    np.testing.assert_array_equal(net.points, untangled(cs).points)
    written = refined([cs], [box], 0)[0]  # vectorize --no-refine: fitted to the outline
    assert problems(written.outline()) == []
    assert chamfer_px(box, written.outline()) < 0.01 < chamfer_px(box, net.outline())
