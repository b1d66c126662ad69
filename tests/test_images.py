import numpy as np
import pytest
from PIL import Image

from glyphvec.errors import ImageError
from glyphvec.fonts import FontSource
from glyphvec.images import load_image
from glyphvec.sample import sample_glyph


def glyph_image(box_font, size=(400, 420), scale=0.35, offset=(40, 30)):
    """Render the box glyph 'B' into a white image at a known place (pixels, y down)."""
    from fontTools.pens.freetypePen import FreeTypePen
    from fontTools.pens.transformPen import TransformPen
    g = FontSource(box_font).glyph("B")
    W, H = size
    pen = FreeTypePen(None)
    # font units → image pixels in FreeType's y-up buffer space
    g.outline.draw(TransformPen(pen, (scale, 0, 0, scale, offset[0], H - offset[1] - 700 * scale)))
    ink = pen.array(width=W, height=H)
    return g, ink


@pytest.mark.parametrize("mode", ["L", "RGB", "RGBA", "P", "I;16", "LA"])
def test_modes_and_frame(tmp_path, box_font, mode):
    g, ink = glyph_image(box_font)
    grey = (1 - ink) * 255
    if mode == "I;16":
        im = Image.fromarray((grey * 257).astype(np.uint16))
    else:
        im = Image.fromarray(grey.astype(np.uint8)).convert(mode)
    p = tmp_path / f"glyph-{mode.replace(';', '')}.png"
    im.save(p)
    s = load_image(p)
    assert not s.inverted
    ref = sample_glyph(g).raster.astype(float) / 255
    assert np.abs(s.ink - ref).mean() < 0.02
    # the transform maps image pixels to the canvas: the glyph's top-left corner
    corner = s.transform.apply([40.0 + 100 * 0.35, 30.0])
    want = sample_glyph(g).transform.apply([100.0, 700.0])
    assert np.allclose(corner, want, atol=0.6 / 128)


def test_light_on_dark_detected_and_forced(tmp_path, box_font):
    g, ink = glyph_image(box_font)
    p = tmp_path / "dark.png"
    Image.fromarray((ink * 255).astype(np.uint8)).save(p)
    s = load_image(p)
    assert s.inverted
    ref = sample_glyph(g).raster.astype(float) / 255
    assert np.abs(s.ink - ref).mean() < 0.02
    forced = load_image(p, invert=False)
    assert not forced.inverted


def test_alpha_composited_on_white(tmp_path, box_font):
    g, ink = glyph_image(box_font)
    rgba = np.zeros(ink.shape + (4,), np.uint8)
    rgba[..., 3] = (ink * 255).astype(np.uint8)  # black ink, transparent elsewhere
    p = tmp_path / "alpha.png"
    Image.fromarray(rgba, "RGBA").save(p)
    s = load_image(p)
    assert not s.inverted and s.ink.max() > 0.9


@pytest.mark.parametrize("fmt", ["JPEG", "GIF", "WEBP", "BMP"])
def test_other_formats(tmp_path, box_font, fmt):
    _, ink = glyph_image(box_font)
    p = tmp_path / f"g.{fmt.lower()}"
    Image.fromarray(((1 - ink) * 255).astype(np.uint8)).convert("RGB").save(p, format=fmt)
    assert load_image(p).ink.max() > 0.8


def test_bad_images(tmp_path):
    blank = tmp_path / "white.png"
    Image.new("L", (50, 50), 255).save(blank)
    with pytest.raises(ImageError, match="blank"):
        load_image(blank)
    black = tmp_path / "black.png"
    Image.new("L", (50, 50), 0).save(black)
    with pytest.raises(ImageError):
        load_image(black)
    tiny = tmp_path / "tiny.png"
    Image.new("L", (1, 1), 0).save(tiny)
    with pytest.raises(ImageError):
        load_image(tiny)
    junk = tmp_path / "junk.png"
    junk.write_bytes(b"not an image at all")
    with pytest.raises(ImageError, match="junk.png"):
        load_image(junk)


def test_huge_image_refused_before_decoding(tmp_path):
    # a 20000 x 20000 PNG compresses to almost nothing: a decompression bomb
    p = tmp_path / "bomb.png"
    from PIL import Image as I
    old = I.MAX_IMAGE_PIXELS
    I.MAX_IMAGE_PIXELS = None
    try:
        I.new("1", (20000, 20000), 1).save(p)
    finally:
        I.MAX_IMAGE_PIXELS = old
    with pytest.raises(ImageError, match="too large"):
        load_image(p)


def test_animated_gif_uses_first_frame(tmp_path, box_font):
    _, ink = glyph_image(box_font)
    a = Image.fromarray(((1 - ink) * 255).astype(np.uint8))
    b = Image.new("L", a.size, 255)
    p = tmp_path / "anim.gif"
    a.save(p, save_all=True, append_images=[b], duration=100, loop=0)
    assert load_image(p).ink.max() > 0.8
