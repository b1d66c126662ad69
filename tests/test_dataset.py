"""The dataset: build (resumable, duplicates once, split by family) and contents, on tiny
fonts built in the tests."""
import json

import numpy as np
from click.testing import CliRunner

from glyphvec.cli import main

LETTERS = "ABCDO"


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def test_dataset_contents(tiny_data, tmp_path, box_font):
    from glyphvec.model.dataset import GlyphData
    idx = json.loads((tiny_data / "index.json").read_text())
    s = idx["summary"]
    # Box: A B C, Quad: D O, CFF: A O, Var: A (default instance only: the test font has
    # no named instances); what a face lacks is reported with its reason
    assert s["glyphs_total"] == 8
    assert s["skipped"].get("not in cmap", 0) == 20 - 8
    n = len(GlyphData(tiny_data, "train")) + len(GlyphData(tiny_data, "val"))
    assert n == s["glyphs_train"] + s["glyphs_val"] == 8
    item = GlyphData(tiny_data, "train" if s["glyphs_train"] else "val").get(0)
    assert item["raster"].shape == (128, 128) and item["field"].shape == (32, 32)
    assert item["field"].dtype == np.float16 and float(item["field"].min()) < 0.02
    # building again resumes: nothing to do, same summary
    r = run("-q", "dataset", "build", tmp_path, "-o", tiny_data, "--letters", LETTERS,
            "--field-res", "32")
    assert r.exit_code == 0
    assert json.loads((tiny_data / "index.json").read_text())["summary"] == s


def test_duplicate_faces_kept_once(tmp_path, box_font):
    src = tmp_path / "src"
    src.mkdir()
    (src / "a.ttf").write_bytes(box_font.read_bytes())
    (src / "b.ttf").write_bytes(box_font.read_bytes())  # the same family shipped twice
    r = run("-q", "dataset", "build", src, "-o", tmp_path / "d", "--letters", "ABC",
            "--field-res", "16")
    assert r.exit_code == 0, r.output
    s = json.loads((tmp_path / "d" / "index.json").read_text())["summary"]
    assert s["duplicate_faces"] == 1 and s["glyphs_train"] + s["glyphs_val"] == 3


def test_split_is_by_family():
    from glyphvec.model.dataset import split_of
    assert split_of("Noto Sans") == split_of("noto sans ")
    sides = {split_of(f"Family {i}") for i in range(200)}
    assert sides == {"train", "val"}


def test_dataset_build_interrupted_resumes_only_what_is_missing(tmp_path, monkeypatch,
                                                                box_font, quad_font, cff_font):
    import shutil
    from glyphvec.model import dataset
    monkeypatch.setattr(dataset, "SHARD_FACES", 1)  # one shard per face
    src = tmp_path / "src"
    src.mkdir()
    for f in (box_font, quad_font, cff_font):
        (src / f.name).write_bytes(f.read_bytes())
    out = tmp_path / "ds"
    full = dataset.build([src], out, LETTERS, field_res=16, progress=False)
    shards = sorted((out / "shards").iterdir())
    assert len(shards) == 3
    # as if killed while building the second shard: it and index.json never landed,
    # and a half-written temporary is lying around
    shutil.rmtree(shards[1])
    (out / "index.json").unlink()
    (out / "shards" / ".00001.tmpdir").mkdir()
    kept = {p.name: p.stat().st_mtime_ns for p in (shards[0], shards[2])}
    again = dataset.build([src], out, LETTERS, field_res=16, progress=False)
    assert again == full
    assert {p.name: p.stat().st_mtime_ns for p in (shards[0], shards[2])} == kept
    assert (out / "shards" / shards[1].name / "done.json").exists()


def test_face_stroke_px_reads_each_faces_wall_width(stroke_data):
    """Frames 20 and 120 units wide: each row gets its face's width, in raster pixels, in
    the ratio of the walls (the raster's scale is the same for both faces' letters)."""
    from glyphvec.model.dataset import GlyphData
    data = GlyphData(stroke_data, "train")
    width = data.face_stroke_px()
    face = np.array([data.get(i)["face"] for i in range(len(data))])
    names = {int(f): data.faces[int(f)]["family"] for f in set(face.tolist())}
    assert sorted(names.values()) == ["Bold Frames", "Thin Frames"]
    by = {names[int(f)]: np.unique(width[face == f]) for f in names}
    assert all(len(v) == 1 for v in by.values())  # one value per face
    thin, bold = float(by["Thin Frames"][0]), float(by["Bold Frames"][0])
    assert 1.0 < thin < 4.0 and bold > 8.0
    assert abs(bold / thin - 6.0) < 1.5


def test_face_hollow_ratio_tells_hollow_faces_from_thin_ones(hollow_data):
    """Frames and bars with walls of the same width both read thin; with the rasters'
    holes filled the bars read the same and the frames as wide as the letters are."""
    from glyphvec.model.dataset import GlyphData
    data = GlyphData(hollow_data, "train")
    face = data.row_faces()
    family = np.array([data.faces[int(f)]["family"] for f in face])
    width, ratio = data.face_stroke_px(), data.face_hollow_ratio()
    assert (width < 4.0).all()
    assert np.allclose(ratio[family == "Thin Bars"], 1.0)
    assert (ratio[family == "Thin Frames"] > 5.0).all()
    # measured where asked only, the faces' values unchanged
    where = family == "Thin Frames"
    part = data.face_hollow_ratio(where=where)
    assert np.isnan(part[~where]).all() and np.array_equal(part[where], ratio[where])
