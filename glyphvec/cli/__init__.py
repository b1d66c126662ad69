"""The ``glyphvec`` command line.

Imports are lazy: ``glyphvec --help`` and every subcommand's ``--help`` load neither torch
nor numba.  Exit status: 0 ok, 1 domain error (one line on stderr naming the file and
glyph; a traceback only with ``-vv``), 2 usage error (click's own).
"""
from __future__ import annotations

import functools
import json
import string
import sys
from pathlib import Path
from typing import NoReturn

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


def fail(msg: str) -> NoReturn:
    click.echo(f"glyphvec: error: {msg}", err=True)
    sys.exit(1)


def handle_errors(fn):
    """One line and exit 1 for domain and OS errors; a traceback only with -vv."""
    @functools.wraps(fn)
    def wrapper(*a, **kw):
        from glyphvec.errors import GlyphvecError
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
    from glyphvec.errors import GlyphvecError
    from glyphvec.inputs.fonts import FontSource, find_fonts, parse_location
    from glyphvec.files import atomic_path
    from glyphvec.inputs.canvas import sample_glyph
    from glyphvec.output.export import char_file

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
            png, npy = d / f"{char_file(ch)}.png", d / f"{char_file(ch)}.npy"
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


# -- templates ---------------------------------------------------------------------------
@main.group()
def templates():
    """Make, list and draw curve templates (glyphvec/data/templates/*.json)."""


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
            f"error {template_error(t, oc) * 128:.2f} px at 128²")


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
@main.group()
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
@click.option("--res", default=128, show_default=True, help="Raster size.")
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


# -- train -------------------------------------------------------------------------------
def _given_on_command_line(given: dict, renames: dict) -> dict:
    """The entries of ``given`` (config field → value) whose option was typed on this command
    line (``renames``: option name → field name where they differ), for --resume: a run
    keeps its own settings except those."""
    from click.core import ParameterSource
    ctx = click.get_current_context()
    out = {}
    for name in ctx.params:
        key = renames.get(name, name)
        if key in given and ctx.get_parameter_source(name) == ParameterSource.COMMANDLINE:
            out[key] = given[key]
    return out


def _resumed_settings(out: Path, config_cls, given: dict, renames: dict, what: str,
                      check=None) -> tuple[dict, dict]:
    """For --resume: the run's saved ``config.json`` and the ``config_cls`` fields to build
    its config from — the run's own values, except those this command line gives
    (:func:`_given_on_command_line`).  ``data``, ``out`` and ``model`` are left to the
    caller: a run trains in the --out it is given (a copied run folder once trained into
    the folder its config.json named).  ``check(saved)`` may raise on a bad file."""
    import dataclasses
    from glyphvec.errors import GlyphvecError
    try:
        saved = json.loads((out / "config.json").read_text())
        if check is not None:
            check(saved)
        names = {f.name for f in dataclasses.fields(config_cls)} - {"model", "data", "out"}
        kept = {k: v for k, v in saved.items() if k in names}
    except (ValueError, KeyError, TypeError, AttributeError) as e:
        raise GlyphvecError(f"not a glyphvec {what} ({str(e)[:80]})",
                            out / "config.json") from None
    kept.update(_given_on_command_line(given, renames))
    return saved, kept


def _resumed_init(saved: dict, default: Path) -> str:
    """The --init model of a classifier run resumed without --init: the shipped default
    model when the run started from a file with its SHA-256, else an error that asks for
    --init (the run records the file's name and hash, not where it lay)."""
    from glyphvec.errors import GlyphvecError
    from glyphvec.files import sha256_file as _sha256
    name, digest = saved.get("init"), saved.get("init_sha256")
    if digest is not None and default.is_file() and _sha256(default) == digest:
        return str(default)
    if name and Path(name).is_absolute() and Path(name).is_file():
        return name  # a run recorded before config.json dropped machine paths
    raise GlyphvecError(f"the run started from the --init model {Path(str(name)).name} "
                        "(not the default model); pass --init with where that file is now")


@main.command()
@click.option("--data", required=True, type=click.Path(path_type=Path))
@click.option("--out", required=True, type=click.Path(path_type=Path))
@click.option("--steps", default=20000, show_default=True)
@click.option("--batch", default=32, show_default=True, help="Per process.")
@click.option("--lr", default=1e-4, show_default=True)
@click.option("--loss", "loss", type=click.Choice(["df", "chamfer"]), default="df",
              show_default=True, help="Distance-field losses, or the Chamfer baseline.")
