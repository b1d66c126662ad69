import pytest

from glyphvec.errors import GlyphvecError
import torch

from glyphvec.model.network import GlyphNet, ModelConfig, load_weights, n_params, save_weights


@pytest.mark.parametrize("coords,pool,condition,passes", [
    (False, "avg", "onehot", 1), (True, "flatten", "onehot", 1),
    (False, "keypoints", "onehot", 1), (False, "avg", "film", 1),
    (False, "keypoints", "film", 1), (False, "avg", "onehot", 2),
    (False, "spatial", "film", 1)])
def test_untrained_model_outputs_its_templates(coords, pool, condition, passes):
    m = GlyphNet(ModelConfig(widths=(8, 16), blocks=(1, 2), coords=coords, pool=pool,
                             condition=condition, keypoints=8, embed=16,
                             passes=passes)).eval()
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


def test_film_and_keypoint_models_see_the_letter_and_round_trip(tmp_path):
    """Lever c: the letter reaches a FiLM model only through its embedding (not as input
    planes), and changes the output once trained away from zero; lever b: the keypoint
    head adds two coordinates per heatmap.  Both save and load with their config."""
    torch.manual_seed(0)
    cfg = ModelConfig(widths=(8, 16), blocks=(1, 1), pool="keypoints", condition="film",
                      keypoints=4, embed=8)
    m = GlyphNet(cfg)
    assert m.stem[0].in_channels == 1  # the image alone
    assert m.fc.in_features == 16 + 2 * 4 + 8
    with torch.no_grad():
        for p in list(m.film.parameters()) + list(m.head_points.parameters()):
            p.normal_(0, 0.1)
    m.eval()
    x = torch.rand(2, 1, 128, 128)

    def delta(letters):  # what the network adds to the letters' templates (logit space)
        out = m(x, torch.tensor(letters))
        return torch.logit(out["points"]) - torch.logit(out["template"].clamp(1e-3, 1 - 1e-3))
    a, d = delta([0, 0]), delta([0, 5])
    assert torch.allclose(a[0], d[0]) and not torch.allclose(a[1], d[1], atol=1e-3)
    b = m(x, torch.tensor([0, 5]))["points"]
    p = tmp_path / "m.safetensors"
    save_weights(m, p)
    back = load_weights(p)
    assert back.cfg == cfg
    assert torch.equal(back(x, torch.tensor([0, 5]))["points"], b)


def test_model_files_with_the_encoder_in_one_piece_still_load():
    """Weights saved before the encoder was split into stem and stages (encoder.0-2 the
    stem, then one entry per residual block) load into the same network."""
    torch.manual_seed(0)
    cfg = ModelConfig(widths=(8, 16), blocks=(1, 2), classifier=False)
    m = GlyphNet(cfg).eval()
    old = {}
    where = {"stages.0.0": 3, "stages.1.0": 4, "stages.1.1": 5}
    for k, v in m.state_dict().items():
        if k.startswith("stem."):
            k = "encoder." + k[5:]
        for new, i in where.items():
            if k.startswith(new + "."):
                k = f"encoder.{i}." + k[len(new) + 1:]
        old[k] = v
    assert any(k.startswith("encoder.5.") for k in old)
    fresh = GlyphNet(cfg).eval()
    fresh.load_state_dict(old)
    x = torch.rand(1, 1, 128, 128)
    assert torch.equal(fresh(x, torch.tensor([3]))["points"], m(x, torch.tensor([3]))["points"])


def test_unknown_head_or_conditioning_is_refused():
    with pytest.raises(GlyphvecError):
        GlyphNet(ModelConfig(widths=(8, 16), blocks=(1, 1), pool="max"))
    with pytest.raises(GlyphvecError):
        GlyphNet(ModelConfig(widths=(8, 16), blocks=(1, 1), condition="text"))


