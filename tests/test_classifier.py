"""The letter classifier trained on its own (glyphvec train-classifier) and model combine."""
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from conftest import cli_run as run, tiny_train


def _state(path):
    from glyphvec.model.network import load_weights
    return load_weights(path).state_dict()


def _train(data, init, out, steps, *extra):
    return run("-q", "train-classifier", "--data", data, "--init", init, "--out", out,
               "--steps", steps, "--batch", 8, "--ckpt-every", 3, "--val-every", 3, *extra)


@pytest.fixture(scope="module")
def cls_run(tiny_data, tiny_model, tmp_path_factory):
    out = tmp_path_factory.mktemp("cls") / "run"
    r = _train(tiny_data, tiny_model, out, 6)
    assert r.exit_code == 0, r.output
    return out


def test_keeps_the_predictor_and_adds_a_residual_classifier(cls_run, tiny_model):
    from glyphvec.model.network import load_weights
    m = load_weights(cls_run / "model.safetensors")
    assert m.cfg.classifier_arch == "res"
    new, old = m.state_dict(), _state(tiny_model)
    pred = [k for k in old if not k.startswith("classifier.")]
    assert pred and all(torch.equal(new[k], old[k]) for k in pred)
    assert any(k.startswith("classifier.body") for k in new)
    assert not any(k.startswith("classifier.features") for k in new)  # the conv4 one is gone
    rows = (cls_run / "log.csv").read_text().splitlines()
    assert rows[0].startswith("step,") and len(rows) >= 2


def test_resume_is_exact(cls_run, tiny_data, tiny_model, tmp_path, monkeypatch):
    import os
    import signal
    import glyphvec.model.classifier as L
    out = tmp_path / "run"
    real, calls = L.augment, []

    def interrupted(x, gen):  # Ctrl-C during the 3rd step: it finishes, then a checkpoint
        calls.append(1)
        if len(calls) == 3:
            os.kill(os.getpid(), signal.SIGINT)
        return real(x, gen)
    monkeypatch.setattr(L, "augment", interrupted)
    cfg = L.ClassifierTrainConfig(str(tiny_data), str(out), str(tiny_model), steps=6, batch=8,
                                  ckpt_every=100, val_every=3)
    before = signal.signal(signal.SIGINT, signal.default_int_handler)  # as in a terminal
    try:
        assert L.train_classifier(cfg, progress=False)["step"] == 3
    finally:
        signal.signal(signal.SIGINT, before)
    monkeypatch.setattr(L, "augment", real)
    # the run records its --init by name and hash, not path: a non-default one is given again
    r = run("-q", "train-classifier", "--data", tiny_data, "--out", out, "--resume",
            "--steps", 6, "--init", tiny_model)
    assert r.exit_code == 0, r.output
    assert json.loads((out / "config.json").read_text())["steps"] == 6
    a, b = _state(cls_run / "model.safetensors"), _state(out / "model.safetensors")
    assert a.keys() == b.keys()
    assert [k for k in a if not torch.equal(a[k], b[k])] == []
    r = _train(tiny_data, tiny_model, out, 6)  # no --resume on a used folder
    assert r.exit_code == 1 and "--resume" in r.output


def test_it_learns_the_training_glyphs(tiny_data, tiny_model, tmp_path):
    from glyphvec.model.dataset import GlyphData
    from glyphvec.apps.predict import Predictor
    out = tmp_path / "run"
    r = run("-q", "train-classifier", "--data", tiny_data, "--init", tiny_model, "--out", out,
            "--steps", 60, "--batch", 16, "--lr", 3e-3, "--no-augment", "--val-every", 60)
    assert r.exit_code == 0, r.output
    data = GlyphData(tiny_data, "train")
    items = [data.get(i) for i in range(len(data))]
    truth = [data.alphabet[int(it["letter"])] for it in items]
    before = Predictor(tiny_model, "cpu").recognise([it["raster"] for it in items])
    after = Predictor(out / "model.safetensors", "cpu").recognise([it["raster"] for it in items])
    acc = lambda res: np.mean([c == t for (c, _), t in zip(res, truth)])  # noqa: E731
    assert acc(after) >= 0.9 > acc(before)


