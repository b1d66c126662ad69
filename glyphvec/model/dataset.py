"""Training data: ``glyphvec dataset build SOURCES... -o DATA/``.

Layout of ``DATA/`` (every array a plain ``.npy``, opened memory-mapped):

* ``faces.json``: the face list (file, face index, location, family, style, class, split),
  fixed before any work so shards are deterministic;
* ``shards/NNNNN/``: one folder per shard of faces, written whole (atomic rename) when
  done, so an interrupted build resumes by skipping finished shards. Arrays, one row per
  glyph: ``raster`` (N, R, R) uint8 (ink 255), ``field`` (N, F, F) float16 (exact unsigned
  distance to the outline, canvas units), ``points`` (N, 256, 2) float16 (outline samples
  by arc length, for the Chamfer ablation), ``letter`` (N,) int16 (index into the
  alphabet), ``face`` (N,) int32 (index into faces.json), ``transform`` (N, 4) float64
  (font units → canvas), ``sig`` (N,) uint64 (hash of the quantised outline);
* ``index.json``: written last: kept rows per split after removing duplicate designs
  (faces whose glyphs all hash like an earlier face's), and the summary.

Splits are by font family, by a hash of the family name, never by glyph.
"""
from __future__ import annotations

import hashlib
import json
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from glyphvec.constants import RES
from glyphvec.errors import GlyphvecError
from glyphvec.geometry.frame import PLACEMENT

FORMAT = "glyphvec-dataset/1"
SHARD_FACES = 64
N_POINTS = 256
VAL_PERCENT = 10


@dataclass
class FaceRef:
    file: str
    face_index: int = 0
    location: dict = field(default_factory=dict)
    family: str = ""
    style: str = ""
    cls: str = ""
    split: str = "train"


def split_of(family: str, val_percent: int = VAL_PERCENT) -> str:
    """Deterministic split by family name: the same family is always on the same side."""
    h = int(hashlib.sha1(family.strip().lower().encode("utf-8")).hexdigest()[:8], 16)
    return "val" if h % 100 < val_percent else "train"


def _instances(path: Path, font_number: int) -> list[tuple[dict, str]]:
    """Default instance plus up to 2 named instances spread along wght/wdth."""
    from fontTools.ttLib import TTFont
    try:
        f = TTFont(str(path), fontNumber=font_number, lazy=True)
    except Exception:
        return [({}, "")]
    if "fvar" not in f:
        return [({}, "")]
    fvar = f["fvar"]
    name = f["name"] if "name" in f else None
    axes = {a.axisTag for a in fvar.axes}
    picked: list[tuple[dict, str]] = [({}, "")]
    cands = []
    for inst in fvar.instances:
        loc = {k: v for k, v in inst.coordinates.items() if k in ("wght", "wdth") and k in axes}
        if not loc:
            continue
        sub = name.getDebugName(inst.subfamilyNameID) if name else ""
        cands.append((loc, sub or ""))
    if cands:
        cands.sort(key=lambda c: (c[0].get("wdth", 100), c[0].get("wght", 400)))
        for k in (0, len(cands) - 1):
            if cands[k] not in picked and len(picked) < 3:
                picked.append(cands[k])
    return picked


def _family(path: Path, font_number: int) -> tuple[str, str]:
    from glyphvec.inputs.fonts import FontSource
    try:
        src = FontSource(path, font_number)
        return src.info.family, src.info.style
    except Exception:
        return path.stem, ""


def plan_faces(sources: list[Path]) -> list[FaceRef]:
    """The faces to take: corpus folders by their manifest, other files and folders whole."""
    from glyphvec.inputs.corpus import corpus_files
    from glyphvec.inputs.fonts import count_faces, find_fonts
    refs: list[FaceRef] = []
    seen = set()
    for src in sources:
        src = Path(src)
        if src.is_dir() and ((src / "debian").is_dir() or (src / "pypi").is_dir()):
            items = corpus_files(src)
        else:
            items = [(p, None, None) for p in find_fonts([src])]
        for path, face_index, entry in items:
            idxs = [face_index] if face_index is not None else range(count_faces(path))
            for fi in idxs:
                for loc, sub in _instances(path, fi):
                    key = (str(path), fi, tuple(sorted(loc.items())))
                    if key in seen:
                        continue
                    seen.add(key)
                    if entry is not None:
                        fam, sty, cls = entry.family, entry.style, entry.cls
                    else:
                        fam, sty = _family(path, fi)
                        cls = ""
                    if sub:
                        sty = sub
                    refs.append(FaceRef(str(path), fi, dict(loc), fam, sty, cls, split_of(fam)))
    return refs