def test_a_second_pass_sees_a_drawing_of_the_first_and_corrects_it(tmp_path):
    """Lever d: with two passes the second sees the image beside the first pass's curves
    drawn as lines, and starts from the first pass's points."""
    import numpy as np
    seg = torch.tensor([[[[0.25, 0.5], [0.5, 0.5], [0.75, 0.5]]]])  # y = 0.5, x .25 … .75
    ink = GlyphNet.drawing(seg, torch.tensor([[True]]), 128)[0, 0].numpy()
    assert ink.shape == (128, 128)
    assert ink[64, 40:88].min() > 0.5 and ink[63, 40:88].min() > 0.5  # on the line
    assert ink[70:, :].max() == 0 and ink[:58, :].max() == 0 and ink[:, :28].max() == 0
    torch.manual_seed(0)
    m = GlyphNet(ModelConfig(widths=(8, 16), blocks=(1, 1), passes=2))
    assert m.stem[0].in_channels == 1 + 1 + 26
    with torch.no_grad():
        m.head_points.weight.normal_(0, 0.05)
    m.eval()
    x = torch.rand(2, 1, 128, 128)
    out = m(x, torch.tensor([0, 14]))
    first = out["first"]
    assert not torch.allclose(first["points"], first["template"], atol=1e-3)
    assert not torch.allclose(out["points"], first["points"], atol=1e-4)
    p = tmp_path / "m.safetensors"
    save_weights(m, p)
    back = load_weights(p)
    assert back.cfg.passes == 2
    assert np.allclose(back(x, torch.tensor([0, 14]))["points"].detach().numpy(),
                       out["points"].detach().numpy())


def _trained_like(cfg, seed=0):
    """A model of ``cfg`` with every weight random (zero-initialised heads would hide a
    growth that forgets them)."""
    torch.manual_seed(seed)
    m = GlyphNet(cfg)
    with torch.no_grad():
        for p in m.parameters():
            p.normal_(0, 0.05)
    return m.eval()


@pytest.mark.parametrize("grow", [dict(pool="spatial"), dict(hidden=48),
                                  dict(pool="spatial", hidden=40), dict(blocks=(2, 2))])
def test_a_grown_model_starts_computing_what_its_source_does(grow):
    """Lever e without starting over: a model with parts added (the spatial pool, a wider
    hidden layer, another residual block) given a trained model's weights computes what
    that model does, and its new parts are there to train."""
    from dataclasses import replace
    from glyphvec.model.network import grow_from
    cfg = ModelConfig(widths=(8, 16), blocks=(1, 1), condition="film", embed=16, hidden=32)
    src = _trained_like(cfg)
    m = GlyphNet(replace(cfg, **grow))
    notes = grow_from(m, src)
    m.eval()
    x, letters = torch.rand(3, 1, 128, 128), torch.tensor([0, 1, 14])
    with torch.no_grad():
        a, b = src(x, letters), m(x, letters)
    assert notes and n_params(m) > n_params(src)
    assert torch.allclose(a["points"], b["points"], atol=1e-5)
    assert torch.allclose(a["strokes"], b["strokes"], atol=1e-6)
    # the new parts learn: a loss on the output reaches them
    m.train()
    out = m(x, letters)
    (out["points"].square().sum() + out["strokes"].sum()).backward()
    new = [k for k, p in m.named_parameters() if k not in dict(src.named_parameters())
           or p.shape != dict(src.named_parameters())[k].shape]
    assert new and all(dict(m.named_parameters())[k].grad is not None for k in new)
    assert any(dict(m.named_parameters())[k].grad.abs().sum() > 0 for k in new)


def test_growth_refuses_what_would_change_the_model():
    from dataclasses import replace
    from glyphvec.model.network import grow_from
    cfg = ModelConfig(widths=(8, 16), blocks=(1, 1), condition="film", embed=16, hidden=32)
    src = _trained_like(cfg)
    for other, word in [(dict(widths=(8, 24)), "cannot grow"), (dict(hidden=16), "cannot grow"),
                        (dict(condition="onehot"), "condition"),
                        (dict(alphabet="ABC"), "alphabet")]:
        with pytest.raises(GlyphvecError, match=word):
            grow_from(GlyphNet(replace(cfg, **other)), src)
    keyed = _trained_like(replace(cfg, pool="keypoints", keypoints=4))
    with pytest.raises(GlyphvecError, match="lacks"):
        grow_from(GlyphNet(cfg), keyed)


