"""Pictures people look at: templates, curves over rasters."""
from __future__ import annotations

import colorsys

import numpy as np

from glyphvec.files import atomic_path
from glyphvec.geometry.outline import eval_quad
from glyphvec.geometry.raster import rasterize


def _colour(i: int, n: int) -> tuple[int, int, int]:
    r, g, b = colorsys.hsv_to_rgb((i / max(n, 1)) % 1.0, 0.85, 0.85)
    return int(r * 255), int(g * 255), int(b * 255)


def draw_curveset(draw, curves, size: int, x0: int = 0, y0: int = 0, points: bool = True):
    """Draw a CurveSet (canvas units) into a PIL ImageDraw at ``size`` px per canvas side."""
    segs = curves.segments
    n = len(segs)
    t = np.linspace(0, 1, 24)
    for i, s in enumerate(segs):
        pts = eval_quad(s[None], t[None])[0] * size + (x0, y0)
        draw.line([tuple(p) for p in pts], fill=_colour(i, n), width=max(1, size // 128))
        if points:
            a, c = s[0] * size + (x0, y0), s[1] * size + (x0, y0)
            r = max(1.5, size / 110)
            draw.ellipse([a[0] - r, a[1] - r, a[0] + r, a[1] + r], fill=(0, 0, 0))
            draw.rectangle([c[0] - r * 0.7, c[1] - r * 0.7, c[0] + r * 0.7, c[1] + r * 0.7],
                           outline=_colour(i, n))


def paste_input_and_curves(img, draw, raster, cs, x0: int, y0: int, tile: int,
                           points: bool = True) -> None:
    """An input raster (ink, uint8) at (x0, y0) and, beside it, ``cs`` filled light grey
    with its curves drawn over: repair's before/after pair."""
    from PIL import Image
    img.paste(Image.fromarray(255 - np.asarray(raster, np.uint8)).resize((tile, tile))
              .convert("RGB"), (x0, y0))
    fill = rasterize(cs.outline(), tile)
    img.paste(Image.fromarray(255 - (fill * 0.35).astype(np.uint8)).convert("RGB"),
              (x0 + tile, y0))
    draw_curveset(draw, cs, tile, x0 + tile, y0, points=points)


def tile_sheet(tiles, out, tile: int = 192, cols: int = 8, labels=None, rasters=None):
    """Contact sheet: one tile per CurveSet, optional grey raster under each."""
    from PIL import Image, ImageDraw
    rows = (len(tiles) + cols - 1) // cols
    img = Image.new("RGB", (cols * tile, rows * (tile + 16)), "white")
    d = ImageDraw.Draw(img)
    for k, cs in enumerate(tiles):
        x0, y0 = (k % cols) * tile, (k // cols) * (tile + 16)
        if rasters is not None and rasters[k] is not None:
            r = Image.fromarray(255 - (np.asarray(rasters[k]) * 0.35).astype(np.uint8))
            img.paste(r.resize((tile, tile)).convert("RGB"), (x0, y0))
        elif cs is not None:
            under = rasterize(cs, tile)
            img.paste(Image.fromarray(255 - (under * 0.25).astype(np.uint8)).convert("RGB"),
                      (x0, y0))
        if cs is not None:
            draw_curveset(d, cs, tile, x0, y0)
        d.rectangle([x0, y0, x0 + tile - 1, y0 + tile - 1], outline=(200, 200, 200))
        if labels:
            d.text((x0 + 4, y0 + tile + 2), labels[k], fill=(0, 0, 0))
    with atomic_path(out, ".png") as tmp:
        img.save(tmp, format="PNG")


def template_sheet(templates, out, tile: int = 192):
    labels = [f"{t.name}  {'/'.join(map(str, t.topology.loop_sizes))}" for t in templates]
    tile_sheet([t.curves for t in templates], out, tile=tile, labels=labels)


def filled_strip(outlines, out, tile: int = 160, labels=None, rasters=None):
    """A row of filled renders (canvas outlines), optionally a row of rasters under it."""
    from PIL import Image, ImageDraw
    rows = 2 if rasters is not None else 1
    img = Image.new("RGB", (len(outlines) * tile, rows * (tile + 16)), "white")
    d = ImageDraw.Draw(img)
    for k, o in enumerate(outlines):
        x0 = k * tile
        if o is not None:
            r = rasterize(o, tile)
            img.paste(Image.fromarray(255 - r).convert("RGB"), (x0, 0))
        if labels:
            d.text((x0 + 4, tile + 2), labels[k], fill=(0, 0, 0))
        if rasters is not None and rasters[k] is not None:
            r = Image.fromarray(255 - np.asarray(rasters[k], np.uint8)).resize((tile, tile))
            img.paste(r.convert("RGB"), (x0, tile + 16))
        d.rectangle([x0, 0, x0 + tile - 1, tile - 1], outline=(200, 200, 200))
    with atomic_path(out, ".png") as tmp:
        img.save(tmp, format="PNG")
