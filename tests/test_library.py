"""The curve-space applications: the index and its search (neighbours), letter recognition
of a query, interpolation, style x structure mixing."""
import json

import numpy as np
import pytest
from PIL import Image

from conftest import cli_run as run
from glyphvec.errors import GlyphvecError


@pytest.fixture(scope="module")
def fonts_dir(tmp_path_factory, box_font, quad_font, cff_font):
    d = tmp_path_factory.mktemp("lib")
    for f in (box_font, quad_font, cff_font):
        (d / f.name).write_bytes(f.read_bytes())
    return d


@pytest.fixture(scope="module")
def index(fonts_dir, tiny_model, tmp_path_factory):
    out = tmp_path_factory.mktemp("idx") / "lib.gvidx"
    r = run("index", fonts_dir, "-o", out, "--model", tiny_model)
    assert r.exit_code == 0, r.output
    return out


def test_index_format_add_and_damage(index, fonts_dir, tiny_model, tmp_path, variable_font):
    from glyphvec.apps.library import Library
    lib = Library.load(index)
    # box: A B C; quad: D O; cff: A O  (the tiny model knows A B C D O)
    chars = sorted(chr(c) for c in lib.letter)
    assert chars == sorted("ABCDOAO") and len(lib.faces) == 3
    assert lib.vectors.shape[1] == 4 * 23 and set(lib.curves) == set("ABCDO")
    # a plain npz: readable without pickle
    with np.load(index, allow_pickle=False) as z:
        assert set(z.files) == {"vectors", "letter", "face", "meta"}
    # the same command again: refused without --add / --force
    r = run("index", fonts_dir, "-o", index, "--model", tiny_model)
    assert r.exit_code == 1 and "--add" in r.output
    copy = tmp_path / "more.gvidx"
    copy.write_bytes(index.read_bytes())
    r = run("index", variable_font, fonts_dir, "-o", copy, "--add", "--model", tiny_model)
    assert r.exit_code == 0, r.output
    more = Library.load(copy)
    assert len(more.faces) == 4 and len(more) == len(lib) + 1  # only the new face added
    # damage a byte in the vectors: refused with a clear message
    data = bytearray(copy.read_bytes())
    k = data.find(b"vectors.npy") + 200
    data[k] ^= 0xFF
    copy.write_bytes(bytes(data))
    with pytest.raises(GlyphvecError, match="damaged"):
        Library.load(copy)
    junk = tmp_path / "junk.gvidx"
    junk.write_bytes(b"PK\x03\x04 not really")
    r = run("neighbors", str(fonts_dir / "Quad-Regular.ttf"), "--letter", "D", "--index", junk,
            "--model", tiny_model)
    assert r.exit_code == 1 and "junk.gvidx" in r.output and "Traceback" not in r.output


def test_index_resumes_after_an_interruption(fonts_dir, tiny_model, tmp_path):
    from glyphvec.apps.library import Library, build_index
    out = tmp_path / "r.gvidx"
    calls = []

    def stop_after_two(n):
        calls.append(n)
        if len(calls) == 2:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        build_index([fonts_dir], out, tiny_model, save_every=1, progress=stop_after_two,
                    log=lambda m: None)
    partial = out.with_name("r.gvidx.partial")
    assert partial.exists() and not out.exists()
    assert len(Library.load(partial).faces) == 2
    msgs = []
    r = build_index([fonts_dir], out, tiny_model, log=msgs.append)
    assert r["faces"] == 1 and any("resuming" in m for m in msgs)
    lib = Library.load(out)
    assert len(lib.faces) == 3 and not partial.exists()
    files = [f["file"] for f in lib.faces]
    assert len(set(files)) == 3


def test_neighbors_finds_the_glyph_itself_first(index, fonts_dir, tiny_model, tmp_path):
    q = fonts_dir / "Quad-Regular.ttf"
    r = run("neighbors", f"{q}:D", "--index", index, "--model", tiny_model, "-k", 3, "--json",
            "-o", tmp_path / "sheet.png")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["letter"] == "D" and doc["neighbors"][0]["file"] == str(q)
    assert doc["neighbors"][0]["distance"] < 1e-6 and len(doc["neighbors"]) == 1  # one D
    sheet = Image.open(tmp_path / "sheet.png")
    assert sheet.size[0] == 2 * 160  # the query and its one neighbour
    r = run("neighbors", str(fonts_dir / "Box-Regular.ttf"), "--letter", "A", "--index", index,
            "--model", tiny_model, "-k", 5)
    assert r.exit_code == 0, r.output
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 2 and "Box-Regular.ttf" in lines[0]  # box A, cff A
    r = run("neighbors", str(fonts_dir / "Box-Regular.ttf"), "--index", index,
            "--model", tiny_model)
    assert r.exit_code == 1 and "--letter" in r.output


def test_image_query_is_recognised_unless_a_letter_is_given(index, tiny_model, tmp_path):
    img = Image.new("L", (120, 120), 255)
    img.paste(0, (30, 20, 90, 100))
    img.save(tmp_path / "query.png")
    # the 2-step model's classifier is never sure: the letter is asked for
    r = run("neighbors", tmp_path / "query.png", "--index", index, "--model", tiny_model,
            "--json")
    assert r.exit_code == 1 and "--letter" in r.output and "not recognised" in r.output
    r = run("neighbors", tmp_path / "query.png", "--index", index, "--model", tiny_model,
            "--letter", "O", "--json")
    doc = json.loads(r.stdout)
    assert doc["letter"] == "O" and doc["recognised"] is None