def test_a_model_with_another_classifier_grows_without_it():
    """The shipped file's classifier is a "res" one (train-classifier); a run grown from it
    trains its own "conv4" beside the points: the points are the source's, the classifier
    is the model's own, and a classifier of the same kind is still taken."""
    from dataclasses import replace
    from glyphvec.model.network import grow_from
    cfg = ModelConfig(widths=(8, 16), blocks=(1, 1), condition="film", embed=16, hidden=32)
    src = _trained_like(replace(cfg, classifier_arch="res"))
    m = GlyphNet(cfg)
    own = {k: v.clone() for k, v in m.state_dict().items() if k.startswith("classifier.")}
    notes = grow_from(m, src)
    assert any("classifier" in n and "res" in n for n in notes)
    m.eval()
    x, letters = torch.rand(2, 1, 128, 128), torch.tensor([0, 14])
    with torch.no_grad():
        assert torch.allclose(m(x, letters)["points"], src(x, letters)["points"], atol=1e-6)
    got = m.state_dict()
    assert own and all(torch.equal(got[k], v) for k, v in own.items())
    bare = GlyphNet(replace(cfg, classifier=False))
    grow_from(bare, src)  # a model without a classifier takes the rest
    assert bare.classifier is None
    same = _trained_like(cfg, seed=1)
    assert not any("classifier" in n for n in grow_from(m, same))
    assert all(torch.equal(m.state_dict()[k], v) for k, v in same.state_dict().items())


def test_a_second_pass_of_its_own_grown_from_a_one_pass_model_starts_as_it():
    """Lever d, its second form: a second network with its own weights, grown from a
    trained one-pass model, returns that model's points; held fixed, the first pass gets
    no gradients and keeps its batch-norm statistics while the second learns."""
    from dataclasses import replace
    from glyphvec.model.network import grow_from
    cfg = ModelConfig(widths=(8, 16), blocks=(1, 1), condition="film", embed=16, hidden=32)
    src = _trained_like(cfg)
    m = GlyphNet(replace(cfg, passes=2, second="own"))
    assert m.stem[0].in_channels == 1 and m.second.stem[0].in_channels == 2
    notes = grow_from(m, src)
    assert any("drawing" in n for n in notes)
    m.eval()
    x, letters = torch.rand(3, 1, 128, 128), torch.tensor([0, 1, 14])
    with torch.no_grad():
        a, b = src(x, letters), m(x, letters)
    assert torch.equal(a["points"], b["first"]["points"])
    assert torch.allclose(a["points"], b["points"], atol=1e-4)  # logit∘sigmoid round trip
    assert torch.allclose(a["strokes"], b["strokes"], atol=1e-6)
    m.freeze_first()
    m.train()
    stats = m.stages[0][0].b1.running_mean.clone()
    out = m(x, letters)
    (out["points"].square().sum() + out["strokes"].sum()).backward()
    assert torch.equal(stats, m.stages[0][0].b1.running_mean)
    assert all(p.grad is None for k, p in m.named_parameters()
               if not k.startswith(("second.", "classifier.")))
    assert m.second.head_points.weight.grad.abs().sum() > 0
    assert m.second.training and not m.stages.training
    with pytest.raises(GlyphvecError, match="second pass of its own"):
        GlyphNet(cfg).freeze_first()
    with pytest.raises(GlyphvecError, match="second"):
        GlyphNet(replace(cfg, passes=2, second="other"))


def test_a_second_pass_of_its_own_round_trips_through_its_file(tmp_path):
    import numpy as np
    m = _trained_like(ModelConfig(widths=(8, 16), blocks=(1, 1), passes=2, second="own"))
    p = tmp_path / "m.safetensors"
    save_weights(m, p, half=True)
    back = load_weights(p)
    assert back.cfg.second == "own" and back.second is not None
    x, letters = torch.rand(2, 1, 128, 128), torch.tensor([0, 14])
    with torch.no_grad():
        a, b = m(x, letters)["points"].numpy(), back(x, letters)["points"].numpy()
    assert np.abs(a - b).max() < 2e-3 and not np.allclose(a, b, atol=0)  # fp16 storage


