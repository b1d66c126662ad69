"""The ``glyphvec`` command line.

Imports are lazy: ``glyphvec --help`` and every subcommand's ``--help`` load neither torch
nor numba.  Exit status: 0 ok, 1 domain error (one line on stderr naming the file and
glyph; a traceback only with ``-vv``), 2 usage error (click's own).
"""
from __future__ import annotations

import functools
import string
import sys
from pathlib import Path

import click

DEFAULT_LETTERS = string.ascii_uppercase


class Ctx:
    verbose: int = 0
    quiet: bool = False


def log(msg: str, level: int = 0) -> None:
    if Ctx.quiet and level <= 0:
        return
    if level <= Ctx.verbose:
        click.echo(msg, err=True)


def fail(msg: str) -> "typing.NoReturn":  # noqa: F821
    click.echo(f"glyphvec: error: {msg}", err=True)
    sys.exit(1)


def handle_errors(fn):
    """One line and exit 1 for domain and OS errors; a traceback only with -vv."""
    @functools.wraps(fn)
    def wrapper(*a, **kw):
        from .errors import GlyphvecError
        try:
            return fn(*a, **kw)
        except (GlyphvecError, OSError, ValueError) as e:
            if Ctx.verbose >= 2:
                raise
            if isinstance(e, OSError) and e.filename:
                fail(f"{e.filename}: {e.strerror or e}")
            fail(str(e))
        except KeyboardInterrupt:
            click.echo("glyphvec: interrupted", err=True)
            sys.exit(130)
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


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("-v", "--verbose", count=True, help="More messages (-vv: tracebacks).")
@click.option("-q", "--quiet", is_flag=True, help="Only errors.")
@click.version_option(package_name="glyphvec")
def main(verbose: int, quiet: bool):
    """glyphvec: consistent vector outlines of glyphs from fonts and images.

    Fonts and images in, quadratic Bézier curves out (SVG, UFO, JSON), following
    Smirnov et al., "Deep Parametric Shape Predictions using Distance Fields".
    """
    Ctx.verbose, Ctx.quiet = verbose, quiet


# -- rasterize ---------------------------------------------------------------------------
@main.command()
@click.argument("fonts", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("-o", "--output", "out", required=True, type=click.Path(path_type=Path),
              help="Folder; writes OUT/<font stem>/<letter>.png and .npy.")
@click.option("--letters", default=None, help="Characters, e.g. A-Z or A,B,C (default A-Z).")
@click.option("--res", default=128, show_default=True, help="Raster size in pixels.")
@click.option("--field/--no-field", default=True, show_default=True,
              help="Also write the exact target distance field (pixels) as .npy.")
@click.option("--font-number", default=0, show_default=True, help="Face in a TTC/OTC.")
@click.option("--location", default=None, help="Variable font instance, e.g. wght=700,wdth=100.")
@click.option("--force", is_flag=True, help="Overwrite existing files.")
@handle_errors
def rasterize(fonts, out, letters, res, field, font_number, location, force):
    """Rasterize glyphs on the model's canvas (and their exact distance fields)."""
    import numpy as np
    from PIL import Image
    from .errors import GlyphvecError
    from .fonts import FontSource, find_fonts, parse_location
    from .io import atomic_path
    from .sample import sample_glyph

    check_out_dir(out)
    loc = parse_location(location)
    chars = parse_letters(letters)
    files = find_fonts(fonts)
    if not files:
        fail(f"{', '.join(map(str, fonts))}: no font files found")
    failures, done = [], 0
    for path in files:
        try:
            src = FontSource(path, font_number, loc)
        except GlyphvecError as e:
            failures.append(str(e))
            click.echo(f"glyphvec: error: {e}", err=True)
            continue
        d = out / path.stem
        for ch in chars:
            png, npy = d / f"{_safe_char(ch)}.png", d / f"{_safe_char(ch)}.npy"
            if not force and (png.exists() or (field and npy.exists())):
                failures.append(f"{png}: exists (use --force to overwrite)")
                click.echo(f"glyphvec: error: {failures[-1]}", err=True)
                continue
            try:
                s = sample_glyph(src.glyph(ch), res=res, field=field)
            except GlyphvecError as e:
                failures.append(str(e))
                click.echo(f"glyphvec: error: {e}", err=True)
                continue
            with atomic_path(png, ".png") as tmp:
                Image.fromarray(255 - s.raster).save(tmp, format="PNG")
            if field:
                with atomic_path(npy, ".npy") as tmp:
                    with open(tmp, "wb") as f:
                        np.save(f, s.field.astype(np.float32))
            done += 1
        log(f"{path}: done")
    log(f"rasterized {done} glyphs from {len(files)} fonts; {len(failures)} failed")
    if failures:
        sys.exit(1)


def _safe_char(ch: str) -> str:
    """File name for a character: itself when it is an ASCII letter or digit, else U+XXXX."""
    return ch if ch.isascii() and ch.isalnum() else f"U+{ord(ch):04X}"


# -- templates ---------------------------------------------------------------------------
@main.group()
def templates():
    """Make, list and draw curve templates (templates/*.json)."""


@templates.command("fit")
@click.option("--font", "font", required=True, type=click.Path(path_type=Path),
              help="A clean reference font.")
@click.option("--letter", "letters", default=None,
              help="Characters to fit (default A-Z), e.g. A or A-Z or 您.")
@click.option("--topology", default=None,
              help="Curves per loop, e.g. 15,4 (default: 15 then 4 per further loop, "
                   "loops by letter as in DESIGN.md §2).")
@click.option("--font-number", default=0, show_default=True)
@click.option("-o", "--output", "out", default=None, type=click.Path(path_type=Path),
              help="Folder to write into (default: the templates/ folder in use).")
@handle_errors
def templates_fit(font, letters, topology, font_number, out):
    """Fit templates to a reference glyph's outline."""
    from .fonts import FontSource
    from .sample import place
    from .templates import default_topology, fit_template, save_template, template_error, \
        template_dir
    src = FontSource(font, font_number)
    out = out or template_dir()
    topo = tuple(int(x) for x in topology.split(",")) if topology else None
    if topo is not None and (not topo or min(topo) < 2):
        raise click.BadParameter("each loop needs at least 2 curves", param_hint="--topology")
    for ch in parse_letters(letters):
        g = src.glyph(ch)
        _, oc = place(g.outline)
        tp = topo or default_topology(ch)
        t = fit_template(oc, tp, ch, ch, {"font": f"{src.info.name}", "file": Path(font).name,
                                          "topology": list(tp)})
        p = save_template(t, out)
        log(f"{p}: {ch} {','.join(map(str, tp))}, "
            f"error {template_error(t, oc) * 128:.2f} px at 128²")


@templates.command("simple")
@click.option("-o", "--output", "out", default=None, type=click.Path(path_type=Path))
@handle_errors
def templates_simple(out):
    """Write the three simple templates (one, two, three loops)."""
    from .templates import save_template, simple_template, template_dir
    for n in (1, 2, 3):
        log(str(save_template(simple_template(n), out or template_dir())))


@templates.command("show")
@click.option("-o", "--output", "out", required=True, type=click.Path(path_type=Path))
@click.option("--dir", "directory", default=None, type=click.Path(path_type=Path),
              help="Templates folder (default: the one in use).")
@handle_errors
def templates_show(out, directory):
    """Draw all templates into one PNG contact sheet."""
    from .preview import template_sheet
    from .templates import load_templates
    ts = load_templates(directory)
    template_sheet(list(ts.values()), out)
    log(f"{out}: {len(ts)} templates")


if __name__ == "__main__":  # pragma: no cover
    main()