def test_interpolate_writes_frames_and_refuses_other_topologies(index, fonts_dir, tiny_model,
                                                                tmp_path):
    from glyphvec.apps.interpolate import interpolate_points
    a, b = np.zeros((3, 2, 2)), np.ones((3, 2, 2))
    path = interpolate_points(a, b, 5)
    assert len(path) == 5 and np.allclose(path[0], a) and np.allclose(path[-1], b)
    assert np.allclose(path[2], 0.5)
    out = tmp_path / "interp"
    r = run("interpolate", f"{fonts_dir / 'Box-Regular.ttf'}:A",
            f"{fonts_dir / 'TestCFF-Regular.otf'}:A", "--index", index, "--model", tiny_model,
            "--steps", 4, "-o", out)
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in out.iterdir()) == [
        "frame_00.svg", "frame_01.svg", "frame_02.svg", "frame_03.svg", "strip.png"]
    assert r.stdout.count("nearest") == 4
    # A (2 loops) and C (1 loop): no path
    r = run("interpolate", f"{fonts_dir / 'Box-Regular.ttf'}:A",
            f"{fonts_dir / 'Box-Regular.ttf'}:C", "--index", index, "--model", tiny_model,
            "-o", tmp_path / "x")
    assert r.exit_code == 1 and "topology" in r.output


def test_warp_is_identity_without_displacement_and_follows_a_shift():
    from glyphvec.apps.mix import warp_outline
    from glyphvec.geometry.curves import Topology
    from glyphvec.geometry.outline import Outline
    rng = np.random.default_rng(0)
    o = Outline([rng.random((6, 3, 2))])
    pts = rng.random((4, 2, 2))
    topo = Topology((4,))
    assert np.allclose(warp_outline(o, pts, pts, topo).segments, o.segments)
    moved = warp_outline(o, pts, pts + [0.1, -0.05], topo)
    assert np.allclose(moved.segments, o.segments + [0.1, -0.05])


def test_mix_and_grid(fonts_dir, tiny_model, tmp_path):
    import ufoLib2
    out = tmp_path / "mix"
    box, cff = fonts_dir / "Box-Regular.ttf", fonts_dir / "TestCFF-Regular.otf"
    r = run("mix", "--style", box, "--structure", cff, "--letter", "A", "-o", out,
            "--model", tiny_model, "--grid", box, "--grid", cff)
    assert r.exit_code == 0, r.output
    ufo = ufoLib2.Font.open(out / "mix-A.ufo", validate=True)
    assert len(ufo) == 2 and ufo.info.styleName.endswith("mix")
    svg = (out / "mix-A.svg").read_text()
    assert svg.startswith("<svg") and "e-0" not in svg
    grid = Image.open(out / "mix-A-grid.png")
    assert grid.size == (3 * 128, 3 * 128)
    r = run("mix", "--style", box, "--structure", cff, "--letter", "A", "-o", out,
            "--model", tiny_model)
    assert r.exit_code == 1 and "--force" in r.output


def test_an_index_of_another_model_is_warned_about_and_not_added_to(index, fonts_dir,
                                                                    tiny_model, tmp_path):
    """The index holds the tiny model's curves: a query with the default model is answered
    with a warning naming both; adding faces with it is refused, the file left alone."""
    q = fonts_dir / "Quad-Regular.ttf"
    same = run("neighbors", f"{q}:D", "--index", index, "--model", tiny_model)
    assert same.exit_code == 0 and "warning" not in same.output
    r = run("neighbors", f"{q}:D", "--index", index)  # the default model
    assert r.exit_code == 0, r.output
    warn = [ln for ln in r.stderr.splitlines() if "warning" in ln]
    assert len(warn) == 1 and str(index) in warn[0] and tiny_model.name in warn[0]
    assert "default.safetensors" in warn[0] and "--model" in warn[0]
    copy = tmp_path / "other.gvidx"
    copy.write_bytes(index.read_bytes())
    before = copy.read_bytes()
    r = run("index", fonts_dir, "-o", copy, "--add")
    assert r.exit_code == 1 and "Traceback" not in r.output
    line = r.output.strip().splitlines()[-1]
    assert str(copy) in line and tiny_model.name in line and "--model" in line
    assert copy.read_bytes() == before and not copy.with_name("other.gvidx.partial").exists()
    # the refused run closed its progress bar: one left open stays in tqdm's list of bars,
    # and a batch run after it in the same process (a script, a notebook) lost its error
    # lines under it
    bad = tmp_path / "cut.ttf"
    bad.write_bytes(q.read_bytes()[:200])
    r = run("vectorize", bad, q, "-o", tmp_path / "v", "--model", tiny_model, "--no-refine")
    assert r.exit_code == 1 and (tmp_path / "v" / "Quad-Regular.ufo").is_dir()
    errs = [ln for ln in r.stderr.splitlines() if ln.startswith("glyphvec: error")]
    assert len(errs) == 1 and str(bad) in errs[0], r.stderr