def test_a_local_correction_grown_from_a_model_starts_as_it_and_learns_alone():
    """--local N: each point moved by the first two stages' maps sampled where it lies.
    Grown from a trained model it returns that model's points; with the model held fixed
    only the correction gets gradients, and once trained it moves the points."""
    from dataclasses import replace
    from glyphvec.model.network import grow_from
    cfg = ModelConfig(widths=(8, 16), blocks=(1, 1), condition="film", embed=16, hidden=32)
    src = _trained_like(cfg)
    m = GlyphNet(replace(cfg, local=2, local_hidden=16, local_patch=3))
    notes = grow_from(m, src)
    assert any(n.startswith("local_mlp") for n in notes)
    m.eval()
    x, letters = torch.rand(3, 1, 128, 128), torch.tensor([0, 1, 14])
    with torch.no_grad():
        a, b = src(x, letters), m(x, letters)
    assert torch.allclose(a["points"], b["points"], atol=1e-5)
    assert torch.allclose(a["segments"], b["segments"], atol=1e-5)
    m.freeze_first()
    m.train()
    stats = m.stages[0][0].b1.running_mean.clone()
    opt = torch.optim.SGD([p for p in m.parameters() if p.requires_grad], lr=0.05)
    for _ in range(2):
        opt.zero_grad()
        out = m(x, letters)
        (out["points"] - 0.5).square().sum().backward()
        opt.step()
    assert torch.equal(stats, m.stages[0][0].b1.running_mean)
    assert all(p.grad is None for k, p in m.named_parameters()
               if not k.startswith(("local_", "classifier.")))
    assert m.local_mlp[0].weight.grad.abs().sum() > 0  # past the zero last layer
    m.eval()
    with torch.no_grad():
        moved = m(x, letters)["points"]
    assert (moved - a["points"]).abs().max() > 1e-3
    with torch.no_grad():  # without it (repair's prior): the network beneath, unchanged
        beneath = m(x, letters, local=False)
    assert torch.allclose(beneath["points"], a["points"], atol=1e-5)
    assert torch.allclose(beneath["segments"], a["segments"], atol=1e-5)
    assert set(beneath) | {"beneath"} == set(b)  # the corrected output also carries them
    assert torch.allclose(b["beneath"], a["points"], atol=1e-5)
    # the correction depends on where the point lies in the maps: another image moves
    # the same slot differently
    with torch.no_grad():
        other = m(torch.rand(3, 1, 128, 128), letters)
        base = src(torch.rand(3, 1, 128, 128), letters)
    assert not torch.allclose(other["points"] - moved, base["points"] - a["points"])
    with pytest.raises(GlyphvecError, match="one-pass"):
        GlyphNet(replace(cfg, local=1, passes=2))
    for far, patch in ((4, 3), (3, 0)):
        with pytest.raises(GlyphvecError, match="local_far"):
            GlyphNet(replace(cfg, local=1, local_patch=patch, local_far=far))


def test_a_correction_grown_with_a_far_patch_and_neighbours_starts_where_it_was():
    """local_far and local_neighbours add inputs at the end of the correction's first layer:
    grown from a correction without them it returns the same points; once those inputs
    are heard they move the points, and the neighbours are the points before and after
    each point along its contour."""
    from dataclasses import replace
    from glyphvec.model.network import grow_from, neighbour_index
    cfg = ModelConfig(widths=(8, 16), blocks=(1, 1), condition="film", embed=16, hidden=32,
                      local=2, local_hidden=16, local_patch=3)
    src = _trained_like(cfg)
    with torch.no_grad():
        src.local_mlp[-1].weight.normal_(0, 0.05)
    m = GlyphNet(replace(cfg, local_far=3, local_neighbours=True))
    notes = grow_from(m, src)
    assert notes == ["local_mlp.0.weight: (16, 129) → (16, 142)"]  # 9 far samples, 4 offsets
    m.eval()
    x, letters = torch.rand(3, 1, 128, 128), torch.tensor([0, 1, 14])
    with torch.no_grad():
        a, b = src(x, letters)["points"], m(x, letters)["points"]
        assert torch.allclose(a, b, atol=1e-6)
        for cols in (slice(129, 138), slice(138, 142)):  # the far patch, the offsets
            m.local_mlp[0].weight.zero_()
            grow_from(m, src)
            m.local_mlp[0].weight[:, cols].normal_(0, 0.5)
            assert (m(x, letters)["points"] - a).abs().max() > 1e-4
    nxt = src.tpl_next[letters]
    before, after = neighbour_index(nxt)
    n = 2 * nxt.shape[1]
    assert torch.equal(torch.gather(before, 1, after), torch.arange(n).expand(3, n))
    for c in range(nxt.shape[1]):  # a start point follows the last curve's control point
        assert after[0, 2 * c] == 2 * c + 1 and after[0, 2 * c + 1] == 2 * nxt[0, c]
        assert before[0, 2 * int(nxt[0, c])] == 2 * c + 1


