"""Commands on data: ``rasterize``, ``templates`` (fit, simple, show), ``dataset`` (fetch, build,
distill)."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from glyphvec.apps.distill import REFINERS  # numpy only: --help stays light
from glyphvec.constants import RES
from glyphvec.cli.common import Ctx, check_out_dir, fail, handle_errors, log, parse_letters


# -- rasterize ---------------------------------------------------------------------------
@click.command()
@click.argument("fonts", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("-o", "--output", "out", required=True, type=click.Path(path_type=Path),
              help="Folder; writes OUT/<font stem>/<letter>.png and .npy.")
@click.option("--letters", default=None, help="Characters, e.g. A-Z or A,B,C (default A-Z).")
@click.option("--res", default=RES, show_default=True, help="Raster size in pixels.")
@click.option("--field/--no-field", default=True, show_default=True,
              help="Also write the exact target distance field (pixels) as .npy.")
@click.option("--font-number", default=0, show_default=True, help="Face in a TTC/OTC.")
@click.option("--location", default=None, help="Variable font instance, e.g. wght=700,wdth=100.")
@click.option("--force", is_flag=True, help="Overwrite existing files.")
@handle_errors
def rasterize(fonts, out, letters, res, field, font_number, location, force):
    """Rasterize glyphs on the model's canvas (and their exact distance fields)."""
    from glyphvec.apps.rasterize import rasterize_font
    from glyphvec.errors import GlyphvecError
    from glyphvec.inputs.fonts import find_fonts, parse_location

    check_out_dir(out)
    loc = parse_location(location)
    chars = parse_letters(letters)
    files = find_fonts(fonts)
    if not files:
        fail(f"{', '.join(map(str, fonts))}: no font files found")
    failures, done = [], 0
    for path in files:
        try:
            n, failed = rasterize_font(path, out, chars, res, field, font_number, loc, force)
        except GlyphvecError as e:
            failures.append(str(e))
            click.echo(f"glyphvec: error: {e}", err=True)
            continue
        for msg in failed:
            click.echo(f"glyphvec: error: {msg}", err=True)
        failures += failed
        done += n
        log(f"{path}: done")
    log(f"rasterized {done} glyphs from {len(files)} fonts; {len(failures)} failed")
    if failures:
        sys.exit(1)


# -- templates ---------------------------------------------------------------------------
@click.group()
def templates():
    """Make, list and draw curve templates (glyphvec/data/templates/*.json)."""


@templates.command("fit")
@click.option("--font", "font", required=True, type=click.Path(path_type=Path),
              help="A clean reference font.")
@click.option("--letter", "letters", default=None,
              help="Characters to fit (default A-Z), e.g. A or A-Z or 您.")
@click.option("--topology", default=None,
              help="Curves per loop, e.g. 15,4 (default: 15 then 4 per further loop, "
                   "loops by letter as in docs/design.md, Contracts).")
@click.option("--font-number", default=0, show_default=True)
@click.option("-o", "--output", "out", default=None, type=click.Path(path_type=Path),
              help="Folder to write into (default: glyphvec/data/templates/ of the package in use).")
@handle_errors
def templates_fit(font, letters, topology, font_number, out):
    """Fit templates to a reference glyph's outline."""
    from glyphvec.inputs.fonts import FontSource
    from glyphvec.inputs.canvas import place
    from glyphvec.model.templates import default_topology, fit_template, save_template, template_error, \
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
            f"error {template_error(t, oc) * RES:.2f} px at 128²")


@templates.command("simple")
@click.option("-o", "--output", "out", default=None, type=click.Path(path_type=Path))
@handle_errors
def templates_simple(out):
    """Write the three simple templates (one, two, three loops)."""
    from glyphvec.model.templates import save_template, simple_template, template_dir
    for n in (1, 2, 3):
        log(str(save_template(simple_template(n), out or template_dir())))


@templates.command("show")
@click.option("-o", "--output", "out", required=True, type=click.Path(path_type=Path))
@click.option("--dir", "directory", default=None, type=click.Path(path_type=Path),
              help="Templates folder (default: the one in use).")
