"""Byte identity of the main job's outputs on fixed inputs, with the shipped model.

A reorganisation of the code (or any change that claims to leave the outputs alone) must
keep every file that ``vectorize`` and ``repair`` write the same, byte for byte: the SHA-256
of each is in ``tests/golden/outputs.sha256``.  The inputs are built here with fontTools'
FontBuilder (a box, two overlapping boxes, a circle of quadratics, a TrueType 'D' with
implied points and a composite 'O') and one raster of the box; font files are written with
``SOURCE_DATE_EPOCH`` set, so their timestamps are fixed.

A change that is meant to change the outputs regenerates the file, and says so in its
commit:  ``python tests/test_golden.py``  (run from the repository root; ``--fresh`` drops
the other CPUs' digests of the CPU-dependent outputs, for a change such as a new model
that changes them everywhere: each other CPU adds its own again).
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


#: outputs whose bytes follow the CPU's vector unit: repair's come out differently on AVX2
#: and AVX-512 machines (with the step-50,000 model, 35 of the 38 files made on an AVX-512
#: machine came out the same on an AVX2 one; these three did not; where in repair's float
#: arithmetic they part is not traced). Their digests are kept per torch CPU capability
#: ("<digest>  <path>  cpu=AVX2"). With the model of 16adcbb (local-v9), an AVX-512 machine
#: gave the AVX2 machine's bytes for all three (twenty-first session of issue 19), while
#: bench/repair.py still parts on them (docs/repair.md).
CPU_DEPENDENT = ("repair/",)


def _cpu() -> str:
    import torch
    return torch.backends.cpu.get_cpu_capability()


def _read_manifest(cpu: str | None = None) -> dict[str, str]:
    """{path: digest} of the portable outputs and, for ``cpu``, of the CPU-dependent ones;
    ``cpu=None``: the raw rows, {(path, cpu or ""): digest}."""
    rows = {}
    for ln in MANIFEST.read_text().splitlines():
        if ln.strip():
            digest, path, *tag = ln.split("  ")
            rows[(path, tag[0].removeprefix("cpu=") if tag else "")] = digest
    if cpu is None:
        return rows
    return {p: d for (p, c), d in rows.items() if c in ("", cpu)}


def _write_manifest(digests: dict[str, str], cpu: str, fresh: bool = False) -> None:
    """This machine's digests; other CPUs' digests of the CPU-dependent outputs are kept,
    unless ``fresh`` (a change that changes the outputs on every CPU: a new model)."""
    rows = {k: d for k, d in (_read_manifest() if MANIFEST.exists() else {}).items()
            if k[1] and k[1] != cpu and not fresh}
    for p, d in digests.items():
        rows[(p, cpu if p.startswith(CPU_DEPENDENT) else "")] = d
    MANIFEST.write_text("".join(f"{d}  {p}" + (f"  cpu={c}" if c else "") + "\n"
                                for (p, c), d in sorted(rows.items())))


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
    want = _read_manifest(_cpu())
    portable = sorted(p for p in got if not p.startswith(CPU_DEPENDENT))
    assert portable == sorted(p for p in want if not p.startswith(CPU_DEPENDENT)), \
        "a different set of output files"
    assert all(p in got for p in want), "a different set of output files"
    changed = [p for p in want if got[p] != want[p]]
    assert not changed, f"outputs changed (not byte-identical): {changed}"
    unchecked = sorted(p for p in got if p not in want)
    if unchecked:  # no digest recorded for this CPU yet: `python tests/test_golden.py` adds it
        import warnings
        warnings.warn(f"golden: no digests for CPU {_cpu()}: {unchecked} not checked")


def test_manifest_keeps_other_cpus_digests(tmp_path, monkeypatch):
    monkeypatch.setattr(sys.modules[__name__], "MANIFEST", tmp_path / "m.sha256")
    _write_manifest({"a.svg": "1", "repair/A.svg": "2"}, "AVX512")
    _write_manifest({"a.svg": "1", "repair/A.svg": "3"}, "AVX2")
    assert _read_manifest("AVX2") == {"a.svg": "1", "repair/A.svg": "3"}
    assert _read_manifest("AVX512") == {"a.svg": "1", "repair/A.svg": "2"}
    assert _read_manifest("NEON") == {"a.svg": "1"}
    _write_manifest({"a.svg": "4", "repair/A.svg": "5"}, "AVX2", fresh=True)
    assert _read_manifest() == {("a.svg", ""): "4", ("repair/A.svg", "AVX2"): "5"}


if __name__ == "__main__":
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        digests = _produce_in_a_fresh_process(Path(d))
    MANIFEST.parent.mkdir(exist_ok=True)
    _write_manifest(digests, _cpu(), fresh="--fresh" in sys.argv)
    print(f"wrote {MANIFEST} ({len(digests)} files; {', '.join(CPU_DEPENDENT)} for CPU {_cpu()})")
