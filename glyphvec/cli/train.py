"""Training commands: ``train``, ``train-classifier``, ``model combine``, ``model average``."""
from __future__ import annotations

import json
from pathlib import Path

import click

from glyphvec.cli.common import Ctx, handle_errors, log


# -- train -------------------------------------------------------------------------------
def _typed_options() -> set:
    """Names of the current command's options that were typed on its command line."""
    from click.core import ParameterSource
    ctx = click.get_current_context()
    return {n for n in ctx.params if ctx.get_parameter_source(n) == ParameterSource.COMMANDLINE}


def _given_on_command_line(given: dict, renames: dict) -> dict:
    """The entries of ``given`` (config field → value) whose option was typed on this command
    line (``renames``: option name → field name where they differ), for --resume: a run
    keeps its own settings except those."""
    keys = {renames.get(n, n) for n in _typed_options()}
    return {k: v for k, v in given.items() if k in keys}


@click.command()
@click.option("--data", required=True, type=click.Path(path_type=Path))
@click.option("--out", required=True, type=click.Path(path_type=Path))
@click.option("--steps", default=20000, show_default=True)
@click.option("--batch", default=32, show_default=True, help="Per process.")
@click.option("--lr", default=1e-4, show_default=True)
@click.option("--loss", "loss", type=click.Choice(["df", "chamfer", "both"]), default="df",
              show_default=True, help="Distance-field losses, the Chamfer baseline, or both "
              "summed (the exact Chamfer sees hairlines the field's band blurs: "
              "docs/training.md).")
@click.option("--no-surface", is_flag=True, help="Ablation: drop the surface term.")
@click.option("--alignment/--no-alignment", default=True,
              help="The alignment term (the paper's; on by default); --no-alignment: the "
              "ablation that drops it (as --recipe shipped does).")
@click.option("--templates", type=click.Choice(["letter", "simple"]), default="letter",
              show_default=True)
@click.option("--align-region", type=click.Choice(["grid", "band"]), default="grid",
              show_default=True, help="Alignment term over the whole grid (the paper) or "
              "only near the true outline.")
@click.option("--lr-schedule", type=click.Choice(["constant", "cosine"]), default="constant",
              show_default=True, help="Constant (the paper) or cosine down to lr/20.")
@click.option("--lr-from", default=0, show_default=True, type=click.IntRange(0),
              help="Cosine: the step where it starts at --lr (e.g. the step a resumed run "
              "is at, to fine-tune it on a decay of its own).")
@click.option("--no-classifier", is_flag=True, help="Model: no letter classifier.")
@click.option("--ckpt-every", default=500, show_default=True)
@click.option("--val-every", default=1000, show_default=True)
@click.option("--val-samples", default=512, show_default=True)
@click.option("--width", default=None, help="Stage widths, e.g. 32,64,128,192.")
@click.option("--seed", default=0, show_default=True)
@click.option("--device", default="auto", show_default=True, help="auto, cpu, cuda, cuda:N")
@click.option("--threads", default=0, help="torch threads (0: default).")
@click.option("--coords", is_flag=True, help="Model: add x, y input channels (CoordConv).")
@click.option("--pool", type=click.Choice(["avg", "flatten", "keypoints", "spatial"]),
              default="avg", show_default=True, help="Model: global average pool, flatten "
              "the last map, the average beside soft-argmax keypoints of the map before it, "
              "or the average beside the last map reduced to 32 channels and flattened.")
@click.option("--condition", type=click.Choice(["onehot", "film"]), default="onehot",
              show_default=True, help="Model: the letter as one-hot input planes (the "
              "paper), or an embedding scaling and shifting each stage's output.")
@click.option("--passes", type=click.IntRange(1, 2), default=1, show_default=True,
              help="Model: 2 adds a second pass that sees the image beside a drawing of the "
              "first pass's curves and corrects them (both passes trained).")
@click.option("--second", type=click.Choice(["shared", "own"]), default="shared",
              show_default=True, help="Model, with --passes 2: the second pass shares the "
              "first's weights, or has a network of its own (grown from --init's one-pass "
              "model, it starts returning that model's points).")
@click.option("--freeze-first", is_flag=True, help="With --passes 2 --second own or "
              "--local N: hold the first pass fixed and train the second, or the local "
              "correction, alone.")
