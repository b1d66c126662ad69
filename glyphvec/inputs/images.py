"""Image input: any raster of one glyph → the canvas frame.

Reads PNG/JPEG/GIF/WebP/BMP (anything Pillow opens), any size and mode (grey, RGB, RGBA,
palette, 16-bit); composites alpha on white; finds the ink (dark on light, or light on
dark: decided from the border, ``invert`` forces it); crops to the ink's bounding box and
places it in the same frame as font glyphs (longest side 0.8 of the canvas, centred).

The recorded ``Transform`` maps image pixel coordinates (origin top-left, y down, pixel
``(i, j)`` covering ``[j, j+1] x [i, i+1]``) to the canvas, so outputs can be written back
in the image's own pixel coordinates.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from glyphvec.constants import RES
from glyphvec.errors import ImageError
from glyphvec.geometry.frame import Transform, frame_for_bounds

#: Larger images are refused before they are decoded (decompression bombs).
MAX_PIXELS = 50_000_000
#: Ink level (0..1) that counts as ink when finding the bounding box.
INK_THRESHOLD = 0.5
#: Less contrast than this between the background and the darkest ink is no glyph.
MIN_INK_CONTRAST = 0.1


#: What is the glyph and what is dirt (:func:`glyph_ink`): ink components smaller than this
#: share of the largest are specks or dust, unless they touch the kept ink ...
SPECK_SHARE = 0.02
#: ... and components further than this share of the glyph's size from the kept ink
#: (a stray glyph, a scanner border, a blot) are not part of it either
NEAR_SHARE = 0.25


@dataclass
class ImageSample:
    path: str
    ink: np.ndarray  # (res, res) float32 in [0, 1] on the canvas
    transform: Transform  # image pixels → canvas
    size: tuple[int, int]  # (width, height) of the source image
    inverted: bool
    full: np.ndarray | None = None  # (H, W) ink of the source image, for the refine target
    dropped: list | None = None  # the ink told from the glyph: [{"box": [...], "pixels": n}]

    @property
    def raster(self) -> np.ndarray:
        return np.round(self.ink * 255).astype(np.uint8)


def read_ink(path, invert: bool | None = None) -> tuple[np.ndarray, bool]:
    """The image as ink coverage in [0, 1] (float32, (H, W)) and whether it was inverted."""
    from PIL import Image, UnidentifiedImageError
    path = Path(path)
    if not path.exists():
        raise ImageError("no such file", path)
    if path.is_dir():
        raise ImageError("is a directory, not an image", path)
    old = Image.MAX_IMAGE_PIXELS
    try:
        Image.MAX_IMAGE_PIXELS = MAX_PIXELS
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            with Image.open(path) as im:
                w, h = im.size
                if w * h > MAX_PIXELS:
                    raise ImageError(f"image is {w}x{h}, more than {MAX_PIXELS} pixels", path)
                im.seek(0)  # animated: the first frame
                grey = _to_grey(im)
    except ImageError:
        raise
    except (Image.DecompressionBombError, Image.DecompressionBombWarning):
        raise ImageError(f"image is too large (more than {MAX_PIXELS} pixels): refused as a "
                         f"possible decompression bomb", path) from None
    except UnidentifiedImageError as e:
        raise ImageError(f"not a readable image ({str(e).splitlines()[0][:160]})", path) from None
    except (OSError, ValueError, SyntaxError) as e:
        raise ImageError(f"cannot decode image ({str(e).splitlines()[0][:160]})", path) from None
    finally:
        Image.MAX_IMAGE_PIXELS = old
    if invert is None:
        border = np.concatenate([grey[0], grey[-1], grey[:, 0], grey[:, -1]])
        invert = bool(np.median(border) < 0.5)  # dark background: light ink
    ink = grey if invert else 1.0 - grey
    return ink.astype(np.float32), invert


def _to_grey(im) -> np.ndarray:
    """Luminance in [0, 1], alpha composited on white."""
    from PIL import Image
    if im.mode in ("I;16", "I;16B", "I;16L", "I"):
        a = np.asarray(im, dtype=np.float64)
        top = 65535.0 if im.mode.startswith("I;16") or a.max() > 255 else 255.0
        return np.clip(a / top, 0, 1)
    if im.mode == "F":
        a = np.asarray(im, dtype=np.float64)
        return np.clip(a / (a.max() if a.max() > 1 else 1.0), 0, 1)
    if im.mode == "P" or im.mode == "PA":
        im = im.convert("RGBA")
    if im.mode in ("RGBA", "LA", "La", "RGBa"):
        im = im.convert("RGBA")
        bg = Image.new("RGBA", im.size, (255, 255, 255, 255))
        im = Image.alpha_composite(bg, im)
    im = im.convert("L")
    return np.asarray(im, dtype=np.float64) / 255.0


def ink_bounds(ink: np.ndarray, threshold: float = INK_THRESHOLD):
    """Bounding box ``(x0, y0, x1, y1)`` in pixel coordinates of pixels above threshold."""
    mask = ink >= threshold
    if not mask.any():
        return None
    rows = np.flatnonzero(mask.any(1))
    cols = np.flatnonzero(mask.any(0))
    return float(cols[0]), float(rows[0]), float(cols[-1] + 1), float(rows[-1] + 1)


def ink_levels(ink: np.ndarray) -> tuple[float, float]:
    """The background's ink level (the median of the border) and the ink's own: the
    highest level that two touching pixels both reach (across, down or diagonally), so
    that a lone dark speck does not count and a one-pixel hairline does."""
    border = np.concatenate([ink[0], ink[-1], ink[:, 0], ink[:, -1]])
    if min(ink.shape) < 2:
        return float(np.median(border)), float(ink.max())
    pairs = (np.minimum(ink[:, :-1], ink[:, 1:]), np.minimum(ink[:-1], ink[1:]),
             np.minimum(ink[:-1, :-1], ink[1:, 1:]), np.minimum(ink[:-1, 1:], ink[1:, :-1]))
    return float(np.median(border)), max(float(q.max()) for q in pairs)


#: the paper's level is taken as a plane fitted to it where the plane spans more than this
#: (ink scale) across the image: uneven light; below it, the border's median
UNEVEN_LIGHT = 0.03
#: a blurred image whose ink has a plateau (pixels this far from the edge, at this share of
#: the darkest level) is stretched like a sharp one: its darkest level is full ink
PLATEAU_SIZE, PLATEAU_SHARE = 5, 0.9


def paper_level(ink: np.ndarray, lo: float, hi: float):
    """The background's ink level: ``lo`` (the border's median) on even paper, or, under
    uneven light, a plane fitted to the background pixels (those 3 px or more from any
    ink above a quarter of the contrast; dust dropped by a second fit without the worst
    residuals), per pixel."""
    from scipy import ndimage
    h, w = ink.shape
    bg = ~ndimage.binary_dilation(ink >= lo + 0.25 * (hi - lo), iterations=3)
    if bg.sum() < max(0.1 * ink.size, 16):
        return lo
    step = max(1, int(np.sqrt(bg.sum() / 20000)))  # a large photo: a sample of its paper
    yy, xx = np.nonzero(bg[::step, ::step])
    yy, xx = yy * step, xx * step
    v = ink[yy, xx].astype(np.float64)
    A = np.c_[np.ones(len(v)), xx / w, yy / h]
    coef = np.linalg.lstsq(A, v, rcond=None)[0]
    r = np.abs(A @ coef - v)
    keep = r <= max(3 * np.median(r), 1e-3)
    if keep.sum() >= 3:
        coef = np.linalg.lstsq(A[keep], v[keep], rcond=None)[0]
    corners = coef[0] + coef[1] * np.array([0, 1, 0, 1]) + coef[2] * np.array([0, 0, 1, 1])
    if corners.max() - corners.min() < UNEVEN_LIGHT:
        return lo
    gy, gx = np.mgrid[0:h, 0:w]
    return (coef[0] + coef[1] * gx / w + coef[2] * gy / h).astype(np.float32)


def _has_plateau(ink: np.ndarray) -> bool:
    """Whether the ink (paper 0, darkest ink 1) reaches ``PLATEAU_SHARE`` over a
    ``PLATEAU_SIZE``² square somewhere: a stroke wider than its blur, whose darkest level
    is the ink's own, not one dimmed by the blur."""
    from scipy import ndimage
    core = ndimage.minimum_filter(ink, size=PLATEAU_SIZE) >= PLATEAU_SHARE
    return bool(core.any())


