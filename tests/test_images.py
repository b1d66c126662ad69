import numpy as np
import pytest
from PIL import Image

from glyphvec.errors import ImageError
from glyphvec.inputs.fonts import FontSource
from glyphvec.inputs.images import load_image
from glyphvec.inputs.canvas import sample_glyph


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


@pytest.mark.parametrize("paper,ink_level", [(0.0, 0.3), (0.25, 0.9), (0.15, 0.45)])
def test_faint_ink_and_grey_paper_are_brought_to_black_on_white(tmp_path, box_font, paper,
                                                                 ink_level):
    g, ink = glyph_image(box_font)
    ref = sample_glyph(g).raster.astype(float) / 255
    dark = paper + (ink_level - paper) * ink  # darkness: paper, and the glyph's ink
    p = tmp_path / "faint.png"
    Image.fromarray(np.uint8(np.rint((1 - dark) * 255))).save(p)
    s = load_image(p)  # before: a peak under 0.5 was refused ("no ink found")
    assert not s.inverted
    assert np.abs(s.ink - ref).mean() < 0.02  # as the black-on-white image gives
    assert s.full.max() > 0.97 and np.median(s.full[0]) < 0.03


def test_a_blurred_hairline_is_kept_at_its_dimmed_level(tmp_path):
    from PIL import ImageFilter
    im = Image.new("L", (200, 200), 255)
    im.paste(0, (99, 30, 101, 170))  # a 2 px stroke, blurred below half-way
    im = im.filter(ImageFilter.GaussianBlur(3))
    p = tmp_path / "hair.png"
    im.save(p)
    s = load_image(p)
    peak = 1 - np.asarray(im, float).min() / 255
    assert peak < 0.5 and abs(s.full.max() - peak) < 0.02  # not stretched: the blur's
    x = s.transform.apply([[100.0, 100.0]])[0]  # its box, centred on the stroke
    assert abs(x[0] - 0.5) < 0.02 and abs(x[1] - 0.5) < 0.02


def test_too_little_contrast_is_no_glyph(tmp_path):
    im = Image.new("L", (60, 60), 250)
    im.paste(240, (20, 20, 40, 40))
    p = tmp_path / "ghost.png"
    im.save(p)
    with pytest.raises(ImageError, match=r"ghost.png.*no ink found.*4 % darker"):
        load_image(p)
    speck = Image.new("L", (60, 60), 255)
    speck.putpixel((30, 30), 0)  # one dark pixel is a speck, not ink
    speck.save(p)
    with pytest.raises(ImageError, match="no ink found"):
        load_image(p)


@pytest.mark.parametrize("diagonal", [False, True])
def test_a_one_pixel_hairline_at_full_contrast_is_ink_as_it_is(tmp_path, diagonal):
    im = Image.new("L", (64, 64), 255)
    for y in range(10, 54):
        im.putpixel((10 + y if diagonal else 20, y), 0)
    p = tmp_path / "hair.png"
    im.save(p)
    s = load_image(p)
    assert np.array_equal(s.full, 1 - np.asarray(im, np.float32) / 255)  # not stretched
