"""Byte identity of the main job's outputs on fixed inputs, with the shipped model.

A reorganisation of the code (or any change that claims to leave the outputs alone) must
keep every file that ``vectorize`` and ``repair`` write the same, byte for byte: the SHA-256
of each is in ``tests/golden/outputs.sha256``.  The inputs are built here with fontTools'
FontBuilder (a box, two overlapping boxes, a circle of quadratics, a TrueType 'D' with
implied points and a composite 'O') and one raster of the box; font files are written with
``SOURCE_DATE_EPOCH`` set, so their timestamps are fixed.

A change that is meant to change the outputs regenerates the file, and says so in its
commit:  ``python tests/test_golden.py``  (run from the repository root).
"""
from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
MANIFEST = HERE / "golden" / "outputs.sha256"


def produce(work: Path) -> dict[str, str]:
    """Write the golden inputs and every output under ``work``; {relative path: sha256}."""
    sys.path.insert(0, str(HERE))
    import conftest as c
    from click.testing import CliRunner
    from glyphvec.cli import main

    fonts = work / "fonts"
    fonts.mkdir(parents=True)
    box = fonts / "Box-Regular.ttf"
    c._ttf({"A": lambda p: c.draw_box(p, 100, 0, 700, 700),
            "B": lambda p: (c.draw_box(p, 100, 0, 500, 700), c.draw_box(p, 300, 200, 800, 500)),
            "C": lambda p: c.draw_circle_quads(p, 450, 350, 350)},
           {ord(k): k for k in "ABC"}, widths={"A": 800, "B": 900, "C": 900}).save(str(box))
    quad = fonts / "Quad-Regular.ttf"
    c._ttf({"D": c.draw_D_quadratic}, {ord("D"): "D", ord("O"): "O"},
           composites={"O": [("D", (0, 0)), ("D", (50, 0))]}).save(str(quad))
    out = work / "out"
    box, quad = box.relative_to(work), quad.relative_to(work)  # as the documents record them
    here = Path.cwd()
    os.chdir(work)
    old = os.environ.get("SOURCE_DATE_EPOCH")
    os.environ["SOURCE_DATE_EPOCH"] = "1700000000"
    try:
        runs = [
            ["vectorize", box, "-o", "out/refined", "--letters", "ABC",
             "--format", "svg,ufo,json,ttf,otf"],
            ["vectorize", quad, "-o", "out/max-error", "--letters", "DO",
             "--max-error", "0.25", "--format", "ufo,json"],
            ["vectorize", box, "-o", "out/network", "--letters", "ABC", "--no-refine",
             "--format", "svg,json"],
            ["rasterize", box, "-o", "out/raster", "--letters", "A"],
        ]
        for args in runs:
            r = CliRunner().invoke(main, ["-q"] + [str(a) for a in args],
                                   catch_exceptions=False)
            assert r.exit_code == 0, (args, r.output)
        png = Path("out/raster/Box-Regular/A.png")
        for args in (["vectorize", png, "-o", "out/image", "--letter", "A"],
                     ["repair", png, "-o", "out/repair", "--letter", "A", "--passes", "2",
                      "--refine-steps", "40"]):
            r = CliRunner().invoke(main, ["-q"] + [str(a) for a in args],
                                   catch_exceptions=False)
            assert r.exit_code == 0, (args, r.output)
    finally:
        os.chdir(here)
        if old is None:
            del os.environ["SOURCE_DATE_EPOCH"]
        else:
            os.environ["SOURCE_DATE_EPOCH"] = old
    return {p.relative_to(out).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(out.rglob("*")) if p.is_file()}


def _read_manifest() -> dict[str, str]:
    rows = (ln.split("  ", 1) for ln in MANIFEST.read_text().splitlines() if ln.strip())
    return {path: digest for digest, path in rows}


def _produce_in_a_fresh_process(work: Path) -> dict[str, str]:
    """:func:`produce` in a new interpreter with one thread: no state of other tests (torch's
    thread count changes float sums) and the same result on any number of cores."""
    import json
    import subprocess
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
    code = (f"import json, sys; sys.path.insert(0, {str(HERE)!r}); import test_golden; "
            f"print(json.dumps(test_golden.produce(__import__('pathlib').Path({str(work)!r}))))")
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_outputs_are_byte_identical_to_the_golden_manifest(tmp_path):
    got = _produce_in_a_fresh_process(tmp_path)
    want = _read_manifest()
    assert sorted(got) == sorted(want), "a different set of output files"
    changed = [p for p in want if got[p] != want[p]]
    assert not changed, f"outputs changed (not byte-identical): {changed}"


if __name__ == "__main__":
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        digests = _produce_in_a_fresh_process(Path(d))
    MANIFEST.parent.mkdir(exist_ok=True)
    MANIFEST.write_text("".join(f"{h}  {p}\n" for p, h in digests.items()))
    print(f"wrote {MANIFEST} ({len(digests)} files)")
