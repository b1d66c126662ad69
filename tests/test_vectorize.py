"""vectorize and eval on tiny fonts and images: outputs, refinement, --max-error, batches,
font files (OTS, reproducible)."""
import json
from pathlib import Path

import numpy as np
from click.testing import CliRunner

from glyphvec.cli import main

LETTERS = "ABCDO"


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def test_vectorize_font_and_image(tiny_model, quad_font, tmp_path):
    import ufoLib2
    out = tmp_path / "v"
    r = run("vectorize", quad_font, "-o", out, "--model", tiny_model)
    assert r.exit_code == 0, r.output
    ufo = ufoLib2.Font.open(out / "Quad-Regular.ufo", validate=True)
    d = next(g for g in ufo if g.unicodes == [ord("D")])
    assert len(d.contours) == 2 and d.width == 800
    # quadratics, and lines where a curve is exactly straight
    assert all(p.type in ("qcurve", "line", None) for c in d.contours for p in c.points)
    doc = json.loads((out / "Quad-Regular" / "curves.json").read_text())
    assert [g["character"] for g in doc["glyphs"]] == ["D", "O"]
    assert doc["glyphs"][0]["loop_sizes"] == [15, 4]
    import hashlib  # the model by name and hash, not by where it lies
    assert doc["model"] == Path(tiny_model).name
    assert doc["model_sha256"] == hashlib.sha256(Path(tiny_model).read_bytes()).hexdigest()
    assert (out / "Quad-Regular" / "svg" / "D.svg").exists()
    assert (out / "Quad-Regular" / "preview.png").exists()
    # again without --force: refused, exit 1
    assert run("vectorize", quad_font, "-o", out, "--model", tiny_model).exit_code == 1
    # an image: letter from the file name, output in its pixel coordinates
    from PIL import Image
    img = Image.new("L", (200, 160), 255)
    img.paste(0, (60, 30, 120, 130))
    img.save(tmp_path / "A.png")
    r = run("vectorize", tmp_path / "A.png", "-o", out, "--model", tiny_model)
    assert r.exit_code == 0, r.output
    j = json.loads((out / "A.json").read_text())
    pts = np.array([p for loop in j["glyphs"][0]["pixels"] for p in loop])
    assert 40 < pts[:, 0].mean() < 140 and 20 < pts[:, 1].mean() < 140
    img.save(tmp_path / "glyph.png")
    # the 2-step model's classifier is never sure (about 1/5): refused, nothing written
    r = run("vectorize", tmp_path / "glyph.png", "-o", out, "--model", tiny_model)
    assert r.exit_code == 1 and "--letter" in r.output and "not recognised" in r.output
    assert not (out / "glyph.json").exists() and not (out / "glyph.svg").exists()
    # the shipped model names a clean D (a render of the test font's D)
    from glyphvec.inputs.canvas import sample_glyph
    from glyphvec.inputs.fonts import FontSource
    d = sample_glyph(FontSource(quad_font).glyph("D"), res=160).raster
    Image.fromarray(255 - d).save(tmp_path / "glyph2.png")
    r = run("vectorize", tmp_path / "glyph2.png", "-o", out)
    assert r.exit_code == 0 and "recognised 'D'" in r.output, r.output
    j = json.loads((out / "glyph2.json").read_text())
    assert j["glyphs"][0]["character"] == "D" and 0.8 <= j["recognised"] <= 1
    # a model without a classifier asks for --letter
    from glyphvec.model.network import GlyphNet, ModelConfig, save_weights
    plain = tmp_path / "plain.safetensors"
    save_weights(GlyphNet(ModelConfig(widths=(8, 16), blocks=(1, 1), classifier=False,
                                      alphabet=LETTERS)), plain)
    r = run("vectorize", tmp_path / "glyph.png", "-o", tmp_path / "p", "--model", plain)
    assert r.exit_code == 1 and "--letter" in r.output


