"""Every bad input, through every command that takes it: exit 1 (2 for usage), one line on
stderr naming the file and what is wrong, no traceback, nothing half-written, and in a
batch the good inputs still done (issue 6)."""
import os
import struct
import zlib

import numpy as np
import pytest
from fontTools.fontBuilder import FontBuilder
from fontTools.pens.ttGlyphPen import TTGlyphPen
from PIL import Image

from conftest import cli_run as run


def _font(path, glyph_names=None, cmap=True, letters=True):
    names = glyph_names or ["A"]
    fb = FontBuilder(1000, isTTF=True)
    fb.setupGlyphOrder([".notdef"] + names)
    fb.setupCharacterMap({(ord("A") if letters else 0x3B1) + i: n
                          for i, n in enumerate(names)})
    glyphs = {}
    for n in [".notdef"] + names:
        p = TTGlyphPen(None)
        p.moveTo((100, 0)); p.lineTo((100, 700)); p.lineTo((600, 700)); p.lineTo((600, 0))
        p.closePath()
        glyphs[n] = p.glyph()
    fb.setupGlyf(glyphs)
    fb.setupHorizontalMetrics({n: (700, 100) for n in glyphs})
    fb.setupHorizontalHeader(ascent=800, descent=-200)
    fb.setupNameTable({"familyName": "Bad", "styleName": "Regular"})
    fb.setupOS2()
    fb.setupPost()
    fb.save(str(path))
    if not cmap:
        from fontTools.ttLib import TTFont
        f = TTFont(str(path))
        del f["cmap"]
        f.save(str(path))
    return path


def _png16(path, w=40, h=40):
    raw = b"".join(b"\0" + struct.pack(">" + "H" * w, *([65535] * w)) for _ in range(h))
    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d))
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 16, 0,
                                                                   0, 0, 0))
                     + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))
    return path


