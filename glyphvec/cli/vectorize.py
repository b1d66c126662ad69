"""The main job and its score: ``vectorize`` and ``eval``."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from glyphvec.cli.common import (Ctx, check_out_dir, fail, handle_errors, log, parse_letters,
                                 shifts_option)


# -- vectorize ---------------------------------------------------------------------------
@click.command()
@click.argument("inputs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("-o", "--output", "out", required=True, type=click.Path(path_type=Path))
@click.option("--letters", default=None, help="Characters (default: all the model has).")
@click.option("--letter", default=None, help="The letter of an image input.")
@click.option("--model", "model", default=None, type=click.Path(path_type=Path),
              help="A model file (default: the shipped one).")
@click.option("--device", default="auto", show_default=True)
@click.option("--font-number", default=0, show_default=True)
@click.option("--location", default=None, help="Variable font instance, e.g. wght=700.")
@click.option("--invert/--no-invert", default=None, help="Image polarity (default: detect).")
@click.option("--force", is_flag=True, help="Overwrite existing outputs.")
@click.option("--jobs", default=1, show_default=True, help="Worker processes (one model each).")
@click.option("--refine-steps", default=None, type=click.IntRange(min=0),
              help="Refinement steps against the exact outline (default: 150).")
@click.option("--no-refine", is_flag=True, help="The network's curves, not refined (--refine-steps 0); a glyph whose "
              "curves would fold or cross is fitted to its outline, without the polish.")
@click.option("--max-error", default=None, type=click.FloatRange(min=0.01),
              help="Adaptive: split curves until each is within PX pixels (at 128²).")
@click.option("--format", "formats", default="svg,ufo,json", show_default=True,
              help="Any of svg,ufo,json,ttf,otf (images: svg and json).")
@shifts_option
@handle_errors
def vectorize(inputs, out, letters, letter, model, device, font_number, location, invert,
              force, jobs, refine_steps, no_refine, max_error, formats, shifts):
    """Vectorise fonts, folders of fonts, or glyph images."""
    from glyphvec.inputs.fonts import parse_location
    from glyphvec.apps.vectorize import FORMATS, VectorizeOptions, classify_inputs, run_batch
    fmts = tuple(f.strip().lower() for f in formats.split(",") if f.strip())
    bad = [f for f in fmts if f not in FORMATS]
    if bad or not fmts:
        raise click.UsageError(f"--format {formats!r}: choose from {','.join(FORMATS)}")
    check_out_dir(out)
    items = classify_inputs(inputs)
    if not items:
        fail(f"{', '.join(map(str, inputs))}: no fonts or images found")
    opts = VectorizeOptions(out=out, letters=parse_letters(letters) if letters else None,
                            letter=letter, model=model, device=device,
                            font_number=font_number, location=parse_location(location),
                            invert=invert, force=force,
                            refine_steps=0 if no_refine else refine_steps,
                            max_error=max_error, formats=fmts, shifts=shifts)
    if no_refine and max_error:
        raise click.UsageError("--max-error refines; it cannot go with --no-refine")
    from tqdm import tqdm
    n_ok, n_glyphs, failures = 0, 0, []
    # closed however the batch ends (an error in run_batch included): a bar left open
    # stays in tqdm's list of bars, and the next batch in this process draws under it
    with tqdm(total=len(items), unit="input", file=sys.stderr, desc="vectorize",
              disable=Ctx.quiet or len(items) < 2) as bar:
        for path, r, err in run_batch(items, opts, jobs):
            bar.update(1)
            if err:
                failures.append(err)
                bar.write(f"glyphvec: error: {err}", file=sys.stderr)
                continue
            n_ok += 1
            n_glyphs += r["glyphs"]
            for msg in r["failed"]:
                bar.write(f"glyphvec: warning: {msg}", file=sys.stderr)
            if r.get("note") and not Ctx.quiet:
                bar.write(r["note"], file=sys.stderr)
            if len(items) < 2:
                log(f"{path}: {r['glyphs']} glyph{'' if r['glyphs'] == 1 else 's'}")
    if len(items) > 1:  # one input: its own line (or its error) says it all
        log(f"vectorised {n_glyphs} glyphs from {n_ok} of {len(items)} inputs"
            + (f"; {len(failures)} failed" if failures else ""))
    if failures:
        sys.exit(1)


# -- eval --------------------------------------------------------------------------------
@click.command("eval")
@click.argument("fonts", nargs=-1, type=click.Path(path_type=Path))
@click.option("--model", "model", default=None, type=click.Path(path_type=Path))
@click.option("--against", default=None, type=click.Path(path_type=Path),
              help="Score this UFO's glyphs instead of the model's predictions.")
@click.option("--letters", default=None)
@click.option("--split", type=click.Choice(["val", "train"]), default=None,
              help="Score the faces of a dataset split (with --data).")
@click.option("--data", default=None, type=click.Path(path_type=Path))
@click.option("--class", "cls", default=None, help="With --split: only faces of this class.")
@click.option("--limit", default=None, type=int, help="At most N fonts.")
@click.option("--json", "json_out", default=None, type=click.Path(path_type=Path))
@click.option("--markdown", "md_out", default=None, type=click.Path(path_type=Path),
              help="Also write mean and per-letter tables as markdown.")
@click.option("--device", default="auto", show_default=True)
@handle_errors
@click.option("--refine-steps", default=None, type=click.IntRange(min=0),
              help="Refinement steps, as vectorize (default: 150).")
@click.option("--no-refine", is_flag=True, help="Score the raw network output.")
@click.option("--max-error", default=None, type=click.FloatRange(min=0.01),
              help="Adaptive, as vectorize.")
@shifts_option
def eval_cmd(fonts, model, against, letters, split, data, cls, limit, json_out, md_out,
             device, refine_steps, no_refine, max_error, shifts):
    """Score vectorisation against the fonts' own outlines (docs/design.md, Metric)."""
    from glyphvec.apps.evaluate import evaluate, print_table, split_faces, spread
    items = [(Path(f), 0, {}, "") for f in fonts]
    if split:
        if not data:
            raise click.UsageError("--split needs --data")
        items += split_faces(Path(data), split, cls)
    if not items:
        raise click.UsageError("give fonts, or --split with --data")
    items = spread(items, limit)
    res = evaluate(items, model, against, parse_letters(letters) if letters else None, device,
                   log=log, refine_steps=0 if no_refine else refine_steps,
                   max_error=max_error, shifts=shifts)
    print_table(res)
    from glyphvec.files import atomic_write_text
    if json_out:
        atomic_write_text(json_out, json.dumps(res, indent=1))
    if md_out and res["mean"]["glyphs"]:
        from glyphvec.apps.evaluate import markdown
        what = f"split {split}" + (f", class {cls}" if cls else "") if split else "fonts"
        atomic_write_text(md_out, markdown(res, what))
    if res["failed_fonts"]:  # a batch scores the others, then reports the failure
        sys.exit(1)