def test_the_curve_beside_a_start_point_is_the_one_it_ends_and_a_control_the_next():
    from glyphvec.model.network import beside_index
    nxt = torch.tensor([[1, 2, 0, 4, 3], [2, 0, 1, 3, 4]])  # loops 0→1→2, 3→4; 2→1→0, 3, 4
    other = beside_index(nxt)
    for b in range(2):
        for c in range(5):
            assert int(nxt[b, other[b, 2 * c]]) == c  # the curve before c ends at c's start
            assert int(other[b, 2 * c + 1]) == int(nxt[b, c])
    assert other[1, 6].item() == 3 and other[1, 7].item() == 3  # a one-curve loop: itself


def test_a_correction_grown_wider_or_with_the_curves_middles_starts_where_it_was():
    """local_mid adds a patch of the image around the middle of each point's curve at the
    end of the first layer, local_hidden widens both hidden layers: grown from a
    correction without them, each returns the same points; the middle patch, once heard,
    moves them, and the new units of a wider one get gradients."""
    from dataclasses import replace
    from glyphvec.geometry.curves import segments_from_points
    from glyphvec.model.network import bezier_at, grow_from, previous_curve
    cfg = ModelConfig(widths=(8, 16), blocks=(1, 1), condition="film", embed=16, hidden=32,
                      local=2, local_hidden=16, local_patch=3)
    src = _trained_like(cfg)
    with torch.no_grad():
        src.local_mlp[-1].weight.normal_(0, 0.05)
    src.eval()
    x, letters = torch.rand(3, 1, 128, 128), torch.tensor([0, 1, 14])
    with torch.no_grad():
        a = src(x, letters)
    s = a["segments"]
    for t in (0.25, 0.5, 0.75):
        q = bezier_at(segments_from_points(a["points"], a["next"]), t)
        assert torch.allclose(q, (1 - t) ** 2 * s[:, :, 0] + 2 * t * (1 - t) * s[:, :, 1]
                              + t ** 2 * s[:, :, 2], atol=1e-7)
    assert torch.allclose(segments_from_points(a["points"], a["next"]), s)
    m = GlyphNet(replace(cfg, local_mid=1))
    assert grow_from(m, src) == ["local_mlp.0.weight: (16, 129) → (16, 138)"]  # 9 samples
    m.eval()
    with torch.no_grad():
        assert torch.allclose(m(x, letters)["points"], a["points"], atol=1e-6)
        m.local_mlp[0].weight[:, 129:].normal_(0, 0.5)
        heard = m(x, letters)["points"]
        assert (heard - a["points"]).abs().max() > 1e-4
    q = GlyphNet(replace(cfg, local_mid=3))  # the quarter points come after the middle
    assert grow_from(q, m) == ["local_mlp.0.weight: (16, 138) → (16, 156)"]
    q.eval()
    with torch.no_grad():
        assert torch.allclose(q(x, letters)["points"], heard, atol=1e-6)
    o = GlyphNet(replace(cfg, local_mid=3, local_mid_other=True))  # the curve beside, last
    assert grow_from(o, q) == ["local_mlp.0.weight: (16, 156) → (16, 183)"]
    o.eval()
    with torch.no_grad():
        assert torch.allclose(o(x, letters)["points"], heard, atol=1e-6)
        o.local_mlp[0].weight[:, 156:].normal_(0, 0.5)
        assert (o(x, letters)["points"] - heard).abs().max() > 1e-4
    mm = GlyphNet(replace(cfg, local_mid=3, local_mid_other=True, local_mid_maps=True))
    assert grow_from(mm, o) == ["local_mlp.0.weight: (16, 183) → (16, 255)"]  # (8 + 16) × 3
    mm.eval()
    with torch.no_grad():
        before = o(x, letters)["points"]
        assert torch.allclose(mm(x, letters)["points"], before, atol=1e-6)
        mm.local_mlp[0].weight[:, 183:].normal_(0, 0.5)
        assert (mm(x, letters)["points"] - before).abs().max() > 1e-4
    mo = GlyphNet(replace(cfg, local_mid=3, local_mid_other=True, local_mid_maps=True,
                          local_mid_other_maps=True))  # the maps on the curve beside, last
    assert grow_from(mo, mm) == ["local_mlp.0.weight: (16, 255) → (16, 327)"]
    mo.eval()
    seen = []
    mo.local_reference = True  # the first layer on the whole input, as one module call
    mo.local_mlp[0].register_forward_hook(lambda mod, i, o: seen.append(i[0]))
    with torch.no_grad():
        before = mm(x, letters)["points"]
        out = mo(x, letters)
        assert torch.allclose(out["points"], before, atol=1e-6)
        own, beside = seen[0][..., 183:255], seen[0][..., 255:327]
        nxt = out["next"]
        prev = previous_curve(nxt)
        for b in range(3):  # a start point sees the curve before's, a control the one after's
            assert torch.equal(beside[b, 0::2], own[b, 2 * prev[b]])
            assert torch.equal(beside[b, 1::2], own[b, 2 * nxt[b]])
        mo.local_mlp[0].weight[:, 255:].normal_(0, 0.5)
        assert (mo(x, letters)["points"] - before).abs().max() > 1e-4
    w = GlyphNet(replace(cfg, local_hidden=24))
    notes = grow_from(w, src)
    assert "local_mlp.2.weight: (16, 16) → (24, 24)" in notes
    w.eval()
    with torch.no_grad():
        assert torch.allclose(w(x, letters)["points"], a["points"], atol=1e-6)
    w.freeze_first()
    (w(x, letters)["points"] - 0.5).square().sum().backward()
    assert w.local_mlp[-1].weight.grad[:, 16:].abs().sum() > 0
    for bad in (dict(local_patch=0, local_mid=1), dict(local_mid=2),
                dict(local_mid_other=True), dict(local_mid_maps=True),
                dict(local_mid_other_maps=True)):
        with pytest.raises(GlyphvecError, match="local_mid"):
            GlyphNet(replace(cfg, **bad))
    assert ModelConfig.from_json(replace(cfg, local_mid=True).to_json()).local_mid == 1


