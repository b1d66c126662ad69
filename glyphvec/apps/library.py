"""The curve-space index of a font collection (``glyphvec index`` / ``neighbors``).

A ``.gvidx`` file is an uncompressed NumPy ``.npz`` read with ``allow_pickle=False``
(no code runs when it is loaded), holding:

* ``vectors`` (N, D) float32: per glyph, the network's control points in canvas units
  (curve start and control, x and y: 4 numbers per curve), zero-padded to D = 4 × the
  model's largest template;
* ``letter`` (N,) int32: the character's code point; ``face`` (N,) int32: row of the
  face table;
* ``meta`` (uint8): UTF-8 JSON with ``format`` ("glyphvec-index/1"), ``faces`` (file,
  face index, family, style, size and mtime of the file), ``curves`` (curves per letter),
  ``model`` (its path and sha256) and ``sha256`` of the three arrays, checked on load so a
  damaged index is refused.

Distances are Euclidean over a letter's own coordinates (the paper's retrieval), exact,
in canvas units.
"""
from __future__ import annotations

import hashlib
import io
import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from glyphvec.errors import GlyphvecError

FORMAT = "glyphvec-index/1"


def _digest(vectors, letter, face) -> str:
    h = hashlib.sha256()
    for a in (vectors, letter, face):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