def _outline_sig(outline_canvas) -> int:
    q = np.round(outline_canvas.segments * 2048).astype(np.int32).tobytes()
    return int.from_bytes(hashlib.blake2b(q, digest_size=8).digest(), "little")


def process_face(ref: FaceRef, alphabet: str, res: int, field_res: int):
    """All glyphs of one face: arrays, plus a list of (what, why) skips."""

    from glyphvec.geometry.fields import outline_field
    from glyphvec.inputs.fonts import FontSource
    from glyphvec.inputs.canvas import sample_glyph
    from glyphvec.geometry.fields import set_threads
    set_threads(1)
    rows, skips = [], []
    try:
        src = FontSource(ref.file, ref.face_index, ref.location or None)
    except GlyphvecError as e:
        return rows, [(f"{ref.file}#{ref.face_index}", e.message)]
    except Exception as e:  # a crash in a reader is a skip, not the end of the build
        return rows, [(f"{ref.file}#{ref.face_index}", f"{type(e).__name__}: {e}"[:200])]
    for li, ch in enumerate(alphabet):
        if not src.has(ch):
            skips.append((f"{ref.file}#{ref.face_index}:{ch}", "not in cmap"))
            continue
        try:
            s = sample_glyph(src.glyph(ch), res=res)
            f = outline_field(s.outline.segments, field_res).numpy() / field_res
            pts = s.outline.sample(N_POINTS)
        except GlyphvecError as e:
            skips.append((f"{ref.file}#{ref.face_index}:{ch}", e.message))
            continue
        except Exception as e:
            skips.append((f"{ref.file}#{ref.face_index}:{ch}", f"{type(e).__name__}: {e}"[:200]))
            continue
        rows.append((s.raster, f.astype(np.float16), pts.astype(np.float16), li,
                     s.transform.to_list(), _outline_sig(s.outline)))
    return rows, skips


def _build_shard(args):
    data, k, refs, first_face, alphabet, res, field_res = args
    from glyphvec.files import atomic_dir
    out = Path(data) / "shards" / f"{k:05d}"
    if (out / "done.json").exists():
        return k, json.loads((out / "done.json").read_text())
    R, F, S, L, FA, T, SG, skips = [], [], [], [], [], [], [], []
    for j, ref in enumerate(refs):
        rows, sk = process_face(FaceRef(**ref), alphabet, res, field_res)
        skips.extend(sk)
        for r in rows:
            R.append(r[0]); F.append(r[1]); S.append(r[2]); L.append(r[3])
            T.append(r[4]); SG.append(r[5]); FA.append(first_face + j)
    n = len(R)
    with atomic_dir(out, overwrite=True) as tmp:
        np.save(tmp / "raster.npy", np.array(R, np.uint8).reshape(n, res, res))
        np.save(tmp / "field.npy", np.array(F, np.float16).reshape(n, field_res, field_res))
        np.save(tmp / "points.npy", np.array(S, np.float16).reshape(n, N_POINTS, 2))
        np.save(tmp / "letter.npy", np.array(L, np.int16))
        np.save(tmp / "face.npy", np.array(FA, np.int32))
        np.save(tmp / "transform.npy", np.array(T, np.float64).reshape(n, 4))
        np.save(tmp / "sig.npy", np.array(SG, np.uint64))
        info = {"glyphs": n, "faces": len(refs), "skips": skips}
        (tmp / "done.json").write_text(json.dumps(info))
    return k, info


