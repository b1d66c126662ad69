"""``--shifts``: the network run on the picture moved by whole pixels, its points moved back
and averaged (glyphvec.apps.predict.SHIFTS)."""
from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from conftest import _ttf, cli_run, draw_box, draw_circle_quads, draw_D_quadratic
from glyphvec.apps.predict import SHIFTS, Predictor, shifted


def test_shifted_moves_ink_along_x_and_y_and_nothing_wraps_around():
    r = np.zeros((2, 6, 8), np.float32)
    r[0, 2, 3] = 1.0  # row (y) 2, column (x) 3
    r[1, 5, 7] = 0.5  # the last row and column
    s = shifted(r, 2, -1)
    assert s[0, 1, 5] == 1.0 and s[0].sum() == 1.0
    assert s[1].sum() == 0.0  # moved past the right edge: gone, not wrapped to the left
    s = shifted(r, -1, 0)
    assert s[1, 5, 6] == 0.5 and s[0, 2, 2] == 1.0 and s.sum() == 1.5
    assert (shifted(r, 0, 0) == r).all()
    assert r[0, 2, 3] == 1.0  # the input is left as it was


@pytest.fixture(scope="module")
def letters_font(tmp_path_factory):
    """D, L, T, H and O as a type designer would draw them, roughly."""
    glyphs = {
        "D": draw_D_quadratic,
        "L": lambda p: (draw_box(p, 100, 0, 220, 700), draw_box(p, 100, 0, 520, 110)),
        "T": lambda p: (draw_box(p, 290, 0, 410, 700), draw_box(p, 50, 590, 650, 700)),
        "H": lambda p: (draw_box(p, 100, 0, 220, 700), draw_box(p, 480, 0, 600, 700),
                        draw_box(p, 100, 300, 600, 400)),
        "O": lambda p: (draw_circle_quads(p, 350, 350, 340),
                        draw_circle_quads(p, 350, 350, 230, ccw=False)),
    }
    fb = _ttf(glyphs, {ord(c): c for c in glyphs}, family="Letters",
              widths={c: 800 for c in glyphs})
    path = tmp_path_factory.mktemp("shifts") / "Letters-Regular.ttf"
    fb.save(str(path))
    return path


def test_points_of_a_moved_picture_are_moved_back_onto_the_picture(letters_font):
    """The shipped network on a picture moved by one pixel puts its curves about one pixel
    further along; moved back, they lie near the curves of the picture as it is, much
    nearer than if they were moved the wrong way."""
    from glyphvec.inputs.canvas import sample_letters
    from glyphvec.inputs.fonts import FontSource
    pred = Predictor(None, "cpu")
    samples, errors = sample_letters(FontSource(letters_font, 0, None), "DLTHO")
    assert not errors and len(samples) == 5
    r = np.stack([s.raster.astype(np.float32) / 255 for s in samples])
    li = torch.tensor([pred.alphabet.index(s.char) for s in samples])
    mask = np.zeros((len(samples), pred.model.tpl_mask.shape[1]), bool)
    for j, s in enumerate(samples):
        mask[j, :pred.topologies[s.char].n_curves] = True
    R = r.shape[-1]
    as_is, _ = pred.moved_back(r, li, True, 0, 0)
    for dx, dy in [(1, 0), (-1, 0), (2, 0), (-2, 0), (0, 1), (0, -1), (1, 1), (-1, -1)]:
        back, _ = pred.moved_back(r, li, True, dx, dy)
        wrong = back + 2 * np.array([dx, dy]) / R  # moved on instead of back
        near = np.abs(back - as_is)[mask].mean() * R
        far = np.abs(wrong - as_is)[mask].mean() * R
        assert near < 0.6 < far, ((dx, dy), near, far)


