"""Templates: per-character curve topology and initial placement (paper §5.1).

One JSON file per template in ``glyphvec/data/templates/`` (schema in ``docs/templates.md``).  Templates
are made by ``fit_template`` from a clean reference glyph, not typed in: the glyph's
contours become loops (largest first, then top to bottom), each split into its number of
curves at equal arc length, starting from its top-left-most point, with each curve's
control point fitted by least squares.  Nothing assumes 26 letters: any character with an
outline and any topology (``15,4,4``) can be fitted.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from glyphvec.errors import GlyphvecError
from glyphvec.geometry.curves import CurveSet, Topology
from glyphvec.geometry.outline import Outline, eval_quad, sample_segments, segment_lengths

FORMAT = "glyphvec-template/1"
FIRST_LOOP, OTHER_LOOP = 15, 4
#: Topology by number of loops (docs/design.md, Contracts): 15 curves on the first loop, 4 on others.
LOOPS = {"B": 3, **{c: 2 for c in "ADOPQR"}}
SIMPLE = ("simple-1", "simple-2", "simple-3")


@dataclass
class Template:
    name: str
    character: str | None
    kind: str  # "letter" or "simple"
    curves: CurveSet
    source: dict

    @property
    def topology(self) -> Topology:
        return self.curves.topology

    def to_json(self) -> dict:
        loops = []
        for loop in self.curves.loops():
            pts = loop[:, :2].reshape(-1, 2)
            loops.append({"curves": len(loop),
                          "points": [[round(float(x), 5), round(float(y), 5)] for x, y in pts]})
        return {"format": FORMAT, "name": self.name, "character": self.character,
                "kind": self.kind, "loops": loops, "source": self.source}

    @classmethod
    def from_json(cls, d: dict, where: str = "template") -> "Template":
        if d.get("format") != FORMAT:
            raise GlyphvecError(f"{where}: not a {FORMAT} file")
        sizes, pts = [], []
        for lp in d["loops"]:
            n = int(lp["curves"])
            p = np.asarray(lp["points"], dtype=np.float64)
            if p.shape != (2 * n, 2) or not np.isfinite(p).all():
                raise GlyphvecError(f"{where}: loop needs {2 * n} finite points, got {p.shape}")
            sizes.append(n)
            pts.append(p.reshape(n, 2, 2))
        cs = CurveSet(np.concatenate(pts, 0), Topology(tuple(sizes)),
                      character=d.get("character"), template=d["name"])
        return cls(d["name"], d.get("character"), d.get("kind", "letter"), cs,
                   d.get("source", {}))


def default_topology(char: str) -> tuple[int, ...]:
    n = LOOPS.get(char, 1)
    return (FIRST_LOOP,) + (OTHER_LOOP,) * (n - 1)


def template_dir() -> Path:
    """The package's ``data/templates/`` folder (the checkout's own in an editable install,
    the installed copy otherwise): data, not a module, so no import can shadow it."""
    from importlib import resources
    return Path(str(resources.files("glyphvec").joinpath("data", "templates")))


def template_file_name(name: str) -> str:
    """A safe file name for a template name (any character: by code point)."""
    if len(name) == 1:
        return f"U+{ord(name):04X}.json"
    safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in name)
    return f"{safe}.json"


def load_templates(directory: Path | None = None) -> dict[str, Template]:
    directory = Path(directory) if directory else template_dir()
    out = {}
    for f in sorted(directory.glob("*.json")):
        t = Template.from_json(json.loads(f.read_text("utf-8")), str(f))
        out[t.name] = t
    return out


def letter_templates(directory: Path | None = None) -> dict[str, Template]:
    return {t.character: t for t in load_templates(directory).values()
            if t.kind == "letter" and t.character}


def simple_for(t: Template, templates: dict[str, Template]) -> Template:
    """The simple template with the same number of loops."""
    return templates[f"simple-{t.topology.n_loops}"]


def save_template(t: Template, directory: Path) -> Path:
    from glyphvec.files import atomic_write_text
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / template_file_name(t.name)
    atomic_write_text(path, json.dumps(t.to_json(), indent=1) + "\n")
    return path


# -- fitting ---------------------------------------------------------------------------
def order_contours(contours: list[np.ndarray]) -> list[np.ndarray]:
    """Largest contour (by |area|) first, the rest top to bottom, then left to right."""
    def area(c):
        return abs(Outline([c]).signed_areas()[0])
    cs = sorted(contours, key=area, reverse=True)
    if len(cs) <= 1:
        return cs
    first, rest = cs[0], cs[1:]
    rest.sort(key=lambda c: (round(float(c[:, 0, 1].mean()), 3), float(c[:, 0, 0].mean())))
    return [first] + rest


def _corners(contour: np.ndarray, min_turn_deg: float = 35.0) -> list[tuple[int, float]]:
    """Segment joints where the tangent turns by more than ``min_turn_deg``: (index, turn)."""
    out = []
    n = len(contour)
    for i in range(n):
        prev, cur = contour[i - 1], contour[i]
        tin = prev[2] - prev[1] if not np.allclose(prev[2], prev[1]) else prev[2] - prev[0]
        tout = cur[1] - cur[0] if not np.allclose(cur[1], cur[0]) else cur[2] - cur[0]
        a, b = np.linalg.norm(tin), np.linalg.norm(tout)
        if a == 0 or b == 0:
            continue
        cosang = float(np.clip(np.dot(tin, tout) / (a * b), -1, 1))
        turn = np.degrees(np.arccos(cosang))
        if turn > min_turn_deg:
            out.append((i, turn))
    return out


def _split_params(contour: np.ndarray, n: int) -> np.ndarray:
    """Arc-length positions (in [0, L)) of ``n`` split points: at the sharpest corners first,
    the rest spread over the arcs between them in proportion to their length."""
    seglen = segment_lengths(contour)
    start = np.concatenate([[0], np.cumsum(seglen)[:-1]])
    L = float(seglen.sum())
    corners = sorted(_corners(contour), key=lambda c: -c[1])[:n]
    pos = sorted(float(start[i]) for i, _ in corners)
    if not pos:
        pos = [0.0]
    # distribute the remaining splits over the gaps, largest remainder first
    gaps = [((pos[(k + 1) % len(pos)] - pos[k]) % L) or L for k in range(len(pos))]
    extra = n - len(pos)
    share = np.array(gaps) / L * extra
    alloc = np.floor(share).astype(int)
    for k in np.argsort(-(share - alloc))[: extra - int(alloc.sum())]:
        alloc[k] += 1
    out = []
    for k, p0 in enumerate(pos):
        m = alloc[k] + 1
        out.extend((p0 + gaps[k] * j / m) % L for j in range(m))
    return np.sort(np.array(out))


def fit_loop(contour: np.ndarray, n: int, samples_per_curve: int = 64) -> np.ndarray:
    """Fit ``n`` quadratics to one closed contour (canvas units) → (n, 2, 2).

    On-curve points go to the contour's corners first (so corners stay sharp), then evenly
    by arc length; the loop starts at its top-left-most split point so templates are made
    the same way for every glyph; each control point is fitted by least squares.
    """
    m = 4096
    pts = sample_segments(contour, m)  # evenly by arc length, from the contour start
    L = float(segment_lengths(contour).sum())
    # sample_segments places point k at arc (k + 0.5) * L / m: corners sit at segment starts
    splits = _split_params(contour, n)
    idx = np.clip(np.round(splits / L * m - 0.5).astype(int), 0, m - 1)
    idx = np.unique(idx)
    while len(idx) < n:  # pathological: fall back to even splits
        idx = np.unique(np.round(np.arange(n) * m / n).astype(int))
    split_pts = pts[idx]
    k0 = int(np.argmin(split_pts[:, 0] + split_pts[:, 1]))
    idx = np.roll(idx, -k0)
    out = np.zeros((n, 2, 2))
    for i in range(n):
        a, b = idx[i], idx[(i + 1) % n]
        q = pts[a: b + 1] if b > a else np.concatenate([pts[a:], pts[: b + 1]])
        p0, p2 = q[0], q[-1]
        chord = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))])
        t = chord / chord[-1] if chord[-1] > 0 else np.linspace(0, 1, len(q))
        w = 2 * (1 - t) * t
        r = q - ((1 - t) ** 2)[:, None] * p0 - (t ** 2)[:, None] * p2
        den = float((w * w).sum())
        p1 = (w[:, None] * r).sum(0) / den if den > 0 else (p0 + p2) / 2
        out[i, 0], out[i, 1] = p0, p1
    return out


def fit_template(outline_canvas: Outline, topology: tuple[int, ...], name: str,
                 character: str | None, source: dict) -> Template:
    """Fit a topology to a glyph outline already placed on the canvas."""
    contours = order_contours(outline_canvas.contours)
    if len(contours) < len(topology):
        raise GlyphvecError(f"glyph has {len(contours)} contours; topology "
                         f"{','.join(map(str, topology))} needs {len(topology)}")
    loops = [fit_loop(c, n) for c, n in zip(contours, topology)]
    cs = CurveSet(np.concatenate(loops, 0), Topology(tuple(topology)), character=character,
                  template=name)
    return Template(name, character, "letter", cs, source)


def simple_template(n_loops: int) -> Template:
    """The paper's simple templates: a ring of 15 curves, with 4-curve loops inside."""
    def circle(cx, cy, r, n, phase=-np.pi * 3 / 4):
        a = phase + 2 * np.pi * np.arange(n) / n
        half = np.pi / n
        starts = np.stack([cx + r * np.cos(a), cy + r * np.sin(a)], -1)
        rc = r / np.cos(half)  # control at the tangent intersection: close to a circle
        ctrl = np.stack([cx + rc * np.cos(a + half), cy + rc * np.sin(a + half)], -1)
        return np.stack([starts, ctrl], 1)
    loops = [circle(0.5, 0.5, 0.4, FIRST_LOOP)]
    centres = {1: [], 2: [(0.5, 0.5)], 3: [(0.5, 0.33), (0.5, 0.67)]}[n_loops]
    r = 0.15 if n_loops == 2 else 0.1
    loops += [circle(cx, cy, r, OTHER_LOOP) for cx, cy in centres]
    # inner loops run the other way round, as counters do
    loops = [loops[0]] + [_reverse_loop(lp) for lp in loops[1:]]
    sizes = (FIRST_LOOP,) + (OTHER_LOOP,) * (n_loops - 1)
    name = f"simple-{n_loops}"
    cs = CurveSet(np.concatenate(loops, 0), Topology(sizes), template=name)
    return Template(name, None, "simple", cs, {"generator": "glyphvec templates simple"})


def _reverse_loop(lp: np.ndarray) -> np.ndarray:
    """Reverse a loop given as (n, [start, control]): curve i (P_i → P_{i+1}, control Q_i)
    becomes P_{i+1} → P_i with the same control."""
    n = len(lp)
    starts, ctrls = lp[:, 0], lp[:, 1]
    new = np.zeros_like(lp)
    for j in range(n):
        i = n - 1 - j
        new[j, 0] = starts[(i + 1) % n]
        new[j, 1] = ctrls[i]
    return new


def template_error(t: Template, outline_canvas: Outline, n: int = 4000) -> float:
    """Mean symmetric sample distance (canvas units) between template and glyph."""
    a = sample_segments(t.curves.segments, n)
    b = outline_canvas.sample(n)
    d = np.sqrt(((a[:, None] - b[None]) ** 2).sum(-1))
    return float(d.min(1).mean() + d.min(0).mean())


__all__ = ["Template", "fit_template", "simple_template", "load_templates",
           "letter_templates", "default_topology", "eval_quad"]
