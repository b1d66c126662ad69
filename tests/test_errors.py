"""Errors by kind (glyphvec/cli/common.py): a user error is one line naming the file, exit 1;
any other exception is a bug: one line that says so, exit 70, the traceback with --debug."""
from __future__ import annotations

import click
from click.testing import CliRunner

from glyphvec.cli import main
from glyphvec.cli.common import EXIT_INTERNAL, handle_errors
from glyphvec.errors import GlyphvecError


def _group(exc: BaseException):
    @click.command()
    @handle_errors
    def boom():
        raise exc
    main.add_command(boom, "boom-test")
    return main


def _invoke(exc, *flags):
    try:
        return CliRunner().invoke(_group(exc), [*flags, "boom-test"])
    finally:
        main.commands.pop("boom-test", None)


def test_a_user_error_is_one_line_and_exit_1():
    r = _invoke(GlyphvecError("not a font file", "x.ttf", "A"))
    assert r.exit_code == 1
    assert r.output.strip() == "glyphvec: error: x.ttf: glyph 'A': not a font file"


def test_an_unreadable_file_is_a_user_error():
    r = _invoke(PermissionError(13, "Permission denied", "/root/x.ttf"))
    assert r.exit_code == 1
    assert r.output.strip() == "glyphvec: error: /root/x.ttf: Permission denied"


def test_any_other_exception_is_an_internal_error():
    for exc in (ValueError("shapes (3,) and (4,) differ"), TypeError("bad operand")):
        r = _invoke(exc)
        assert r.exit_code == EXIT_INTERNAL == 70
        lines = r.output.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("glyphvec: internal error")
        assert type(exc).__name__ in lines[0] and "--debug" in lines[0]
        assert "Traceback" not in r.output


def test_debug_shows_the_traceback():
    r = _invoke(TypeError("bad operand"), "--debug")
    assert isinstance(r.exception, TypeError)  # not turned into an exit status: it propagates
    r = _invoke(GlyphvecError("not a font file", "x.ttf"), "--debug")
    assert isinstance(r.exception, GlyphvecError)


def test_usage_errors_stay_click_s_own():
    r = _invoke(click.UsageError("--format 'x': choose from svg"))
    assert r.exit_code == 2 and "Usage:" in r.output


def test_a_real_command_reports_a_bad_input_as_a_user_error(tmp_path):
    bad = tmp_path / "bad.ttf"
    bad.write_bytes(b"not a font at all")
    r = CliRunner().invoke(main, ["vectorize", str(bad), "-o", str(tmp_path / "out")])
    assert r.exit_code == 1 and "bad.ttf" in r.output and "internal error" not in r.output


def _script(tmp_path, argv, extra=""):
    """The console script (glyphvec.cli.run) in a fresh interpreter."""
    import subprocess
    import sys
    code = (f"import atexit, sys\n{extra}\nsys.argv = {['glyphvec', *argv]!r}\n"
            "from glyphvec.cli import run\nrun()\n")
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=tmp_path, timeout=120)


def test_the_console_script_keeps_exit_status_output_and_exit_handlers(tmp_path):
    """run() leaves without tearing the interpreter down: the exit status is main's, what
    was printed is flushed, and the exit handlers still run."""
    r = _script(tmp_path, ["vectorize", str(tmp_path / "missing.ttf"), "-o", "out"],
                extra="atexit.register(lambda: print('handlers ran'))")
    assert r.returncode == 1
    assert "missing.ttf" in r.stderr and r.stdout.strip() == "handlers ran"
    assert not (tmp_path / "out").exists()
    r = _script(tmp_path, ["--help"])
    assert r.returncode == 0 and "vectorize" in r.stdout and r.stdout.endswith("\n")
    r = _script(tmp_path, ["vectorize", "--bogus"])
    assert r.returncode == 2 and "No such option" in r.stderr