@click.option("--no-surface", is_flag=True, help="Ablation: drop the surface term.")
@click.option("--no-alignment", is_flag=True, help="Ablation: drop the alignment term.")
@click.option("--templates", type=click.Choice(["letter", "simple"]), default="letter",
              show_default=True)
@click.option("--align-region", type=click.Choice(["grid", "band"]), default="grid",
              show_default=True, help="Alignment term over the whole grid (the paper) or "
              "only near the true outline.")
@click.option("--lr-schedule", type=click.Choice(["constant", "cosine"]), default="constant",
              show_default=True, help="Constant (the paper) or cosine down to lr/20.")
@click.option("--no-classifier", is_flag=True, help="Model: no letter classifier.")
@click.option("--ckpt-every", default=500, show_default=True)
@click.option("--val-every", default=1000, show_default=True)
@click.option("--val-samples", default=512, show_default=True)
@click.option("--width", default=None, help="Stage widths, e.g. 32,64,128,192.")
@click.option("--seed", default=0, show_default=True)
@click.option("--device", default="auto", show_default=True, help="auto, cpu, cuda, cuda:N")
@click.option("--threads", default=0, help="torch threads (0: default).")
@click.option("--coords", is_flag=True, help="Model: add x, y input channels (CoordConv).")
@click.option("--pool", type=click.Choice(["avg", "flatten"]), default="avg",
              show_default=True, help="Model: global average pool, or flatten the last map.")
@click.option("--template-hold", default=1500, show_default=True,
              help="Steps at full template weight before it decays.")
@click.option("--template-decay", default=500.0, show_default=True,
              help="Decay constant of the template weight (steps).")
@click.option("--damage", default=0.0, show_default=True, type=click.FloatRange(0, 1),
              help="Fraction of input images damaged (erased blob, cut band, noise, blur; "
              "the target stays the clean outline): a prior for `repair`.")
@click.option("--time-limit", default=0.0, help="Stop with a checkpoint after N minutes.")
@click.option("--resume", is_flag=True, help="Continue the run in --out.")
@handle_errors
def train(data, out, steps, batch, lr, loss, no_surface, no_alignment, templates, ckpt_every,
          val_every, val_samples, width, seed, device, threads, coords, pool, template_hold,
          template_decay, time_limit, resume, align_region, lr_schedule, no_classifier,
          damage):
    """Train the predictor (also under torchrun --nproc_per_node=N)."""
    from glyphvec.model.network import ModelConfig
    from glyphvec.model.training import TrainConfig, train as run_train
    mc = ModelConfig(templates=templates, coords=coords, pool=pool,
                     classifier=not no_classifier)
    if width:
        mc.widths = tuple(int(w) for w in width.split(","))
        mc.blocks = (1,) * len(mc.widths)
    cfg = TrainConfig(str(data), str(out), steps, batch, lr, loss, not no_surface,
                      not no_alignment, ckpt_every=ckpt_every, val_every=val_every,
                      val_samples=val_samples, seed=seed, device=device, threads=threads,
                      time_limit_min=time_limit, template_hold=template_hold,
                      template_decay=template_decay, align_region=align_region,
                      lr_schedule=lr_schedule, damage=damage, model=mc)
    if resume and (out / "config.json").exists():
        # the run's own settings, except what this command line says explicitly
        # (e.g. more --steps, another --lr or --time-limit); the model cannot change
        given = {"steps": steps, "batch": batch, "lr": lr, "ckpt_every": ckpt_every,
                 "val_every": val_every, "val_samples": val_samples, "device": device,
                 "threads": threads, "time_limit_min": time_limit,
                 "align_region": align_region, "lr_schedule": lr_schedule,
                 "damage": damage, "surface": not no_surface,
                 "alignment": not no_alignment, "loss": loss}
        saved, kept = _resumed_settings(
            out, TrainConfig, given, {"time_limit": "time_limit_min",
                                      "no_surface": "surface", "no_alignment": "alignment"},
            "run configuration", check=lambda d: ModelConfig.from_json(json.dumps(d["model"])))
        cfg = TrainConfig(str(data), str(out), model=ModelConfig.from_json(
            json.dumps(saved["model"])), **kept)
    r = run_train(cfg, resume=resume, progress=not Ctx.quiet)
    log(f"trained to step {r['step']} in {r['wall_s']:.0f} s")


