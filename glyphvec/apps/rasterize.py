"""``glyphvec rasterize``: a font's glyphs on the model's canvas, as PNG rasters and (with
``field``) their exact target distance fields in pixels, ``OUT/<font stem>/<L>.png|.npy``."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from glyphvec.constants import RES
from glyphvec.files import atomic_path
from glyphvec.inputs.canvas import sample_letters
from glyphvec.inputs.fonts import FontSource
from glyphvec.output.export import char_file


def rasterize_font(path: Path, out: Path, chars: str, res: int = RES, field: bool = True,
                   font_number: int = 0, location=None,
                   force: bool = False) -> tuple[int, list[str]]:
    """Write each of ``chars`` of one font; returns (glyphs written, failure messages in
    the order met).  A font that cannot be opened raises
    :class:`~glyphvec.errors.GlyphvecError`; a letter that cannot be used, or whose files
    exist (without ``force``), is a failure and the others go on."""
    from PIL import Image
    src = FontSource(path, font_number, location)
    folder = out / Path(path).stem
    done, failures = 0, []
    for ch in chars:
        png, npy = folder / f"{char_file(ch)}.png", folder / f"{char_file(ch)}.npy"
        if not force and (png.exists() or (field and npy.exists())):
            failures.append(f"{png}: exists (use --force to overwrite)")
            continue
        samples, errors = sample_letters(src, ch, res=res, field=field)
        if errors:
            failures.append(str(errors[0]))
            continue
        s = samples[0]
        with atomic_path(png, ".png") as tmp:
            Image.fromarray(255 - s.raster).save(tmp, format="PNG")
        if field:
            with atomic_path(npy, ".npy") as tmp:
                with open(tmp, "wb") as f:
                    np.save(f, s.field.astype(np.float32))
        done += 1
    return done, failures