# The first layer's width, counted by hand for widths (8, 16) and a 3x3 patch: the two maps
# at the point (8 + 16 = 24), the patch (9), the slot (32) and the glyph (64) make 129; the
# far patch adds 9, the neighbours 4; each sample along a curve adds a patch (9) and, with
# the maps options, the maps (24), for the point's own curve and again for the one beside.
@pytest.mark.parametrize("options,width", [
    (dict(), 129),
    (dict(local_far=3, local_neighbours=True), 129 + 9 + 4),
    (dict(local_mid=1), 129 + 9),
    (dict(local_mid=3, local_mid_other=True), 129 + 27 + 27),
    (dict(local_mid=3, local_mid_maps=True), 129 + 27 + 72),
    (dict(local_mid=3, local_mid_other_maps=True), 129 + 27 + 72),
    (dict(local_far=3, local_neighbours=True, local_mid=3, local_mid_other=True,
          local_mid_maps=True, local_mid_other_maps=True),  # the shipped correction's
     129 + 9 + 4 + 27 + 27 + 72 + 72),
])
def test_the_correction_s_first_layer_in_parts_is_the_layer_on_its_whole_input(options, width):
    """_local computes the first layer in parts (the samples at each point per point, those
    along a curve once a curve, the slot's and glyph's once): the same points and the same
    gradients as the layer on the whole input, for each set of options; every column of
    the layer is in a part, and the last one (of the last option's part) is heard."""
    from dataclasses import replace
    from glyphvec.model.network import local_columns
    cfg = ModelConfig(widths=(8, 16), blocks=(1, 1), condition="film", embed=16, hidden=32,
                      local=2, local_hidden=16, local_patch=3, **options)
    m = _trained_like(cfg)
    with torch.no_grad():
        m.local_mlp[-1].weight.normal_(0, 0.05)
        m.local_mlp[0].weight.normal_(0, 0.3)
    D = m.local_mlp[0].weight.shape[1]
    assert D == width
    cols = local_columns(cfg)
    assert all(torch.equal(cols[k], m.local_cols[k]) for k in cols)
    heard = torch.cat([c for c in cols.values()])
    assert set(heard.tolist()) - {D} == set(range(D))  # each column in some part ...
    for name in ("point", "slot", "glyph"):  # ... once, but a curve's may sit at D
        assert D not in cols[name].tolist()
    m.eval()
    x, letters = torch.rand(3, 1, 128, 128), torch.tensor([0, 1, 14])
    got = {}
    for ref in (False, True):
        m.local_reference = ref
        m.zero_grad()
        out = m(x, letters)
        (out["points"] - 0.5).square().sum().backward()
        got[ref] = (out["points"].detach(), m.local_mlp[0].weight.grad.clone(),
                    m.local_slot.weight.grad.clone(), m.local_glyph.weight.grad.clone())
    for a, b in zip(got[False], got[True]):
        assert torch.allclose(a, b, atol=1e-5, rtol=1e-4)
    assert (got[False][0] - m(x, letters, local=False)["points"]).abs().max() > 1e-3
    m.local_reference = False
    with torch.no_grad():  # the last column (of the last part given) is heard in parts
        before = m(x, letters)["points"]
        m.local_mlp[0].weight[:, D - 1] += 3.0
        assert (m(x, letters)["points"] - before).abs().max() > 1e-4