def normalise_ink(ink: np.ndarray, path=None) -> np.ndarray:
    """Ink with the background at 0 and full ink at 1, as a black-on-white image has it.

    A faint scan (pencil, a light grey print), ink on grey paper or a photo: its levels
    are stretched so that the darkest ink is full, and the edge (the 0.5 contour) lies
    half-way between paper and ink; under uneven light the paper's level is a plane
    fitted to it (:func:`paper_level`), so the edge is half-way everywhere. A blurred image
    whose strokes are all thinner than the blur only has its background taken off: there
    the blur itself dims the strokes, which the deconvolution of repair and vectorize
    undoes (``trace.blur_target``), so its level is kept; where a stroke is wider than the
    blur (a plateau of ink), the darkest level is full ink and is stretched as in a sharp
    image. An image at full contrast on even paper comes back as it is."""
    lo, hi = ink_levels(ink)
    if lo >= 0.5:  # the border is ink: a polarity forced against it (``--invert``); as is
        return ink
    if hi - lo < MIN_INK_CONTRAST:
        raise ImageError(f"no ink found (the darkest ink is {100 * (hi - lo):.0f} % darker "
                         f"than the background; at least {100 * MIN_INK_CONTRAST:.0f} % "
                         f"is needed)", path)
    border = np.concatenate([ink[0], ink[-1], ink[:, 0], ink[:, -1]])
    if lo <= 0.02 and hi >= 0.98 and np.ptp(border) < UNEVEN_LIGHT:
        return ink  # full contrast on even paper: no plane to fit (0.4 s on a 12 MP scan)
    paper = paper_level(ink, lo, hi)
    if np.ndim(paper) == 0 and lo <= 0.02 and hi >= 0.98:
        return ink
    from glyphvec.geometry.trace import BLURRED_EDGE_PX, edge_width
    flat = ink - paper  # the darkest ink is the same level everywhere, the paper is not
    contrast = np.maximum(hi - paper, MIN_INK_CONTRAST)
    stretched = np.clip(flat / contrast, 0.0, 1.0).astype(np.float32)
    if edge_width(stretched) < BLURRED_EDGE_PX or _has_plateau(stretched):
        return stretched
    return np.clip(flat / np.maximum(1.0 - paper, MIN_INK_CONTRAST), 0.0, 1.0
                   ).astype(np.float32)