@dataclass
class Library:
    vectors: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.float32))
    letter: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    face: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    faces: list = field(default_factory=list)
    curves: dict = field(default_factory=dict)  # character → number of curves
    model: dict = field(default_factory=dict)

    def __len__(self) -> int:
        self.flush()
        return len(self.letter)

    def other_model(self, pred) -> str | None:
        """None when the index was made with ``pred``'s model file (or records none, as
        indexes from before the record); else what differs, for a message.  An index's
        vectors are one model's curves: a query or new faces from another model (a new
        default model, say) are not comparable with them."""
        want = self.model.get("sha256")
        have = pred.identity()
        if not want or want == have["model_sha256"]:
            return None
        name = Path(self.model.get("path", "?")).name
        return (f"built with the model {name} (sha256 {want[:12]}), not with "
                f"{have['model']} ({have['model_sha256'][:12]})")

    # -- building ----------------------------------------------------------------------
    def face_keys(self) -> set:
        """(file, face index, size, mtime) of every indexed face: what ``build`` skips."""
        return {(f["file"], int(f["face_index"]), int(f["size"]), round(f["mtime"], 3))
                for f in self.faces}

    def add(self, face: dict, chars: list[str], points: list[np.ndarray], dim: int) -> None:
        """Add one face's glyphs: ``points[i]`` (C, 2, 2) canvas control points.  Rows are
        gathered and joined to the arrays by ``flush`` (saving flushes), so building a
        large index does not copy the arrays once per face."""
        if self.vectors.shape[1] not in (0, dim):
            raise GlyphvecError(f"index has {self.vectors.shape[1]} numbers per glyph, the model "
                             f"{dim}: build a new index for this model")
        k = len(self.faces)
        self.faces.append(face)
        rows = np.zeros((len(chars), dim), np.float32)
        for i, (ch, p) in enumerate(zip(chars, points)):
            v = np.asarray(p, np.float32).reshape(-1)
            rows[i, :len(v)] = v
            self.curves[ch] = len(v) // 4
        pend = self.__dict__.setdefault("_pending", [])
        pend.append((rows, np.array([ord(c) for c in chars], np.int32),
                     np.full(len(chars), k, np.int32)))

    def flush(self) -> None:
        pend = self.__dict__.pop("_pending", [])
        if pend:
            self.__dict__.pop("_by_letter", None)
        if not pend:
            return
        dim = pend[0][0].shape[1]
        old = self.vectors if self.vectors.size else np.zeros((0, dim), np.float32)
        self.vectors = np.concatenate([old] + [p[0] for p in pend])
        self.letter = np.concatenate([self.letter] + [p[1] for p in pend]).astype(np.int32)
        self.face = np.concatenate([self.face] + [p[2] for p in pend]).astype(np.int32)

    # -- files -------------------------------------------------------------------------
    def save(self, path) -> None:
        from glyphvec.files import atomic_write_bytes
        self.flush()
        meta = {"format": FORMAT, "faces": self.faces, "curves": self.curves,
                "model": self.model, "sha256": _digest(self.vectors, self.letter, self.face)}
        buf = io.BytesIO()
        np.savez(buf, vectors=self.vectors, letter=self.letter, face=self.face,
                 meta=np.frombuffer(json.dumps(meta).encode("utf-8"), np.uint8))
        atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load(cls, path) -> "Library":
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in ("vectors", "letter", "face", "meta")}
            meta = json.loads(arrays["meta"].tobytes().decode("utf-8"))
        except FileNotFoundError:
            raise GlyphvecError("index file not found", path) from None
        except (OSError, ValueError, KeyError, zipfile.BadZipFile, UnicodeDecodeError) as e:
            raise GlyphvecError(f"not a glyphvec index, or damaged ({str(e)[:100]})",
                                path) from None
        if meta.get("format") != FORMAT:
            raise GlyphvecError(f"not a glyphvec index (format {meta.get('format')!r})", path)
        v, le, fa = arrays["vectors"], arrays["letter"], arrays["face"]
        if meta.get("sha256") != _digest(v, le, fa):
            raise GlyphvecError("index is damaged (checksum differs); rebuild it", path)
        return cls(v, le, fa, meta["faces"], meta["curves"], meta.get("model", {}))

    # -- search ------------------------------------------------------------------------
    def search(self, char: str, query: np.ndarray, k: int = 7) -> list[tuple[int, float]]:
        """The k nearest glyphs of ``char`` to ``query`` (C, 2, 2): (row, distance)."""
        self.flush()
        cache = self.__dict__.setdefault("_by_letter", {})
        if char not in cache:  # the letter's rows, contiguous: one pass per query
            r = np.flatnonzero(self.letter == ord(char))
            n = 4 * int(self.curves.get(char, 0))
            cache[char] = (r, np.ascontiguousarray(self.vectors[r, :n]))
        rows, mat = cache[char]
        if len(rows) == 0:
            return []
        q = np.asarray(query, np.float32).reshape(-1)
        if len(q) != mat.shape[1]:
            raise GlyphvecError(f"query has {len(q) // 4} curves, the index's {char!r} "
                             f"{mat.shape[1] // 4}")
        diff = mat - q
        d = np.sqrt(np.einsum("ij,ij->i", diff, diff, dtype=np.float64))
        k = min(k, len(d))
        part = np.argpartition(d, k - 1)[:k] if k < len(d) else np.arange(len(d))
        order = part[np.lexsort((part, d[part]))]
        return [(int(rows[i]), float(d[i])) for i in order]

    def points(self, row: int) -> np.ndarray:
        self.flush()
        ch = chr(int(self.letter[row]))
        n = int(self.curves[ch])
        return self.vectors[row, :4 * n].astype(np.float64).reshape(n, 2, 2)

    def describe(self, row: int) -> dict:
        f = self.faces[int(self.face[row])]
        return {"character": chr(int(self.letter[row])), "family": f.get("family", ""),
                "style": f.get("style", ""), "file": f["file"], "face_index": f["face_index"]}


# -- building an index ----------------------------------------------------------------------
def _wface(pred, letters, item):
    """One face → (face dict, chars, points) or (face dict, None, error message)."""
    from glyphvec.inputs.fonts import FontSource
    from glyphvec.inputs.canvas import sample_letters
    path, fi, size, mtime = item
    face = {"file": str(path), "face_index": fi, "size": size, "mtime": mtime}
    try:
        src = FontSource(path, fi)
        face.update(family=src.info.family, style=src.info.style)
        chars = [c for c in (letters or pred.alphabet) if pred.has(c) and src.has(c)]
        samples, _ = sample_letters(src, chars)  # a glyph that cannot be used is left out
        if not samples:
            return face, None, f"{path}: no glyph of the alphabet to index"
        res = pred.predict([s.raster for s in samples], [s.char for s in samples])
        return face, [s.char for s in samples], [r["points"] for r in res]
    except GlyphvecError as e:
        return face, None, str(e)


