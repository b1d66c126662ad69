"""``glyphvec blend`` (glyphvec/apps/blend.py): compatible masters from unrelated fonts,
normalised to one units-per-em, a joint split, the variable font read back, bad input."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import _ttf, cli_run as run, draw_box


def _polygon(pen, pts):
    pen.moveTo(pts[0])
    for p in pts[1:]:
        pen.lineTo(p)
    pen.closePath()


def _font(path, upm: int, style: str, I, L, widths):
    """A font of I and L drawn for 1000 units, scaled to ``upm``."""
    k = upm / 1000.0

    def scaled(draw):
        def fn(pen):
            from fontTools.pens.transformPen import TransformPen
            draw(TransformPen(pen, (k, 0, 0, k, 0, 0)))
        return fn
    fb = _ttf({"I": scaled(I), "L": scaled(L)}, {ord("I"): "I", ord("L"): "L"},
              family="Blend Test", style=style,
              widths={n: int(w * k) for n, w in widths.items()})
    fb.font["head"].unitsPerEm = upm
    fb.save(str(path))
    return path


@pytest.fixture(scope="module")
def masters(tmp_path_factory):
    d = tmp_path_factory.mktemp("blend")
    light = _font(d / "Light.ttf", 1000, "Light", lambda p: draw_box(p, 250, 0, 350, 700),
                  lambda p: _polygon(p, [(100, 0), (100, 700), (180, 700), (180, 80),
                                         (500, 80), (500, 0)]), {"I": 600, "L": 560})
    heavy = _font(d / "Heavy.ttf", 2048, "Heavy", lambda p: draw_box(p, 150, 0, 450, 700),
                  lambda p: _polygon(p, [(100, 0), (100, 700), (380, 700), (380, 250),
                                         (620, 250), (620, 0)]), {"I": 600, "L": 700})
    return light, heavy


def test_blend_writes_compatible_masters_and_a_variable_font(masters, tmp_path):
    import ufoLib2
    from fontTools.designspaceLib import DesignSpaceDocument
    from fontTools.varLib import interpolatable
    light, heavy = masters
    out = tmp_path / "out"
    r = run("-q", "blend", light, heavy, "-o", out, "--name", "Test")
    assert r.exit_code == 0, r.output
    ds = DesignSpaceDocument.fromfile(str(out / "Test.designspace"))
    assert [(a.tag, a.minimum, a.default, a.maximum) for a in ds.axes] == [("B001", 0, 0, 100)]
    assert [s.location for s in ds.sources] == [{ds.axes[0].name: 0}, {ds.axes[0].name: 100}]
    assert len(ds.instances) == 3
    ufos = [ufoLib2.Font.open(out / s.filename, validate=True) for s in ds.sources]
    assert not interpolatable.test(ufos, names=["light", "heavy"])
    for g in ("I", "L"):
        a, b = (u[g].contours for u in ufos)
        assert [len(c.points) for c in a] == [len(c.points) for c in b]
        assert [[p.type for p in c.points] for c in a] == [[p.type for p in c.points] for c in b]
    # the 2048-unit font normalised to the first font's 1000 units, its widths too
    assert {u.info.unitsPerEm for u in ufos} == {1000}
    xs = [p.x for c in ufos[1]["I"].contours for p in c.points]
    assert abs(min(xs) - 150) <= 3 and abs(max(xs) - 450) <= 3
    assert ufos[1]["L"].width == 700 and ufos[0]["L"].width == 560
    assert ufos[1].info.ascender == ufos[0].info.ascender


def test_the_variable_font_reads_back_between_its_masters(masters, tmp_path):
    from fontTools.ttLib import TTFont
    from fontTools.varLib import instancer
    light, heavy = masters
    out = tmp_path / "out"
    assert run("-q", "blend", light, heavy, "-o", out, "--name", "Test").exit_code == 0
    path = out / "Test-VF.ttf"

    def at(v):
        f = instancer.instantiateVariableFont(TTFont(path), {"B001": v})
        coords = f["glyf"]["I"].getCoordinates(f["glyf"])[0]
        return np.array(coords, float), f["hmtx"]["L"][0]
    (a, wa), (m, wm), (b, wb) = at(0), at(50), at(100)
    assert np.allclose(m, (a + b) / 2, atol=1)  # every point half-way
    assert not np.allclose(a, b, atol=5)
    assert wa == 560 and wb == 700 and wm == 630  # advance widths interpolated
    vf = TTFont(path)
    assert [i.coordinates["B001"] for i in vf["fvar"].instances] == [25, 50, 75]
    try:
        import ots
    except ImportError:  # pragma: no cover - a test dependency
        pytest.skip("opentype-sanitizer is not installed")
    res = ots.sanitize(str(path), str(tmp_path / "ots.ttf"), capture_output=True)
    assert res.returncode == 0, res.stderr


def test_a_joint_split_gives_every_master_the_same_curves():
    """--max-error: a curve is split in both masters where either needs it."""
    from glyphvec.geometry.curves import CurveSet, Topology
    from glyphvec.geometry.fitting import fit_compatible
    from glyphvec.geometry.metrics import chamfer_px
    from glyphvec.geometry.outline import QuadSegmentPen
    from conftest import draw_circle_quads
    on = np.array([[0.3, 0.2], [0.3, 0.8], [0.7, 0.8], [0.7, 0.2]])
    guess = CurveSet(np.stack([on, on], 1), Topology((4,)), character="O")
    box = QuadSegmentPen()
    draw_box(box, 0.3, 0.2, 0.7, 0.8)
    disk = QuadSegmentPen()
    draw_circle_quads(disk, 0.5, 0.5, 0.3)
    targets = [box.outline(), disk.outline()]
    plain = fit_compatible([guess, guess], targets)
    assert [cs.topology for cs, _ in plain] == [Topology((4,))] * 2
    split = fit_compatible([guess, guess], targets, max_error_px=0.1)
    (a, _), (b, _) = split
    assert a.topology == b.topology and a.topology.n_curves > 4
    assert np.array_equal(a.origin, b.origin)
    # the disk needed the splits; both are within the error now
    assert chamfer_px(targets[1], plain[1][0].outline()) > 0.1
    assert max(chamfer_px(t, cs.outline()) for cs, t in zip((a, b), targets)) < 0.1


def _box_and_disk():
    from glyphvec.geometry.outline import QuadSegmentPen
    from conftest import draw_circle_quads
    box, disk = QuadSegmentPen(), QuadSegmentPen()
    draw_box(box, 0.3, 0.2, 0.7, 0.8)
    draw_circle_quads(disk, 0.5, 0.5, 0.3)
    return box.outline(), disk.outline()


def test_masters_place_their_points_on_the_same_parts_of_the_letter():
    """Each master's network guess alone would turn a disk's four points by 45° against a
    box's corners (the correspondence turned: interpolatable's wrong start point and an
    underweight middle); placed near one guess for all, they stand for the same parts."""
    from fontTools.varLib import interpolatable
    from glyphvec.geometry.curves import CurveSet, Topology
    from glyphvec.geometry.fitting import fit_compatible
    from glyphvec.geometry.outline import Outline
    from glyphvec.output.export import draw_quadratics
    on = np.array([[0.3, 0.2], [0.3, 0.8], [0.7, 0.8], [0.7, 0.2]])
    ang = np.radians([225, 135, 45, -45]) + np.radians(45)  # the same order, turned 45°
    turned = np.c_[0.5 + 0.3 * np.cos(ang), 0.5 + 0.3 * np.sin(ang)]
    guesses = [CurveSet(np.stack([p, p], 1), Topology((4,)), character="O")
               for p in (on, turned)]
    targets = _box_and_disk()
    (a, _), (b, _) = fit_compatible(guesses, targets)
    # the disk's points where the box has its corners: on the diagonals, not the axes
    d = np.abs(b.points[:, 0] - 0.5)
    assert np.all(np.abs(d[:, 0] - d[:, 1]) < 0.03), b.points[:, 0]

    class G:
        def __init__(self, o):
            self.o, self.width = o, 0

        def draw(self, pen):
            draw_quadratics(self.o, pen)
    sets = [{"O": G(Outline([c * 1000 for c in cs.outline().contours]))} for cs in (a, b)]
    assert not interpolatable.test(sets, names=["box", "disk"])


def test_instances_between_masters_are_checked():
    from glyphvec.apps.blend import instances_clean
    from glyphvec.geometry.outline import Outline
    box, _ = _box_and_disk()
    sq = Outline([c * 1000 for c in box.contours])
    # the same box drawn from the opposite corner: compatible points, but the middle
    # instance collapses through a point
    far = Outline([np.roll(c, 2, axis=0) for c in sq.contours])
    assert instances_clean([sq, Outline([c + 100 for c in sq.contours])])
    assert not instances_clean([sq, far])


def test_a_letter_whose_instances_fold_is_refitted_with_joint_splits(tmp_path, monkeypatch):
    """A letter clean in every master but folding between them is fitted again with curves
    split alike in all masters (here the check is made to fail for the first fit)."""
    from conftest import draw_circle_quads
    from glyphvec.apps import blend
    from glyphvec.apps.predict import Predictor

    def ring(r_out, r_in):
        return lambda p: (draw_circle_quads(p, 350, 350, r_out),
                          draw_circle_quads(p, 350, 350, r_in, ccw=False))
    paths = []
    for name, (ro, ri) in {"Thin": (330, 290), "Bold": (340, 200)}.items():
        fb = _ttf({"O": ring(ro, ri)}, {ord("O"): "O"}, family="Ring", style=name,
                  widths={"O": 700})
        fb.save(str(tmp_path / f"{name}.ttf"))
        paths.append(tmp_path / f"{name}.ttf")
    pred = Predictor()
    first = blend.blend_masters(pred, paths, "O")
    n0 = sum(len(c) for c in first[0][1][0][1].contours)
    real = blend.instances_clean
    monkeypatch.setattr(blend, "instances_clean",
                        lambda outs: sum(len(c) for c in outs[0].contours) > n0 and real(outs))
    again = blend.blend_masters(pred, paths, "O")
    a, b = (m[1][0][1] for m in again)
    assert [len(c) for c in a.contours] == [len(c) for c in b.contours]
    assert sum(len(c) for c in a.contours) > n0
    assert real([a, b])


def test_bad_masters_are_one_line_errors_and_nothing_is_written(masters, tmp_path):
    light, heavy = masters
    no_l = _ttf({"I": lambda p: draw_box(p, 250, 0, 350, 700)}, {ord("I"): "I"})
    no_l.save(str(tmp_path / "NoL.ttf"))
    out = tmp_path / "out"
    r = run("-q", "blend", light, tmp_path / "NoL.ttf", "-o", out, "--letters", "IL")
    assert r.exit_code == 1
    assert "NoL.ttf" in r.output and "'L'" in r.output and len(r.output.splitlines()) == 1
    assert not out.exists() or not any(out.iterdir())
    # an I in two pieces cannot have the template's one loop
    two = _ttf({"I": lambda p: (draw_box(p, 250, 0, 350, 300), draw_box(p, 250, 400, 350, 700)),
                "L": lambda p: _polygon(p, [(100, 0), (100, 700), (180, 700), (180, 80),
                                            (500, 80), (500, 0)])},
               {ord("I"): "I", ord("L"): "L"})
    two.save(str(tmp_path / "Two.ttf"))
    r = run("-q", "blend", light, tmp_path / "Two.ttf", "-o", out)
    assert r.exit_code == 1 and "compatible" in r.output and "'I'" in r.output
    assert not out.exists() or not any(out.iterdir())
    r = run("-q", "blend", light, "-o", out)
    assert r.exit_code == 2