def test_shifts_average_the_network_over_the_moves(letters_font):
    from glyphvec.inputs.canvas import sample_letters
    from glyphvec.inputs.fonts import FontSource
    samples, _ = sample_letters(FontSource(letters_font, 0, None), "DO")
    rasters, chars = [s.raster for s in samples], [s.char for s in samples]
    one = Predictor(None, "cpu")
    r = np.stack([x.astype(np.float32) / 255 for x in rasters])
    li = torch.tensor([one.alphabet.index(c) for c in chars])
    for n in (3, 5):
        got = Predictor(None, "cpu", shifts=n).predict(rasters, chars)
        runs = [one.moved_back(r, li, True, dx, dy) for dx, dy in SHIFTS[n]]
        want_p = np.mean([p for p, _ in runs], 0)
        want_s = np.mean([s for _, s in runs], 0)
        plain = one.predict(rasters, chars)
        for j, c in enumerate(chars):
            k = one.topologies[c].n_curves
            assert np.abs(got[j]["points"] - want_p[j, :k]).max() < 1e-12
            assert np.abs(got[j]["strokes"] - want_s[j, :k]).max() < 1e-12
            assert np.abs(got[j]["points"] - plain[j]["points"]).max() > 1e-4
    with pytest.raises(ValueError, match="shifts"):
        Predictor(None, "cpu", shifts=4)


def test_vectorize_and_eval_take_shifts_and_the_output_records_them(tiny_model, quad_font,
                                                                      tmp_path):
    from PIL import Image
    img = np.full((160, 160), 255, np.uint8)
    img[30:130, 50:110] = 0
    Image.fromarray(img).save(tmp_path / "A.png")
    docs = {}
    for n in ("1", "5"):
        out = tmp_path / f"out{n}"
        r = cli_run("-q", "vectorize", tmp_path / "A.png", "--letter", "A", "--model",
                    tiny_model, "--no-refine", "--shifts", n, "-o", out)
        assert r.exit_code == 0, r.output
        docs[n] = json.loads((out / "A.json").read_text())
    assert "shifts" not in docs["1"] and docs["5"]["shifts"] == 5
    assert docs["1"]["glyphs"][0]["pixels"] != docs["5"]["glyphs"][0]["pixels"]
    Image.fromarray(img[:, ::-1].copy()).save(tmp_path / "B.png")  # worker processes too
    r = cli_run("-q", "vectorize", tmp_path / "A.png", tmp_path / "B.png", "--letter", "A",
                "--model", tiny_model, "--no-refine", "--shifts", "5", "--jobs", "2", "-o",
                tmp_path / "jobs")
    assert r.exit_code == 0, r.output
    for stem in "AB":
        assert json.loads((tmp_path / "jobs" / f"{stem}.json").read_text())["shifts"] == 5
    got = json.loads((tmp_path / "jobs" / "A.json").read_text())["glyphs"][0]["pixels"]
    want = docs["5"]["glyphs"][0]["pixels"]  # the same moves in a worker (one thread)
    assert [len(c) for c in got] == [len(c) for c in want]
    assert all(np.allclose(g, w, atol=1e-3) for g, w in zip(got, want))
    r = cli_run("-q", "eval", quad_font, "--model", tiny_model, "--no-refine", "--shifts", "3",
                "--json", tmp_path / "e.json")
    assert r.exit_code == 0, r.output
    assert json.loads((tmp_path / "e.json").read_text())["shifts"] == 3
    r = cli_run("-q", "repair", tmp_path / "A.png", "--letter", "A", "--model", tiny_model,
                "--refine-steps", "0", "--passes", "1", "--shifts", "3", "-o", tmp_path / "rep")
    assert r.exit_code == 0, r.output
    assert json.loads((tmp_path / "rep" / "A.json").read_text())["shifts"] == 3
    r = cli_run("-q", "vectorize", tmp_path / "A.png", "--letter", "A", "--model", tiny_model,
                "--shifts", "4", "-o", tmp_path / "bad")
    assert r.exit_code == 2 and "--shifts" in r.output
    assert not (tmp_path / "bad").exists()
