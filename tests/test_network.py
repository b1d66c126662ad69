import pytest

from glyphvec.errors import GlyphvecError
import torch

from glyphvec.model.network import GlyphNet, ModelConfig, load_weights, n_params, save_weights


@pytest.mark.parametrize("coords,pool", [(False, "avg"), (True, "flatten")])
def test_untrained_model_outputs_its_templates(coords, pool):
    m = GlyphNet(ModelConfig(widths=(8, 16), blocks=(1, 1), coords=coords, pool=pool)).eval()
    x = torch.rand(3, 1, 128, 128)
    letters = torch.tensor([0, 1, 14])  # A, B, O
    out = m(x, letters)
    assert out["points"].shape == (3, 23, 2, 2) and out["segments"].shape == (3, 23, 3, 2)
    assert out["mask"].sum(1).tolist() == [19, 23, 19]
    mask = out["mask"]
    assert torch.allclose(out["points"][mask], out["template"][mask], atol=1e-3)
    assert (out["strokes"] > 0).all() and (out["strokes"] < 0.02).all()


def test_weights_round_trip_and_refuse_foreign_files(tmp_path):
    from glyphvec.errors import GlyphvecError
    m = GlyphNet(ModelConfig(widths=(8, 16), blocks=(1, 1), pool="flatten", coords=True))
    p = tmp_path / "m.safetensors"
    save_weights(m, p)
    back = load_weights(p)
    assert back.cfg == m.cfg and n_params(back) == n_params(m)
    junk = tmp_path / "junk.safetensors"
    junk.write_bytes(b"\x08\x00\x00\x00\x00\x00\x00\x00{}      ")
    with pytest.raises(GlyphvecError):
        load_weights(junk)


def test_letter_classifier_sees_only_the_image():
    torch.manual_seed(0)
    m = GlyphNet(ModelConfig(widths=(8, 16), blocks=(1, 1))).eval()
    x = torch.rand(2, 1, 128, 128)
    assert "letter_logits" not in m(x, torch.tensor([0, 1]))  # inference skips it
    a = m(x, torch.tensor([0, 1]), classify=True)["letter_logits"]
    b = m(x, torch.tensor([5, 7]), classify=True)["letter_logits"]
    assert a.shape == (2, 26) and torch.equal(a, b)  # the given letter does not leak in
    p = m.recognise(x)
    assert torch.allclose(p.sum(1), torch.ones(2)) and (p >= 0).all()
    plain = GlyphNet(ModelConfig(widths=(8, 16), blocks=(1, 1), classifier=False))
    assert "letter_logits" not in plain(x, torch.tensor([0, 1]), classify=True)
    with pytest.raises(GlyphvecError):
        plain.recognise(x)


def test_model_files_from_before_the_classifier_still_load(tmp_path):
    import json
    cfg = ModelConfig(widths=(8, 16), blocks=(1, 1), classifier=False)
    d = json.loads(cfg.to_json())
    del d["classifier"]
    assert ModelConfig.from_json(json.dumps(d)) == cfg