@click.option("--local", default=0, show_default=True, type=click.IntRange(0, 8),
              help="Model: rounds of a local correction, each point moved by what the "
              "first two stages' maps hold where it lies (grown from --init's model, it "
              "starts returning that model's points).")
@click.option("--local-patch", default=5, show_default=True, type=click.IntRange(0, 15),
              help="Model, with --local: the image itself sampled on a patch of N×N points "
              "a pixel apart around each point, beside the maps (0: the maps alone).")
@click.option("--local-far", default=0, show_default=True, type=click.IntRange(0, 9),
              help="Model, with --local-patch: also a second patch of that size, its points "
              "N pixels apart, on the image averaged over N×N squares (N odd; 0: none).")
@click.option("--local-neighbours", is_flag=True, help="Model, with --local: each point "
              "also given its offsets to the points before and after it on its contour.")
@click.option("--local-mid", default=0, show_default=True, type=click.Choice(["0", "1", "3"]),
              help="Model, with --local-patch: each point also given the image on a patch "
              "around the middle of its curve (1), and its quarter points (3).")
@click.option("--local-mid-other", is_flag=True, help="Model, with --local-mid: each point "
              "also given those patches on the other curve beside it (a start point: the "
              "curve it ends; a control point: the curve after its own).")
@click.option("--local-mid-maps", is_flag=True, help="Model, with --local-mid: each point "
              "also given the first two stages' maps at its curve's --local-mid points.")
@click.option("--local-mid-other-maps", is_flag=True, help="Model, with --local-mid: each "
              "point also given those maps at the --local-mid points of the curve beside it.")
@click.option("--local-hidden", default=128, show_default=True, type=click.IntRange(1),
              help="Model, with --local: units of the correction's two hidden layers (grown "
              "from a narrower one, it starts where that one was).")
@click.option("--order-weight", default=0.0, show_default=True, type=click.FloatRange(0),
              help="With --local: weight of a loss on points the correction moves back past "
              "their neighbours along the contour (px²; a swap is a small fold).")
@click.option("--fold-weight", default=0.0, show_default=True, type=click.FloatRange(0),
              help="Weight of a loss on curves whose control point lies behind their start "
              "or past their end along the chord (px²; such a curve runs back along itself: "
              "a fold, or a loop crossing its neighbour).")
@click.option("--iou-weight", default=0.0, show_default=True, type=click.FloatRange(0),
              help="Weight of a loss of 1 − IoU of the curves' fill with the clean input's "
              "(per glyph, smooth: hairlines count as the metric counts them).")
@click.option("--blocks", default=None, help="Residual blocks per stage, e.g. 1,2,2,1 "
              "(default: one each).")
@click.option("--template-hold", default=1500, show_default=True,
              help="Steps at full template weight before it decays.")
@click.option("--template-decay", default=500.0, show_default=True,
              help="Decay constant of the template weight (steps).")
@click.option("--damage", default=0.0, show_default=True, type=click.FloatRange(0, 1),
              help="Fraction of input images damaged (erased blob, cut band, noise, blur; "
              "the target stays the clean outline): a prior for `repair`.")
@click.option("--damage-mix", default=0.0, show_default=True, type=click.FloatRange(0, 1),
              help="Of the damaged images, the fraction given a second damage on top "
              "(one of those or specks of dust): erasure with noise, blur with dust.")
@click.option("--thin-repeat", default=1, show_default=True, type=click.IntRange(1),
              help="Draw the glyphs of thin faces (median stroke under --thin-px pixels of "
              "the raster) this many times an epoch.")
@click.option("--thin-px", default=4.0, show_default=True, type=click.FloatRange(0),
              help="With --thin-repeat: the stroke width below which a face is thin.")
@click.option("--thin-hollow", default=0.0, show_default=True, type=click.FloatRange(0),
              help="With --thin-repeat: a face whose stroke reads more than this many times "
              "wider with its letters' holes filled is hollow, inline or ruled, not thin, "
              "and is drawn once (2 parts them in corpus-v1; 0: not looked at).")
@click.option("--class-repeat", "class_repeat", multiple=True, metavar="CLASS=K",
              help="Draw the glyphs of faces of this class (the corpus lists' class: "
              "sans-serif, serif, monospace, ...) K times an epoch; may be given again for "
              "another class.")
@click.option("--precision", type=click.Choice(["auto", "fp32", "bf16"]), default=None,
              help="The network's arithmetic: bf16 autocast (fp32 weights, optimizer and "
                   "loss), fp32, or auto (the default): bf16 on a CPU with AMX or a GPU "
                   "with bf16, fp32 elsewhere (docs/benchmarks.md).")