def test_combine_takes_each_part_from_its_file(cls_run, tiny_data, tiny_model, tmp_path):
    from glyphvec.model.network import load_weights
    # another predictor (trained 3 steps) with the classifier of the classifier run
    other = tmp_path / "other"
    assert tiny_train(tiny_data, other, 3).exit_code == 0
    out = tmp_path / "combined.safetensors"
    r = run("-q", "model", "combine", other / "model.safetensors",
            cls_run / "model.safetensors", "-o", out)
    assert r.exit_code == 0, r.output
    m = load_weights(out).state_dict()
    p, c = _state(other / "model.safetensors"), _state(cls_run / "model.safetensors")
    for k, v in m.items():
        assert torch.equal(v, (c if k.startswith("classifier.") else p)[k]), k
    assert not torch.equal(p["fc.weight"], c["fc.weight"])  # the two predictors differ
    r = run("-q", "model", "combine", other / "model.safetensors",
            cls_run / "model.safetensors", "-o", out)
    assert r.exit_code == 1 and "--force" in r.output
    bare = tmp_path / "bare"
    assert tiny_train(tiny_data, bare, 1, "--no-classifier").exit_code == 0
    r = run("-q", "model", "combine", tiny_model, bare / "model.safetensors", "-o",
            tmp_path / "x.safetensors")
    assert r.exit_code == 1 and "no letter classifier" in r.output
    assert not (tmp_path / "x.safetensors").exists()
    # --half: fp16 matrices in a file about half the size, loaded back as fp32, the same
    # points to fp16's precision
    half = tmp_path / "half.safetensors"
    r = run("-q", "model", "combine", other / "model.safetensors",
            cls_run / "model.safetensors", "-o", half, "--half")
    assert r.exit_code == 0, r.output
    assert half.stat().st_size < 0.6 * out.stat().st_size
    from safetensors import safe_open
    with safe_open(str(half), framework="pt") as f:
        dtypes = {k: f.get_slice(k).get_dtype() for k in f.keys()}
    assert dtypes["fc.weight"] == "F16" and dtypes["fc.bias"] == "F32"
    assert dtypes["tpl_points"] == "F32"
    a, b = load_weights(out), load_weights(half)
    assert all(p.dtype == torch.float32 for p in b.parameters())
    x, letters = torch.rand(2, 1, 128, 128), torch.tensor([0, 2])
    with torch.no_grad():
        pa, pb = a(x, letters)["points"], b(x, letters)["points"]
    assert not torch.equal(pa, pb) and torch.allclose(pa, pb, atol=2e-3)


def test_model_files_from_before_the_second_classifier_load_as_conv4():
    from glyphvec.model.network import ModelConfig
    d = json.loads(ModelConfig().to_json())
    del d["classifier_arch"]
    assert ModelConfig.from_json(json.dumps(d)).classifier_arch == "conv4"


def test_augmentation_is_reproducible_and_keeps_ink():
    from glyphvec.model.classifier import augment
    x = torch.zeros(8, 1, 64, 64)
    x[:, :, 16:48, 28:36] = 1  # a vertical bar
    a = augment(x, torch.Generator().manual_seed(3))
    b = augment(x, torch.Generator().manual_seed(3))
    assert torch.equal(a, b)
    assert not torch.equal(a, augment(x, torch.Generator().manual_seed(4)))
    assert a.min() >= 0 and a.max() <= 1
    ink = a.sum((1, 2, 3)) / x.sum((1, 2, 3))
    assert bool((ink > 0.4).all()) and bool((ink < 2.5).all())


def test_resume_after_the_init_model_moved(tiny_data, tiny_model, tmp_path):
    import shutil
    init = tmp_path / "init.safetensors"
    shutil.copy(tiny_model, init)
    out = tmp_path / "run"
    assert _train(tiny_data, init, out, 3).exit_code == 0
    moved = tmp_path / "moved.safetensors"
    init.rename(moved)
    r = run("-q", "train-classifier", "--data", tiny_data, "--out", out, "--resume",
            "--steps", 6)
    assert r.exit_code == 1 and "init.safetensors" in r.output and "--init" in r.output
    r = run("-q", "train-classifier", "--data", tiny_data, "--out", out, "--resume",
            "--steps", 6, "--init", moved)
    assert r.exit_code == 0, r.output
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["init"] == "moved.safetensors" and len(cfg["init_sha256"]) == 64
    assert json.loads((out / "config.json").read_text())["batch"] == 8  # the run's own


def test_resume_of_a_copied_run_folder_trains_where_it_is(tiny_data, tiny_model, tmp_path):
    import shutil
    first, copy = tmp_path / "first", tmp_path / "copy"
    assert _train(tiny_data, tiny_model, first, 3).exit_code == 0
    shutil.copytree(first, copy)
    before = {p.name: p.read_bytes() for p in first.iterdir()}
    r = run("-q", "train-classifier", "--data", tiny_data, "--out", copy, "--resume",
            "--steps", 6, "--init", tiny_model)
    assert r.exit_code == 0, r.output
    assert {p.name: p.read_bytes() for p in first.iterdir()} == before  # untouched
    cfg = (copy / "config.json").read_text()
    assert "out" not in json.loads(cfg)
    assert str(tmp_path) not in cfg and '"/' not in cfg  # no machine paths
    assert json.loads((copy / "config.json").read_text())["steps"] == 6
    last = (copy / "log.csv").read_text().strip().splitlines()[-1]
    assert last.split(",")[0] == "6"


def test_resume_without_init_finds_the_default_model_by_its_hash(tiny_model, tmp_path):
    import hashlib
    from glyphvec.model.classifier import resumed_init as _resumed_init
    from glyphvec.errors import GlyphvecError
    digest = hashlib.sha256(Path(tiny_model).read_bytes()).hexdigest()
    # the run started from a file with the default model's hash: the default is taken
    assert _resumed_init({"init": "default.safetensors", "init_sha256": digest},
                         Path(tiny_model)) == str(tiny_model)
    # any other file: asked for, by name
    with pytest.raises(GlyphvecError, match="mine.safetensors.*--init"):
        _resumed_init({"init": "mine.safetensors", "init_sha256": "0" * 64}, Path(tiny_model))
