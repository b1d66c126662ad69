"""Self-distillation targets (``glyphvec dataset distill DATA/ --name NAME``): the training
glyphs' curves refined from a model's prediction against the glyph's own outline, stored
beside the dataset for a point loss in training (``glyphvec train --distill NAME``).  No
label is added: the targets come from the fonts' outlines.

Two refiners (``--refiner``):

- ``clean`` (the default): :func:`glyphvec.apps.refine.refine_clean`, the template's curves,
  in order, fitted to the outline by correspondence (corners on points, straight edges
  straight).  It places the points along the outline afresh, so a target can be the
  network's shape drawn with its points slid along it (docs/training.md, lever (a)).
- ``gradient``: the surface loss's gradient refinement (:func:`glyphvec.apps.refine.refine_points`,
  ``vectorize``'s default settings) from the network's own points, which moves them onto
  the outline from where the network put them (sliding them along it half as far as the
  clean refinement places them afresh, measured: docs/training.md).  A glyph is kept where
  the refined loss is within :data:`glyphvec.apps.refine.RETRY_LOSS`, clean or not: on the
  corpus the network's own curves fold or cross for half the training glyphs and more
  (serif and script faces), and keeping only clean refinements kept 526 of the first 7,800
  rows (docs/training.md).  The topology is the template's by construction.

``meta.json``'s ``rows_clean`` counts the kept targets that are clean outlines
(:mod:`glyphvec.geometry.structure`), for both refiners (None for a set resumed from a
partial set saved before the count).

Layout: ``DATA/distill/NAME/`` holds ``points.npy`` (G, C, 2, 2) float32, one row per
dataset row (all shards, global order), the curves padded to the model's ``max_curves``;
``valid.npy`` (G,) bool, true where a row was distilled and its refined curves kept the
template's topology (a glyph whose loops were added or dropped has no target); and
``meta.json`` (format, the model's file and SHA-256, the refiner, the rows asked for, done,
kept and clean).  The folder is written whole under a temporary name; running again with
the same name, model and refiner is a no-op, with another model or refiner an error (choose
another name).

Resumable: every ``save_every`` faces the work so far is saved to ``DATA/distill/.NAME.partial/``
(the same arrays and ``state.json``: the faces done, the model's SHA-256, the split, limit
and refiner); a run stopped part way (Ctrl-C, a kill, the machine going away) and started
again with the same name, model, limit and refiner goes on from there, and the finished set
is the same as one made in one go.  Another model, limit or refiner against a partial set
is an error.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from glyphvec.errors import GlyphvecError

FORMAT = "glyphvec-distill/1"
REFINERS = ("clean", "gradient")


def _gradient_targets(curves, outlines) -> list:
    """Each glyph's curves refined by the surface loss from where the network put them, or
    None where the refinement ended far from the outline."""
    from glyphvec.apps.refine import RETRY_LOSS, RefineConfig, _pack, refine_points
    from glyphvec.geometry.curves import CurveSet
    pts, nxt, mask = _pack(curves)
    out, loss = refine_points(pts, nxt, mask, outlines, RefineConfig(), return_loss=True)
    return [CurveSet(out[i, :cs.topology.n_curves], cs.topology, None, cs.transform,
                     cs.character, cs.template, cs.origin) if loss[i] <= RETRY_LOSS else None
            for i, cs in enumerate(curves)]


def _save_partial(part: Path, points, valid, state: dict) -> None:
    """The work so far, each file replaced whole (a stop mid-write keeps the last save)."""
    from glyphvec.files import atomic_path, atomic_write_text
    for n, a in (("points", points), ("valid", valid)):
        with atomic_path(part / f"{n}.npy", ".npy") as tmp:
            np.save(tmp, a)
    # the state last: it names only faces whose rows are in the arrays saved above
    atomic_write_text(part / "state.json", json.dumps(state))


def distill_dataset(pred, data_path: Path, name: str, limit: int | None = None,
                    split: str = "train", progress=None, save_every: int = 25,
                    refiner: str = "clean") -> dict:
    """Distill the first ``limit`` rows of ``split`` (all when None) with ``refiner``
    (:data:`REFINERS`), face by face, going on from a partial set of the same name, model,
    limit and refiner if one was left."""
    if refiner not in REFINERS:
        raise ValueError(f"refiner {refiner!r}: not one of {REFINERS}")
    import shutil
    from glyphvec.apps.refine import refine_clean
    from glyphvec.files import atomic_dir, sha256_file
    from glyphvec.geometry.structure import problems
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
        if meta.get("refiner", "clean") != refiner:  # sets before --refiner were clean
            raise GlyphvecError(f"distill set {name!r} was made with --refiner "
                                f"{meta.get('refiner', 'clean')}; choose another --name",
                                data_path)
        return meta
    total = sum(len(sh["letter"]) for sh in data.shards)
    c_max = pred.model.cfg.max_curves
    points = np.zeros((total, c_max, 2, 2), np.float32)
    valid = np.zeros(total, bool)
    rows = data.rows[:limit] if limit else data.rows
    part = Path(data_path) / "distill" / f".{name}.partial"
    key = {"model_sha256": model_sha, "split": split, "limit": limit, "refiner": refiner}
    state = {**key, "faces_done": [], "done": 0, "clean": 0}
    if (part / "state.json").exists():
        try:
            old = json.loads((part / "state.json").read_text())
            arrays = np.load(part / "points.npy"), np.load(part / "valid.npy")
        except (OSError, ValueError) as e:
            raise GlyphvecError(f"partial distill set {name!r} is unreadable ({e}); remove "
                                f"{part} to start again", data_path) from None
        old.setdefault("refiner", "clean")  # partial sets before --refiner
        if {k: old.get(k) for k in key} != key:
            raise GlyphvecError(f"partial distill set {name!r} was started with another "
                                f"model, --limit or --refiner; remove {part} or choose "
                                f"another --name", data_path)
        if arrays[0].shape == points.shape and arrays[1].shape == valid.shape:
            points, valid, state = arrays[0], arrays[1], old
    done_faces = set(state["faces_done"])
    by_face: dict[int, list[int]] = {}
    for i in range(len(rows)):
        g = int(rows[i])
        k = int(np.searchsorted(data.offsets, g, side="right") - 1)
        face = int(data.shards[k]["face"][g - int(data.offsets[k])])
        by_face.setdefault(face, []).append(i)
    done, kept = state["done"], int(valid.sum())  # a row is valid where it was kept
    clean = state.get("clean")  # None: a partial set from before the count, not known
    since = 0
    for face, items in by_face.items():
        if since >= save_every:  # every face before this one is whole in the arrays
            state.update(done=done, clean=clean, faces_done=sorted(done_faces))
            _save_partial(part, points, valid, state)
            since = 0
        if progress:
            progress(len(items))
        if face in done_faces:
            continue
        since += 1
        done_faces.add(face)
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
                             [s.transform for s in samples], False)  # refined: polishes()
        outlines = [s.outline for s in samples]
        refined = (refine_clean(curves, outlines) if refiner == "clean"
                   else _gradient_targets(curves, outlines))
        for i, s, c0, cs in zip(which, samples, curves, refined):
            done += 1
            if cs is None or cs.topology != c0.topology:
                continue
            g = int(rows[i])
            points[g, :cs.topology.n_curves] = cs.points
            valid[g] = True
            kept += 1
            if clean is not None:
                clean += not problems(cs.outline())
    meta = {"format": FORMAT, "model": Path(pred.path).name if getattr(pred, "path", None)
            else "", "model_sha256": model_sha, "refiner": refiner, "split": split,
            "rows_asked": int(len(rows)),
            "rows_done": done, "rows_kept": kept, "rows_clean": clean}
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_dir(out) as tmp:
        np.save(tmp / "points.npy", points)
        np.save(tmp / "valid.npy", valid)
        (tmp / "meta.json").write_text(json.dumps(meta, indent=1))
    shutil.rmtree(part, ignore_errors=True)
    return meta