@click.option("--distill", default="", help="Also a point loss to the dataset's distill set "
              "NAME (glyphvec dataset distill).")
@click.option("--distill-weight", default=1.0, show_default=True,
              help="Weight of the point loss (squared canvas units).")
@click.option("--compile/--no-compile", "compile_", default=False,
              help="torch.compile the network (a one-off compile, ~40 s here); a resumed "
                   "run keeps its choice unless one of these is given.")
@click.option("--time-limit", default=0.0, help="Stop with a checkpoint after N minutes.")
@click.option("--recipe", type=click.Choice(["paper", "shipped"]), default="paper",
              show_default=True, help="Defaults of a new run: the paper's, or those the "
              "shipped model was trained with (FiLM, stages 48-224, cosine lr 3e-4, no "
              "alignment, damaged inputs; docs/model-card.md). Options given still win.")
@click.option("--init", "init", default=None,
              type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="Start a new run from this model file's weights (the model may add parts "
              "to it: a wider hidden layer, --pool spatial from avg, more blocks; it starts "
              "computing what the file does).")
@click.option("--template-alpha", default=10.0, show_default=True,
              help="Weight of the template term at the start (0: none, e.g. with --init).")
@click.option("--hidden", default=256, show_default=True, type=click.IntRange(1),
              help="Model: units of the fully connected layer.")
