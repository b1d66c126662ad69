"""The ``glyphvec`` command line: the ``main`` group, and the commands of its modules
(:mod:`~glyphvec.cli.vectorize`, :mod:`~glyphvec.cli.library`, :mod:`~glyphvec.cli.train`,
:mod:`~glyphvec.cli.data`).  Each command parses its options and calls the library;
what it does lives in :mod:`glyphvec.apps`, :mod:`glyphvec.model` and below.

Imports are lazy: ``glyphvec --help`` and every subcommand's ``--help`` load neither torch
nor numba.  Exit status: 0 ok; 1 a user error (one line on stderr naming the file and
glyph); 2 a usage error (click's own); 70 an internal error, a bug (one line, and the
traceback with ``--debug``); 130 interrupted.
"""
from __future__ import annotations

import click

from glyphvec.cli.common import Ctx


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("-v", "--verbose", count=True, help="More messages (-vv: tracebacks).")
@click.option("-q", "--quiet", is_flag=True, help="Only errors.")
@click.option("--debug", is_flag=True, help="Tracebacks instead of one-line errors.")
@click.version_option(package_name="glyphvec")
def main(verbose: int, quiet: bool, debug: bool):
    """glyphvec: consistent vector outlines of glyphs from fonts and images.

    Fonts and images in, quadratic Bézier curves out (SVG, UFO, JSON), following
    Smirnov et al., "Deep Parametric Shape Predictions using Distance Fields".
    """
    Ctx.verbose, Ctx.quiet, Ctx.debug = verbose, quiet, debug or verbose >= 2


from glyphvec.cli import data  # noqa: E402
main.add_command(data.rasterize)
main.add_command(data.templates)
main.add_command(data.dataset)
from glyphvec.cli import train  # noqa: E402
main.add_command(train.train)
main.add_command(train.train_classifier)
main.add_command(train.model)
from glyphvec.cli import vectorize  # noqa: E402
main.add_command(vectorize.vectorize)
main.add_command(vectorize.eval_cmd)
from glyphvec.cli import library  # noqa: E402
main.add_command(library.index_cmd)
main.add_command(library.neighbors)
main.add_command(library.blend)
main.add_command(library.interpolate)
main.add_command(library.mix)
main.add_command(library.repair)
main.add_command(library.explore)


def run() -> None:
    """The ``glyphvec`` console script: :func:`main`, then an exit that skips tearing the
    interpreter down.  Once torch and numba are loaded, the interpreter's shutdown (module
    by module, object by object) takes ~0.5 s on the project machine (docs/benchmarks.md),
    longer than some commands' work; every file is written and closed by then, the exit
    handlers (``atexit``: temporary folders, worker pools) still run, and the streams are
    flushed first."""
    import atexit
    import os
    import sys
    try:
        main()
        code = 0
    except SystemExit as e:
        if e.code is None or isinstance(e.code, int):
            code = e.code or 0
        else:  # sys.exit("message")
            print(e.code, file=sys.stderr)
            code = 1
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe: nothing more to say on it
            pass
    os._exit(code)
