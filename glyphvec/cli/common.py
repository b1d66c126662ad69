"""What every command shares: messages (``log``, ``fail``), errors by kind
(``handle_errors``), the letters and shifts options, the output folder check."""
from __future__ import annotations

import functools
import sys
from pathlib import Path
from typing import NoReturn

import click

from glyphvec.constants import ALPHABET, SHIFTS

DEFAULT_LETTERS = ALPHABET

#: ``--shifts`` of the commands that run the network on pictures (``vectorize``, ``eval``,
#: ``repair``): a key of :data:`glyphvec.constants.SHIFTS`, given to the command as an int
shifts_option = click.option(
    "--shifts", default="1", show_default=True,
    type=click.Choice([str(k) for k in sorted(SHIFTS)]),
    callback=lambda ctx, param, value: int(value),
    help="Run the network on the picture moved by whole pixels along x (3: by one each way; "
         "5: by one and two) and average its curves: closer network curves for as many "
         "times its time (docs/accuracy.md, Shifts).")


class Ctx:
    verbose: int = 0
    quiet: bool = False
    debug: bool = False  # tracebacks instead of one-line errors


def log(msg: str, level: int = 0) -> None:
    if Ctx.quiet and level <= 0:
        return
    if level <= Ctx.verbose:
        click.echo(msg, err=True)


def fail(msg: str) -> NoReturn:
    click.echo(f"glyphvec: error: {msg}", err=True)
    sys.exit(1)


#: exit status of an internal error (a bug): EX_SOFTWARE of sysexits.h
EXIT_INTERNAL = 70


def handle_errors(fn):
    """Errors by kind.  A user error — :class:`~glyphvec.errors.GlyphvecError`, or an
    ``OSError`` (a file that cannot be read or written) — is one line naming the file (and
    glyph), exit 1.  Anything else is a bug in glyphvec: one line that says so, exit 70,
    and the traceback with ``--debug`` (or ``-vv``).  click's usage errors pass through
    (exit 2)."""
    @functools.wraps(fn)
    def wrapper(*a, **kw):
        from glyphvec.errors import GlyphvecError
        try:
            return fn(*a, **kw)
        except (click.exceptions.ClickException, click.exceptions.Abort,
                click.exceptions.Exit):
            raise
        except (GlyphvecError, OSError) as e:
            if Ctx.debug:
                raise
            if isinstance(e, OSError) and not isinstance(e, GlyphvecError) and e.filename:
                fail(f"{e.filename}: {e.strerror or e}")
            fail(str(e))
        except KeyboardInterrupt:
            click.echo("glyphvec: interrupted", err=True)
            sys.exit(130)
        except Exception as e:
            if Ctx.debug:
                raise
            what = (str(e).strip().splitlines() or [""])[0][:200]
            click.echo(f"glyphvec: internal error (a bug in glyphvec; please report it): "
                       f"{type(e).__name__}: {what} -- run again with --debug for the "
                       f"traceback", err=True)
            sys.exit(EXIT_INTERNAL)
    return wrapper


def parse_letters(text: str | None) -> str:
    if not text:
        return DEFAULT_LETTERS
    out = []
    for part in text.split(","):
        part = part.strip()
        if len(part) == 3 and part[1] == "-":
            out.extend(chr(c) for c in range(ord(part[0]), ord(part[2]) + 1))
        else:
            out.extend(part)
    return "".join(dict.fromkeys(out))


def check_out_dir(path: Path) -> None:
    if path.exists() and not path.is_dir():
        fail(f"{path}: output path exists and is not a folder")