@click.option("--resume", is_flag=True, help="Continue the run in --out.")
@handle_errors
def train(data, out, steps, batch, lr, loss, no_surface, alignment, templates, ckpt_every,
          val_every, val_samples, width, seed, device, threads, coords, pool, template_hold,
          template_decay, time_limit, resume, align_region, lr_schedule, lr_from, no_classifier,
          damage, damage_mix, precision, compile_, distill, distill_weight, condition, blocks,
          passes, recipe, init, template_alpha, hidden, second, freeze_first, local, local_patch,
          local_far, local_neighbours, local_mid, local_mid_other, local_mid_maps,
          local_mid_other_maps, local_hidden, order_weight, fold_weight, iou_weight, thin_repeat,
          thin_px, thin_hollow, class_repeat):
    """Train the predictor (also under torchrun --nproc_per_node=N)."""
    from glyphvec.model.checkpoint import resumed_settings
    from glyphvec.model.network import ModelConfig
    from glyphvec.model.training import SHIPPED_RECIPE, TrainConfig, train as run_train
    given = _typed_options()
    if recipe != "paper" and resume and (out / "config.json").exists():
        raise click.UsageError("--recipe sets up a new run; --resume continues with the "
                               "run's own settings (give the options to change instead)")
    if init is not None and resume:
        raise click.UsageError("--init starts a new run from a model file; --resume "
                               "continues the run in --out")
    if "second" in given and passes != 2:
        raise click.UsageError("--second is the second pass's weights: only with --passes 2")
    if "local_patch" in given and not local:
        raise click.UsageError("--local-patch is part of the local correction: only with "
                               "--local N")
    for name in ("local_far", "local_neighbours", "local_mid", "local_mid_other",
                 "local_mid_maps", "local_mid_other_maps", "local_hidden", "order_weight"):
        if name in given and not local:
            raise click.UsageError(f"--{name.replace('_', '-')} is part of the local "
                                   f"correction: only with --local N")
    if local_far and not local_patch:
        raise click.UsageError("--local-far is a second image patch: not with --local-patch 0")
    if int(local_mid) and not local_patch:
        raise click.UsageError("--local-mid samples the image on a patch: not with "
                               "--local-patch 0")
    for flag, on in (("--local-mid-other", local_mid_other), ("--local-mid-maps", local_mid_maps),
                     ("--local-mid-other-maps", local_mid_other_maps)):
        if on and not int(local_mid):
            raise click.UsageError(f"{flag} samples at the --local-mid points: give "
                                   f"--local-mid 1 or 3")
    if local_far % 2 == 0 and local_far:
        raise click.UsageError("--local-far must be odd (the averaging square is centred on "
                               "each sample)")
    if local and passes != 1:
        raise click.UsageError("--local is a correction of a one-pass model: not with "
                               "--passes 2")
    for flag in ("thin_px", "thin_hollow"):
        if flag in given and thin_repeat == 1:
            raise click.UsageError(f"--{flag.replace('_', '-')} says which faces "
                                   f"--thin-repeat draws again: give --thin-repeat 2 or more")
    repeats = {}
    for item in class_repeat:
        name, _, k = item.rpartition("=")
        if not name or not k.isdigit() or int(k) < 1 or name in repeats:
            raise click.BadParameter(f"{item!r}: CLASS=K, K a whole number ≥ 1, each class "
                                     f"once", param_hint="--class-repeat")
        repeats[name] = int(k)
    if freeze_first and init is None and not resume:
        raise click.UsageError("--freeze-first holds a first pass fixed: give it with --init")
    mc = ModelConfig(templates=templates, coords=coords, pool=pool, condition=condition,
                     passes=passes, second=second, classifier=not no_classifier,
                     hidden=hidden, local=local,
                     local_patch=local_patch if local else 0,
                     local_far=local_far if local else 0,
                     local_neighbours=local_neighbours and bool(local),
                     local_mid=int(local_mid) if local else 0,
                     local_mid_other=local_mid_other and bool(local),
                     local_mid_maps=local_mid_maps and bool(local),
                     local_mid_other_maps=local_mid_other_maps and bool(local),
                     local_hidden=local_hidden)
    if recipe == "shipped":
        m = SHIPPED_RECIPE["model"]
        if "condition" not in given:
            mc.condition = m["condition"]
        if "width" not in given:  # --blocks alone changes the recipe's blocks only
            mc.widths, mc.blocks = tuple(m["widths"]), tuple(m["blocks"])
    try:
        if width:
            mc.widths = tuple(int(w) for w in width.split(","))
            mc.blocks = (1,) * len(mc.widths)
        if blocks:
            mc.blocks = tuple(int(b) for b in blocks.split(","))
    except ValueError:
        raise click.BadParameter("a comma-separated list of whole numbers",
                                 param_hint="--width/--blocks") from None
    if len(mc.blocks) != len(mc.widths) or min(mc.blocks) < 1:
        raise click.BadParameter(f"{len(mc.widths)} numbers ≥ 1, one per stage",
                                 param_hint="--blocks")
    fields = dict(steps=steps, batch=batch, lr=lr, loss=loss, surface=not no_surface,
                  alignment=alignment, ckpt_every=ckpt_every, val_every=val_every,
                  val_samples=val_samples, seed=seed, device=device, threads=threads,
                  time_limit_min=time_limit, template_hold=template_hold,
                  template_decay=template_decay, align_region=align_region,
                  lr_schedule=lr_schedule, lr_from=lr_from, damage=damage, damage_mix=damage_mix,
                  compile=compile_, distill=distill,
                  distill_weight=distill_weight, template_alpha=template_alpha,
                  init=str(init) if init else "", freeze_first=freeze_first,
                  order_weight=order_weight, fold_weight=fold_weight, iou_weight=iou_weight,
                  thin_repeat=thin_repeat, thin_px=thin_px, thin_hollow=thin_hollow,
                  class_repeat=repeats)
    if precision:
        fields["precision"] = precision
    if recipe == "shipped":
        fields.update({k: v for k, v in SHIPPED_RECIPE["train"].items() if k not in given})
    cfg = TrainConfig(data=str(data), out=str(out), model=mc, **fields)
    if resume and (out / "config.json").exists():
        # the run's own settings, except what this command line says explicitly (e.g. more
        # --steps, another --lr or --time-limit); the model, seed and template schedule
        # cannot change
        fixed = {"seed", "template_hold", "template_decay", "template_alpha", "freeze_first",
                 "thin_repeat", "thin_px", "thin_hollow", "class_repeat"}  # the data order
        explicit = _given_on_command_line(
            {k: v for k, v in fields.items() if k not in fixed},
            {"time_limit": "time_limit_min", "no_surface": "surface",
             "compile_": "compile"})
        saved, kept = resumed_settings(
            out, TrainConfig, explicit, "run configuration",
            check=lambda d: ModelConfig.from_json(json.dumps(d["model"])))
        cfg = TrainConfig(data=str(data), out=str(out), model=ModelConfig.from_json(
            json.dumps(saved["model"])), **kept)
    if "lr_from" in given and cfg.lr_schedule != "cosine":
        raise click.BadParameter("only with --lr-schedule cosine (the run's schedule is "
                                 f"{cfg.lr_schedule})", param_hint="--lr-from")
    if cfg.lr_schedule == "cosine" and cfg.lr_from >= cfg.steps:
        raise click.BadParameter(f"{cfg.lr_from} is not below --steps ({cfg.steps})",
                                 param_hint="--lr-from")
    r = run_train(cfg, resume=resume, progress=not Ctx.quiet)
    log(f"trained to step {r['step']} in {r['wall_s']:.0f} s")


