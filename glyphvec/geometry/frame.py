"""The canvas frame of docs/design.md, Contracts.

The canvas is the unit square, y down; rasters put ``res`` pixels on a side, pixel
``(i, j)`` covering ``[j/res, (j+1)/res] x [i/res, (i+1)/res]``.  A glyph is placed by its
outline's bounding box: the longest side becomes ``FILL`` (0.8) of the canvas, centred.

``Transform`` maps source coordinates (font units, y up; or image pixels, y down) to canvas
coordinates by ``x' = sx*x + dx, y' = sy*y + dy`` (``sy < 0`` flips a y-up source).  It is
stored with every sample so exports can apply ``inverse``.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

#: The placement policy: a recorded config field.  Datasets and checkpoints store it and
#: refuse a mismatch, because changing it changes what the model sees.
PLACEMENT = {"policy": "bbox-longest-side", "fill": 0.8, "centred": True}
FILL = PLACEMENT["fill"]


@dataclass(frozen=True)
class Transform:
    sx: float
    sy: float
    dx: float
    dy: float

    def apply(self, pts):
        """Map an ``(..., 2)`` array of source points to the canvas."""
        pts = np.asarray(pts, dtype=np.float64)
        return np.stack([pts[..., 0] * self.sx + self.dx, pts[..., 1] * self.sy + self.dy], -1)

    def inverse_apply(self, pts):
        """Map an ``(..., 2)`` array of canvas points back to source coordinates."""
        pts = np.asarray(pts, dtype=np.float64)
        return np.stack([(pts[..., 0] - self.dx) / self.sx, (pts[..., 1] - self.dy) / self.sy], -1)

    def inverse(self) -> "Transform":
        return Transform(1.0 / self.sx, 1.0 / self.sy, -self.dx / self.sx, -self.dy / self.sy)

    def then(self, other: "Transform") -> "Transform":
        """``other(self(p))``."""
        return Transform(self.sx * other.sx, self.sy * other.sy,
                         self.dx * other.sx + other.dx, self.dy * other.sy + other.dy)

    def affine(self) -> tuple[float, float, float, float, float, float]:
        """The 6-tuple of ``fontTools.misc.transform.Transform`` / ``TransformPen``."""
        return (self.sx, 0.0, 0.0, self.sy, self.dx, self.dy)

    def to_list(self) -> list[float]:
        return [self.sx, self.sy, self.dx, self.dy]

    @classmethod
    def from_list(cls, v) -> "Transform":
        sx, sy, dx, dy = (float(x) for x in v)
        return cls(sx, sy, dx, dy)

    def as_dict(self) -> dict:
        return asdict(self)


def frame_for_bounds(bounds, y_up: bool = True, fill: float = FILL) -> Transform:
    """The transform placing ``bounds = (xmin, ymin, xmax, ymax)`` on the canvas.

    ``y_up`` for font units (the canvas is y down), ``False`` for image pixels.
    """
    xmin, ymin, xmax, ymax = (float(v) for v in bounds)
    w, h = xmax - xmin, ymax - ymin
    side = max(w, h)
    if not np.isfinite(side) or side <= 0:
        raise ValueError("degenerate bounding box")
    s = fill / side
    cx, cy = (xmin + xmax) / 2, (ymin + ymax) / 2
    sy = -s if y_up else s
    return Transform(s, sy, 0.5 - s * cx, 0.5 - sy * cy)


def pixel_grid(res: int, dtype=np.float32) -> np.ndarray:
    """Canvas coordinates of the pixel centres of a ``res``² raster, ``(res*res, 2)``,
    row-major (row = y)."""
    c = (np.arange(res, dtype=np.float64) + 0.5) / res
    yy, xx = np.meshgrid(c, c, indexing="ij")
    return np.stack([xx.ravel(), yy.ravel()], -1).astype(dtype)