@pytest.fixture(scope="module")
def bad(tmp_path_factory, box_font, bitmap_font):
    d = tmp_path_factory.mktemp("bad")
    good = box_font.read_bytes()
    out = {}
    out["truncated"] = d / "truncated.ttf"
    out["truncated"].write_bytes(good[: len(good) // 3])
    flipped = bytearray(good)
    for k in range(40, len(flipped), 97):
        flipped[k] ^= 0x5A
    out["bitflipped"] = d / "bitflipped.ttf"
    out["bitflipped"].write_bytes(bytes(flipped))
    out["random"] = d / "random.otf"
    out["random"].write_bytes(np.random.default_rng(0).bytes(3000))
    out["empty"] = d / "empty.ttf"
    out["empty"].write_bytes(b"")
    out["nocmap"] = _font(d / "nocmap.ttf", cmap=False)
    out["noletters"] = _font(d / "greek.ttf", letters=False)
    out["slashes"] = _font(d / "slashes.ttf", ["../../evil", "a/b"])
    out["bitmap"] = bitmap_font
    return out


@pytest.fixture(scope="module")
def bad_images(tmp_path_factory):
    d = tmp_path_factory.mktemp("badimg")
    out = {}
    Image.new("L", (1, 1), 0).save(d / "tiny.png")
    out["1x1"] = d / "tiny.png"
    Image.new("L", (300, 300), 255).save(d / "white.png")
    out["white"] = d / "white.png"
    Image.new("L", (300, 300), 0).save(d / "black.png")
    out["black"] = d / "black.png"
    out["notimage"] = d / "notimage.png"
    out["notimage"].write_text("hello")
    # a 20000 x 20000 PNG header (decompression bomb): refused before decoding
    out["bomb"] = _png16(d / "bomb.png", 1, 1)
    data = bytearray(out["bomb"].read_bytes())
    data[16:24] = struct.pack(">II", 20000, 20000)
    data[29:33] = struct.pack(">I", zlib.crc32(bytes(data[12:29])))
    out["bomb"].write_bytes(bytes(data))
    return out


def _check(r, name, code=1):
    assert r.exit_code == code, (name, r.exit_code, r.output)
    assert "Traceback" not in r.output, r.output
    errs = [ln for ln in r.stderr.splitlines() if ln.startswith("glyphvec: error")]
    assert errs and any(name in ln for ln in errs), (name, r.stderr)


FONT_CASES = ["truncated", "bitflipped", "random", "empty", "nocmap", "noletters", "bitmap"]


@pytest.mark.parametrize("case", FONT_CASES)
def test_bad_fonts_in_every_font_command(case, bad, box_font, tiny_model, tmp_path):
    f = bad[case]
    # vectorize: the good font in the same batch is still done
    out = tmp_path / "v"
    r = run("vectorize", f, box_font, "-o", out, "--model", tiny_model, "--no-refine")
    _check(r, f.name)
    assert (out / "Box-Regular.ufo").is_dir()
    assert not (out / f"{f.stem}.ufo").exists() and not (out / f.stem).exists()
    assert not [p for p in out.rglob("*") if "tmp" in p.name]
    # rasterize, eval, index
    _check(run("rasterize", f, "-o", tmp_path / "r", "--no-field"), f.name)
    _check(run("eval", f, "--model", tiny_model, "--no-refine"), f.name)
    r = run("index", f, "-o", tmp_path / "i.gvidx", "--model", tiny_model)
    assert "Traceback" not in r.output and f.name in r.stderr
    _check(run("neighbors", f, "--letter", "A", "--index", tmp_path / "none.gvidx",
               "--model", tiny_model), "none.gvidx")


@pytest.mark.parametrize("case", ["1x1", "white", "black", "notimage", "bomb"])
def test_bad_images_in_every_image_command(case, bad_images, tiny_model, tmp_path):
    f = bad_images[case]
    ok = tmp_path / "A.png"
    im = Image.new("L", (100, 100), 255)
    im.paste(0, (20, 20, 80, 80))
    im.save(ok)
    out = tmp_path / "v"
    r = run("vectorize", f, ok, "-o", out, "--model", tiny_model, "--letter", "A",
            "--no-refine")
    _check(r, f.name)
    assert (out / "A.svg").exists() and not (out / f"{f.stem}.svg").exists()
    r = run("repair", f, ok, "-o", tmp_path / "rep", "--letter", "A", "--model", tiny_model)
    _check(r, f.name)
    assert (tmp_path / "rep" / "A.json").exists()


def _one_line(r, name):
    """stderr is the error alone: one line naming the file."""
    assert r.exit_code == 1 and "Traceback" not in r.output, r.output
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("glyphvec: error: ") and name in lines[0], \
        r.stderr


def test_one_bad_input_is_one_line(bad, bad_images, tiny_model, tmp_path):
    """A command given one input that cannot be read says so in one line, not that line
    and a batch's summary of 0 of 1 inputs done; a batch still ends with its summary."""
    f, img = bad["truncated"], bad_images["white"]
    _one_line(run("vectorize", f, "-o", tmp_path / "v", "--model", tiny_model,
                  "--no-refine"), f.name)
    _one_line(run("vectorize", img, "-o", tmp_path / "v", "--model", tiny_model,
                  "--letter", "A", "--no-refine"), img.name)
    _one_line(run("repair", img, "-o", tmp_path / "rep", "--letter", "A", "--model",
                  tiny_model), img.name)
    assert not (tmp_path / "v").exists() or not any((tmp_path / "v").iterdir())
    r = run("vectorize", f, img, "-o", tmp_path / "v", "--model", tiny_model, "--letter",
            "A", "--no-refine")
    assert r.exit_code == 1 and r.stderr.strip().splitlines()[-1].endswith(
        "from 0 of 2 inputs; 2 failed"), r.stderr


def test_sixteen_bit_png_is_read(tiny_model, tmp_path):
    from glyphvec.inputs.images import read_ink
    p = _png16(tmp_path / "grey16.png")
    ink, _ = read_ink(p)
    assert ink.shape == (40, 40) and ink.dtype == np.float32


def test_glyph_names_with_slashes_do_not_escape(bad, tiny_model, tmp_path):
    out = tmp_path / "o"
    r = run("vectorize", bad["slashes"], "-o", out, "--model", tiny_model, "--no-refine",
            "--letters", "AB", "--format", "svg,ufo,json,ttf")
    assert r.exit_code == 0, r.output
    inside = {p.resolve() for p in out.rglob("*")}
    assert all(str(p).startswith(str(out.resolve())) for p in inside)
    assert not list(tmp_path.glob("evil*")) and not (tmp_path.parent / "evil").exists()
    assert sorted(p.name for p in (out / "slashes" / "svg").iterdir()) == ["A.svg", "B.svg"]


def test_directory_without_fonts_and_bad_output_paths(tmp_path, box_font, tiny_model):
    empty = tmp_path / "nofonts"
    empty.mkdir()
    (empty / "readme.txt").write_text("no fonts here")
    _check(run("vectorize", empty, "-o", tmp_path / "o", "--model", tiny_model), "nofonts")
    _check(run("index", empty, "-o", tmp_path / "x.gvidx", "--model", tiny_model), "nofonts")
    afile = tmp_path / "afile"
    afile.write_text("x")
    _check(run("vectorize", box_font, "-o", afile, "--model", tiny_model), "afile")
    if os.geteuid() != 0:  # root ignores permissions
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        _check(run("vectorize", box_font, "-o", ro, "--model", tiny_model), "ro")
    out = tmp_path / "again"
    assert run("vectorize", box_font, "-o", out, "--model", tiny_model,
               "--no-refine").exit_code == 0
    before = (out / "Box-Regular" / "curves.json").read_bytes()
    _check(run("vectorize", box_font, "-o", out, "--model", tiny_model, "--no-refine"),
           "exists")
    assert (out / "Box-Regular" / "curves.json").read_bytes() == before


def test_output_names_are_safe():
    from glyphvec.output.export import safe_stem
    assert safe_stem("CON") == "_CON" and safe_stem("nul.regular") == "_nul.regular"
    assert safe_stem("COM1") == "_COM1" and safe_stem("Console") == "Console"
    assert safe_stem("..") == "font" and safe_stem(".hidden") == "hidden"
    assert safe_stem("a:b*c") == "a_b_c" and "/" not in safe_stem("x\\\\y")