def build(sources, out: Path, alphabet: str, res: int = RES, field_res: int = 64,
          jobs: int = 1, limit: int | None = None, progress: bool = True) -> dict:
    """Build (or resume) a dataset; returns the summary written to index.json."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    faces_path = out / "faces.json"
    meta = {"format": FORMAT, "alphabet": alphabet, "res": res, "field_res": field_res,
            "placement": PLACEMENT, "n_points": N_POINTS, "val_percent": VAL_PERCENT}
    if faces_path.exists():
        saved = json.loads(faces_path.read_text())
        if saved["meta"] != meta:
            raise GlyphvecError(f"{out}: holds a dataset built with other settings "
                             f"({saved['meta']}); use another folder")
        refs = saved["faces"]
    else:
        refs = [asdict(r) for r in plan_faces([Path(s) for s in sources])]
        if limit:
            refs = refs[:limit]
        from glyphvec.files import atomic_write_text
        atomic_write_text(faces_path, json.dumps({"meta": meta, "faces": refs}))
    shards = [(str(out), k, refs[i: i + SHARD_FACES], i, alphabet, res, field_res)
              for k, i in enumerate(range(0, len(refs), SHARD_FACES))]
    from tqdm import tqdm
    with tqdm(total=len(shards), desc="shards", unit="shard", file=sys.stderr,
              disable=not progress) as bar:
        results = {}
        if jobs > 1:
            import multiprocessing as mp
            with mp.get_context("spawn").Pool(jobs) as pool:
                for k, info in pool.imap_unordered(_build_shard, shards):
                    results[k] = info
                    bar.update(1)
        else:
            for a in shards:
                k, info = _build_shard(a)
                results[k] = info
                bar.update(1)
    return finalize(out, refs, len(shards))


def finalize(out: Path, refs: list[dict], n_shards: int) -> dict:
    """Dedupe faces by their glyph signatures and write index.json."""
    from glyphvec.files import atomic_write_text
    face_sigs: dict[int, list] = {}
    offsets = []
    total = 0
    skips = []
    for k in range(n_shards):
        d = out / "shards" / f"{k:05d}"
        info = json.loads((d / "done.json").read_text())
        skips.extend(info["skips"])
        face = np.load(d / "face.npy")
        sig = np.load(d / "sig.npy")
        for f, s in zip(face.tolist(), sig.tolist()):
            face_sigs.setdefault(f, []).append(s)
        offsets.append(total)
        total += len(face)
    seen, dup_faces = {}, set()
    for f in sorted(face_sigs):
        key = tuple(sorted(face_sigs[f]))
        if key in seen:
            dup_faces.add(f)
        else:
            seen[key] = f
    keep = {"train": [], "val": []}
    for k in range(n_shards):
        face = np.load(out / "shards" / f"{k:05d}" / "face.npy")
        for r, f in enumerate(face.tolist()):
            if f not in dup_faces:
                keep[refs[f]["split"]].append(offsets[k] + r)
    reasons: dict[str, int] = {}
    for _, why in skips:
        key = why.split(" (")[0][:80]
        reasons[key] = reasons.get(key, 0) + 1
    faces_with_glyphs = len(face_sigs)
    summary = {
        "font_files": len({r["file"] for r in refs}),
        "font_files_with_glyphs": len({refs[f]["file"] for f in face_sigs}),
        "faces_planned": len(refs), "faces_with_glyphs": faces_with_glyphs,
        "duplicate_faces": len(dup_faces), "glyphs_total": total,
        "glyphs_train": len(keep["train"]), "glyphs_val": len(keep["val"]),
        "families_train": len({refs[f]["family"] for f in face_sigs
                               if f not in dup_faces and refs[f]["split"] == "train"}),
        "families_val": len({refs[f]["family"] for f in face_sigs
                             if f not in dup_faces and refs[f]["split"] == "val"}),
        "skipped": reasons,
    }
    atomic_write_text(out / "index.json", json.dumps(
        {"format": FORMAT, "shards": n_shards, "offsets": offsets, "train": keep["train"],
         "val": keep["val"], "duplicate_faces": sorted(dup_faces), "summary": summary}))
    atomic_write_text(out / "skipped.tsv", "".join(f"{a}\t{b}\n" for a, b in skips))
    return summary


class GlyphData:
    """Memory-mapped view of a built dataset (all shards concatenated)."""

    def __init__(self, path: Path, split: str = "train", distill: str | None = None):
        """``distill``: also each row's self-distillation target (``DATA/distill/NAME/``,
        :mod:`glyphvec.apps.distill`): ``target`` (C, 2, 2) and ``target_valid``."""
        self.path = Path(path)
        idx_file = self.path / "index.json"
        if not idx_file.exists():
            raise GlyphvecError(f"{self.path}: not a finished dataset (no index.json); "
                             f"run glyphvec dataset build again to finish it")
        index = json.loads(idx_file.read_text())
        meta = json.loads((self.path / "faces.json").read_text())
        self.meta = meta["meta"]
        self.faces = meta["faces"]
        if self.meta.get("placement") != PLACEMENT:
            raise GlyphvecError(f"{self.path}: built with placement {self.meta.get('placement')}, "
                             f"this glyphvec uses {PLACEMENT}")
        self.rows = np.asarray(index[split], dtype=np.int64)
        self.offsets = np.asarray(index["offsets"] + [10 ** 18], dtype=np.int64)
        self.shards = []
        for k in range(index["shards"]):
            d = self.path / "shards" / f"{k:05d}"
            self.shards.append({n: np.load(d / f"{n}.npy", mmap_mode="r") for n in
                                ("raster", "field", "points", "letter", "face", "transform")})
        self.alphabet = self.meta["alphabet"]
        self._faces_of_rows = None  # row_faces(), read once
        self.distill = None
        if distill:
            d = self.path / "distill" / distill
            if not (d / "meta.json").exists():
                raise GlyphvecError(f"{self.path}: no distill set {distill!r} (make it with "
                                    f"glyphvec dataset distill)")
            self.distill = (np.load(d / "points.npy", mmap_mode="r"),
                            np.load(d / "valid.npy", mmap_mode="r"))

    def __len__(self) -> int:
        return len(self.rows)

    def _row_shards(self):
        """Per shard holding rows of this split: the shard, the rows' positions in this
        split and their rows within the shard."""
        shard = np.searchsorted(self.offsets, self.rows, side="right") - 1
        for k in np.unique(shard):
            at = np.nonzero(shard == k)[0]
            yield self.shards[int(k)], at, self.rows[at] - self.offsets[k]

    def row_faces(self) -> np.ndarray:
        """Per row, its face's index in ``faces.json``'s list (``self.faces``); read from
        the shards once, then kept (the rows never change)."""
        if self._faces_of_rows is None:
            face = np.empty(len(self.rows), dtype=np.int64)
            for sh, at, r in self._row_shards():
                face[at] = np.asarray(sh["face"][r])
            face.setflags(write=False)
            self._faces_of_rows = face
        return self._faces_of_rows

    def face_stroke_px(self, fill_holes: bool = False,
                       where: np.ndarray | None = None) -> np.ndarray:
        """Per row, its face's stroke width in raster pixels: the median over the face's
        glyphs in this split of 2 · ink area / ink boundary length (the raster at half ink;
        a stroke of width w and length L has area wL and a boundary 2L long). The boundary
        is counted in pixel edges, so a diagonal stroke reads a little thin.

        ``fill_holes``: the same on each raster with its holes filled (scipy's
        ``binary_fill_holes``).  A letter without a counter reads the same; a hollow
        (outline, inline) face's letters, whose ink is a thin ring round the letter's
        shape, read as thick as the letter is (:meth:`face_hollow_ratio`).  ``where``: a
        mask of the rows to measure (whole faces); the others are NaN."""
        if fill_holes:
            from scipy.ndimage import binary_fill_holes
        width = np.full(len(self.rows), np.nan)
        for sh, at, r in self._row_shards():
            if where is not None:
                keep = where[at]
                at, r = at[keep], r[keep]
                if not len(at):
                    continue
            ink = np.asarray(sh["raster"][r]) > 127
            if fill_holes:
                ink = np.stack([binary_fill_holes(x) for x in ink])
            area = ink.sum((1, 2))
            edge = ((ink[:, 1:, :] != ink[:, :-1, :]).sum((1, 2))
                    + (ink[:, :, 1:] != ink[:, :, :-1]).sum((1, 2))
                    + ink[:, 0, :].sum(1) + ink[:, -1, :].sum(1)
                    + ink[:, :, 0].sum(1) + ink[:, :, -1].sum(1))
            width[at] = 2 * area / np.maximum(edge, 1)
        face = self.row_faces()
        out = np.full_like(width, np.nan)
        order = np.argsort(face, kind="stable")
        cuts = np.nonzero(np.diff(face[order]))[0] + 1
        for group in np.split(order, cuts):
            if not np.isnan(width[group]).all():
                out[group] = np.nanmedian(width[group])
        return out

    def face_hollow_ratio(self, where: np.ndarray | None = None,
                          plain: np.ndarray | None = None) -> np.ndarray:
        """Per row, its face's stroke width with the rasters' holes filled over the width
        as it is (:meth:`face_stroke_px`). Of corpus-v1's faces under 4 px, those of solid
        strokes read 1.00–1.5 (a counter filled moves the median letter little), the
        hollow, inline and ruled ones, whose rings and rules read as thin strokes,
        2.09–30 (docs/training.md, thirty-ninth session).
        ``where`` as there (NaN elsewhere); ``plain``: ``face_stroke_px()`` where the
        caller has it already, so the rasters are not read for it again."""
        if plain is None:
            plain = self.face_stroke_px(False, where)
        return self.face_stroke_px(True, where) / plain

    def face_class(self) -> np.ndarray:
        """Per row, its face's class as ``faces.json`` has it (the corpus list's "class":
        sans-serif, serif, ...; "" for a face from outside the corpus lists)."""
        names = np.array([f.get("cls", "") for f in self.faces] or [""], dtype=object)
        return names[self.row_faces()]

    def get(self, i: int) -> dict:
        g = int(self.rows[i])
        k = int(np.searchsorted(self.offsets, g, side="right") - 1)
        r = g - int(self.offsets[k])
        sh = self.shards[k]
        out = {n: np.asarray(sh[n][r]) for n in sh}
        if self.distill is not None:
            out["target"] = np.asarray(self.distill[0][g])
            out["target_valid"] = bool(self.distill[1][g])
        return out