@handle_errors
def templates_show(out, directory):
    """Draw all templates into one PNG contact sheet."""
    from glyphvec.output.preview import template_sheet
    from glyphvec.model.templates import load_templates
    ts = load_templates(directory)
    template_sheet(list(ts.values()), out)
    log(f"{out}: {len(ts)} templates")


# -- dataset -----------------------------------------------------------------------------
@click.group()
def dataset():
    """Fetch the training corpus and build datasets from fonts."""


@dataset.command("fetch")
@click.option("-o", "--output", "out", required=True, type=click.Path(path_type=Path),
              help="Folder for the corpus (debian/ and pypi/ inside).")
@click.option("--no-debian", is_flag=True, help="Skip the Debian packages.")
@click.option("--no-pypi", is_flag=True, help="Skip the PyPI wheels.")
@handle_errors
def dataset_fetch(out, no_debian, no_pypi):
    """Download the corpus listed in glyphvec/data/corpus/ (resumable)."""
    from glyphvec.inputs.corpus import fetch
    s = fetch(out, debian=not no_debian, pypi=not no_pypi)
    log(f"debian: {s['debian_ok']} ok, {len(s['debian_failed'])} failed; "
        f"pypi: {s['pypi_ok']} ok, {len(s['pypi_failed'])} failed")
    if s["debian_failed"] or s["pypi_failed"]:
        fail(f"{out}: could not fetch {', '.join(s['debian_failed'] + s['pypi_failed'])}")


@dataset.command("build")
@click.argument("sources", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("-o", "--output", "out", required=True, type=click.Path(path_type=Path))
@click.option("--letters", default=None, help="Characters (default A-Z).")
@click.option("--res", default=RES, show_default=True, help="Raster size.")
@click.option("--field-res", default=64, show_default=True, help="Target field (loss) grid.")
@click.option("--jobs", default=1, show_default=True, help="Worker processes.")
@click.option("--limit", default=None, type=int, help="Take only the first N faces.")
@handle_errors
def dataset_build(sources, out, letters, res, field_res, jobs, limit):
    """Build a memory-mapped dataset (resumable: run again to finish)."""
    from glyphvec.model.dataset import build
    check_out_dir(out)
    s = build(sources, out, parse_letters(letters), res, field_res, jobs, limit,
              progress=not Ctx.quiet)
    log(json.dumps(s, indent=1))


@dataset.command("distill")
@click.argument("data", type=click.Path(path_type=Path))
@click.option("--name", required=True, help="The distill set's name (DATA/distill/NAME/).")
@click.option("--model", "model", default=None, type=click.Path(path_type=Path),
              help="The model whose refined curves are the targets (default: the shipped one).")
@click.option("--limit", default=None, type=int, help="Only the first N training rows.")
@click.option("--refiner", type=click.Choice(REFINERS), default="clean",
              show_default=True, help="clean: fitted to the outline by correspondence (points "
              "placed afresh); gradient: the network's own points moved onto the outline.")
@handle_errors
def dataset_distill(data, name, model, limit, refiner):
    """Self-distillation targets: the training glyphs' curves refined from MODEL's
    prediction against their outlines, for `glyphvec train --distill NAME`.  Stopped part
    way, the same command goes on from its last save (every 25 faces)."""
    from tqdm import tqdm
    from glyphvec.apps.distill import distill_dataset
    from glyphvec.apps.predict import Predictor
    from glyphvec.model.dataset import GlyphData
    rows = len(GlyphData(data, "train"))  # not a dataset: the one-line error, before a bar
    pred = Predictor(model)
    # delay: no bar before an error found up front or a set that is already made
    with tqdm(total=min(limit or rows, rows), unit="glyph", file=sys.stderr, desc="distill",
              disable=Ctx.quiet, delay=1) as bar:
        meta = distill_dataset(pred, data, name, limit, progress=bar.update,
                               refiner=refiner)
    log(json.dumps(meta, indent=1))