def test_a_local_correction_round_trips_through_its_file(tmp_path):
    import numpy as np
    m = _trained_like(ModelConfig(widths=(8, 16), blocks=(1, 1), local=1, local_hidden=16))
    with torch.no_grad():
        m.local_mlp[-1].weight.normal_(0, 0.1)
    p = tmp_path / "m.safetensors"
    save_weights(m, p)
    back = load_weights(p)
    assert back.cfg.local == 1
    x, letters = torch.rand(2, 1, 128, 128), torch.tensor([0, 14])
    with torch.no_grad():
        a, b = m(x, letters)["points"].numpy(), back(x, letters)["points"].numpy()
    assert np.abs(a - b).max() < 1e-6
    from glyphvec.apps.predict import Predictor  # inference: with it, or beneath it
    pred = Predictor(p, "cpu")
    for local in (True, False):
        with torch.no_grad():
            want = m(x, letters, local=local)["points"].numpy()[:, :pred.topologies["A"].n_curves]
        got = pred.predict([x[0, 0].numpy()], ["A"], local=local)[0]["points"]
        assert np.abs(got - want[0]).max() < 1e-6
    assert np.abs(pred.predict([x[0, 0].numpy()], ["A"])[0]["points"] - got).max() > 1e-3


def test_the_same_weights_and_metadata_give_the_same_bytes(tmp_path):
    """safetensors writes its metadata in a random order from one save to the next; the
    weights file is made canonical so the model card's SHA-256 can be reproduced."""
    from safetensors import safe_open
    from safetensors.torch import load_file
    from glyphvec.model.network import weights_bytes
    torch.manual_seed(0)
    m = GlyphNet(ModelConfig(widths=(8, 16), blocks=(1, 1), classifier=False))
    extra = {"step": "7", "train": {"lr": 1e-4}, "combined_from": {"a": "b"}, "z": "last"}
    blobs = {weights_bytes(m, extra) for _ in range(8)}
    assert len(blobs) == 1
    blob = blobs.pop()
    n = int.from_bytes(blob[:8], "little")
    assert (8 + n) % 8 == 0 and blob[8:9] == b"{"
    p = tmp_path / "m.safetensors"
    p.write_bytes(blob)
    with safe_open(str(p), framework="pt") as f:
        meta = f.metadata()
    assert meta["step"] == "7" and meta["z"] == "last" and "config" in meta
    state = load_file(str(p))
    assert state.keys() == m.state_dict().keys()
    assert all(torch.equal(state[k], v) for k, v in m.state_dict().items())
    assert load_weights(p).cfg == m.cfg
