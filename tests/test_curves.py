import numpy as np
from fontTools.pens.recordingPen import RecordingPen

from glyphvec.geometry.curves import CurveSet, Topology, segments_from_points
from glyphvec.geometry.frame import Transform, frame_for_bounds
from glyphvec.model.templates import letter_templates


def test_topology_next_and_padding():
    t = Topology((3, 2))
    assert t.next_index().tolist() == [1, 2, 0, 4, 3]
    nxt, mask = t.padded(7)
    assert nxt.tolist() == [1, 2, 0, 4, 3, 5, 6] and mask.sum() == 5


def test_segments_share_endpoints_numpy_and_torch():
    import torch
    cs = letter_templates()["A"].curves
    segs = cs.segments
    nxt = cs.topology.next_index()
    assert np.allclose(segs[:, 2], segs[nxt, 0])
    tseg = segments_from_points(torch.tensor(cs.points), torch.tensor(nxt))
    assert np.allclose(tseg.numpy(), segs)


def test_draw_closed_loops_and_source_space():
    cs = letter_templates()["B"].curves
    cs.transform = frame_for_bounds((0, 0, 500, 700))  # font units, y up
    rec = RecordingPen()
    cs.draw(rec, space="source")
    ops = [op for op, _ in rec.value]
    assert ops.count("moveTo") == 3 and ops.count("closePath") == 3
    assert ops.count("qCurveTo") == 23
    pts = np.array([a[-1] for op, a in rec.value if op == "qCurveTo"])
    assert pts[:, 0].min() >= -1 and pts[:, 0].max() <= 501 and pts[:, 1].max() <= 701


def test_json_has_canvas_and_source_points():
    t = Transform(2.0, -2.0, 0.5, 0.5)
    cs = CurveSet(letter_templates()["O"].curves.points, Topology((15, 4)), transform=t,
                  character="O", template="O")
    d = cs.to_json()
    assert d["loop_sizes"] == [15, 4] and len(d["canvas"][0]) == 30 and len(d["canvas"][1]) == 8
    c0, s0 = np.array(d["canvas"][0][0]), np.array(d["source"][0][0])
    assert np.allclose(t.apply(s0), c0, atol=1e-5)


def test_split_keeps_the_geometry_and_the_origin():
    from glyphvec.geometry.curves import CurveSet, Topology
    from glyphvec.geometry.metrics import chamfer_px
    rng = np.random.default_rng(0)
    cs = CurveSet(rng.random((7, 2, 2)), Topology((4, 3)))
    two = cs.split({1: 0.3, 4: 0.5, 6: 0.7})
    assert two.topology.loop_sizes == (5, 5)
    assert two.origin.tolist() == [0, 1, 1, 2, 3, 4, 4, 5, 6, 6]
    # the same shape: every point of the halves lies on the original curves
    assert chamfer_px(cs.outline(), two.outline()) < 1e-3
    assert two.to_json()["origin"] == two.origin.tolist()
    # splitting again keeps tracing back to the template curve
    assert two.split({2: 0.5}).origin.tolist()[:4] == [0, 1, 1, 1]


def test_an_outline_draws_straight_segments_as_lines_and_the_rest_as_curves():
    """A segment whose control point is its chord's midpoint (to 1e-9 of the coordinates'
    size) is drawn as a line; one off it by more, as a quadratic."""
    from glyphvec.geometry.outline import Outline
    c = np.array([[[0, 0], [500, 0], [1000, 0]],                      # a line
                  [[1000, 0], [1000, 500 + 1e-7], [1000, 1000]],      # within 1e-9 × 1000
                  [[1000, 1000], [500, 1500], [0, 1000]],             # a curve
                  [[0, 1000], [0, 500 + 1e-5], [0, 0]]], float)       # a curve, just off
    rec = RecordingPen()
    Outline([c]).draw(rec)
    assert [op for op, _ in rec.value] == ["moveTo", "lineTo", "lineTo", "qCurveTo",
                                           "qCurveTo", "closePath"]
    assert rec.value[3][1] == ((500.0, 1500.0), (0.0, 1000.0))