@click.command("train-classifier")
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
    from glyphvec.model.checkpoint import resumed_settings
    from glyphvec.model.classifier import ClassifierTrainConfig, resumed_init
    from glyphvec.model.classifier import train_classifier as run
    from glyphvec.apps.predict import DEFAULT_MODEL
    given = dict(arch=arch, steps=steps, batch=batch, lr=lr, augment=not no_augment,
                 ckpt_every=ckpt_every, val_every=val_every, seed=seed, threads=threads,
                 time_limit_min=time_limit)
    cfg = ClassifierTrainConfig(data=str(data), out=str(out), init=str(init or DEFAULT_MODEL),
                                **given)
    if resume and (out / "config.json").exists():
        # the run's own settings, except what this command line says explicitly
        explicit = _given_on_command_line(given, {"time_limit": "time_limit_min",
                                                  "no_augment": "augment"})
        saved, kept = resumed_settings(out, ClassifierTrainConfig, explicit, "classifier run")
        if init is None:  # the run records its --init by name and hash, not by path
            cfg.init = resumed_init(saved, Path(DEFAULT_MODEL))
        kept["init"] = cfg.init
        cfg = ClassifierTrainConfig(data=str(data), out=str(out), **kept)
    r = run(cfg, resume=resume, progress=not Ctx.quiet)
    acc = r.get("last_val_accuracy")
    log(f"trained the classifier to step {r['step']} in {r['wall_s']:.0f} s"
        + (f"; held-out accuracy {100 * acc:.2f}%" if acc == acc and acc is not None else ""))


@click.group()
def model():
    """Model files."""


@model.command("combine")
@click.argument("predictor", type=click.Path(path_type=Path))
@click.argument("classifier", type=click.Path(path_type=Path))
@click.option("-o", "--output", "out", required=True, type=click.Path(path_type=Path))
@click.option("--force", is_flag=True, help="Overwrite OUT.")
@click.option("--half", is_flag=True, help="Store the convolution and matrix weights as fp16: "
              "half the file, the same figures to 0.001 px (docs/model-card.md).")
@handle_errors
def model_combine(predictor, classifier, out, force, half):
    """One model file: the predictor of PREDICTOR with the letter classifier of CLASSIFIER."""
    from glyphvec.errors import GlyphvecError
    from glyphvec.model.network import combine, load_weights, save_weights
    from glyphvec.files import sha256_file as _sha256
    if out.exists() and not force:
        raise GlyphvecError("exists; pass --force to overwrite", out)
    p, c = load_weights(predictor), load_weights(classifier)
    try:
        m = combine(p, c)
    except GlyphvecError as e:
        raise GlyphvecError(e.message, classifier) from None
    save_weights(m, out, {"combined_from": {"predictor": predictor.name,
                                            "predictor_sha256": _sha256(predictor),
                                            "classifier": classifier.name,
                                            "classifier_sha256": _sha256(classifier)}},
                 half=half)
    log(f"wrote {out}: predictor of {predictor.name}, classifier "
        f"({m.cfg.classifier_arch}) of {classifier.name}" + (", fp16 weights" if half else ""))


@model.command("average")
@click.argument("models", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("-o", "--output", "out", required=True, type=click.Path(path_type=Path))
@click.option("--force", is_flag=True, help="Overwrite OUT.")
@handle_errors
def model_average(models, out, force):
    """One model file whose weights are the mean of MODELS' (two or more files of one
    design, e.g. runs continued from the same file)."""
    from glyphvec.errors import GlyphvecError
    from glyphvec.model.network import average, load_weights, save_weights
    from glyphvec.files import sha256_file as _sha256
    if out.exists() and not force:
        raise GlyphvecError("exists; pass --force to overwrite", out)
    mean = average([load_weights(p) for p in models], models)
    save_weights(mean, out, {"averaged_from": [
        {"model": p.name, "sha256": _sha256(p)} for p in models]})
    log(f"wrote {out}: the mean of {len(models)} models")
