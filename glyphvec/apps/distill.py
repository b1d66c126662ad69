"""Self-distillation targets (``glyphvec dataset distill DATA/ --name NAME``): the training
glyphs' curves as the clean refinement makes them from a model's prediction
(:func:`glyphvec.apps.refine.refine_clean`: the template's curves, in order, on the glyph's
own outline), stored beside the dataset for a point loss in training (``glyphvec train
--distill NAME``).  No label is added: the targets come from the fonts' outlines.

Layout: ``DATA/distill/NAME/`` holds ``points.npy`` (G, C, 2, 2) float32, one row per
dataset row (all shards, global order), the curves padded to the model's ``max_curves``;
``valid.npy`` (G,) bool, true where a row was distilled and its refined curves kept the
template's topology (a glyph whose loops were added or dropped has no target); and
``meta.json`` (format, the model's file and SHA-256, the rows asked for and done).  The
folder is written whole under a temporary name; running again with the same name and model
is a no-op, with another model an error (choose another name).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from glyphvec.errors import GlyphvecError

FORMAT = "glyphvec-distill/1"


def distill_dataset(pred, data_path: Path, name: str, limit: int | None = None,
                    split: str = "train", progress=None) -> dict:
    """Distill the first ``limit`` rows of ``split`` (all when None), face by face."""
    from glyphvec.apps.refine import refine_clean
    from glyphvec.files import atomic_dir, sha256_file
    from glyphvec.inputs.canvas import sample_glyph
    from glyphvec.inputs.fonts import FontSource
    from glyphvec.model.dataset import GlyphData
    data = GlyphData(Path(data_path), split)
    out = Path(data_path) / "distill" / name
    model_sha = sha256_file(pred.path) if getattr(pred, "path", None) else ""
    if (out / "meta.json").exists():
        meta = json.loads((out / "meta.json").read_text())
        if meta.get("model_sha256") != model_sha:
            raise GlyphvecError(f"distill set {name!r} was made with another model; choose "
                                f"another --name", data_path)
        return meta
    total = sum(len(sh["letter"]) for sh in data.shards)
    c_max = pred.model.cfg.max_curves
    points = np.zeros((total, c_max, 2, 2), np.float32)
    valid = np.zeros(total, bool)
    rows = data.rows[:limit] if limit else data.rows
    by_face: dict[int, list[int]] = {}
    for i in range(len(rows)):
        g = int(rows[i])
        k = int(np.searchsorted(data.offsets, g, side="right") - 1)
        face = int(data.shards[k]["face"][g - int(data.offsets[k])])
        by_face.setdefault(face, []).append(i)
    done = kept = 0
    for face, items in by_face.items():
        if progress:
            progress(len(items))
        ref = data.faces[face]
        try:
            src = FontSource(ref["file"], ref.get("face_index", 0), ref.get("location") or None)
        except GlyphvecError:
            continue  # the corpus moved or lacks the file: no target for its rows
        samples, which = [], []
        for i in items:
            ch = data.alphabet[int(data.get(i)["letter"])]
            try:
                samples.append(sample_glyph(src.glyph(ch)))
                which.append(i)
            except GlyphvecError:
                pass
        if not samples:
            continue
        curves = pred.curves([s.raster for s in samples], [s.char for s in samples],
                             [s.transform for s in samples])
        refined = refine_clean(curves, [s.outline for s in samples])
        for i, s, c0, cs in zip(which, samples, curves, refined):
            done += 1
            if cs.topology != c0.topology:
                continue
            g = int(rows[i])
            points[g, :cs.topology.n_curves] = cs.points
            valid[g] = True
            kept += 1
    meta = {"format": FORMAT, "model": Path(pred.path).name if getattr(pred, "path", None)
            else "", "model_sha256": model_sha, "split": split, "rows_asked": int(len(rows)),
            "rows_done": done, "rows_kept": kept}
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_dir(out) as tmp:
        np.save(tmp / "points.npy", points)
        np.save(tmp / "valid.npy", valid)
        (tmp / "meta.json").write_text(json.dumps(meta, indent=1))
    return meta