def test_eval_cross_checks(box_font, quad_font, tmp_path):
    """The metric on the font's own outlines is ~0, and on a shifted copy ~ the shift."""
    from fontTools.pens.transformPen import TransformPen
    from glyphvec.output.export import build_ufo, write_ufo
    from glyphvec.inputs.fonts import FontSource
    from glyphvec.inputs.canvas import sample_glyph
    src = FontSource(quad_font)
    g = src.glyph("D")
    write_ufo(build_ufo([("D", g.outline, g.advance)], src.info), tmp_path / "same.ufo")
    r = run("eval", quad_font, "--against", tmp_path / "same.ufo", "--letters", "D",
            "--json", tmp_path / "same.json", "--markdown", tmp_path / "same.md")
    assert r.exit_code == 0, r.output
    assert "| D |" in (tmp_path / "same.md").read_text()
    assert json.loads((tmp_path / "same.json").read_text())["mean"]["chamfer_px"] < 0.01
    # shift by 5 font units: at the canvas scale, shift_px = 5 * sx * 128
    from glyphvec.geometry.outline import QuadSegmentPen
    pen = QuadSegmentPen()
    g.outline.draw(TransformPen(pen, (1, 0, 0, 1, 5, 0)))
    write_ufo(build_ufo([("D", pen.outline(), g.advance)], src.info), tmp_path / "shift.ufo")
    r = run("eval", quad_font, "--against", tmp_path / "shift.ufo", "--letters", "D",
            "--json", tmp_path / "shift.json")
    got = json.loads((tmp_path / "shift.json").read_text())["mean"]["chamfer_px"]
    shift_px = 5 * sample_glyph(g).transform.sx * 128
    # a pure translation along x: outline points on vertical edges move by the full shift,
    # on horizontal edges by less; the symmetric mean lies between 0 and 2 * shift
    assert 0.3 * shift_px < got < 2 * shift_px


def test_vectorize_batch_with_jobs_carries_on(tiny_model, quad_font, box_font, tmp_path):
    bad = tmp_path / "broken.ttf"
    bad.write_bytes(b"\x00\x01\x00\x00" + b"\xff" * 60)
    out = tmp_path / "v"
    r = run("vectorize", quad_font, bad, box_font, "-o", out, "--model", tiny_model,
            "--jobs", 2)
    assert r.exit_code == 1
    assert "broken.ttf" in r.output and "Traceback" not in r.output
    assert (out / "Quad-Regular.ufo").is_dir() and (out / "Box-Regular.ufo").is_dir()
    assert not list(out.glob(".*tmp*"))


def test_refinement_is_on_by_default_and_can_be_turned_off(tiny_model, quad_font, tmp_path):
    from glyphvec.inputs.fonts import FontSource
    from glyphvec.geometry.metrics import chamfer_px
    from glyphvec.geometry.outline import Outline
    from glyphvec.inputs.canvas import sample_glyph

    def vec(out, *flags):
        r = CliRunner().invoke(main, ["vectorize", str(quad_font), "-o", str(out), "--model",
                                      str(tiny_model), "--letters", "D", *flags])
        assert r.exit_code == 0, r.output
        g = json.loads((out / "Quad-Regular" / "curves.json").read_text())["glyphs"][0]
        loops = []
        for lp in g["canvas"]:
            p = np.array(lp).reshape(-1, 2, 2)
            ends = np.roll(p[:, 0], -1, axis=0)
            loops.append(np.concatenate([p, ends[:, None]], 1))
        return g, Outline(loops)
    truth = sample_glyph(FontSource(quad_font).glyph("D")).outline
    raw_doc, raw = vec(tmp_path / "raw", "--no-refine")
    ref_doc, ref = vec(tmp_path / "ref")
    few_doc, few = vec(tmp_path / "few", "--refine-steps", "10")
    e_raw, e_ref, e_few = (chamfer_px(truth, o) for o in (raw, ref, few))
    assert ref_doc["loop_sizes"] == raw_doc["loop_sizes"]
    assert e_ref < 0.5 and e_ref < e_few < e_raw, (e_raw, e_few, e_ref)
    # eval refines the same way unless told not to
    r = CliRunner().invoke(main, ["eval", str(quad_font), "--model", str(tiny_model),
                                  "--letters", "D", "--json", str(tmp_path / "e.json")])
    assert r.exit_code == 0, r.output
    e = json.loads((tmp_path / "e.json").read_text())
    assert abs(e["mean"]["chamfer_px"] - e_ref) < 0.05 and e["refine_s_per_font"] > 0


