"""CurveSet: closed loops of quadratic Béziers sharing endpoints (docs/design.md, Contracts).

A loop of ``n`` curves has ``2n`` free points: for curve ``i`` its on-curve start ``P_i``
and its control ``Q_i``; its end is ``P_{i+1 mod n}``.  Points are stored as
``(C, 2, 2)`` = (curve, [start, control], xy), in canvas units (unit square, y down).

``CurveSet.draw(pen)`` is the one producer every writer consumes (SVG, UFO, TTF, JSON,
previews), optionally through the inverse of the sample's frame.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from fontTools.pens.transformPen import TransformPen

from glyphvec.geometry.frame import Transform
from glyphvec.geometry.outline import Outline


@dataclass(frozen=True)
class Topology:
    loop_sizes: tuple[int, ...]

    @property
    def n_curves(self) -> int:
        return sum(self.loop_sizes)

    @property
    def n_loops(self) -> int:
        return len(self.loop_sizes)

    def next_index(self) -> np.ndarray:
        """For each curve, the index of the curve whose start is its end."""
        out, base = [], 0
        for n in self.loop_sizes:
            out.extend(base + (i + 1) % n for i in range(n))
            base += n
        return np.array(out, dtype=np.int64)

    def loop_of(self) -> np.ndarray:
        return np.repeat(np.arange(self.n_loops), self.loop_sizes)

    def padded(self, c_max: int) -> tuple[np.ndarray, np.ndarray]:
        """``next`` index and validity mask padded to ``c_max`` curves."""
        nxt = np.arange(c_max, dtype=np.int64)
        nxt[: self.n_curves] = self.next_index()
        mask = np.zeros(c_max, dtype=bool)
        mask[: self.n_curves] = True
        return nxt, mask


def segments_from_points(points, next_idx):
    """(..., C, 2, 2) points + (..., C) next index → (..., C, 3, 2) segments.

    Works on numpy arrays and torch tensors alike (the model uses the torch path)."""
    if isinstance(points, np.ndarray):
        ends = np.take_along_axis(points[..., 0, :], next_idx[..., None], axis=-2)
        return np.concatenate([points, ends[..., None, :]], axis=-2)
    import torch
    idx = next_idx[..., None].expand(*next_idx.shape, 2)
    ends = torch.gather(points[..., 0, :], -2, idx)
    return torch.cat([points, ends[..., None, :]], dim=-2)


@dataclass
class CurveSet:
    """One glyph's predicted (or template) curves."""
    points: np.ndarray  # (C, 2, 2) canvas units
    topology: Topology
    strokes: np.ndarray | None = None  # (C,), loss-only
    transform: Transform | None = None  # source → canvas, of the sample
    character: str | None = None
    template: str | None = None
    origin: np.ndarray | None = None  # (C,) the template curve each curve descends from

    def __post_init__(self):
        self.points = np.asarray(self.points, dtype=np.float64).reshape(-1, 2, 2)
        if len(self.points) != self.topology.n_curves:
            raise ValueError(f"{len(self.points)} curves for topology {self.topology}")
        if self.origin is None:
            self.origin = np.arange(len(self.points))
        self.origin = np.asarray(self.origin, dtype=np.int64)

    def split(self, where: dict[int, float]) -> "CurveSet":
        """Split curves ``{index: t}`` in two at ``t`` (de Casteljau); the halves keep the
        curve's place in its loop and its ``origin``, so correspondence survives."""
        nxt = self.topology.next_index()
        pts, origin, sizes = [], [], []
        base = 0
        for n in self.topology.loop_sizes:
            k = 0
            for i in range(base, base + n):
                p0, q = self.points[i]
                p2 = self.points[nxt[i], 0]
                if i in where:
                    t = float(where[i])
                    qa, qb = p0 + t * (q - p0), q + t * (p2 - q)
                    mid = qa + t * (qb - qa)
                    pts += [[p0, qa], [mid, qb]]
                    origin += [self.origin[i]] * 2
                    k += 2
                else:
                    pts.append([p0, q])
                    origin.append(self.origin[i])
                    k += 1
            sizes.append(k)
            base += n
        return CurveSet(np.array(pts), Topology(tuple(sizes)), None, self.transform,
                        self.character, self.template, np.array(origin))

    @property
    def segments(self) -> np.ndarray:
        return segments_from_points(self.points, self.topology.next_index())

    def loops(self) -> list[np.ndarray]:
        segs, out, base = self.segments, [], 0
        for n in self.topology.loop_sizes:
            out.append(segs[base: base + n])
            base += n
        return out

    def outline(self, space: str = "canvas") -> Outline:
        o = Outline(self.loops())
        if space == "source":
            if self.transform is None:
                raise ValueError("curve set has no frame to map back to source units")
            o = o.transformed(self.transform.inverse())
        return o

    def draw(self, pen, space: str = "canvas") -> None:
        """Draw every loop as a closed contour of quadratic segments.

        ``space="source"`` maps back through the inverse frame (font units or image pixels).
        """
        if space == "source":
            if self.transform is None:
                raise ValueError("curve set has no frame to map back to source units")
            pen = TransformPen(pen, self.transform.inverse().affine())
        for loop in self.loops():
            pen.moveTo(tuple(loop[0, 0]))
            for _, c, e in loop:
                pen.qCurveTo(tuple(c), tuple(e))
            pen.closePath()

    def to_json(self) -> dict:
        d = {
            "character": self.character,
            "template": self.template,
            "loop_sizes": list(self.topology.loop_sizes),
            "origin": [int(o) for o in self.origin],
            "canvas": [_loop_points(lp) for lp in self.loops()],
        }
        if self.transform is not None:
            inv = self.transform.inverse()
            d["source"] = [_loop_points(inv.apply(lp)) for lp in self.loops()]
            d["transform"] = self.transform.to_list()
        if self.strokes is not None:
            d["strokes"] = [round(float(s), 6) for s in self.strokes]
        return d


def _loop_points(loop: np.ndarray) -> list[list[float]]:
    """A loop as its alternating on-curve / control points (2n points)."""
    pts = loop[:, :2].reshape(-1, 2)
    return [[round(float(x), 6), round(float(y), 6)] for x, y in pts]