def build_index(paths, out: Path, model=None, device="auto", letters=None, add=False,
                jobs: int = 1, save_every: int = 25, progress=None, log=print,
                on_total=None) -> dict:
    """Index every face of the fonts under ``paths`` into ``out``.

    Resumable: progress is saved every ``save_every`` faces to ``out.partial``; running
    the same command again continues from it.  ``add``: extend an existing ``out``.
    Faces already in the index (same file, face, size and mtime) are skipped."""
    from glyphvec.inputs.fonts import count_faces, find_fonts
    from glyphvec.apps.predict import DEFAULT_MODEL
    out = Path(out)
    partial = out.with_name(out.name + ".partial")
    if partial.exists():
        lib = Library.load(partial)
        log(f"resuming {partial} ({len(lib.faces)} faces done)")
    elif add and out.exists():
        lib = Library.load(out)
    else:
        lib = Library()
    files = find_fonts(paths)
    if not files:
        raise GlyphvecError("no font files found", ", ".join(map(str, paths)))
    items, failed = [], []
    done = lib.face_keys()
    for f in files:
        try:
            st = f.stat()
            n = count_faces(f)
        except (OSError, GlyphvecError) as e:
            failed.append(f"{f}: {e}")
            continue
        for fi in range(n):
            if (str(f), fi, int(st.st_size), round(st.st_mtime, 3)) not in done:
                items.append((f, fi, st.st_size, st.st_mtime))
    mpath = Path(model) if model else DEFAULT_MODEL
    from glyphvec.apps.predict import Predictor
    from glyphvec.apps.workers import map_inputs
    pred = Predictor(model, device)
    other = lib.other_model(pred)
    if other:  # before any work: the file on disk stays as it was
        raise GlyphvecError(f"{other}: add with --model naming that model, or build a new "
                            "index", partial if partial.exists() else out)
    lib.model = lib.model or {"path": str(mpath), "sha256": pred.identity()["model_sha256"]}
    if on_total:  # how many faces are left to do, for a progress bar with an ETA (drawn
        on_total(len(items))  # after the check above, so that its error has a line of its own)
    dim = 4 * pred.model.cfg.max_curves
    results = map_inputs(_wface, items, pred, model, device, letters, jobs)
    n_glyphs = 0
    try:
        for k, (face, chars, pts) in enumerate(results, 1):
            if chars is None:
                failed.append(pts)
            else:
                lib.add(face, chars, pts, dim)
                n_glyphs += len(chars)
            if k % save_every == 0:
                lib.save(partial)
            if progress:
                progress(1)
    finally:
        results.close()  # ends the worker pool, if any
    lib.save(out)
    if partial.exists():
        partial.unlink()
    return {"faces": len(items), "glyphs": n_glyphs, "total": len(lib), "failed": failed}


def neighbour_sheet(pred, lib, q, hits, out) -> None:
    """A contact sheet PNG: the query's curves, then each hit's, over their rasters."""
    from glyphvec.geometry.curves import CurveSet
    from glyphvec.output.preview import tile_sheet
    from glyphvec.inputs.canvas import sample_glyph
    tiles = [pred.curves([q.raster], [q.char], [q.transform])[0]]
    rasters, labels = [q.raster], [f"query {q.label}"[:28]]
    for row, dist in hits:
        info = lib.describe(row)
        ras = None
        try:
            from glyphvec.inputs.fonts import FontSource
            ras = sample_glyph(FontSource(info["file"], info["face_index"]).glyph(
                info["character"])).raster
        except Exception:  # a font that has moved since it was indexed: curves only
            pass
        tiles.append(CurveSet(lib.points(row), pred.topologies[info["character"]]))
        rasters.append(ras)
        labels.append(f"{dist:.3f} {info['family']} {info['style']}"[:28])
    tile_sheet(tiles, out, tile=160, cols=min(len(tiles), 8), labels=labels, rasters=rasters)