def test_image_refinement_follows_the_grey_edge(tiny_model, tmp_path):
    """A grey (anti-aliased) box image: refined curves land on its edge in image pixels."""
    from PIL import Image, ImageDraw
    big = Image.new("L", (800, 640), 255)
    ImageDraw.Draw(big).rectangle([240, 120, 479, 519], fill=0)  # x 240..480, y 120..520
    big.resize((200, 160), Image.Resampling.BOX).save(tmp_path / "D.png")  # edges at .0/.5
    out = tmp_path / "o"
    r = CliRunner().invoke(main, ["vectorize", str(tmp_path / "D.png"), "-o", str(out),
                                  "--model", str(tiny_model)])
    assert r.exit_code == 0, r.output
    g = json.loads((out / "D.json").read_text())["glyphs"][0]
    outer = np.array(g["pixels"][0])[0::2]  # on-curve points of the outer loop
    # every on-curve point lies on the box's boundary x∈{60,120} or y∈{30,130}
    dx = np.minimum(abs(outer[:, 0] - 60), abs(outer[:, 0] - 120))
    dy = np.minimum(abs(outer[:, 1] - 30), abs(outer[:, 1] - 130))
    assert np.median(np.minimum(dx, dy)) < 0.5


def _corner_gaps(loops, corners):
    """Distance from each corner to the nearest point of the quadratic loops (pixels)."""
    pts = []
    for lp in loops:
        lp = np.array(lp)
        t = np.linspace(0, 1, 64)[:, None]
        for i in range(0, len(lp), 2):
            a, b, c = lp[i], lp[i + 1], lp[(i + 2) % len(lp)]
            pts.append((1 - t) ** 2 * a + 2 * (1 - t) * t * b + t ** 2 * c)
    pts = np.concatenate(pts)
    return [float(np.min(np.linalg.norm(pts - c, axis=1))) for c in corners]


def test_image_refinement_of_a_blurred_image_keeps_the_corners(tiny_model, tmp_path):
    """Blurred by radius 4, a box's 0.5 contour cuts each corner by about 3 px; vectorize
    refines against the deconvolved edge instead (trace.blur_target)."""
    from PIL import Image, ImageFilter
    img = Image.new("L", (200, 200), 255)
    img.paste(0, (60, 40, 140, 160))
    img.filter(ImageFilter.GaussianBlur(4)).save(tmp_path / "D.png")
    out = tmp_path / "o"
    r = CliRunner().invoke(main, ["vectorize", str(tmp_path / "D.png"), "-o", str(out),
                                  "--model", str(tiny_model)])
    assert r.exit_code == 0, r.output
    g = json.loads((out / "D.json").read_text())["glyphs"][0]
    gaps = _corner_gaps(g["pixels"][:1], [(60, 40), (140, 40), (140, 160), (60, 160)])
    assert max(gaps) < 2.0, gaps


def test_vectorize_max_error_records_where_curves_come_from(tiny_model, quad_font, tmp_path):
    import ufoLib2
    out = tmp_path / "ad"
    r = run("vectorize", quad_font, "-o", out, "--model", tiny_model, "--letters", "D",
            "--max-error", "0.3", "--refine-steps", "40")
    assert r.exit_code == 0, r.output
    g = json.loads((out / "Quad-Regular" / "curves.json").read_text())["glyphs"][0]
    n = sum(g["loop_sizes"])
    assert n > 19 and len(g["origin"]) == n and max(g["origin"]) < 19
    assert [len(lp) for lp in g["canvas"]] == [2 * k for k in g["loop_sizes"]]
    ufo = ufoLib2.Font.open(out / "Quad-Regular.ufo", validate=True)
    assert len(ufo["D"].contours) == 2
    r = run("vectorize", quad_font, "-o", tmp_path / "x", "--model", tiny_model,
            "--max-error", "0.3", "--no-refine")
    assert r.exit_code == 2 and "--no-refine" in r.output


