"""The outline of a grey glyph image: its 0.5 iso-contour, at sub-pixel precision (for a
blurred image, on its deconvolution: :func:`blur_target`).

An anti-aliased image encodes the edge position within a pixel in its grey levels; a
thresholded mask throws that away.  Marching squares (contourpy) on the ink coverage
recovers the edge as a polyline; its segments (straight lines as degenerate quadratics)
are the refinement target for image inputs, as the font's own outline is for fonts.
"""
from __future__ import annotations

import math

import numpy as np

from glyphvec.constants import RES
from glyphvec.geometry.frame import Transform
from glyphvec.geometry.outline import Outline


def iso_outline(ink: np.ndarray, transform: Transform, level: float = 0.5,
                min_step: float = 0.25 / RES, min_area: float = 0.0) -> Outline:
    """Closed polylines where ``ink`` (H, W) crosses ``level``, mapped by ``transform``
    (image pixels → canvas); vertices closer than ``min_step`` canvas units are merged and
    contours enclosing less than ``min_area`` (canvas units²) dropped (specks, like
    potrace's ``--turdsize``)."""
    import contourpy
    z = np.pad(np.asarray(ink, dtype=np.float64), 1)  # every contour closes inside the pad
    gen = contourpy.contour_generator(z=z, line_type=contourpy.LineType.Separate)
    contours = []
    for line in gen.lines(level):
        pts = transform.apply(np.asarray(line, dtype=np.float64) - 1.0 + 0.5)  # pixel centres
        pts = pts[_spaced(pts.tolist(), min_step)]
        if len(pts) >= 2 and np.hypot(*(pts[-1] - pts[0])) < min_step:
            pts = pts[:-1]  # the closing vertex repeats the first
        if len(pts) < 3:
            continue
        x, y = pts[:, 0], pts[:, 1]
        if min_area and 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) \
                < min_area:
            continue
        a, c = pts, np.roll(pts, -1, axis=0)
        contours.append(np.stack([a, 0.5 * (a + c), c], 1))
    return Outline(contours)


def _spaced(pts: list, min_step: float) -> list[int]:
    """Indices of the vertices kept when each is dropped that lies closer than
    ``min_step`` to the last one kept (the first is kept): one pass over Python floats, as
    a traced picture's contours have thousands of vertices."""
    keep, (lx, ly) = [0], pts[0]
    for i, (x, y) in enumerate(pts[1:], 1):
        if math.hypot(x - lx, y - ly) >= min_step:
            keep.append(i)
            lx, ly = x, y
    return keep


#: an image whose grey edge band is wider than this (pixels) is treated as blurred
BLURRED_EDGE_PX = 2.5
#: deconvolution of a blurred image (:func:`blur_target`): Richardson–Lucy iterations, the
#: blur widths tried (times the estimate of :func:`blur_sigma`) and the grey levels tried
DEBLUR_ITERS = 30
DEBLUR_SIGMA_SCALES = (1.0, 0.85, 0.7, 0.55, 0.4)
DEBLUR_LEVELS = (0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5)


def edge_width(ink: np.ndarray) -> float:
    """The mean width in pixels of the grey band along the image's edges: grey pixels
    (0.05–0.95) per pixel of 0.5 iso-contour; about 1 on a sharp anti-aliased glyph,
    about 7 after a Gaussian blur of radius 2."""
    o = iso_outline(ink, Transform(1.0, 1.0, 0.0, 0.0))
    length = sum(float(np.linalg.norm(c[:, 2] - c[:, 0], axis=1).sum()) for c in o.contours)
    return float(((ink > 0.05) & (ink < 0.95)).sum()) / max(length, 1.0)


def blur_sigma(ink: np.ndarray) -> float:
    """The standard deviation in pixels of a Gaussian blur that would give ``ink`` its
    steepest edges: a blurred step has a peak slope of 1 / (√(2π) σ) (σ² includes the
    1/12 of a pixel's box filter). On a stroke thinner than the blur the slope is lower,
    so σ comes out too large there; :func:`blur_target` tries smaller ones as well."""
    gy, gx = np.gradient(np.asarray(ink, np.float64))
    g = np.hypot(gx, gy)
    edge = g > 0.01
    if not edge.any():
        return 0.0
    m = float(np.percentile(g[edge], 99.5))
    return math.sqrt(max(1.0 / (2 * math.pi * m * m) - 1.0 / 12, 0.0))


def deblur(ink: np.ndarray, sigmas, iters: int = DEBLUR_ITERS) -> np.ndarray:
    """Richardson–Lucy deconvolution of ``ink`` (H, W, in [0, 1]) by a Gaussian of each of
    ``sigmas`` pixels → (len(sigmas), H, W), kept ≤ 1 at every iteration (ink is at most
    full): the blur undone as far as the image allows, so that edges are steep again and
    strokes the blur dimmed regain their full ink."""
    import torch
    from glyphvec.geometry.blur import gaussian
    sigmas = list(np.atleast_1d(np.asarray(sigmas, np.float64)))
    d = torch.tensor(np.asarray(ink, np.float32)).clamp(1e-4, 1.0)[None].repeat(
        len(sigmas), 1, 1)
    u = d.clone()
    for _ in range(iters):
        u = (u * gaussian(d / gaussian(u, sigmas).clamp(min=1e-6), sigmas)).clamp(max=1.0)
    return u.clamp(0, 1).numpy().astype(np.float64)


