"""Training: exact resume (Ctrl-C, kill -9), DDP on 2 CPU processes, ablation and schedule
switches, damage, bad data."""
import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from click.testing import CliRunner
from safetensors.torch import load_file

from glyphvec.cli import main

LETTERS = "ABCDO"


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def _train(data, out, steps, *extra):
    return run("-q", "train", "--data", data, "--out", out, "--steps", steps, "--batch", 4,
               "--ckpt-every", 2, "--val-every", 2, "--val-samples", 4, "--width", "8,16",
               *extra)


def _same_weights(a: Path, b: Path) -> bool:
    """Whether two run folders' model files hold bit-identical tensors."""
    wa, wb = load_file(a / "model.safetensors"), load_file(b / "model.safetensors")
    return wa.keys() == wb.keys() and all(np.array_equal(wa[k].numpy(), wb[k].numpy())
                                          for k in wa)


def _resumed_as_whole(data, a: Path, b: Path, steps: int, *opts) -> dict:
    """Train ``a`` for ``steps`` with ``opts``, ``b`` for half of them and then ``--resume``
    without the options (the run keeps its own); assert both end bit-identical and return
    ``b``'s saved config."""
    assert _train(data, a, steps, *opts).exit_code == 0
    assert _train(data, b, steps // 2, *opts).exit_code == 0
    r = _train(data, b, steps, "--resume")
    assert r.exit_code == 0, r.output
    assert _same_weights(a, b)
    return json.loads((b / "config.json").read_text())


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
    import csv
    rows = list(csv.DictReader(open(b / "log.csv")))  # the stop's step has its row: the
    assert [r["step"] for r in rows] == ["4"]  # training time up to the stop is kept
    stopped_at = float(rows[0]["time_s"])
    assert stopped_at > 0
    r = _train(tiny_data, b, 6, "--resume")
    assert r.exit_code == 0, r.output
    rows = list(csv.DictReader(open(b / "log.csv")))
    assert [r["step"] for r in rows][:2] == ["4", "6"] and float(rows[1]["time_s"]) > stopped_at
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


@pytest.mark.parametrize("flags,present,absent", [
    (["--loss", "chamfer"], ["chamfer"], ["surface", "alignment"]),
    (["--loss", "both"], ["chamfer", "surface", "alignment"], []),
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


def test_loss_both_is_the_surface_loss_plus_the_chamfer_loss(tiny_data):
    """--loss both: on one batch, the total is the distance-field total plus the Chamfer
    term, and the Chamfer term is the one --loss chamfer computes."""
    import torch
    from glyphvec.geometry.frame import pixel_grid
    from glyphvec.model.dataset import GlyphData
    from glyphvec.model.network import GlyphNet, ModelConfig
    from glyphvec.model.training import TrainConfig, collate, compute_loss
    data = GlyphData(Path(tiny_data), "train")
    batch = collate([data.get(i) for i in range(min(8, len(data)))])
    res = int(data.meta["field_res"])
    grid = torch.tensor(pixel_grid(res))
    torch.manual_seed(0)
    model = GlyphNet(ModelConfig(alphabet=data.alphabet))
    with torch.no_grad():
        model.head_points.weight.normal_(0, 1e-2)
        out = model(batch["image"], batch["letter"])
    got = {}
    for loss in ("df", "chamfer", "both"):
        total, terms = compute_loss(out, batch, TrainConfig(loss=loss), 10_000, grid, res)
        got[loss] = (total.item(), terms)
    assert got["both"][1]["chamfer"] == pytest.approx(got["chamfer"][1]["chamfer"])
    assert got["both"][1]["surface"] == pytest.approx(got["df"][1]["surface"])
    assert got["both"][0] == pytest.approx(got["df"][0] + got["chamfer"][1]["chamfer"])
    assert got["chamfer"][1]["chamfer"] > 0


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
    a, b, c, d = (tmp_path / n for n in "abcd")
    saved = _resumed_as_whole(tiny_data, a, b, 4, "--damage", "0.5", "--damage-mix", "0.5")
    assert saved["damage"] == 0.5 and saved["damage_mix"] == 0.5  # kept on resume
    assert _train(tiny_data, c, 4).exit_code == 0  # same seed, clean inputs
    assert _train(tiny_data, d, 4, "--damage", "0.5").exit_code == 0  # one damage each
    for other in (c, d):
        assert not _same_weights(a, other), other


def test_damage_outside_0_1_is_refused_before_anything_is_written(tiny_data, tmp_path):
    r = _train(tiny_data, tmp_path / "r", 2, "--damage", "30")
    assert r.exit_code == 2 and "--damage" in r.output
    r = _train(tiny_data, tmp_path / "r", 2, "--damage", "0.5", "--damage-mix", "-1")
    assert r.exit_code == 2 and "--damage-mix" in r.output
    assert not (tmp_path / "r").exists()


def test_bf16_loss_and_gradients_agree_with_fp32(tiny_data):
    """One fixed batch through the same weights: the bf16 step (autocast, channels-last)
    gives the fp32 loss within 1 %, every gradient tensor of more than 100 values at a
    cosine similarity above 0.95 (measured 0.96-0.9999: bf16 keeps 8 bits of mantissa) and
    the whole gradient above 0.99."""
    import torch
    from glyphvec.geometry.frame import pixel_grid
    from glyphvec.model.dataset import GlyphData
    from glyphvec.model.network import GlyphNet, ModelConfig
    from glyphvec.model.training import (TrainConfig, collate, compute_loss, forward,
                                         prepare_model)
    data = GlyphData(Path(tiny_data), "train")
    batch = collate([data.get(i) for i in range(min(8, len(data)))])
    res = int(data.meta["field_res"])
    grid = torch.tensor(pixel_grid(res))
    got = {}
    for precision in ("fp32", "bf16"):
        torch.manual_seed(0)
        cfg = TrainConfig(alignment=False, precision=precision,
                          model=ModelConfig(alphabet=data.alphabet))
        model = GlyphNet(cfg.model)
        with torch.no_grad():  # the heads start at zero (the template): give the encoder a
            for head in (model.head_points, model.head_strokes):  # gradient to compare
                head.weight.normal_(0, 1e-2)
        model.train()
        net = prepare_model(model, cfg)
        out = forward(net, batch["image"], batch["letter"], precision)
        assert out["points"].dtype == torch.float32
        loss, _ = compute_loss(out, batch, cfg, 10_000, grid, res)
        loss.backward()
        got[precision] = (loss.item(), {k: p.grad.clone() for k, p in model.named_parameters()
                                        if p.grad is not None})
        assert all(p.dtype == torch.float32 for p in model.parameters())  # fp32 master weights
    (l32, g32), (l16, g16) = got["fp32"], got["bf16"]
    assert abs(l16 - l32) <= 0.01 * abs(l32)
    assert g32.keys() == g16.keys()
    cos = torch.nn.functional.cosine_similarity
    for k in g32:
        a, b = g32[k].flatten(), g16[k].flatten()
        if a.numel() > 100:
            assert a.norm() > 0 and cos(a, b, dim=0) > 0.95, k
    whole = [torch.cat([g[k].flatten() for k in g32]) for g in (g32, g16)]
    assert cos(whole[0], whole[1], dim=0) > 0.99


def test_auto_precision_follows_the_machine(monkeypatch):
    """The default, auto: bf16 on a CPU with AMX tiles, fp32 on one without (where bf16 is
    emulated, 5× slower than fp32: docs/benchmarks.md); an explicit choice stands."""
    import torch
    from glyphvec.errors import GlyphvecError
    from glyphvec.model import training
    cpu = torch.device("cpu")
    assert training.TrainConfig().precision == "auto"
    monkeypatch.setattr(training, "_has_amx", lambda: True)
    assert training.resolved_precision("auto", cpu) == "bf16"
    monkeypatch.setattr(training, "_has_amx", lambda: False)
    assert training.resolved_precision("auto", cpu) == "fp32"
    assert training.resolved_precision("bf16", cpu) == "bf16"
    assert training.resolved_precision("fp32", cpu) == "fp32"
    with pytest.raises(GlyphvecError, match="precision"):
        training.resolved_precision("fp16", cpu)


def test_a_run_says_how_much_of_the_data_it_draws(tiny_data, tmp_path):
    """A run from step 0 says how many glyphs its steps draw and in which seed's order (a
    run from --init starts that order again); a resumed run counts only the steps left."""
    from glyphvec.model.dataset import GlyphData
    n = len(GlyphData(Path(tiny_data), "train"))
    r = _train(tiny_data, tmp_path / "a", 3, "--seed", 5)
    assert r.exit_code == 0, r.output
    epochs = 3 * 4 / n
    assert f"steps 0 to 3 draw 12 glyphs, {epochs:.2f} epochs, in --seed 5's order" in r.output
    assert ("from its start" in r.output) == (epochs < 1)
    r = _train(tiny_data, tmp_path / "a", 5, "--resume")
    assert r.exit_code == 0, r.output
    assert f"steps 3 to 5 draw 8 glyphs, {8 / n:.2f} epochs, in --seed 5's order" in r.output
    assert "from its start" not in r.output


def test_auto_precision_is_kept_as_asked_and_said(tiny_data, tmp_path, monkeypatch):
    """config.json keeps "auto" (a resumed run follows the machine it lands on); the run
    says what it resolved to, and warns of bf16 asked for on a CPU without AMX."""
    from glyphvec.model import training
    monkeypatch.setattr(training, "_has_amx", lambda: False)
    r = _train(tiny_data, tmp_path / "a", 2)
    assert r.exit_code == 0, r.output
    assert json.loads((tmp_path / "a" / "config.json").read_text())["precision"] == "auto"
    assert "precision fp32 (auto)" in r.output and "warning" not in r.output
    r = _train(tiny_data, tmp_path / "b", 2, "--precision", "bf16")
    assert r.exit_code == 0, r.output
    assert "precision bf16\n" in r.output and "without AMX is emulated" in r.output


def test_resume_keeps_compile_unless_told_otherwise(tiny_data, tmp_path):
    """A run recorded with --compile keeps it on --resume; --no-compile turns it off."""
    a = tmp_path / "a"
    assert _train(tiny_data, a, 2).exit_code == 0
    cfg = json.loads((a / "config.json").read_text())
    assert cfg["compile"] is False
    cfg["compile"] = True  # as a run started with --compile records it
    (a / "config.json").write_text(json.dumps(cfg))
    assert _train(tiny_data, a, 2, "--resume").exit_code == 0  # no step left: no compile
    assert json.loads((a / "config.json").read_text())["compile"] is True
    r = _train(tiny_data, a, 3, "--resume", "--no-compile")
    assert r.exit_code == 0, r.output
    assert json.loads((a / "config.json").read_text())["compile"] is False


def test_bf16_training_resumes_exactly(tiny_data, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert _train(tiny_data, a, 4, "--precision", "bf16").exit_code == 0
    assert _train(tiny_data, b, 2, "--precision", "bf16").exit_code == 0
    r = _train(tiny_data, b, 4, "--resume")  # the run's precision is kept on resume
    assert r.exit_code == 0, r.output
    assert json.loads((b / "config.json").read_text())["precision"] == "bf16"
    wa, wb = load_file(a / "model.safetensors"), load_file(b / "model.safetensors")
    for k in wa:
        assert np.array_equal(wa[k].numpy(), wb[k].numpy()), k


def test_distill_targets_and_training_with_them(tiny_data, tiny_model, tmp_path):
    """glyphvec dataset distill: refined curves of the training glyphs beside the dataset
    (on their outlines, the template's topology), made once per name and model; train
    --distill adds the point loss to them."""
    import shutil
    import torch
    from glyphvec.geometry.metrics import chamfer_to_samples_px
    from glyphvec.geometry.curves import CurveSet
    from glyphvec.model.dataset import GlyphData
    data = tmp_path / "ds"
    shutil.copytree(tiny_data, data)
    r = run("-q", "dataset", "distill", data, "--name", "t1")
    assert r.exit_code == 0, r.output
    meta = json.loads((data / "distill" / "t1" / "meta.json").read_text())
    assert meta["rows_kept"] > 0 and meta["model_sha256"]
    d = GlyphData(data, "train", distill="t1")
    from glyphvec.apps.predict import Predictor
    topo = Predictor().topologies
    checked = 0
    for i in range(len(d)):
        row = d.get(i)
        if not row["target_valid"]:
            continue
        ch = d.alphabet[int(row["letter"])]
        n = topo[ch].n_curves
        cs = CurveSet(row["target"][:n].astype(np.float64), topo[ch])
        err = chamfer_to_samples_px(torch.tensor(row["points"].astype(np.float32)),
                                    cs.segments)
        assert err < 0.5, (ch, err)
        checked += 1
    assert checked == meta["rows_kept"]
    # the same name and model again: nothing to do; another model: an error
    assert run("-q", "dataset", "distill", data, "--name", "t1").exit_code == 0
    r = run("-q", "dataset", "distill", data, "--name", "t1", "--model", tiny_model)
    assert r.exit_code == 1 and "another model" in r.output
    out = tmp_path / "run"
    r = _train(data, out, 2, "--distill", "t1", "--distill-weight", "10")
    assert r.exit_code == 0, r.output
    rows = list(csv.DictReader(open(out / "log.csv")))
    assert rows[0]["distill"] not in ("", "0.0")
    assert _train(data, tmp_path / "bad", 2, "--distill", "nope").exit_code == 1


def test_distill_gradient_targets_keep_the_networks_placement(tiny_data, tmp_path):
    """--refiner gradient: the network's own points moved onto the outline.  Its targets lie
    on the outline and sit nearer the network's points than the clean refinement's (which
    places the points afresh); rows_clean counts the clean ones; a set's refiner is part of
    its identity."""
    import shutil
    import torch
    from glyphvec.apps.predict import Predictor
    from glyphvec.geometry.curves import CurveSet
    from glyphvec.geometry.metrics import chamfer_to_samples_px
    from glyphvec.geometry.structure import problems
    from glyphvec.inputs.canvas import sample_glyph
    from glyphvec.inputs.fonts import FontSource
    from glyphvec.model.dataset import GlyphData
    data = tmp_path / "ds"
    shutil.copytree(tiny_data, data)
    r = run("-q", "dataset", "distill", data, "--name", "g", "--refiner", "gradient")
    assert r.exit_code == 0, r.output
    meta = json.loads((data / "distill" / "g" / "meta.json").read_text())
    assert meta["refiner"] == "gradient" and meta["rows_kept"] > 0
    assert run("-q", "dataset", "distill", data, "--name", "c").exit_code == 0
    r = run("-q", "dataset", "distill", data, "--name", "c", "--refiner", "gradient")
    assert r.exit_code == 1 and "--refiner clean" in r.output
    pred = Predictor()
    g, c = GlyphData(data, "train", distill="g"), GlyphData(data, "train", distill="c")
    moved, clean = {"g": [], "c": []}, 0
    for i in range(len(g)):
        row = g.get(i)
        if not row["target_valid"]:
            continue
        ch = g.alphabet[int(row["letter"])]
        ref = g.faces[int(row["face"])]
        s = sample_glyph(FontSource(ref["file"], ref.get("face_index", 0),
                                    ref.get("location") or None).glyph(ch))
        net = pred.curves([s.raster], [ch], [s.transform])[0]
        n = net.topology.n_curves
        cs = CurveSet(row["target"][:n].astype(np.float64), net.topology)
        err = chamfer_to_samples_px(torch.tensor(row["points"].astype(np.float32)),
                                    cs.segments)
        assert err < 0.75, (ch, err)
        clean += not problems(cs.outline())
        if c.get(i)["target_valid"]:
            for k, t in (("g", row["target"]), ("c", c.get(i)["target"])):
                moved[k].append(np.median(np.linalg.norm(t[:n] - net.points, axis=-1)))
    assert clean == meta["rows_clean"] <= meta["rows_kept"]
    assert moved["g"], "no glyph has both targets"
    assert np.mean(moved["g"]) < np.mean(moved["c"]), moved


def test_film_keypoint_runs_resume_exactly_and_bad_blocks_are_refused(tiny_data, tmp_path):
    """The lever models (--condition film, --pool keypoints, --blocks, --passes 2) train,
    keep their model on --resume and resume exactly; a --blocks list that does not fit the
    stages is refused before anything is written."""
    opts = ("--condition", "film", "--pool", "keypoints", "--blocks", "1,2", "--passes", "2")
    a, b = tmp_path / "a", tmp_path / "b"
    assert _train(tiny_data, a, 4, *opts).exit_code == 0
    assert _train(tiny_data, b, 2, *opts).exit_code == 0
    r = _train(tiny_data, b, 4, "--resume")
    assert r.exit_code == 0, r.output
    model = json.loads((b / "config.json").read_text())["model"]
    assert (model["condition"], model["pool"], model["blocks"], model["passes"]) == \
        ("film", "keypoints", [1, 2], 2)
    wa, wb = load_file(a / "model.safetensors"), load_file(b / "model.safetensors")
    assert any(k.startswith("film.") for k in wa)
    for k in wa:
        assert np.array_equal(wa[k].numpy(), wb[k].numpy()), k
    bad = tmp_path / "bad"
    r = _train(tiny_data, bad, 2, "--blocks", "1,1,1")
    assert r.exit_code == 2 and "--blocks" in r.output and not bad.exists()


def test_init_starts_a_new_run_from_a_model_file_grown(tiny_data, tmp_path):
    """--init: a new run starts from a model file's weights, with the spatial pool added;
    the run records which file and resumes exactly. With --resume, or from a file that is not a model, it is refused."""
    from glyphvec.model.network import load_weights
    src = tmp_path / "src"
    assert _train(tiny_data, src, 4, "--condition", "film").exit_code == 0
    model = src / "model.safetensors"
    opts = ("--condition", "film", "--init", model, "--pool", "spatial",
            "--template-alpha", 0, "--lr", 1e-5)
    a, b = tmp_path / "a", tmp_path / "b"
    r = _train(tiny_data, a, 4, *opts)
    assert r.exit_code == 0, r.output
    cfg = json.loads((a / "config.json").read_text())
    assert cfg["init"] == "model.safetensors" and cfg["model"]["pool"] == "spatial"
    assert len(cfg["init_sha256"]) == 64 and cfg["template_alpha"] == 0
    grown = load_weights(a / "model.safetensors")
    assert "reduce.weight" in grown.state_dict()
    assert not np.allclose(grown.state_dict()["fc.weight"][:, -8:].numpy(), 0)  # it learned
    assert _train(tiny_data, b, 2, *opts).exit_code == 0
    assert _train(tiny_data, b, 4, "--resume").exit_code == 0
    wa, wb = load_file(a / "model.safetensors"), load_file(b / "model.safetensors")
    for k in wa:
        assert np.array_equal(wa[k].numpy(), wb[k].numpy()), k
    r = _train(tiny_data, b, 6, "--resume", "--init", model)
    assert r.exit_code == 2 and "--init" in r.output
    junk = tmp_path / "junk.safetensors"
    junk.write_bytes(b"not a model")
    bad = tmp_path / "bad"
    r = _train(tiny_data, bad, 2, "--init", junk)
    assert r.exit_code == 1 and "junk.safetensors" in r.output
    assert len(r.output.splitlines()) == 1 and not bad.exists()
    r = _train(tiny_data, bad, 2, "--init", model)  # onehot model from a film file
    assert r.exit_code == 1 and "condition" in r.output and not bad.exists()


def test_recipe_shipped_trains_the_shipped_network_and_typed_options_win(tiny_data, tmp_path):
    """`--recipe shipped` gives a new run the shipped model's network and training settings;
    an option typed beside it wins; the paper's defaults stay the default; a run that exists
    is not set up again by --resume --recipe."""
    from safetensors import safe_open
    from glyphvec.apps.predict import DEFAULT_MODEL
    with safe_open(str(DEFAULT_MODEL), framework="pt") as f:
        shipped = json.loads(f.metadata()["config"])
    common = ("--batch", 4, "--ckpt-every", 100, "--val-every", 100, "--val-samples", 4)
    a = tmp_path / "a"
    r = run("-q", "train", "--data", tiny_data, "--out", a, "--steps", 1, "--recipe", "shipped",
            *common)
    assert r.exit_code == 0, r.output
    cfg = json.loads((a / "config.json").read_text())
    for k in ("condition", "widths", "blocks", "pool", "stem", "hidden", "embed", "templates"):
        assert cfg["model"][k] == shipped[k], k
    assert (cfg["lr"], cfg["lr_schedule"], cfg["alignment"], cfg["template_hold"],
            cfg["template_decay"], cfg["damage"], cfg["damage_mix"]) == \
        (3e-4, "cosine", False, 100, 100, 0.5, 0.5)
    b = tmp_path / "b"
    r = run("-q", "train", "--data", tiny_data, "--out", b, "--steps", 1, "--recipe", "shipped",
            "--width", "8,16", "--lr", "0.001", "--damage", 0, *common)
    assert r.exit_code == 0, r.output
    cfg = json.loads((b / "config.json").read_text())
    assert (cfg["model"]["widths"], cfg["model"]["blocks"], cfg["model"]["condition"]) == \
        ([8, 16], [1, 1], "film")
    assert (cfg["lr"], cfg["damage"], cfg["lr_schedule"]) == (0.001, 0, "cosine")
    assert cfg["alignment"] is False
    e = tmp_path / "e"  # --blocks alone: the recipe's stages, deeper
    r = run("-q", "train", "--data", tiny_data, "--out", e, "--steps", 1, "--recipe", "shipped",
            "--blocks", "1,3,3,1", *common)
    assert r.exit_code == 0, r.output
    cfg = json.loads((e / "config.json").read_text())
    assert (cfg["model"]["widths"], cfg["model"]["blocks"]) == (shipped["widths"], [1, 3, 3, 1])
    d = tmp_path / "d"  # the one term the recipe drops can be asked for again
    r = run("-q", "train", "--data", tiny_data, "--out", d, "--steps", 1, "--recipe", "shipped",
            "--width", "8,16", "--alignment", *common)
    assert r.exit_code == 0, r.output
    assert json.loads((d / "config.json").read_text())["alignment"] is True
    c = tmp_path / "c"
    assert _train(tiny_data, c, 1).exit_code == 0
    cfg = json.loads((c / "config.json").read_text())
    assert (cfg["model"]["condition"], cfg["alignment"], cfg["lr_schedule"], cfg["damage"]) \
        == ("onehot", True, "constant", 0)
    before = (b / "log.csv").read_bytes()
    r = run("-q", "train", "--data", tiny_data, "--out", b, "--steps", 3, "--resume",
            "--recipe", "shipped")
    assert r.exit_code == 2 and "--recipe" in r.output
    assert (b / "log.csv").read_bytes() == before


def test_distill_stopped_part_way_goes_on_and_ends_as_one_run(tiny_data, tiny_model,
                                                              tmp_path):
    """A distill run stopped after a face keeps what it did (DATA/distill/.NAME.partial/)
    and the next run with the same name, model and limit refines only the faces left; the
    finished set equals one made in one go; another --limit or --refiner against the
    partial set is refused."""
    import shutil
    from glyphvec.apps.distill import distill_dataset
    from glyphvec.apps.predict import Predictor
    from glyphvec.errors import GlyphvecError
    data = tmp_path / "ds"
    shutil.copytree(tiny_data, data)
    pred = Predictor(tiny_model)
    whole = distill_dataset(pred, data, "whole")
    faces = []  # faces refined (one pred.curves call each)
    real = pred.curves

    def spy(rasters, chars, transforms, local=True):
        faces.append(len(rasters))
        return real(rasters, chars, transforms, local)
    pred.curves = spy
    calls = []

    def stop_at_second(n):
        calls.append(n)
        if len(calls) == 2:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        distill_dataset(pred, data, "part", progress=stop_at_second, save_every=1)
    first = len(faces)
    assert first == 1 and (data / "distill" / ".part.partial" / "state.json").exists()
    assert not (data / "distill" / "part").exists()
    with pytest.raises(GlyphvecError, match="another model, --limit or --refiner"):
        distill_dataset(pred, data, "part", limit=3)
    with pytest.raises(GlyphvecError, match="another model, --limit or --refiner"):
        distill_dataset(pred, data, "part", refiner="gradient")
    meta = distill_dataset(pred, data, "part", save_every=1)
    assert len(faces) > first and not (data / "distill" / ".part.partial").exists()
    # the face done before the stop was not refined again
    assert sum(faces[first:]) == whole["rows_done"] - faces[0]
    for k in ("rows_asked", "rows_done", "rows_kept", "rows_clean"):
        assert meta[k] == whole[k], k
    for f in ("points.npy", "valid.npy"):
        assert np.array_equal(np.load(data / "distill" / "part" / f),
                              np.load(data / "distill" / "whole" / f)), f


def test_cosine_from_a_resumed_step(tiny_data, tmp_path):
    """``--lr-from``: a resumed run fine-tuned on a cosine of its own, from --lr at that step
    down to lr/20 at --steps, instead of the tail of a cosine counted from step 0."""
    import torch
    from glyphvec.model.training import TrainConfig, lr_at
    c = TrainConfig(lr=1e-3, steps=100, lr_schedule="cosine", lr_from=60)
    assert lr_at(c, 0) == lr_at(c, 60) == 1e-3 and abs(lr_at(c, 100) - 5e-5) < 1e-12
    assert lr_at(c, 70) > lr_at(c, 80) > lr_at(c, 90) > lr_at(c, 100)
    assert abs(lr_at(c, 80) - lr_at(TrainConfig(lr=1e-3, steps=40, lr_schedule="cosine"),
                                    20)) < 1e-15
    out = tmp_path / "ft"
    assert _train(tiny_data, out, 3).exit_code == 0
    before = (out / "config.json").read_text()
    # a start at or past the end is refused, and the run is left as it was
    r = _train(tiny_data, out, 6, "--lr-schedule", "cosine", "--lr-from", 6, "--resume")
    assert r.exit_code == 2 and "--lr-from" in r.output
    assert (out / "config.json").read_text() == before
    # and on a schedule it does not change (the run's own is constant)
    r = _train(tiny_data, out, 6, "--lr-from", 3, "--resume")
    assert r.exit_code == 2 and "--lr-schedule cosine" in r.output
    assert (out / "config.json").read_text() == before
    r = _train(tiny_data, out, 6, "--lr", "0.002", "--lr-schedule", "cosine", "--lr-from", 3,
               "--resume")
    assert r.exit_code == 0, r.output
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["lr_schedule"] == "cosine" and cfg["lr_from"] == 3 and cfg["steps"] == 6
    state = torch.load(out / "resume.pt", weights_only=False)
    lr = state["optimizer"]["param_groups"][0]["lr"]
    want = lr_at(TrainConfig(lr=0.002, steps=6, lr_schedule="cosine", lr_from=3), 5)
    assert abs(lr - want) < 1e-12 and lr < 0.002


def test_logged_time_goes_on_across_a_resume(tiny_data, tmp_path):
    """log.csv's time_s is the run's training time over its sessions: a resumed run's rows
    go on from the last one instead of starting again from 0."""
    import csv
    out = tmp_path / "t"
    assert _train(tiny_data, out, 3).exit_code == 0
    first = [float(r["time_s"]) for r in csv.DictReader(open(out / "log.csv"))]
    assert _train(tiny_data, out, 6, "--resume").exit_code == 0
    rows = list(csv.DictReader(open(out / "log.csv")))
    t = [float(r["time_s"]) for r in rows]
    assert [int(r["step"]) for r in rows] == [2, 3, 4, 6] and t[:2] == first
    assert t == sorted(t) and t[2] > first[-1]


def _resumes_to(tiny_data, run, opts, trained):
    """Two steps of ``opts``, resumed to four, give the weights ``trained`` (four steps in
    one go) tensor for tensor: exact resume."""
    assert _train(tiny_data, run, 2, *opts).exit_code == 0
    assert _train(tiny_data, run, 4, "--resume").exit_code == 0
    wb = load_file(run / "model.safetensors")
    for k in trained:
        assert np.array_equal(trained[k].numpy(), wb[k].numpy()), k


def test_a_second_pass_of_its_own_trains_on_a_first_held_fixed(tiny_data, tmp_path):
    """--passes 2 --second own --freeze-first from a one-pass model file: the run's first
    pass stays that file's, its second pass learns, and the run resumes exactly; without
    --init it is refused before a folder is made."""
    from glyphvec.model.network import load_weights
    src = tmp_path / "src"
    assert _train(tiny_data, src, 4, "--condition", "film").exit_code == 0
    model = src / "model.safetensors"
    opts = ("--condition", "film", "--init", model, "--passes", 2, "--second", "own",
            "--freeze-first", "--template-alpha", 0, "--lr", 1e-3)
    a, b = tmp_path / "a", tmp_path / "b"
    r = _train(tiny_data, a, 4, *opts)
    assert r.exit_code == 0, r.output
    cfg = json.loads((a / "config.json").read_text())
    assert cfg["freeze_first"] is True and cfg["model"]["second"] == "own"
    first, trained = load_file(model), load_file(a / "model.safetensors")
    for k, v in first.items():
        if not k.startswith("classifier."):
            assert np.array_equal(v.numpy(), trained[k].numpy()), k
    assert not np.allclose(trained["second.head_points.weight"].numpy(), 0)
    assert load_weights(a / "model.safetensors").second is not None
    _resumes_to(tiny_data, b, opts, trained)
    bad = tmp_path / "bad"
    r = _train(tiny_data, bad, 2, "--passes", 2, "--second", "own", "--freeze-first")
    assert r.exit_code == 2 and "--init" in r.output and not bad.exists()
    r = _train(tiny_data, bad, 2, "--second", "own")
    assert r.exit_code == 2 and "--passes 2" in r.output and not bad.exists()
    r = _train(tiny_data, bad, 2, "--condition", "film", "--init", model, "--freeze-first")
    assert r.exit_code == 1 and "second pass of its own" in r.output and not bad.exists()


def test_a_local_correction_trains_on_a_model_held_fixed(tiny_data, tmp_path):
    """--local N --freeze-first from a model file: the run's network stays that file's, the
    correction learns, and the run resumes exactly; --local with two passes is refused
    before a folder is made."""
    from glyphvec.model.network import load_weights
    src = tmp_path / "src"
    assert _train(tiny_data, src, 4, "--condition", "film").exit_code == 0
    model = src / "model.safetensors"
    opts = ("--condition", "film", "--init", model, "--local", 2, "--freeze-first",
            "--template-alpha", 0, "--lr", 1e-3)
    a, b = tmp_path / "a", tmp_path / "b"
    r = _train(tiny_data, a, 4, *opts)
    assert r.exit_code == 0, r.output
    cfg = json.loads((a / "config.json").read_text())
    assert cfg["freeze_first"] is True and cfg["model"]["local"] == 2
    first, trained = load_file(model), load_file(a / "model.safetensors")
    for k, v in first.items():
        if not k.startswith("classifier."):
            assert np.array_equal(v.numpy(), trained[k].numpy()), k
    assert not np.allclose(trained["local_mlp.4.weight"].numpy(), 0)
    assert load_weights(a / "model.safetensors").cfg.local == 2
    _resumes_to(tiny_data, b, opts, trained)
    bad = tmp_path / "bad"
    r = _train(tiny_data, bad, 2, "--passes", 2, "--local", 1)
    assert r.exit_code == 2 and "--local" in r.output and not bad.exists()
    r = _train(tiny_data, bad, 2, "--local-patch", 3)
    assert r.exit_code == 2 and "--local N" in r.output and not bad.exists()
    for extra in (("--local-far", 3), ("--local-neighbours",), ("--local-mid", 1),
                  ("--local-mid-other",), ("--local-mid-maps",), ("--local-mid-other-maps",),
                  ("--local-hidden", 64)):
        r = _train(tiny_data, bad, 2, *extra)
        assert r.exit_code == 2 and "--local N" in r.output and not bad.exists()
    r = _train(tiny_data, bad, 2, "--local", 1, "--local-patch", 0, "--local-far", 3)
    assert r.exit_code == 2 and "--local-patch 0" in r.output and not bad.exists()
    r = _train(tiny_data, bad, 2, "--local", 1, "--local-far", 4)
    assert r.exit_code == 2 and "odd" in r.output and not bad.exists()
    r = _train(tiny_data, bad, 2, "--local", 1, "--local-patch", 0, "--local-mid", 3)
    assert r.exit_code == 2 and "--local-patch 0" in r.output and not bad.exists()
    for flag in ("--local-mid-other", "--local-mid-maps", "--local-mid-other-maps"):
        r = _train(tiny_data, bad, 2, "--local", 1, flag)
        assert r.exit_code == 2 and "--local-mid 1 or 3" in r.output and not bad.exists()
    c = tmp_path / "c"  # the middles' patch and a wider correction, grown from the same file
    r = _train(tiny_data, c, 2, *opts, "--local-mid", 3, "--local-mid-other",
               "--local-mid-maps", "--local-mid-other-maps", "--local-hidden", 48,
               "--order-weight", 0.1)
    assert r.exit_code == 0, r.output
    m = load_weights(c / "model.safetensors")
    assert m.cfg.local_mid == 3 and m.cfg.local_mid_other and m.cfg.local_mid_maps
    assert m.cfg.local_mid_other_maps
    assert m.cfg.local_hidden == 48
    assert m.local_mlp[2].weight.shape == (48, 48)
    assert json.loads((c / "config.json").read_text())["order_weight"] == 0.1
    rows = list(csv.DictReader(open(c / "log.csv")))
    assert all(float(r["order"]) >= 0 for r in rows if r["loss"])  # logged, a loss term
    r = _train(tiny_data, bad, 2, "--order-weight", 0.1)
    assert r.exit_code == 2 and "--local N" in r.output and not bad.exists()


def test_a_log_begun_with_fewer_columns_keeps_them(tmp_path):
    """A run resumed from a log of an older version appends rows under the log's own
    header, not under columns it does not have."""
    from glyphvec.model.runlog import append_log
    (tmp_path / "log.csv").write_text("step,time_s,loss\n10,1.0,0.5\n")
    append_log(tmp_path, {"step": 20, "time_s": 2.0, "loss": 0.25, "order": 0.1})
    rows = list(csv.DictReader(open(tmp_path / "log.csv")))
    assert rows[-1] == {"step": "20", "time_s": "2.0", "loss": "0.25"}
    new = tmp_path / "new"
    new.mkdir()
    append_log(new, {"step": 10, "loss": 0.5, "order": 0.1})
    assert list(csv.DictReader(open(new / "log.csv")))[0]["order"] == "0.1"


def test_iou_weight_is_a_loss_term_and_resumes_exactly(tiny_data, tmp_path):
    """--iou-weight adds 1 − IoU of the curves' fill with the clean glyph (logged as
    iou_loss, recorded in config.json), changes the weights, and a resumed run is exact;
    every run's validation logs the fill's IoU (val_iou), with the weight or without."""
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    opts = ("--iou-weight", 0.5, "--damage", 0.5)
    assert _train(tiny_data, a, 4, *opts).exit_code == 0
    assert _train(tiny_data, b, 2, *opts).exit_code == 0
    r = _train(tiny_data, b, 4, "--resume")
    assert r.exit_code == 0, r.output
    assert json.loads((b / "config.json").read_text())["iou_weight"] == 0.5
    wa, wb = load_file(a / "model.safetensors"), load_file(b / "model.safetensors")
    for k in wa:
        assert np.array_equal(wa[k].numpy(), wb[k].numpy()), k
    rows = list(csv.DictReader(open(a / "log.csv")))
    assert all(0 <= float(r["iou_loss"]) <= 1 for r in rows if r["loss"])
    assert all(0 <= float(r["val_iou"]) <= 1 for r in rows if r["val_loss"])
    assert _train(tiny_data, c, 4, "--damage", 0.5).exit_code == 0
    wc = load_file(c / "model.safetensors")
    assert any(not np.array_equal(wa[k].numpy(), wc[k].numpy()) for k in wa)
    rows = list(csv.DictReader(open(c / "log.csv")))
    assert not any(r["iou_loss"] for r in rows)
    assert all(0 <= float(r["val_iou"]) <= 1 for r in rows if r["val_loss"])
    r = _train(tiny_data, tmp_path / "bad", 2, "--iou-weight", -1)
    assert r.exit_code == 2 and "--iou-weight" in r.output and not (tmp_path / "bad").exists()


def test_fold_weight_is_a_loss_term_and_resumes_exactly(tiny_data, tmp_path):
    """--fold-weight adds the loss on control points behind their curves' ends (logged as
    fold, recorded in config.json), changes the weights, and a resumed run is exact."""
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    opts = ("--fold-weight", 10, "--lr", 0.05)  # a large step: the curves fold at once
    assert _train(tiny_data, a, 4, *opts).exit_code == 0
    assert _train(tiny_data, b, 2, *opts).exit_code == 0
    r = _train(tiny_data, b, 4, "--resume")
    assert r.exit_code == 0, r.output
    assert json.loads((b / "config.json").read_text())["fold_weight"] == 10
    assert _same_weights(a, b)
    rows = [r for r in csv.DictReader(open(a / "log.csv")) if r["loss"]]
    assert rows and all(float(r["fold"]) >= 0 for r in rows)
    assert any(float(r["fold"]) > 0 for r in rows)  # the large step folds some curves
    assert _train(tiny_data, c, 4, "--lr", 0.05).exit_code == 0
    assert not _same_weights(a, c)
    assert not any(r["fold"] for r in csv.DictReader(open(c / "log.csv")))
    r = _train(tiny_data, tmp_path / "bad", 2, "--fold-weight", -1)
    assert r.exit_code == 2 and "--fold-weight" in r.output and not (tmp_path / "bad").exists()


def test_iou_loss_scores_the_clean_glyph_not_the_damaged_input(tiny_data, tmp_path,
                                                               monkeypatch):
    import glyphvec.model.training as T
    seen, fills = [], []
    real_forward, real_iou = T.forward, T.losses.fill_iou

    def forward(net, image, *a, **kw):
        seen.append(image.clone())
        return real_forward(net, image, *a, **kw)

    def fill_iou(segments, mask, fill, *a, **kw):
        fills.append(fill.clone())
        return real_iou(segments, mask, fill, *a, **kw)
    monkeypatch.setattr(T, "forward", forward)
    monkeypatch.setattr(T.losses, "fill_iou", fill_iou)
    r = _train(tiny_data, tmp_path / "a", 3, "--iou-weight", 0.5, "--damage", 1,
               "--val-every", 100)
    assert r.exit_code == 0, r.output
    pairs = list(zip(seen, fills))[:3]  # the training steps' (validation's come after)
    assert len(pairs) == 3
    assert any(not torch.equal(img, fill) for img, fill in pairs)  # the input was damaged
    for _, fill in pairs:  # ... the fill scored is a dataset raster (k/255), undamaged
        k = fill * 255
        assert torch.allclose(k, k.round(), atol=1e-3)


def test_sampler_pool_draws_each_entry_once_an_epoch_and_resumes():
    from glyphvec.model.loop import Sampler
    pool = np.array([0, 1, 2, 3, 4, 5, 1, 1, 4])
    s = Sampler(6, 3, seed=5, pool=pool)
    epoch = np.concatenate([s.next() for _ in range(3)])
    assert sorted(epoch.tolist()) == sorted(pool.tolist())
    t = Sampler(6, 3, seed=5, pool=pool)
    t.load_state(s.state())
    assert all(np.array_equal(s.next(), t.next()) for _ in range(7))
    with pytest.raises(ValueError):
        Sampler(4, 2, seed=0, pool=np.array([0, 4]))


def test_thin_pool_repeats_the_thin_faces_rows(stroke_data):
    from glyphvec.model.dataset import GlyphData
    from glyphvec.model.training import thin_pool
    data = GlyphData(stroke_data, "train")
    assert thin_pool(data, 1, 4.0) == (None, 0)
    width = data.face_stroke_px()
    cut = float(np.sqrt(width.min() * width.max()))
    pool, n = thin_pool(data, 3, cut)
    thin = set(np.nonzero(width < cut)[0].tolist())
    assert n == len(thin) == len(data) // 2
    counts = np.bincount(pool, minlength=len(data))
    assert all(counts[i] == (3 if i in thin else 1) for i in range(len(data)))


def _classed(stroke_data, to: Path, classes: dict) -> Path:
    """A copy of the frames dataset whose faces have the corpus classes ``classes``
    (family → class) in faces.json, as a dataset built from the corpus lists has them."""
    import shutil
    shutil.copytree(stroke_data, to)
    meta = json.loads((to / "faces.json").read_text())
    for f in meta["faces"]:
        f["cls"] = classes.get(f["family"], "")
    (to / "faces.json").write_text(json.dumps(meta))
    return to


def test_class_repeat_draws_a_class_k_times_on_top_of_thin_faces(stroke_data, tmp_path):
    from glyphvec.errors import GlyphvecError
    from glyphvec.model.dataset import GlyphData
    from glyphvec.model.training import draw_pool, thin_pool
    d = _classed(stroke_data, tmp_path / "d", {"Thin Frames": "sans-serif",
                                               "Bold Frames": "serif"})
    data = GlyphData(d, "train")
    cls = data.face_class()
    families = [data.faces[int(data.get(i)["face"])]["family"] for i in range(len(data))]
    assert [c == "sans-serif" for c in cls] == [f == "Thin Frames" for f in families]
    sans = cls == "sans-serif"
    assert draw_pool(data, 1, 4.0, {})[0] is None
    pool, counts, n_thin = draw_pool(data, 1, 4.0, {"serif": 2})
    assert n_thin == 0 and np.array_equal(counts, np.where(sans, 1, 2))
    assert np.array_equal(np.bincount(pool, minlength=len(data)), counts)
    # the thin face is the sans one: thin × class; the bold serif face is drawn once
    pool, counts, n_thin = draw_pool(data, 3, 6.0, {"sans-serif": 2})
    assert n_thin == sans.sum() and np.array_equal(counts, np.where(sans, 6, 1))
    assert np.array_equal(np.bincount(pool, minlength=len(data)), counts)
    # thin faces alone: the pool --thin-repeat drew before classes could be repeated
    thin = np.nonzero(data.face_stroke_px() < 6.0)[0]
    assert np.array_equal(thin_pool(data, 3, 6.0)[0],
                          np.concatenate([np.arange(len(data)), thin, thin]))
    with pytest.raises(GlyphvecError, match="no training glyphs of class 'script'.*sans-serif"):
        draw_pool(data, 1, 4.0, {"script": 2})


def test_class_repeat_training_resumes_exactly_and_refuses_bad_classes(stroke_data, tmp_path):
    d = _classed(stroke_data, tmp_path / "d", {"Thin Frames": "sans-serif",
                                               "Bold Frames": "serif"})
    a, b, c = (tmp_path / n for n in "abc")
    saved = _resumed_as_whole(d, a, b, 4, "--class-repeat", "serif=3")
    assert saved["class_repeat"] == {"serif": 3}  # the pool kept on resume
    assert _train(d, c, 4).exit_code == 0  # the same seed, each glyph once
    assert not _same_weights(a, c)
    for bad in ("serif", "serif=0", "=2", "serif=two"):
        r = _train(d, tmp_path / "e", 2, "--class-repeat", bad)
        assert r.exit_code == 2 and "--class-repeat" in r.output, bad
    r = _train(d, tmp_path / "e", 2, "--class-repeat", "serif=2", "--class-repeat", "serif=3")
    assert r.exit_code == 2
    r = _train(d, tmp_path / "e", 2, "--class-repeat", "script=2")
    assert r.exit_code == 1 and "no training glyphs of class 'script'" in r.output
    assert "Traceback" not in r.output
    assert not (tmp_path / "e").exists()


def test_thin_repeat_training_resumes_exactly_and_draws_otherwise(stroke_data, tmp_path):
    a, b, c = (tmp_path / n for n in "abc")
    saved = _resumed_as_whole(stroke_data, a, b, 4, "--thin-repeat", "3", "--thin-px", "6")
    assert saved["thin_repeat"] == 3 and saved["thin_px"] == 6  # the pool kept on resume
    assert _train(stroke_data, c, 4).exit_code == 0  # the same seed, each glyph once
    assert not _same_weights(a, c)
    r = _train(stroke_data, tmp_path / "d", 2, "--thin-px", "6")
    assert r.exit_code == 2 and "--thin-repeat" in r.output
    assert not (tmp_path / "d").exists()


def test_thin_hollow_leaves_hollow_faces_out_of_the_thin_repeat(hollow_data, tmp_path):
    from glyphvec.model.dataset import GlyphData
    from glyphvec.model.training import draw_pool, thin_rows
    data = GlyphData(hollow_data, "train")
    family = np.array([data.faces[int(f)]["family"] for f in data.row_faces()])
    bars = family == "Thin Bars"
    assert thin_rows(data, 4.0).all()  # both read thin by their strokes
    assert np.array_equal(thin_rows(data, 4.0, 2.0), bars)
    pool, counts, n_thin = draw_pool(data, 3, 4.0, {}, 2.0)
    assert n_thin == bars.sum() and np.array_equal(counts, np.where(bars, 3, 1))
    assert np.array_equal(np.bincount(pool, minlength=len(data)), counts)
    # the option: kept on resume, refused without --thin-repeat
    a, b, c = (tmp_path / n for n in "abc")
    saved = _resumed_as_whole(hollow_data, a, b, 4, "--thin-repeat", "3", "--thin-hollow", "2")
    assert saved["thin_hollow"] == 2
    assert _train(hollow_data, c, 4, "--thin-repeat", "3").exit_code == 0
    assert not _same_weights(a, c)  # another pool, so another data order
    r = _train(hollow_data, tmp_path / "d", 2, "--thin-hollow", "2")
    assert r.exit_code == 2 and "--thin-repeat" in r.output
    assert not (tmp_path / "d").exists()