def test_font_files_out_pass_ots_render_like_the_ufo_and_are_reproducible(
        tiny_model, quad_font, tmp_path, monkeypatch):
    import ots
    import ufoLib2
    from fontTools.ttLib import TTFont
    from glyphvec.inputs.fonts import FontSource
    from glyphvec.geometry.metrics import iou
    from glyphvec.geometry.outline import QuadSegmentPen
    from glyphvec.inputs.canvas import sample_glyph
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")
    outs = []
    for k in range(2):
        out = tmp_path / f"f{k}"
        r = run("vectorize", quad_font, "-o", out, "--model", tiny_model, "--refine-steps", 20,
                "--format", "ufo,ttf,otf,svg,json")
        assert r.exit_code == 0, r.output
        outs.append(out)
    for fmt in ("ttf", "otf"):
        a, b = (o / f"Quad-Regular.{fmt}" for o in outs)
        assert a.read_bytes() == b.read_bytes()  # reproducible with SOURCE_DATE_EPOCH
        res = ots.sanitize(str(a), str(tmp_path / f"clean.{fmt}"), capture_output=True)
        assert res.returncode == 0, res.stderr
        f = TTFont(str(a))
        assert f.getBestCmap()[ord("D")] == "D" and f.getGlyphOrder()[0] == ".notdef"
        assert f["hmtx"]["D"][0] == 800  # the source's advance width
        assert ("glyf" in f) == (fmt == "ttf") and ("CFF " in f) == (fmt == "otf")
        assert f["head"].created == f["head"].modified == 1700000000 + 2082844800  # seconds since 1904
    # same bytes for the other outputs too (determinism, issue 6)
    for rel in ("Quad-Regular/curves.json", "Quad-Regular/svg/D.svg",
                "Quad-Regular.ufo/glyphs/D_.glif"):
        assert (outs[0] / rel).read_bytes() == (outs[1] / rel).read_bytes(), rel
    # the TTF's glyph, read back through FontSource (FreeType-compatible path), fills the
    # same pixels as the UFO's
    ufo = ufoLib2.Font.open(outs[0] / "Quad-Regular.ufo")
    pen = QuadSegmentPen()
    ufo["D"].draw(pen)
    g = FontSource(outs[0] / "Quad-Regular.ttf").glyph("D")
    s = sample_glyph(g)
    assert iou(s.outline, pen.outline().transformed(s.transform)) > 0.98
    r = run("vectorize", quad_font, "-o", tmp_path / "bad", "--model", tiny_model,
            "--format", "svg,pdf")
    assert r.exit_code == 2 and "pdf" in r.output


def test_eval_scores_the_outline_as_written(quad_font, tiny_model, monkeypatch):
    """IoU is taken of the nonzero fill of what vectorize writes: a hollow letter's loops
    that refinement left running one way (a ring drawn as two discs, a double ring as four)
    score as the turned contours of the file, not as the filled discs they would give
    unturned; and eval passes every predicted outline through that turning."""
    from conftest import draw_circle_quads
    from glyphvec.apps import evaluate as ev
    from glyphvec.geometry.metrics import iou
    from glyphvec.geometry.outline import QuadSegmentPen

    def rings(radii, turn):
        pen = QuadSegmentPen()
        for k, r in enumerate(radii):
            draw_circle_quads(pen, 0.5, 0.5, r, ccw=(k % 2 == 0) or not turn)
        return pen.outline()
    for radii in ([0.4, 0.2], [0.4, 0.32, 0.24, 0.16]):
        truth, one_way = rings(radii, True), rings(radii, False)
        assert iou(truth, one_way) < 0.8
        assert iou(truth, ev.as_written(one_way)) > 0.99
        assert iou(truth, ev.as_written(truth)) > 0.99
    seen = []
    real = ev.as_written
    monkeypatch.setattr(ev, "as_written", lambda o: seen.append(o) or real(o))
    r = ev.evaluate([(quad_font, 0, {}, "")], model=tiny_model, letters="DO", log=lambda m: None,
                    refine_steps=0)
    assert len(seen) == r["mean"]["glyphs"] > 0


