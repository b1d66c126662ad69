"""glyphvec model average: the mean of several model files of one design."""
import torch

from conftest import cli_run as run
from glyphvec.model.network import GlyphNet, ModelConfig, load_weights, save_weights


def _models(tmp_path, n, **cfg):
    paths = []
    for i in range(n):
        torch.manual_seed(i)
        m = GlyphNet(ModelConfig(widths=(8, 16), blocks=(1, 1), **cfg))
        for b in m.buffers():  # batch-norm statistics differ too
            if b.is_floating_point():
                b.add_(torch.rand_like(b))
        p = tmp_path / f"m{i}.safetensors"
        save_weights(m, p)
        paths.append(p)
    return paths


def test_average_is_the_mean_of_every_tensor(tmp_path):
    paths = _models(tmp_path, 3)
    out = tmp_path / "mean.safetensors"
    r = run("-q", "model", "average", *paths, "-o", out)
    assert r.exit_code == 0, r.output
    states = [load_weights(p).state_dict() for p in paths]
    m = load_weights(out)
    assert m.cfg == load_weights(paths[0]).cfg
    floats = 0
    for k, v in m.state_dict().items():
        if v.is_floating_point():
            want = (states[0][k].double() + states[1][k].double() + states[2][k].double()) / 3
            assert torch.allclose(v.double(), want, atol=1e-6), k
            floats += not torch.equal(states[0][k], states[1][k])
        else:
            assert torch.equal(v, states[0][k]), k
    assert floats > 10  # the inputs did differ
    # the same inputs give the same bytes; an existing OUT needs --force
    again = tmp_path / "again.safetensors"
    assert run("-q", "model", "average", *paths, "-o", again).exit_code == 0
    assert again.read_bytes() == out.read_bytes()
    r = run("-q", "model", "average", *paths, "-o", out)
    assert r.exit_code == 1 and "--force" in r.output


def test_average_refuses_models_of_another_design_and_a_single_file(tmp_path):
    a = _models(tmp_path, 1)[0]
    other = tmp_path / "other"
    other.mkdir()
    b = _models(other, 1, coords=True)[0]
    out = tmp_path / "out.safetensors"
    r = run("-q", "model", "average", a, b, "-o", out)
    assert r.exit_code == 1, r.output
    assert "differs in design" in r.output and "coords" in r.output and str(b) in r.output
    assert "Traceback" not in r.output and not out.exists()
    r = run("-q", "model", "average", a, "-o", out)
    assert r.exit_code == 1 and "two models or more" in r.output and not out.exists()
    junk = tmp_path / "junk.safetensors"
    junk.write_bytes(b"not a model")
    r = run("-q", "model", "average", a, junk, "-o", out)
    assert r.exit_code == 1 and "junk.safetensors" in r.output and not out.exists()
