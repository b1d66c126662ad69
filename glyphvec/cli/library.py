"""Applications on the curve space: ``index``, ``neighbors``, ``interpolate``, ``mix``, ``repair``, ``explore``."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from glyphvec.cli.common import (Ctx, check_out_dir, fail, handle_errors, log, parse_letters,
                                 shifts_option)


# -- index / neighbors -------------------------------------------------------------------
@click.command("index")
@click.argument("inputs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("-o", "--output", "out", required=True, type=click.Path(path_type=Path),
              help="The index file (.gvidx).")
@click.option("--add", is_flag=True, help="Extend an existing index.")
@click.option("--force", is_flag=True, help="Replace an existing index.")
@click.option("--letters", default=None, help="Characters (default: all the model has).")
@click.option("--model", "model", default=None, type=click.Path(path_type=Path))
@click.option("--device", default="auto", show_default=True)
@click.option("--jobs", default=1, show_default=True, help="Worker processes.")
@handle_errors
def index_cmd(inputs, out, add, force, letters, model, device, jobs):
    """Vectorise a font collection into a curve-space index (resumable)."""
    from glyphvec.apps.library import build_index
    partial = out.with_name(out.name + ".partial")
    if out.exists() and not (add or force) and not partial.exists():
        fail(f"{out}: exists (use --add to extend it or --force to replace it)")
    if out.exists() and force and not add:
        out.unlink()
    from tqdm import tqdm
    # closed however build_index ends, so an error's line starts a line of its own
    with tqdm(unit="face", file=sys.stderr, desc="index", disable=Ctx.quiet,
              delay=1.0) as bar:
        def total(n):
            bar.total = n
            bar.refresh()
        r = build_index(inputs, out, model, device,
                        parse_letters(letters) if letters else None, add, jobs,
                        progress=bar.update, log=log, on_total=total)
    for msg in r["failed"]:
        log(f"glyphvec: warning: {msg}")
    log(f"indexed {r['glyphs']} glyphs from {r['faces']} faces into {out} "
        f"({r['total']} glyphs in all)" + (f"; {len(r['failed'])} failed" if r["failed"] else ""))


def _warn_other_model(lib, pred, index_path) -> None:
    """A warning when the index holds another model's curves than the query's."""
    other = lib.other_model(pred)
    if other:
        log(f"glyphvec: warning: {index_path}: {other}; distances compare two models' "
            "curves: pass --model naming that model, or build a new index")


@click.command()
@click.argument("query")
@click.option("--index", "index_path", required=True, type=click.Path(path_type=Path))
@click.option("-k", default=7, show_default=True, type=click.IntRange(min=1))
@click.option("--letter", default=None, help="The letter (fonts; images are recognised).")
@click.option("--model", "model", default=None, type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="JSON on stdout.")
@click.option("-o", "--output", "out", default=None, type=click.Path(path_type=Path),
              help="A contact sheet PNG: the query, then its neighbours.")
@handle_errors
def neighbors(query, index_path, k, letter, model, as_json, out):
    """The k nearest glyphs of the index to QUERY (an image, or a font with --letter)."""
    from glyphvec.apps.query import curves_of, load_query
    from glyphvec.apps.library import Library
    from glyphvec.apps.predict import Predictor
    lib = Library.load(index_path)
    pred = Predictor(model)
    _warn_other_model(lib, pred, index_path)
    q = load_query(pred, query, letter, log=log)
    cs = curves_of(pred, q)
    hits = lib.search(q.char, cs.points, k)
    if not hits:
        fail(f"{index_path}: no {q.char!r} in the index")
    rows = [dict(rank=i + 1, distance=round(d, 6), **lib.describe(r))
            for i, (r, d) in enumerate(hits)]
    if as_json:
        click.echo(json.dumps({"query": str(query), "letter": q.char,
                               "recognised": q.recognised, "neighbors": rows}, indent=1))
    else:
        for r in rows:
            click.echo(f"{r['rank']:3d}  {r['distance']:.4f}  {r['family']} {r['style']}  "
                       f"{r['file']}" + (f"#{r['face_index']}" if r["face_index"] else ""))
    if out:
        from glyphvec.apps.library import neighbour_sheet
        neighbour_sheet(pred, lib, q, hits, out)
        log(f"wrote {out}")


# -- blend / interpolate / mix / repair --------------------------------------------------
@click.command()
@click.argument("fonts", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("-o", "--output", "out", required=True, type=click.Path(path_type=Path))
@click.option("--letters", default=None,
              help="Characters (default: those of the model's that every font has).")
@click.option("--max-error", default=None, type=click.FloatRange(min=0.01),
              help="Split curves (in every master alike) until each is within PX pixels "
                   "(at 128²).")
@click.option("--name", default=None, help="The output's name (default: from the fonts).")
@click.option("--model", "model", default=None, type=click.Path(path_type=Path))
@click.option("--force", is_flag=True)
@handle_errors
def blend(fonts, out, letters, max_error, name, model, force):
    """A variable font from FONTS: the first is the default master, each other one the far
    end of an axis of its own (B001, B002, ...: 0 to 100)."""
    from glyphvec.apps.blend import blend_fonts
    from glyphvec.apps.predict import Predictor
    if len(fonts) < 2:
        raise click.UsageError("blend needs at least two fonts")
    check_out_dir(out)
    pred = Predictor(model)
    chosen = parse_letters(letters) if letters else None
    r = blend_fonts(pred, list(fonts), out, chosen, max_error, force, name)
    log(f"wrote {r['variable_font']}, {r['designspace']} and {len(r['masters'])} master UFOs "
        f"({r['glyphs']} glyphs; axes " + ", ".join(f"{t} {n!r}" for t, n in r["axes"]) + ")")



@click.command()
@click.argument("a")
@click.argument("b")
@click.option("--index", "index_path", required=True, type=click.Path(path_type=Path))
@click.option("--steps", default=8, show_default=True, type=click.IntRange(min=2))
@click.option("--letter", default=None, help="Letter for font inputs (or FONT:A).")
@click.option("--model", "model", default=None, type=click.Path(path_type=Path))
@click.option("-o", "--output", "out", required=True, type=click.Path(path_type=Path))
@click.option("--force", is_flag=True)
@handle_errors
def interpolate(a, b, index_path, steps, letter, model, out, force):
    """A straight path in curve space from A to B, with the nearest real glyph at each step."""
    from glyphvec.apps.interpolate import write_interpolation
    from glyphvec.apps.library import Library
    from glyphvec.apps.predict import Predictor
    from glyphvec.apps.query import load_query
    check_out_dir(out)
    lib = Library.load(index_path)
    pred = Predictor(model)
    _warn_other_model(lib, pred, index_path)
    qa, qb = load_query(pred, a, letter, log=log), load_query(pred, b, letter, log=log)
    ta, tb = pred.topologies[qa.char], pred.topologies[qb.char]
    if ta != tb:
        fail(f"{a} ({qa.char}) and {b} ({qb.char}): their templates differ in topology "
             f"({ta.loop_sizes} against {tb.loop_sizes}), no path between them")
    frames, strip = write_interpolation(pred, lib, qa, qb, steps, out, force, echo=click.echo)
    log(f"wrote {frames} frames and {strip}")


@click.command()
@click.option("--style", "style", required=True, type=click.Path(path_type=Path),
              help="The font whose outline is warped.")
@click.option("--structure", required=True, type=click.Path(path_type=Path),
              help="The font whose curves give the structure.")
@click.option("--letter", required=True)
@click.option("--model", "model", default=None, type=click.Path(path_type=Path))
@click.option("--grid", "grid", multiple=True, type=click.Path(path_type=Path),
              help="Fonts for a style × structure matrix PNG (repeat the option).")
@click.option("-o", "--output", "out", required=True, type=click.Path(path_type=Path))
@click.option("--force", is_flag=True)
@handle_errors
def mix(style, structure, letter, model, grid, out, force):
    """Warp STYLE's outline of a letter onto STRUCTURE's curves (the paper's mixing)."""
    from glyphvec.apps.mix import mix_glyphs
    from glyphvec.apps.predict import Predictor
    check_out_dir(out)
    pred = Predictor(model)
    r = mix_glyphs(pred, style, structure, letter, out, force, grid, log=log)
    log(f"wrote {', '.join(str(p) for p in r)}")


@click.command()
@click.argument("images", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("-o", "--output", "out", required=True, type=click.Path(path_type=Path))
@click.option("--letter", default=None, help="The letter (default: recognised).")
@click.option("--model", "model", default=None, type=click.Path(path_type=Path))
@click.option("--force", is_flag=True)
@click.option("--refine-steps", default=100, show_default=True, type=click.IntRange(min=0),
              help="Robust refinement steps (0: the network's prior alone).")
@click.option("--passes", default=5, show_default=True, type=click.IntRange(min=1),
              help="Network + refinement passes; each after the first shows the network "
                   "the image with the last curves filled in, and each refines against "
                   "the image with that prediction put in where ink is missing.")
@shifts_option
@handle_errors
def repair(images, out, letter, model, force, refine_steps, passes, shifts):
    """Vectorise noisy, broken or partly missing glyph images from the learned prior.

    For each IMAGE writes OUT/<stem>.svg, OUT/<stem>.json (image pixel coordinates) and
    OUT/<stem>.compare.png; with one IMAGE, -o may name the SVG itself (fixed.svg: then
    fixed.json and fixed.compare.png beside it)."""
    from glyphvec.apps.repair import repair_image
    from glyphvec.errors import GlyphvecError
    from glyphvec.apps.predict import Predictor
    stem = None
    if out.suffix.lower() == ".svg" and not out.is_dir():
        if len(images) != 1:
            fail(f"{out}: -o names one SVG file, but {len(images)} images were given "
                 f"(give a folder)")
        out, stem = out.parent, out.stem
    check_out_dir(out)
    pred = Predictor(model, shifts=shifts)
    failures = 0
    from tqdm import tqdm
    with tqdm(total=len(images), unit="image", file=sys.stderr, desc="repair",
              disable=Ctx.quiet or len(images) < 2) as bar:
        for p in images:
            try:
                repair_image(pred, p, out, letter, force, steps=refine_steps, passes=passes,
                             log=None if Ctx.quiet else
                             lambda m: bar.write(m, file=sys.stderr), stem=stem)
            except (GlyphvecError, OSError) as e:
                failures += 1
                bar.write(f"glyphvec: error: {e}", file=sys.stderr)
            bar.update(1)
    if len(images) > 1 or not failures:  # one image that failed: its error says it all
        log(f"repaired {len(images) - failures} of {len(images)} images"
            + (f"; {failures} failed" if failures else ""))
    if failures:
        sys.exit(1)


# -- explore -----------------------------------------------------------------------------
@click.command()
@click.option("--index", "index_path", required=True, type=click.Path(path_type=Path))
@click.option("--port", default=8765, show_default=True, type=click.IntRange(0, 65535))
@click.option("--host", default="127.0.0.1", show_default=True,
              help="Interface to bind (loopback by default; the page has no login).")
@click.option("--model", "model", default=None, type=click.Path(path_type=Path))
@handle_errors
def explore(index_path, port, host, model):
    """Browse an index by dragging a glyph's control points (a local web page)."""
    from glyphvec.apps.explore import serve
    from glyphvec.apps.library import Library
    from glyphvec.apps.predict import Predictor
    lib = Library.load(index_path)
    pred = Predictor(model)
    _warn_other_model(lib, pred, index_path)
    srv = serve(lib, pred, host, port)
    h, p = srv.server_address[:2]
    click.echo(f"glyphvec explore: http://{h}:{p}/  (Ctrl-C to stop)", err=True)
    try:
        srv.serve_forever()
    finally:
        srv.server_close()