def glyph_ink(ink: np.ndarray, threshold: float = INK_THRESHOLD, near: float = NEAR_SHARE
              ) -> tuple[np.ndarray, list[dict]]:
    """The glyph's own ink and what was told from it (specks, dust, a scanner border, a
    stray glyph at the edge), by connected components of the ink (8-connected, at
    ``threshold``): the largest component that does not touch the image's border is the
    glyph (the largest of all when every one does); a component joins it when it is at
    least ``SPECK_SHARE`` of its size and lies within ``near`` (``NEAR_SHARE``) of the
    glyph's size of the ink kept so far (one at the image's edge only if the glyph reaches
    the edge too; ``near=inf``: at any distance, for ink already framed as one glyph).
    Returns the ink with the dropped components cleared (with a pixel around them, their
    anti-aliased rims) and pinholes in the glyph (enclosed background specks) filled, and,
    per dropped component, its box (image pixels) and size."""
    from scipy import ndimage
    mask = ink >= threshold
    lab, n = ndimage.label(mask, structure=np.ones((3, 3), bool))
    if n == 0:
        return ink, []
    sizes = np.bincount(lab.ravel())[1:]
    boxes = ndimage.find_objects(lab)
    h, w = ink.shape

    def at_edge(b) -> bool:  # a component's box (slices) reaches the image's border
        return b[0].start == 0 or b[1].start == 0 or b[0].stop == h or b[1].stop == w
    touches = np.array([at_edge(b) for b in boxes])
    order = np.argsort(-sizes)
    inner = [i for i in order if not touches[i]]
    main = inner[0] if inner and sizes[inner[0]] >= 0.25 * sizes[order[0]] else order[0]
    kept = {int(main)}

    def box(i):
        b = boxes[i]
        return b[1].start, b[0].start, b[1].stop, b[0].stop  # x0, y0, x1, y1

    x0, y0, x1, y1 = box(main)
    grew = True
    while grew:
        grew = False
        span = max(x1 - x0, y1 - y0)
        for i in order:
            if int(i) in kept:
                continue
            bx0, by0, bx1, by1 = box(i)
            gap = max(bx0 - x1, x0 - bx1, by0 - y1, y0 - by1, 0)
            big = sizes[i] >= SPECK_SHARE * sizes[main]
            if touches[i] and not touches[main] and gap > 1:
                continue  # at the image's edge, apart from the glyph: a border, a neighbour
            if big and gap <= near * span:
                kept.add(int(i))
                x0, y0, x1, y1 = min(x0, bx0), min(y0, by0), max(x1, bx1), max(y1, by1)
                grew = True
    drop = [int(i) for i in range(n) if i not in kept]
    out = ink.copy()
    # pinholes: background specks enclosed by the glyph's ink, filled
    holes, m = ndimage.label(~mask)
    if m > 1:
        hsize = np.bincount(holes.ravel())
        hboxes = ndimage.find_objects(holes)
        small = [j + 1 for j in range(m)
                 if hsize[j + 1] < SPECK_SHARE * sizes[main] and not at_edge(hboxes[j])]
        if small:
            out[np.isin(holes, small)] = 1.0
    if not drop:
        return out, []
    gone = np.isin(lab, np.array(drop) + 1)
    near_kept = ndimage.binary_dilation(np.isin(lab, np.array(sorted(kept)) + 1),
                                        iterations=1)
    gone = ndimage.binary_dilation(gone, iterations=1) & ~near_kept
    out[gone] = 0.0
    dropped = [{"box": [int(v) for v in box(i)], "pixels": int(sizes[i])}
               for i in sorted(drop, key=lambda i: -sizes[i])]
    return out, dropped


