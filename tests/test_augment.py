"""Input damage for training the predictor (glyphvec/augment.py)."""
import torch

from glyphvec.model import augment


def _letters(B=6, side=64):
    """Bars and rings of ink on a white canvas, in [0, 1]."""
    x = torch.zeros(B, 1, side, side)
    yy, xx = torch.meshgrid(torch.arange(side).float(), torch.arange(side).float(),
                            indexing="ij")
    for b in range(B):
        r = ((xx - 32) ** 2 + (yy - 32) ** 2).sqrt()
        x[b, 0] = ((r > 12 + b) & (r < 22 + b)).float()
        x[b, 0, 8:56, 30 - b // 2: 35 + b // 2] = 1
    return x


def _gen(seed=0):
    return torch.Generator().manual_seed(seed)


def test_erase_and_cut_remove_ink_and_add_none():
    x = _letters()
    for f in (augment.erase_blobs, augment.cut_bands):
        y = f(x, _gen())
        assert y.shape == x.shape
        assert torch.all(y <= x)  # only background is painted
        lost = 1 - (y > 0.5).sum((1, 2, 3)).float() / (x > 0.5).sum((1, 2, 3)).float()
        assert torch.all(lost > 0.01) and torch.all(lost < 0.5), (f.__name__, lost)


def test_noise_flips_about_the_asked_fraction():
    x = _letters()
    y = augment.salt_and_pepper(x, _gen(), lo=0.1, hi=0.1)
    changed = (y != x).float().mean().item()
    assert 0.03 < changed < 0.07  # half of the 10 % drawn pixels already had the value


def test_blur_keeps_the_ink_and_softens_edges():
    x = _letters()
    y = augment.blur(x, _gen(), lo=0.02, hi=0.02)
    assert torch.allclose(y.sum((1, 2, 3)), x.sum((1, 2, 3)), rtol=0.02)
    grey = ((y > 0.05) & (y < 0.95)).float().mean().item()
    assert grey > 5 * ((x > 0.05) & (x < 0.95)).float().mean().item() + 0.05


def test_damage_fraction_and_determinism():
    x = _letters(B=64)
    assert torch.equal(augment.damage(x, _gen(), 0.0), x)
    a, b = augment.damage(x, _gen(3), 0.5), augment.damage(x, _gen(3), 0.5)
    assert torch.equal(a, b)
    hit = (a != x).flatten(1).any(1).float().mean().item()
    assert 0.3 < hit < 0.7
    assert torch.all((a >= 0) & (a <= 1))
    every = augment.damage(x, _gen(4), 1.0)
    assert (every != x).flatten(1).any(1).all()


def test_damaged_images_get_one_kind_each_and_all_kinds_occur():
    x = _letters(B=48)
    out = augment.damage(x, _gen(), 1.0)
    kinds = []
    for b in range(len(x)):
        y, x0 = out[b], x[b]
        grey = ((y > 0.001) & (y < 0.999)).any()
        added = ((y > 0.5) & (x0 < 0.5)).any()
        removed = ((y < 0.5) & (x0 > 0.5)).any()
        if grey:
            kinds.append("blur")
        elif added:
            kinds.append("noise")
        else:
            assert removed and torch.all(y <= x0)
            kinds.append("erase or cut")
    assert set(kinds) == {"blur", "noise", "erase or cut"}


def test_specks_add_small_squares_of_ink_and_remove_none():
    x = _letters()
    y = augment.specks(x, _gen(), n=30, lo=1, hi=3)
    assert torch.all(y >= x)
    added = ((y > 0.5) & (x < 0.5)).sum((1, 2, 3))
    # 30 squares of 1-9 px, some on ink or on each other
    assert torch.all(added >= 10) and torch.all(added <= 30 * 9), added


def _damage_before_the_mix(x, gen, p):
    """``augment.damage`` as it was before ``mix`` existed (runs trained then resume with
    the same random numbers only if mix 0 still draws exactly these)."""
    B = x.shape[0]
    hit = torch.rand(B, generator=gen) < p
    kind = torch.randint(len(augment.KINDS), (B,), generator=gen)
    out = x
    for k, f in enumerate((augment.erase_blobs, augment.cut_bands, augment.salt_and_pepper,
                           augment.blur)):
        out = torch.where((hit & (kind == k))[:, None, None, None], f(x, gen), out)
    return out.clamp(0, 1)


def test_damage_mix_puts_a_second_damage_on_the_first():
    x = _letters(B=64)
    one = augment.damage(x, _gen(5), 1.0)
    for p in (0.5, 1.0):  # mix 0 (the default) is the stream of before
        assert torch.equal(augment.damage(x, _gen(7), p, mix=0.0),
                           _damage_before_the_mix(x, _gen(7), p))
    both = augment.damage(x, _gen(5), 1.0, mix=1.0)
    # every image damaged twice: unlike one damage and unlike the clean image
    assert (both != one).flatten(1).any(1).all()
    assert (both != x).flatten(1).any(1).all()
    assert torch.all((both >= 0) & (both <= 1))
    half = augment.damage(x, _gen(5), 1.0, mix=0.5)
    again = (half != one).flatten(1).any(1).float().mean().item()
    assert 0.25 < again < 0.75
    # a second kind of damage occurs: ink added to an erased or cut image, say
    removed = ((one < 0.5) & (x > 0.5)).flatten(1).any(1)
    only_removed = removed & (one <= x).flatten(1).all(1)
    added = ((both > 0.5) & (one < 0.5)).flatten(1).any(1)
    assert (only_removed & added).any()