@main.command("train-classifier")
@click.option("--data", required=True, type=click.Path(path_type=Path))
@click.option("--out", required=True, type=click.Path(path_type=Path))
@click.option("--init", "init", default=None, type=click.Path(path_type=Path),
              help="Model whose predictor is kept (default: the shipped model; with "
              "--resume: where the run's model file is now, if it moved).")
@click.option("--arch", type=click.Choice(["res"]), default="res", show_default=True)
@click.option("--steps", default=6000, show_default=True)
@click.option("--batch", default=128, show_default=True)
@click.option("--lr", default=2e-3, show_default=True, help="Peak (AdamW, cosine).")
@click.option("--no-augment", is_flag=True, help="Train on the glyphs exactly as stored.")
@click.option("--ckpt-every", default=500, show_default=True)
@click.option("--val-every", default=1000, show_default=True)
@click.option("--seed", default=0, show_default=True)
@click.option("--threads", default=0, help="torch threads (0: default).")
@click.option("--time-limit", default=0.0, help="Stop with a checkpoint after N minutes.")
@click.option("--resume", is_flag=True, help="Continue the run in --out.")
@handle_errors
def train_classifier(data, out, init, arch, steps, batch, lr, no_augment, ckpt_every,
                     val_every, seed, threads, time_limit, resume):
    """Train the letter classifier alone (augmented), keeping a model's predictor."""
    from glyphvec.model.classifier import ClassifierTrainConfig, train_classifier as run
    from glyphvec.apps.predict import DEFAULT_MODEL
    given = dict(arch=arch, steps=steps, batch=batch, lr=lr, augment=not no_augment,
                 ckpt_every=ckpt_every, val_every=val_every, seed=seed, threads=threads,
                 time_limit_min=time_limit)
    cfg = ClassifierTrainConfig(str(data), str(out), str(init or DEFAULT_MODEL), **given)
    if resume and (out / "config.json").exists():
        # the run's own settings, except what this command line says explicitly
        saved, kept = _resumed_settings(out, ClassifierTrainConfig, given,
                                        {"time_limit": "time_limit_min",
                                         "no_augment": "augment"}, "classifier run")
        if init is None:  # the run records its --init by name and hash, not by path
            cfg.init = _resumed_init(saved, Path(DEFAULT_MODEL))
        kept["init"] = cfg.init
        cfg = ClassifierTrainConfig(str(data), str(out), **kept)
    r = run(cfg, resume=resume, progress=not Ctx.quiet)
    acc = r.get("last_val_accuracy")
    log(f"trained the classifier to step {r['step']} in {r['wall_s']:.0f} s"
        + (f"; held-out accuracy {100 * acc:.2f}%" if acc == acc and acc is not None else ""))


@main.group()
def model():
    """Model files."""


@model.command("combine")
@click.argument("predictor", type=click.Path(path_type=Path))
@click.argument("classifier", type=click.Path(path_type=Path))
@click.option("-o", "--output", "out", required=True, type=click.Path(path_type=Path))
@click.option("--force", is_flag=True, help="Overwrite OUT.")
@handle_errors
def model_combine(predictor, classifier, out, force):
    """One model file: the predictor of PREDICTOR with the letter classifier of CLASSIFIER."""
    from glyphvec.errors import GlyphvecError
    from glyphvec.model.network import combine
    from glyphvec.model.network import load_weights, save_weights
    from glyphvec.files import sha256_file as _sha256
    if out.exists() and not force:
        raise GlyphvecError("exists; pass --force to overwrite", out)
    p, c = load_weights(predictor), load_weights(classifier)
    try:
        m = combine(p, c)
    except ValueError as e:
        raise GlyphvecError(str(e), classifier) from None
    save_weights(m, out, {"combined_from": {"predictor": predictor.name,
                                            "predictor_sha256": _sha256(predictor),
                                            "classifier": classifier.name,
                                            "classifier_sha256": _sha256(classifier)}})
    log(f"wrote {out}: predictor of {predictor.name}, classifier "
        f"({m.cfg.classifier_arch}) of {classifier.name}")


# -- vectorize ---------------------------------------------------------------------------
@main.command()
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
@click.option("--no-refine", is_flag=True, help="The raw network output (--refine-steps 0).")
@click.option("--max-error", default=None, type=click.FloatRange(min=0.01),
              help="Adaptive: split curves until each is within PX pixels (at 128²).")
@click.option("--format", "formats", default="svg,ufo,json", show_default=True,
              help="Any of svg,ufo,json,ttf,otf (images: svg and json).")
