import subprocess
import sys

import numpy as np
from click.testing import CliRunner
from PIL import Image

from glyphvec.cli import main


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def test_help_does_not_import_torch():
    code = ("import sys\nfrom click.testing import CliRunner\nfrom glyphvec.cli import main\n"
            "cmds = [[]]\n"
            "for c, cmd in main.commands.items():\n"
            "    cmds.append([c])\n"
            "    cmds += [[c, s] for s in getattr(cmd, 'commands', {})]\n"
            "for c in cmds:\n"
            "    r = CliRunner().invoke(main, c + ['--help'])\n"
            "    assert r.exit_code == 0, (c, r.output)\n"
            "bad = [m for m in ('torch', 'numba') if m in sys.modules]\n"
            "assert not bad, bad\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_rasterize_writes_png_and_field(tmp_path, box_font):
    out = tmp_path / "out"
    r = run("rasterize", box_font, "-o", out, "--letters", "A,C")
    assert r.exit_code == 0, r.output
    png = out / "Box-Regular" / "A.png"
    im = np.asarray(Image.open(png))
    assert im.shape == (128, 128) and im.min() == 0 and im.max() == 255
    field = np.load(out / "Box-Regular" / "C.npy")
    assert field.shape == (128, 128) and field.min() < 0.5 and field.max() > 20
    # again without --force: refuses, keeps the file
    r = run("rasterize", box_font, "-o", out, "--letters", "A")
    assert r.exit_code == 1 and "exists" in r.output
    assert run("rasterize", box_font, "-o", out, "--letters", "A", "--force").exit_code == 0


def test_rasterize_batch_reports_failures_and_carries_on(tmp_path, box_font):
    bad = tmp_path / "bad.ttf"
    bad.write_bytes(b"\0" * 100)
    out = tmp_path / "o"
    r = run("rasterize", bad, box_font, "-o", out, "--letters", "A,Z", "--no-field")
    assert r.exit_code == 1
    lines = [ln for ln in r.output.splitlines() if ln.startswith("glyphvec: error")]
    assert any("bad.ttf" in ln for ln in lines)
    assert any("'Z'" in ln and "Box-Regular.ttf" in ln for ln in lines)
    assert (out / "Box-Regular" / "A.png").exists()
    assert "Traceback" not in r.output
    assert not list(out.rglob("*.tmp*"))


def test_output_path_that_is_a_file(tmp_path, box_font):
    f = tmp_path / "file"
    f.write_text("x")
    r = run("rasterize", box_font, "-o", f)
    assert r.exit_code == 1 and "not a folder" in r.output


def test_usage_error_is_status_2(box_font):
    assert run("rasterize", box_font).exit_code == 2


def test_templates_fit_and_show(tmp_path, quad_font):
    r = run("templates", "fit", "--font", quad_font, "--letter", "D", "--topology", "6,4",
            "-o", tmp_path)
    assert r.exit_code == 0, r.output
    assert (tmp_path / "U+0044.json").exists()
    r = run("templates", "show", "--dir", tmp_path, "-o", tmp_path / "sheet.png")
    assert r.exit_code == 0 and (tmp_path / "sheet.png").stat().st_size > 1000
