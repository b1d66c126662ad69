"""Dataset build, training, exact resume, DDP (2 CPU processes), vectorize and eval on
tiny fonts built in the tests."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from safetensors.torch import load_file

from glyphvec.cli import main

LETTERS = "ABCDO"


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def test_dataset_contents(tiny_data, tmp_path, box_font):
    from glyphvec.model.dataset import GlyphData
    idx = json.loads((tiny_data / "index.json").read_text())
    s = idx["summary"]
    # Box: A B C, Quad: D O, CFF: A O, Var: A (default instance only: the test font has
    # no named instances); what a face lacks is reported with its reason
    assert s["glyphs_total"] == 8
    assert s["skipped"].get("not in cmap", 0) == 20 - 8
    n = len(GlyphData(tiny_data, "train")) + len(GlyphData(tiny_data, "val"))
    assert n == s["glyphs_train"] + s["glyphs_val"] == 8
    item = GlyphData(tiny_data, "train" if s["glyphs_train"] else "val").get(0)
    assert item["raster"].shape == (128, 128) and item["field"].shape == (32, 32)
    assert item["field"].dtype == np.float16 and float(item["field"].min()) < 0.02
    # building again resumes: nothing to do, same summary
    r = run("-q", "dataset", "build", tmp_path, "-o", tiny_data, "--letters", LETTERS,
            "--field-res", "32")
    assert r.exit_code == 0
    assert json.loads((tiny_data / "index.json").read_text())["summary"] == s


def test_duplicate_faces_kept_once(tmp_path, box_font):
    src = tmp_path / "src"
    src.mkdir()
    (src / "a.ttf").write_bytes(box_font.read_bytes())
    (src / "b.ttf").write_bytes(box_font.read_bytes())  # the same family shipped twice
    r = run("-q", "dataset", "build", src, "-o", tmp_path / "d", "--letters", "ABC",
            "--field-res", "16")
    assert r.exit_code == 0, r.output
    s = json.loads((tmp_path / "d" / "index.json").read_text())["summary"]
    assert s["duplicate_faces"] == 1 and s["glyphs_train"] + s["glyphs_val"] == 3


def test_split_is_by_family():
    from glyphvec.model.dataset import split_of
    assert split_of("Noto Sans") == split_of("noto sans ")
    sides = {split_of(f"Family {i}") for i in range(200)}
    assert sides == {"train", "val"}


def _train(data, out, steps, *extra):
    return run("-q", "train", "--data", data, "--out", out, "--steps", steps, "--batch", 4,
               "--ckpt-every", 2, "--val-every", 2, "--val-samples", 4, "--width", "8,16",
               *extra)


def test_train_and_resume_exactly(tiny_data, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert _train(tiny_data, a, 6).exit_code == 0
    assert _train(tiny_data, b, 3).exit_code == 0
    r = _train(tiny_data, b, 6, "--resume")
    assert r.exit_code == 0, r.output
    wa, wb = load_file(a / "model.safetensors"), load_file(b / "model.safetensors")
    assert wa.keys() == wb.keys()
    for k in wa:
        assert np.array_equal(wa[k].numpy(), wb[k].numpy()), k
    log = (a / "log.csv").read_text().splitlines()
    assert log[0].startswith("step,") and (a / "loss.png").exists()
    # a second run into the same folder without --resume is refused
    assert _train(tiny_data, a, 6).exit_code == 1


def test_ctrl_c_finishes_the_step_then_resume_is_exact(tiny_data, tmp_path, monkeypatch):
    import os
    import signal
    import glyphvec.model.training as T
    from glyphvec.model.network import ModelConfig
    a, b = tmp_path / "a", tmp_path / "b"
    assert _train(tiny_data, a, 6).exit_code == 0
    real, calls = T.compute_loss, []

    def interrupted(*args, **kw):  # Ctrl-C in the middle of the 4th step
        calls.append(1)
        if len(calls) == 4:
            os.kill(os.getpid(), signal.SIGINT)
        return real(*args, **kw)
    monkeypatch.setattr(T, "compute_loss", interrupted)
    cfg = T.TrainConfig(str(tiny_data), str(b), 6, 4, ckpt_every=100, val_every=1000,
                        model=ModelConfig(widths=(8, 16), blocks=(1, 1)))
    before = signal.signal(signal.SIGINT, signal.default_int_handler)  # as in a terminal
    try:
        assert T.train(cfg, progress=False)["step"] == 4  # that step finished, then stopped
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # put back
    finally:
        signal.signal(signal.SIGINT, before)
    monkeypatch.setattr(T, "compute_loss", real)
    r = _train(tiny_data, b, 6, "--resume")
    assert r.exit_code == 0, r.output
    wa, wb = load_file(a / "model.safetensors"), load_file(b / "model.safetensors")
    for k in wa:
        assert np.array_equal(wa[k].numpy(), wb[k].numpy()), k


def test_damaged_checkpoint_refused(tiny_data, tmp_path):
    a = tmp_path / "a"
    assert _train(tiny_data, a, 2).exit_code == 0
    w = a / "resume.pt"
    data = bytearray(w.read_bytes())
    data[len(data) // 2] ^= 0xFF  # inside a stored tensor: the zip's CRC catches it
    w.write_bytes(bytes(data))
    r = _train(tiny_data, a, 4, "--resume")
    assert r.exit_code == 1 and "damaged" in r.output and "resume.pt" in r.output


def test_kill_9_then_resume_continues_exactly(tiny_data, tmp_path):
    """SIGKILL at arbitrary moments (between or inside checkpoint writes), then --resume:
    the run ends bit-identical to one that was never interrupted."""
    import signal
    import time
    ref, run_dir = tmp_path / "ref", tmp_path / "killed"

    def args(out):
        return [sys.executable, "-m", "glyphvec.cli", "-q", "train", "--data", str(tiny_data),
                "--out", str(out), "--steps", "30", "--batch", "4", "--ckpt-every", "1",
                "--val-every", "1000", "--width", "8,16", "--threads", "1"]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    r = subprocess.run(args(ref), env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    for delay in (0.0, 0.013, 0.037):
        extra = ["--resume"] if (run_dir / "resume.pt").exists() else []
        p = subprocess.Popen(args(run_dir) + extra, env=env, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
        # wait until this process has written a checkpoint of its own, then kill it
        # without warning a little later (mid-step or mid-write)
        ck = run_dir / "resume.pt"
        seen = ck.stat().st_mtime_ns if ck.exists() else 0
        t0 = time.time()
        while time.time() - t0 < 60 and (not ck.exists() or ck.stat().st_mtime_ns == seen):
            time.sleep(0.005)
        time.sleep(delay)
        p.send_signal(signal.SIGKILL)
        p.wait()
    r = subprocess.run(args(run_dir) + ["--resume"], env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    wa, wb = load_file(ref / "model.safetensors"), load_file(run_dir / "model.safetensors")
    for key in wa:
        assert np.array_equal(wa[key].numpy(), wb[key].numpy()), key
    steps = [int(ln.split(",")[0]) for ln in (run_dir / "log.csv").read_text().splitlines()[1:]]
    assert steps == sorted(set(steps))  # no row logged twice across the kills
    assert not [q for q in run_dir.iterdir() if "tmp" in q.name]


def test_ddp_two_cpu_processes(tiny_data, tmp_path):
    out = tmp_path / "ddp"
    env = dict(os.environ, OMP_NUM_THREADS="1")
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node=2",
           "--master_port=29533", "-m", "glyphvec.cli", "-q", "train", "--data",
           str(tiny_data), "--out", str(out), "--steps", "3", "--batch", "2", "--width",
           "8,16", "--val-every", "3", "--val-samples", "2", "--device", "cpu"]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert (out / "model.safetensors").exists()
    state = json.loads((out / "config.json").read_text())
    assert state["steps"] == 3


def test_vectorize_font_and_image(tiny_model, quad_font, tmp_path):
    import ufoLib2
    out = tmp_path / "v"
    r = run("vectorize", quad_font, "-o", out, "--model", tiny_model)
    assert r.exit_code == 0, r.output
    ufo = ufoLib2.Font.open(out / "Quad-Regular.ufo", validate=True)
    d = next(g for g in ufo if g.unicodes == [ord("D")])
    assert len(d.contours) == 2 and d.width == 800
    assert all(p.type in ("qcurve", None) for c in d.contours for p in c.points)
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
    r = run("vectorize", tmp_path / "glyph.png", "-o", out, "--model", tiny_model)
    assert r.exit_code == 0 and "recognised" in r.output  # the classifier names it
    j = json.loads((out / "glyph.json").read_text())
    assert j["glyphs"][0]["character"] in LETTERS and 0 < j["recognised"] <= 1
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


@pytest.mark.parametrize("flags,present,absent", [
    (["--loss", "chamfer"], ["chamfer"], ["surface", "alignment"]),
    (["--no-surface"], ["alignment"], ["surface", "chamfer"]),
    (["--no-alignment"], ["surface"], ["alignment", "chamfer"]),
    (["--templates", "simple"], ["surface", "alignment"], ["chamfer"]),
])
def test_ablation_switches(tiny_data, tmp_path, flags, present, absent):
    import csv
    out = tmp_path / "abl"
    r = run("-q", "train", "--data", tiny_data, "--out", out, "--steps", 10, "--batch", 4,
            "--width", "8,16", "--val-every", 100, *flags)
    assert r.exit_code == 0, r.output
    row = list(csv.DictReader(open(out / "log.csv")))[-1]
    for k in present:
        assert row[k] != "" and float(row[k]) >= 0, k
    for k in absent:
        assert row[k] == "", k
    cfg = json.loads((out / "config.json").read_text())
    if "simple" in flags:
        assert cfg["model"]["templates"] == "simple"
        # the simple template of a one-loop letter is the 15-curve ring, not the letter's
        from glyphvec.model.network import load_weights
        m = load_weights(out / "model.safetensors")
        from glyphvec.model.templates import load_templates
        ring = load_templates()["simple-1"].curves.points
        c = m.cfg.alphabet.index("C")
        assert np.allclose(m.tpl_points[c, :15].numpy(), ring, atol=1e-6)


def test_resume_keeps_the_runs_settings_unless_given(tiny_data, tmp_path):
    out = tmp_path / "r"
    assert _train(tiny_data, out, 2, "--lr", "0.002").exit_code == 0
    # resume without --lr: the run's 0.002 stays; with --steps: more steps
    r = run("-q", "train", "--data", tiny_data, "--out", out, "--steps", 4, "--resume")
    assert r.exit_code == 0, r.output
    text = (out / "config.json").read_text()
    cfg = json.loads(text)
    assert cfg["lr"] == 0.002 and cfg["steps"] == 4 and cfg["batch"] == 4
    # the run records no machine paths: the dataset by its folder's name, no run folder
    assert cfg["data"] == Path(tiny_data).name and "out" not in cfg
    assert str(tmp_path) not in text and '"/' not in text
    r = run("-q", "train", "--data", tiny_data, "--out", out, "--steps", 5, "--lr", "0.0005",
            "--no-alignment", "--resume")
    assert r.exit_code == 0
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["lr"] == 0.0005 and cfg["alignment"] is False and cfg["surface"] is True


def test_model_and_schedule_flags_reach_the_run(tiny_data, tmp_path):
    out = tmp_path / "cf"
    r = _train(tiny_data, out, 2, "--coords", "--pool", "flatten", "--template-hold", 0,
               "--template-decay", 100)
    assert r.exit_code == 0, r.output
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["model"]["coords"] is True and cfg["model"]["pool"] == "flatten"
    assert cfg["template_hold"] == 0 and cfg["template_decay"] == 100
    import csv
    w = [float(row["template_w"]) for row in csv.DictReader(open(out / "log.csv"))]
    assert w == [] or w[0] < 10


def test_cosine_schedule_and_classifier_logged(tiny_data, tmp_path):
    import csv
    from glyphvec.model.training import TrainConfig, lr_at
    c = TrainConfig(lr=1e-3, steps=100, lr_schedule="cosine")
    assert lr_at(c, 0) == 1e-3 and abs(lr_at(c, 100) - 5e-5) < 1e-12
    assert lr_at(c, 25) > lr_at(c, 50) > lr_at(c, 75) > lr_at(c, 100)
    assert lr_at(TrainConfig(lr=1e-3), 50) == 1e-3
    out = tmp_path / "cos"
    r = _train(tiny_data, out, 3, "--lr-schedule", "cosine", "--align-region", "band")
    assert r.exit_code == 0, r.output
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["lr_schedule"] == "cosine" and cfg["align_region"] == "band"
    assert cfg["model"]["classifier"] is True
    rows = list(csv.DictReader(open(out / "log.csv")))
    assert rows and float(rows[-1]["classify"]) > 0
    assert 0 <= float(rows[-1]["accuracy"]) <= 1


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


def test_dataset_build_interrupted_resumes_only_what_is_missing(tmp_path, monkeypatch,
                                                                box_font, quad_font, cff_font):
    import shutil
    from glyphvec.model import dataset
    monkeypatch.setattr(dataset, "SHARD_FACES", 1)  # one shard per face
    src = tmp_path / "src"
    src.mkdir()
    for f in (box_font, quad_font, cff_font):
        (src / f.name).write_bytes(f.read_bytes())
    out = tmp_path / "ds"
    full = dataset.build([src], out, LETTERS, field_res=16, progress=False)
    shards = sorted((out / "shards").iterdir())
    assert len(shards) == 3
    # as if killed while building the second shard: it and index.json never landed,
    # and a half-written temporary is lying around
    shutil.rmtree(shards[1])
    (out / "index.json").unlink()
    (out / "shards" / ".00001.tmpdir").mkdir()
    kept = {p.name: p.stat().st_mtime_ns for p in (shards[0], shards[2])}
    again = dataset.build([src], out, LETTERS, field_res=16, progress=False)
    assert again == full
    assert {p.name: p.stat().st_mtime_ns for p in (shards[0], shards[2])} == kept
    assert (out / "shards" / shards[1].name / "done.json").exists()


def test_an_ignored_sigint_stays_ignored():
    import signal
    from glyphvec.model.signals import StopSignals
    before = signal.signal(signal.SIGINT, signal.SIG_IGN)  # as under nohup
    try:
        s = StopSignals()
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        assert signal.getsignal(signal.SIGTERM) == s._on
        s.restore()
    finally:
        signal.signal(signal.SIGINT, before)


def test_bad_data_leaves_no_run_folder(tmp_path):
    for cmd in ("train", "train-classifier"):
        out = tmp_path / cmd
        r = run("-q", cmd, "--data", tmp_path / "missing", "--out", out)
        assert r.exit_code == 1 and "missing" in r.output and len(r.output.splitlines()) == 1
        assert not out.exists()


def test_damage_training_resumes_exactly_and_differs_from_clean(tiny_data, tmp_path):
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    assert _train(tiny_data, a, 4, "--damage", "0.5").exit_code == 0
    assert _train(tiny_data, b, 2, "--damage", "0.5").exit_code == 0
    r = _train(tiny_data, b, 4, "--resume")  # the run's damage is kept on resume
    assert r.exit_code == 0, r.output
    assert json.loads((b / "config.json").read_text())["damage"] == 0.5
    wa, wb = load_file(a / "model.safetensors"), load_file(b / "model.safetensors")
    for k in wa:
        assert np.array_equal(wa[k].numpy(), wb[k].numpy()), k
    assert _train(tiny_data, c, 4).exit_code == 0  # same seed, clean inputs
    wc = load_file(c / "model.safetensors")
    assert any(not np.array_equal(wa[k].numpy(), wc[k].numpy()) for k in wa)


def test_damage_outside_0_1_is_refused_before_anything_is_written(tiny_data, tmp_path):
    r = _train(tiny_data, tmp_path / "r", 2, "--damage", "30")
    assert r.exit_code == 2 and "--damage" in r.output
    assert not (tmp_path / "r").exists()