@handle_errors
def vectorize(inputs, out, letters, letter, model, device, font_number, location, invert,
              force, jobs, refine_steps, no_refine, max_error, formats):
    """Vectorise fonts, folders of fonts, or glyph images."""
    from glyphvec.inputs.fonts import parse_location
    from glyphvec.apps.vectorize import FORMATS, classify_inputs, run_batch
    fmts = tuple(f.strip().lower() for f in formats.split(",") if f.strip())
    bad = [f for f in fmts if f not in FORMATS]
    if bad or not fmts:
        raise click.UsageError(f"--format {formats!r}: choose from {','.join(FORMATS)}")
    check_out_dir(out)
    items = classify_inputs(inputs)
    if not items:
        fail(f"{', '.join(map(str, inputs))}: no fonts or images found")
    opts = {"out": out, "letters": parse_letters(letters) if letters else None,
            "letter": letter, "model": model, "device": device, "font_number": font_number,
            "location": parse_location(location), "invert": invert, "force": force,
            "refine_steps": 0 if no_refine else refine_steps, "max_error": max_error,
            "formats": fmts}
    if no_refine and max_error:
        raise click.UsageError("--max-error refines; it cannot go with --no-refine")
    from tqdm import tqdm
    n_ok, n_glyphs, failures = 0, 0, []
    bar = tqdm(total=len(items), unit="input", file=sys.stderr, desc="vectorize",
               disable=Ctx.quiet or len(items) < 2)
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
            log(f"{path}: {r['glyphs']} glyphs")
    bar.close()
    log(f"vectorised {n_glyphs} glyphs from {n_ok} of {len(items)} inputs"
        + (f"; {len(failures)} failed" if failures else ""))
    if failures:
        sys.exit(1)


# -- eval --------------------------------------------------------------------------------
@main.command("eval")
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
def eval_cmd(fonts, model, against, letters, split, data, cls, limit, json_out, md_out,
             device, refine_steps, no_refine, max_error):
    """Score vectorisation against the fonts' own outlines (DESIGN.md §3)."""
    import numpy as np
    from glyphvec.apps.evaluate import evaluate, print_table
    items = [(Path(f), 0, {}, "") for f in fonts]
    if split:
        if not data:
            raise click.UsageError("--split needs --data")
        faces = json.loads((Path(data) / "faces.json").read_text())["faces"]
        index = json.loads((Path(data) / "index.json").read_text())
        dups = set(index.get("duplicate_faces", []))
        items += [(Path(f["file"]), f["face_index"], f["location"], f["cls"])
                  for k, f in enumerate(faces) if f["split"] == split and k not in dups
                  and (cls is None or f["cls"] == cls)]
    if not items:
        raise click.UsageError("give fonts, or --split with --data")
    if limit and len(items) > limit:  # evenly spaced, so a limit still spans the list
        items = [items[int(i)] for i in np.linspace(0, len(items) - 1, limit)]
    res = evaluate(items, model, against, parse_letters(letters) if letters else None, device,
                   log=log, refine_steps=0 if no_refine else refine_steps,
                   max_error=max_error)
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


# -- index / neighbors -------------------------------------------------------------------
@main.command("index")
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
    bar = tqdm(unit="face", file=sys.stderr, desc="index", disable=Ctx.quiet, delay=1.0)
    def total(n):
        bar.total = n
        bar.refresh()
    r = build_index(inputs, out, model, device, parse_letters(letters) if letters else None,
                    add, jobs, progress=bar.update, log=log, on_total=total)
    bar.close()
    for msg in r["failed"]:
        log(f"glyphvec: warning: {msg}")
    log(f"indexed {r['glyphs']} glyphs from {r['faces']} faces into {out} "
        f"({r['total']} glyphs in all)" + (f"; {len(r['failed'])} failed" if r["failed"] else ""))


def _sheet(pred, lib, q, hits, out):
    from glyphvec.geometry.curves import CurveSet
    from glyphvec.output.preview import tile_sheet
    from glyphvec.inputs.canvas import sample_glyph
    tiles = [pred.curves([q.raster], [q.char], [q.transform])[0]]
    rasters, labels = [q.raster], [f"query {q.label}"[:28]]
    for row, dist in hits:
        info = lib.describe(row)
        ras = None
        try:
            from glyphvec.inputs.fonts import FontSource
            ras = sample_glyph(FontSource(info["file"], info["face_index"]).glyph(
                info["character"])).raster
        except Exception:  # a font that has moved since it was indexed: curves only
            pass
        tiles.append(CurveSet(lib.points(row), pred.topologies[info["character"]]))
        rasters.append(ras)
        labels.append(f"{dist:.3f} {info['family']} {info['style']}"[:28])
    tile_sheet(tiles, out, tile=160, cols=min(len(tiles), 8), labels=labels, rasters=rasters)


