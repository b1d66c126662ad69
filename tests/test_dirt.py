"""Pictures as they come (glyphvec/inputs/images.py, glyph_ink): the frame is taken from the
glyph, not from its dirt; what was told from it is recorded in the JSON."""
from __future__ import annotations

import io
import json

import numpy as np
import pytest
from PIL import Image

from conftest import cli_run as run


@pytest.fixture(scope="module")
def clean(quad_font):
    """A 256² render of the quadratic D (ink 255) placed with a margin."""
    from glyphvec.inputs.canvas import sample_glyph
    from glyphvec.inputs.fonts import FontSource
    r = sample_glyph(FontSource(quad_font).glyph("D"), res=200).raster
    img = np.zeros((256, 256), np.uint8)
    img[28:228, 28:228] = r
    return img


def _save(tmp_path, name, ink, jpeg=False):
    """Ink (0..255, ink high) written black on white."""
    p = tmp_path / name
    im = Image.fromarray(255 - np.asarray(ink, np.uint8))
    if jpeg:
        buf = io.BytesIO()
        im.save(buf, format="JPEG", quality=60)
        p.write_bytes(buf.getvalue())
    else:
        im.save(p)
    return p


def _frame(path):
    from glyphvec.inputs.images import load_image
    s = load_image(path)
    return np.array([s.transform.sx, s.transform.dx, s.transform.dy]), s


def _close(a, b, px=1.5):
    """Two frames agree within ``px`` image pixels of placement and 2 % of scale."""
    (ta, _), (tb, _) = a, b
    return abs(ta[0] / tb[0] - 1) < 0.02 and \
        np.all(np.abs(ta[1:] - tb[1:]) / ta[0] < px)


def test_specks_and_dust_do_not_move_the_frame(clean, tmp_path):
    ref = _frame(_save(tmp_path, "clean.png", clean))
    rng = np.random.default_rng(3)
    dirty = clean.copy()
    for _ in range(40):  # specks of 1–3 px, some by the borders
        y, x = rng.integers(0, 253, 2)
        dirty[y:y + rng.integers(1, 4), x:x + rng.integers(1, 4)] = 255
    dirty[2:4, 250:252] = 255  # a speck in the corner, far outside the glyph's box
    got = _frame(_save(tmp_path, "specks.png", dirty))
    assert _close(got, ref)
    assert len(got[1].dropped) >= 10 and all(d["pixels"] <= 9 for d in got[1].dropped)


def test_salt_and_pepper_does_not_move_the_frame(clean, tmp_path):
    ref = _frame(_save(tmp_path, "clean.png", clean))
    rng = np.random.default_rng(5)
    noisy = clean.copy()
    noisy[rng.random(noisy.shape) < 0.01] = 255
    noisy[rng.random(noisy.shape) < 0.01] = 0
    assert _close(_frame(_save(tmp_path, "sp.png", noisy)), ref)


def test_a_stray_glyph_at_the_edge_is_dropped(clean, tmp_path):
    ref = _frame(_save(tmp_path, "clean.png", clean))
    wide = np.zeros((256, 320), np.uint8)
    wide[:, :256] = clean
    wide[60:200, 290:320] = 255  # a neighbour's stem, cut by the image's edge
    got = _frame(_save(tmp_path, "stray.png", wide))
    assert _close(got, ref)
    assert got[1].dropped and got[1].dropped[0]["box"][2] == 320


def test_grey_paper_uneven_light_jpeg_and_a_slight_rotation(clean, tmp_path):
    ref = _frame(_save(tmp_path, "clean.png", clean))
    yy, xx = np.mgrid[0:256, 0:256] / 255.0
    paper = 40 + 50 * xx * yy  # grey, darker towards one corner (ink scale: 0 is white)
    ink = np.clip(paper + (clean / 255.0) * (230 - paper), 0, 255)
    got = _frame(_save(tmp_path, "grey.jpg", ink, jpeg=True))
    assert _close(got, ref, px=2.5)
    rot = np.asarray(Image.fromarray(clean).rotate(2.5, resample=Image.BICUBIC))
    got = _frame(_save(tmp_path, "rot.png", rot))
    (t, _), (t0, _) = got, ref
    assert abs(t[0] / t0[0] - 1) < 0.06  # the rotated box is a little larger, no more


def test_vectorize_and_repair_record_what_was_dropped(clean, tmp_path, tiny_model):
    dirty = clean.copy()
    dirty[5:8, 5:8] = 255
    p = _save(tmp_path, "D.png", dirty)
    for cmd in ("vectorize", "repair"):
        out = tmp_path / cmd
        r = run(cmd, p, "-o", out, "--model", tiny_model, "--letter", "D")
        assert r.exit_code == 0, r.output
        doc = json.loads((out / "D.json").read_text())
        assert doc["dropped"] == [{"box": [5, 5, 8, 8], "pixels": 9}]


def test_a_character_the_model_has_not_is_refused(tmp_path):
    """A lowercase g (the issue's example: once written out as a B at confidence 0.47)."""
    from conftest import real_fonts
    from glyphvec.inputs.canvas import sample_glyph
    from glyphvec.inputs.fonts import FontSource
    fonts = [f for f in real_fonts() if f.name == "DejaVuSans.ttf"]
    if not fonts:
        pytest.skip("DejaVu Sans is not installed")
    g = sample_glyph(FontSource(fonts[0]).glyph("g"), res=160).raster
    p = _save(tmp_path, "glyph.png", g)
    r = run("vectorize", p, "-o", tmp_path / "out")
    assert r.exit_code == 1 and "--letter" in r.output and "glyph.png" in r.output
    assert not (tmp_path / "out" / "glyph.json").exists()
    r = run("vectorize", p, "-o", tmp_path / "out", "--letter", "G")  # the user decides
    assert r.exit_code == 0 and (tmp_path / "out" / "glyph.json").exists()


def _edge_offset(a: np.ndarray, b: np.ndarray) -> float:
    """Mean distance (pixels) from the 0.5 contour of ``a`` to that of ``b``."""
    from glyphvec.geometry.frame import Transform
    from glyphvec.geometry.trace import iso_outline
    pa, pb = (iso_outline(x, Transform(1.0, 1.0, 0.0, 0.0), 0.5).sample(4000) for x in (a, b))
    return float(np.sqrt(((pa[:, None] - pb[None]) ** 2).sum(-1)).min(1).mean())


def test_uneven_light_on_a_blurred_scan_keeps_the_edge_half_way(clean):
    """A blurred glyph on paper that darkens across the page (ink at 90 %): the paper is
    taken off as a plane and the ink stretched by its plateau, so the 0.5 contour is where
    the blurred clean glyph has it."""
    from scipy import ndimage
    from glyphvec.inputs.images import normalise_ink, paper_level
    blurred = ndimage.gaussian_filter(clean / 255.0, 1.2)
    yy, xx = np.mgrid[0:256, 0:256] / 256.0
    paper = 0.08 + 0.25 * (0.7 * xx + 0.3 * yy)
    scan = paper + blurred * (0.9 - paper)
    got = normalise_ink(scan.astype(np.float32))
    assert _edge_offset(got, blurred) < 0.05  # 0.25 px before
    plane = paper_level(scan, float(np.median(scan[0])), 0.9)
    assert np.ndim(plane) == 2 and np.abs(plane - paper).max() < 0.01
    # even paper: the border's level, no plane
    assert np.ndim(paper_level(0.1 + blurred * 0.8, 0.1, 0.9)) == 0