def load_image(path, res: int = RES, invert: bool | None = None) -> ImageSample:
    """Read an image, bring its levels to black on white (:func:`normalise_ink`) and place
    its ink on the ``res``² canvas."""
    from PIL import Image
    ink, inverted = read_ink(path, invert)
    h, w = ink.shape
    if ink.max() - ink.min() < 1e-3:
        raise ImageError("image is blank (a single colour, no glyph to find)", path)
    ink = normalise_ink(ink, path)
    ink, dropped = glyph_ink(ink)  # the frame comes from the glyph, not from its dirt
    bounds = ink_bounds(ink)
    if bounds is None:  # a blurred hairline keeps its dimmed level: its box from half of it
        bounds = ink_bounds(ink, 0.5 * ink_levels(ink)[1])
    if bounds is None:
        raise ImageError("no ink found (nothing darker than half-way)", path)
    if bounds == (0.0, 0.0, float(w), float(h)) and ink.mean() > 0.95:
        raise ImageError("image is all ink (no background to find a glyph on)", path)
    t = frame_for_bounds(bounds, y_up=False)
    # canvas [0, 1]² in image pixels; pad so the box lies inside, then resample (antialiased)
    inv = t.inverse()
    x0, y0 = inv.dx, inv.dy
    x1, y1 = inv.sx + inv.dx, inv.sy + inv.dy
    pad = int(np.ceil(max(0.0, -x0, -y0, x1 - w, y1 - h))) + 2
    padded = np.pad(ink, pad)
    img = Image.fromarray(padded.astype(np.float32))
    box = (x0 + pad, y0 + pad, x1 + pad, y1 + pad)
    out = img.resize((res, res), Image.Resampling.BOX if (x1 - x0) > res else
                     Image.Resampling.BICUBIC, box=box)
    arr = np.clip(np.asarray(out, dtype=np.float32), 0.0, 1.0)
    return ImageSample(str(path), arr, t, (w, h), inverted, ink, dropped)
