"""Inference: rasters + letters → CurveSets, with the shipped default model or ``--model``."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from glyphvec.constants import SHIFTS
from glyphvec.geometry.curves import CurveSet, Topology

DEFAULT_MODEL = Path(__file__).resolve().parent.parent / "weights" / "default.safetensors"


def shifted(r: np.ndarray, dx: int, dy: int) -> np.ndarray:
    """``r`` (..., H, W) moved ``dx`` pixels along x (columns) and ``dy`` along y (rows),
    background (0) coming in at the edges; nothing wraps around."""
    out = np.zeros_like(r)
    H, W = r.shape[-2:]
    out[..., max(dy, 0): H + min(dy, 0), max(dx, 0): W + min(dx, 0)] = \
        r[..., max(-dy, 0): H + min(-dy, 0), max(-dx, 0): W + min(-dx, 0)]
    return out


def loop_sizes_from_next(nxt: np.ndarray, mask: np.ndarray) -> tuple[int, ...]:
    sizes, start = [], 0
    for i in range(int(mask.sum())):
        if nxt[i] <= i:  # the curve closing its loop points back to the loop's start
            sizes.append(i - start + 1)
            start = i + 1
    return tuple(sizes)


class Predictor:
    def __init__(self, model_path=None, device: str = "auto", batch: int = 64,
                 shifts: int = 1):
        import torch
        from glyphvec.errors import GlyphvecError
        if shifts not in SHIFTS:
            raise ValueError(f"shifts must be one of {sorted(SHIFTS)}, not {shifts}")
        self.shifts = shifts
        from glyphvec.model.network import load_weights
        from glyphvec.model.network import pick_device
        path = Path(model_path) if model_path else DEFAULT_MODEL
        if not path.exists():
            raise GlyphvecError("model file not found" + (
                "; this glyphvec has no default model yet: train one with glyphvec train "
                "and pass --model RUN/model.safetensors" if model_path is None else ""), path)
        self.device = pick_device(device)
        self.model = load_weights(path, self.device)
        self.path = path
        self.batch = batch
        self.alphabet = self.model.cfg.alphabet
        self.torch = torch
        nxt = self.model.tpl_next.cpu().numpy()
        mask = self.model.tpl_mask.cpu().numpy()
        self.topologies = {ch: Topology(loop_sizes_from_next(nxt[i], mask[i]))
                           for i, ch in enumerate(self.alphabet)}

    def identity(self) -> dict:
        """How an output names the model that made it: the file's name and SHA-256 (not
        where it lies on this machine), and ``shifts`` when the network ran on more than the
        picture as it is."""
        if not hasattr(self, "_sha256"):
            from glyphvec.files import sha256_file
            self._sha256 = sha256_file(self.path)
        return {"model": self.path.name, "model_sha256": self._sha256,
                **({"shifts": self.shifts} if self.shifts > 1 else {})}

    def has(self, ch: str) -> bool:
        return ch in self.alphabet

    def predict(self, rasters: list[np.ndarray], letters: list[str],
                local: bool = True) -> list[dict]:
        """``rasters``: (R, R) uint8 ink or float [0, 1]; returns points/strokes per glyph
        (``local=False``: without the model's local correction, if it has one), the mean
        over the predictor's ``shifts`` of the picture (:data:`SHIFTS`)."""
        torch = self.torch
        out = []
        for lo in range(0, len(rasters), self.batch):
            r = np.stack([np.asarray(x, dtype=np.float32) / (255.0 if np.asarray(x).dtype ==
                                                             np.uint8 else 1.0)
                          for x in rasters[lo: lo + self.batch]])
            li = torch.tensor([self.alphabet.index(c) for c in letters[lo: lo + self.batch]])
            moves = SHIFTS[self.shifts]
            pts = st = 0.0
            for dx, dy in moves:
                p, s = self.moved_back(r, li, local, dx, dy)
                pts, st = pts + p, st + s
            pts, st = pts / len(moves), st / len(moves)
            for j, ch in enumerate(letters[lo: lo + self.batch]):
                n = self.topologies[ch].n_curves
                out.append({"points": pts[j, :n], "strokes": st[j, :n]})
        return out

    def moved_back(self, r: np.ndarray, li, local: bool, dx: int, dy: int):
        """The network's points and strokes (float64 arrays) for the rasters ``r`` (B, R, R)
        moved by (``dx``, ``dy``) pixels, the points moved back onto ``r``'s canvas."""
        torch = self.torch
        R = r.shape[-1]
        x = shifted(r, dx, dy) if dx or dy else r
        with torch.no_grad():
            o = self.model(torch.from_numpy(x)[:, None].to(self.device),
                           li.to(self.device), local=local)
        pts = o["points"].cpu().numpy().astype(np.float64)
        pts = pts - np.array([dx, dy], np.float64) / R
        return pts, o["strokes"].cpu().numpy().astype(np.float64)

    def recognise(self, rasters) -> list[tuple[str, float]]:
        """The letter of each raster by the model's classifier, with its probability."""
        from glyphvec.errors import GlyphvecError
        if self.model.classifier is None:
            raise GlyphvecError("this model has no letter classifier; pass --letter",
                                self.path)
        torch = self.torch
        r = np.stack([np.asarray(x, dtype=np.float32) / (255.0 if np.asarray(x).dtype ==
                                                         np.uint8 else 1.0) for x in rasters])
        with torch.no_grad():
            p = self.model.recognise(torch.from_numpy(r)[:, None].to(self.device)).cpu()
        conf, idx = p.max(1)
        return [(self.alphabet[int(i)], float(c)) for i, c in zip(idx, conf)]

    def curves(self, rasters, letters, transforms, local: bool = True) -> list[CurveSet]:
        res = self.predict(rasters, letters, local)
        return [CurveSet(r["points"], self.topologies[ch], r["strokes"], t, ch, ch)
                for r, ch, t in zip(res, letters, transforms)]