def test_a_polish_starts_beneath_a_local_correction_and_no_refine_takes_it(
        tiny_model, quad_font, tmp_path):
    """A model with a local correction: what is refined starts from the network beneath it
    (so the refined outline is that network's), what is not is the correction's points."""
    from dataclasses import replace
    import torch
    from glyphvec.model.network import GlyphNet, grow_from, load_weights, save_weights
    base = load_weights(tiny_model)
    m = GlyphNet(replace(base.cfg, local=1, local_hidden=8, local_patch=3))
    grow_from(m, base)
    with torch.no_grad():
        m.local_mlp[-1].weight.normal_(0, 0.5)
    save_weights(m.eval(), tmp_path / "local.safetensors")

    def points(model, out, *flags):
        r = run("vectorize", quad_font, "-o", tmp_path / out, "--model", model,
                "--letters", "DO", "--format", "json", *flags)
        assert r.exit_code == 0, r.output
        doc = json.loads((tmp_path / out / "Quad-Regular" / "curves.json").read_text())
        return [np.array(g["canvas"][0]) for g in doc["glyphs"]]
    for a, b in zip(points(tiny_model, "b"), points(tmp_path / "local.safetensors", "l")):
        assert np.array_equal(a, b)
    raw = zip(points(tiny_model, "b0", "--no-refine"),
              points(tmp_path / "local.safetensors", "l0", "--no-refine"))
    assert any(a.shape != b.shape or np.abs(a - b).max() > 1e-3 for a, b in raw)


def test_an_image_s_no_refine_glyph_that_folds_is_fitted_to_its_edge(tmp_path):
    """`vectorize IMAGE --no-refine`, as for a font: the network's curves where they are
    clean, and a glyph whose curves cross fitted to the image's edge (the CLI's promise)."""
    from PIL import Image, ImageDraw
    from glyphvec.apps.vectorize import vectorize_image
    from glyphvec.geometry.curves import CurveSet, Topology
    from glyphvec.geometry.outline import Outline
    from glyphvec.geometry.structure import problems
    im = Image.new("L", (128, 128), 255)
    ImageDraw.Draw(im).rectangle([50, 20, 77, 107], fill=0)
    im.save(tmp_path / "I.png")

    def ring(corners):
        r = np.array(corners, float) / 128
        return np.stack([r, 0.5 * (r + np.roll(r, -1, 0))], 1)
    shapes = {"bow": ring([[50, 20], [78, 108], [78, 20], [50, 108]]),  # crosses itself
              "box": ring([[51, 21], [77, 21], [77, 107], [51, 107]])}

    class Pred:
        shape = "bow"

        def has(self, ch):
            return ch == "I"

        def identity(self):
            return {"model": "fake", "model_sha256": "0"}

        def curves(self, rasters, chars, transforms, local=True):
            return [CurveSet(shapes[self.shape].copy(), Topology((4,)), transform=t,
                             character="I") for t in transforms]
    pred = Pred()
    for shape in ("bow", "box"):
        pred.shape = shape
        out = tmp_path / shape
        vectorize_image(pred, tmp_path / "I.png", out, "I", False, refine_steps=0,
                        formats=("json",))
        g = json.loads((out / "I.json").read_text())["glyphs"][0]
        loops = []
        for lp in g["pixels"]:
            p = np.array(lp, float).reshape(-1, 2, 2)
            loops.append(np.concatenate([p, np.roll(p[:, 0], -1, 0)[:, None]], 1))
        assert not problems(Outline(loops)), shape
        if shape == "box":  # clean as it came: the network's own points, unmoved
            from glyphvec.inputs.images import load_image
            t = load_image(tmp_path / "I.png").transform
            want = CurveSet(shapes["box"], Topology((4,)), transform=t).outline("source")
            assert np.allclose(np.array(g["pixels"][0], float)[0::2],
                               want.contours[0][:, 0], atol=1e-6)