def blur_target(ink: np.ndarray) -> tuple[np.ndarray, float]:
    """The image and the grey level whose contour is the glyph's edge in ``ink`` (in [0, 1]):
    ``(ink, 0.5)`` for a sharp image; for a blurred one (:func:`edge_width`) the
    deconvolved image (:func:`deblur`) and level that best explain it: each candidate (σ
    from :func:`blur_sigma` times each of ``DEBLUR_SIGMA_SCALES``, each level of
    ``DEBLUR_LEVELS``) has its contour rendered, blurred by its σ and compared with the
    image, and the closest wins. A thin stroke, dimmed below 0.5 by the blur, comes back at
    its width, and corners the blur rounded come back sharp (docs/repair.md has the
    measurements)."""
    if edge_width(despeckle(ink)) < BLURRED_EDGE_PX:  # the median: noise is not blur
        return ink, 0.5
    ink = np.asarray(ink, np.float64)
    s0 = blur_sigma(ink)
    if s0 <= 0:
        return ink, 0.5
    import torch
    from glyphvec.geometry.blur import gaussian
    h, w = ink.shape
    from glyphvec.geometry.raster import coverage_on
    px = Transform(1.0, 1.0, 0.0, 0.0)  # contours in image pixels: rendered as they are
    sigmas = [s0 * f for f in DEBLUR_SIGMA_SCALES]
    target = torch.tensor(ink, dtype=torch.float32)
    best = (float("inf"), ink, 0.5)
    for sigma, u in zip(sigmas, deblur(ink, sigmas)):
        levels, renders = [], []
        for level in DEBLUR_LEVELS:
            o = iso_outline(u, px, level)
            if o.contours:
                levels.append(level)
                renders.append(coverage_on(o, px, h, w))
        if not levels:
            continue
        model = gaussian(torch.tensor(np.stack(renders), dtype=torch.float32),
                         [sigma] * len(levels))
        err = ((model - target[None]) ** 2).mean((1, 2))
        k = int(torch.argmin(err))
        if float(err[k]) < best[0]:
            best = (float(err[k]), u, levels[k])
    return best[1], best[2]


#: :func:`fill_gaps`: missing ink is where the prior has ink, the image has none, and a disk
#: of this radius (pixels at 128²) fits; thinner disagreements are the prior's own misfit
GAP_RADIUS_PX = 2.5
#: ... and the filled region reaches this much further (pixels at 128²): to the rims, and
#: into the corners of a square gap ((√2 − 1) × the radius from the erosion's rounded
#: ones); the value was chosen on the repair bench (docs/repair.md: radius and growth)
GAP_GROW_PX = 1.1


def fill_gaps(edge: np.ndarray, level: float, prior: np.ndarray, px: float = 1.0,
              radius_px: float | None = None, grow_px: float | None = None) -> np.ndarray:
    """``edge`` (an image's ink, or its deconvolution, whose ``level`` contour is the
    glyph's edge) with the prior's ink ``prior`` (coverage in [0, 1] on the same grid) put
    in where ink is missing: where the prior has ink and the image none, in a region wide
    enough to hold a disk of ``radius_px`` (an erased blob, a cut through a stroke), and
    ``grow_px`` beyond it. Narrower disagreements (the prior a pixel or two off along an
    edge) are left to the image, and where nothing is missing ``edge`` itself comes back.
    ``px``: image pixels per pixel at 128²; the sizes default to ``GAP_RADIUS_PX`` and
    ``GAP_GROW_PX`` as they are when called.

    Repair refines the curves against the contour of the result, so the rims of a gap pull
    nothing and the prior's shape stands where the image has nothing to say
    (docs/repair.md)."""
    from scipy import ndimage
    radius_px = GAP_RADIUS_PX if radius_px is None else radius_px
    grow_px = GAP_GROW_PX if grow_px is None else grow_px
    e = np.asarray(edge, np.float64)
    prior = np.asarray(prior, np.float64)
    miss = (prior > 0.5) & (e < level)
    if not miss.any():
        return edge  # nothing missing: ``edge`` itself, as given
    # erosion by a disk of radius r: what lies further than r from every other pixel
    inner = ndimage.distance_transform_edt(np.pad(miss, 1))[1:-1, 1:-1] > radius_px * px
    if not inner.any():
        return edge
    region = ndimage.distance_transform_edt(~inner) <= (radius_px + grow_px) * px
    return np.where(region, np.maximum(e, prior), e)


def despeckle(raster) -> np.ndarray:
    """A 3×3 median of a uint8 raster (or of ink in [0, 1], returned as such): removes
    isolated noise pixels, keeps strokes wider than a pixel."""
    from PIL import Image, ImageFilter
    a = np.asarray(raster)
    if a.dtype == np.uint8:
        return np.asarray(Image.fromarray(a).filter(ImageFilter.MedianFilter(3)))
    u8 = np.clip(np.rint(a * 255), 0, 255).astype(np.uint8)
    return np.asarray(Image.fromarray(u8).filter(ImageFilter.MedianFilter(3)),
                      np.float32) / 255
