"""Bounded fuzzing of font and image loading (hypothesis): whatever the bytes, loading
either works or raises GlyphvecError, the one-line error every command reports.  CI runs
a few hundred cases; ``GLYPHVEC_FUZZ_EXAMPLES=20000 pytest tests/test_fuzz.py`` runs
longer, and ``GLYPHVEC_FUZZ_RANDOM=1`` with fresh random cases (docs/robustness.md)."""
import io
import os
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image

from glyphvec.errors import GlyphvecError

N = int(os.environ.get("GLYPHVEC_FUZZ_EXAMPLES", "150"))
SETTINGS = settings(max_examples=N, deadline=None,
                    derandomize=not os.environ.get("GLYPHVEC_FUZZ_RANDOM"),
                    suppress_health_check=list(HealthCheck))
TMP = Path(tempfile.mkdtemp(prefix="glyphvec-fuzz-"))


def mutate(data: bytes, edits) -> bytes:
    b = bytearray(data)
    for kind, pos, val in edits:
        if not b:
            break
        i = pos % len(b)
        if kind == 0:
            b[i] = val
        elif kind == 1:
            del b[i: i + 1 + val % 64]
        elif kind == 2:
            b[i:i] = bytes([val]) * (1 + val % 16)
        else:
            b = b[:i]
    return bytes(b)


EDITS = st.lists(st.tuples(st.integers(0, 3), st.integers(0, 1 << 20), st.integers(0, 255)),
                 min_size=1, max_size=8)


def _seed_font():
    import sys
    sys.path.insert(0, str(Path(__file__).parent))
    from conftest import UPM, _ttf, draw_box, draw_circle_quads
    fb = _ttf({"A": lambda p: draw_box(p, 100, 0, 700, 700),
               "O": lambda p: draw_circle_quads(p, 450, 350, 350)},
              {ord("A"): "A", ord("O"): "O"})
    buf = io.BytesIO()
    fb.save(buf)
    del UPM
    return buf.getvalue()


FONT = _seed_font()


def _png():
    im = Image.new("L", (64, 48), 255)
    im.paste(0, (10, 10, 40, 40))
    buf = io.BytesIO()
    im.save(buf, format="PNG")
    return buf.getvalue()


PNG = _png()


@SETTINGS
@given(EDITS, st.sampled_from([".ttf", ".otf", ".woff2", ".ttc"]))
def test_fuzz_font_loading(edits, suffix):
    from glyphvec.inputs.fonts import FontSource
    from glyphvec.inputs.canvas import sample_glyph
    p = TMP / f"f{suffix}"
    p.write_bytes(mutate(FONT, edits))
    try:
        src = FontSource(p)
        for ch in "AO":
            if src.has(ch):
                try:
                    sample_glyph(src.glyph(ch))
                except GlyphvecError:
                    pass
    except GlyphvecError:
        pass


@SETTINGS
@given(EDITS, st.sampled_from([".png", ".gif", ".jpg", ".bmp"]))
def test_fuzz_image_loading(edits, suffix):
    from glyphvec.inputs.images import load_image
    p = TMP / f"i{suffix}"
    p.write_bytes(mutate(PNG, edits))
    try:
        load_image(p)
    except GlyphvecError:
        pass