@main.command()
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
        _sheet(pred, lib, q, hits, out)
        log(f"wrote {out}")


# -- interpolate / mix / repair ----------------------------------------------------------
@main.command()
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
    from glyphvec.apps.interpolate import interpolate_points
    from glyphvec.apps.query import curves_of, load_query
    from glyphvec.geometry.curves import CurveSet
    from glyphvec.output.export import glyph_svg, write_svg
    from glyphvec.apps.library import Library
    from glyphvec.output.preview import filled_strip
    from glyphvec.apps.predict import Predictor
    from glyphvec.inputs.canvas import sample_glyph
    check_out_dir(out)
    lib = Library.load(index_path)
    pred = Predictor(model)
    qa, qb = load_query(pred, a, letter, log=log), load_query(pred, b, letter, log=log)
    ta, tb = pred.topologies[qa.char], pred.topologies[qb.char]
    if ta != tb:
        fail(f"{a} ({qa.char}) and {b} ({qb.char}): their templates differ in topology "
             f"({ta.loop_sizes} against {tb.loop_sizes}), no path between them")
    pa, pb = curves_of(pred, qa).points, curves_of(pred, qb).points
    frames = interpolate_points(pa, pb, steps)
    names = [out / f"frame_{i:02d}.svg" for i in range(len(frames))] + [out / "strip.png"]
    if not force and any(p.exists() for p in names):
        fail(f"{out}: holds frames already (use --force to overwrite)")
    outlines, rasters, labels = [], [], []
    for i, p in enumerate(frames):
        cs = CurveSet(p, ta)
        o = cs.outline()
        write_svg(names[i], glyph_svg(o.transformed(_canvas_px()), image_size=(512, 512)))
        outlines.append(o)
        ch = qa.char if i < len(frames) / 2 else qb.char
        hit = lib.search(ch, p, 1)
        if hit:
            info = lib.describe(hit[0][0])
            click.echo(f"step {i}: nearest {info['family']} {info['style']} {ch} "
                       f"({hit[0][1]:.4f})  {info['file']}")
            try:
                from glyphvec.inputs.fonts import FontSource
                rasters.append(sample_glyph(FontSource(info["file"], info["face_index"])
                                            .glyph(ch)).raster)
            except Exception:
                rasters.append(None)
            labels.append(f"{info['family']}"[:24])
        else:
            rasters.append(None)
            labels.append("")
    filled_strip(outlines, names[-1], labels=labels, rasters=rasters)
    log(f"wrote {len(frames)} frames and {names[-1]}")


def _canvas_px():
    from glyphvec.geometry.frame import Transform
    return Transform(512.0, 512.0, 0.0, 0.0)


@main.command()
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
    r = mix_glyphs(pred, style, structure, letter, out, force, grid)
    log(f"wrote {', '.join(str(p) for p in r)}")


@main.command()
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
@handle_errors
def repair(images, out, letter, model, force, refine_steps, passes):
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
    pred = Predictor(model)
    failures = 0
    from tqdm import tqdm
    bar = tqdm(total=len(images), unit="image", file=sys.stderr, desc="repair",
               disable=Ctx.quiet or len(images) < 2)
    for p in images:
        try:
            repair_image(pred, p, out, letter, force, steps=refine_steps, passes=passes,
                         log=None if Ctx.quiet else lambda m: bar.write(m, file=sys.stderr),
                         stem=stem)
        except (GlyphvecError, OSError, ValueError) as e:
            failures += 1
            bar.write(f"glyphvec: error: {e}", file=sys.stderr)
        bar.update(1)
    bar.close()
    log(f"repaired {len(images) - failures} of {len(images)} images"
        + (f"; {failures} failed" if failures else ""))
    if failures:
        sys.exit(1)


# -- explore -----------------------------------------------------------------------------
@main.command()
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
    srv = serve(lib, Predictor(model), host, port)
    h, p = srv.server_address[:2]
    click.echo(f"glyphvec explore: http://{h}:{p}/  (Ctrl-C to stop)", err=True)
    try:
        srv.serve_forever()
    finally:
        srv.server_close()


if __name__ == "__main__":  # pragma: no cover
    main()
