"""The predictor: image + letter → control points and stroke widths (paper §4.4).

A small ResNet over the 128² raster with the letter as broadcast one-hot input channels
(the paper's conditioning), global pooling, a 256-unit hidden layer, and two sigmoid
heads: control points (rescaled to the canvas) and per-curve stroke widths.

The point head predicts an offset in logit space from the letter's template:
``points = sigmoid(logit(template_ℓ) + Δ(x))`` with the last layer zero-initialised, so an
untrained network already outputs the template; the decaying template loss of the paper
keeps it there early on.  Templates, topology and config live in the module (buffers and
config), so a weights file is self-contained.

Options measured as issue 19's levers (docs/training.md): ``pool="keypoints"`` (soft-argmax
positions beside the average), ``condition="film"`` (a letter embedding scaling and
shifting every stage instead of one-hot input planes), wider or deeper stages, and
``passes=2`` (a second pass that sees a drawing of the first pass's curves; with
``second="own"`` a network of its own, which can be trained on a first pass held fixed).
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, replace

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from glyphvec.constants import ALPHABET, RES
from glyphvec.errors import GlyphvecError
from glyphvec.geometry.curves import segments_from_points
from glyphvec.geometry.frame import PLACEMENT


@dataclass
class ModelConfig:
    res: int = RES  # input raster size
    alphabet: str = ALPHABET  # one template (and one-hot channel) per character
    stem: int = 24  # channels of the stride-2 stem convolution
    widths: tuple = (32, 64, 128, 192)  # channels of the residual stages (each stride 2)
    blocks: tuple = (1, 1, 1, 1)  # residual blocks per stage
    hidden: int = 256  # the paper's fully connected layer
    max_curves: int = 23  # 15 + 4 + 4: the largest template (B)
    max_stroke: float = 0.02  # stroke width range in canvas units (0.02 = 2.56 px at 128²)
    templates: str = "letter"  # "letter" or "simple"
    coords: bool = False  # add x, y coordinate channels to the input (CoordConv)
    pool: str = "avg"  # "avg" (global average, as ResNet), "flatten" (keeps the layout) or
    # "keypoints": the average beside the soft-argmax positions of `keypoints` heatmaps
    # drawn on the last stage but one (where things are, issue 19 lever b);
    # "spatial": the average beside the last map itself, reduced by a 1×1 convolution to
    # `spatial` channels and flattened (the layout kept at a size the file can afford)
    keypoints: int = 64
    spatial: int = 32
    condition: str = "onehot"  # "onehot": the letter as L broadcast input planes (the
    # paper); "film": an embedding scaling and shifting every stage's output (lever c)
    embed: int = 64  # size of the letter embedding for "film"
    passes: int = 1  # 2: a second pass sees the image beside a drawing of the first pass's
    # curves and corrects them (issue 19 lever d)
    second: str = "shared"  # the second pass's weights: "shared" with the first, or "own":
    # a network of the same design with one more input channel (the drawing), whose point
    # offsets start from the first pass's points
    local: int = 0  # rounds of a local correction: each point moved by what the first two
    # stages' maps hold where it lies (bilinear samples at the point), a small network
    # shared by all points and rounds (issue 19, lever b in another form); 0: none
    local_hidden: int = 128
    local_patch: int = 0  # with local: also the input image sampled on a patch of this
    # many by this many points a pixel apart around the point (0: none)
    local_far: int = 0  # with local_patch: also a second patch of that size, its points this
    # many pixels apart (odd), on the image averaged over squares of that side (0: none)
    local_neighbours: bool = False  # with local: each point also given its offsets to the
    # points before and after it along its contour (what a fold or a crossing is made of)
    local_mid: int = 0  # with local_patch: each point also given the image on a patch around
    # points of its curve (where a control point's curve actually runs): 1 its middle,
    # B(1/2); 3 also its quarter points, B(1/4) and B(3/4); 0 none
    local_mid_other: bool = False  # with local_mid: each point also given those patches on
    # the other curve beside it along its contour (a start point is also the end of the
    # curve before; a control point is given the curve after its own)
    local_mid_maps: bool = False  # with local_mid: each point also given the first two
    # stages' maps at its own curve's local_mid points (what the encoder saw there)
    local_mid_other_maps: bool = False  # with local_mid: also those maps at the local_mid
    # points of the other curve beside it (the curve local_mid_other's patches are on)
    classifier: bool = True  # a small separate CNN that recognises the letter from the image
    classifier_arch: str = "conv4"  # "conv4" (trained beside the predictor) or "res"
    placement: dict = field(default_factory=lambda: dict(PLACEMENT))

    def to_json(self) -> str:
        d = asdict(self)
        d["widths"], d["blocks"] = list(self.widths), list(self.blocks)
        return json.dumps(d, sort_keys=True)

    @classmethod
    def from_json(cls, s: str) -> "ModelConfig":
        d = json.loads(s)
        d["widths"], d["blocks"] = tuple(d["widths"]), tuple(d["blocks"])
        d["local_mid"] = int(d.get("local_mid", 0))  # a flag before the quarter points
        d.setdefault("classifier", False)  # model files from before the classifier
        d.setdefault("classifier_arch", "conv4")  # ... and from before its second design
        d.setdefault("keypoints", 64)  # ... and from before levers b, c
        d.setdefault("condition", "onehot")
        d.setdefault("embed", 64)
        d.setdefault("passes", 1)  # ... and from before lever d
        d.setdefault("spatial", 32)  # ... and from before the spatial pool
        d.setdefault("second", "shared")  # ... and from before the second pass's own weights
        return cls(**d)


class Block(nn.Module):
    def __init__(self, cin: int, cout: int, stride: int):
        super().__init__()
        self.c1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.b1 = nn.BatchNorm2d(cout)
        self.c2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.b2 = nn.BatchNorm2d(cout)
        self.skip = None
        if stride != 1 or cin != cout:
            self.skip = nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False),
                                      nn.BatchNorm2d(cout))

    def forward(self, x):
        y = F.relu(self.b1(self.c1(x)))
        y = self.b2(self.c2(y))
        return F.relu(y + (x if self.skip is None else self.skip(x)))


class LetterClassifier(nn.Module):
    """Image → letter logits, from the image alone (the predictor's encoder sees the letter
    as input, so it cannot be asked).  Four stride-2 conv layers on the raster pooled to
    64², then 256 hidden units; trained with cross-entropy beside the predictor."""

    def __init__(self, n_letters: int, res: int = RES):
        super().__init__()
        chans, layers, cin = (32, 64, 128, 128), [nn.AvgPool2d(2)], 1
        for c in chans:
            layers += [nn.Conv2d(cin, c, 3, 2, 1, bias=False), nn.BatchNorm2d(c), nn.ReLU()]
            cin = c
        self.features = nn.Sequential(*layers)
        side = res // 32
        self.fc = nn.Sequential(nn.Flatten(), nn.Linear(cin * side * side, 256), nn.ReLU(),
                                nn.Linear(256, n_letters))

    def forward(self, image):
        return self.fc(self.features(image))


class ResClassifier(nn.Module):
    """Image → letter logits: the raster pooled to 64², a stride-2 stem and four residual
    blocks (32, 64, 128, 256 channels), global average pooling, dropout, one linear layer.
    Trained on its own with augmentation (``glyphvec train-classifier``, glyphvec/letters.py);
    :meth:`body` takes the 64² image, which is what that training feeds it."""

    WIDTHS = (32, 64, 128, 256)

    def __init__(self, n_letters: int, res: int = RES):
        super().__init__()
        if res % 64:
            raise ValueError(f"the residual classifier needs a raster of 64·k pixels, not {res}")
        w = self.WIDTHS
        self.pool = nn.AvgPool2d(res // 64) if res > 64 else nn.Identity()
        self.body = nn.Sequential(
            nn.Conv2d(1, w[0], 3, 2, 1, bias=False), nn.BatchNorm2d(w[0]), nn.ReLU(),
            Block(w[0], w[0], 1), Block(w[0], w[1], 2), Block(w[1], w[2], 2),
            Block(w[2], w[3], 2), nn.AdaptiveAvgPool2d(1), nn.Flatten(), nn.Dropout(0.2),
            nn.Linear(w[3], n_letters))

    def forward(self, image):
        return self.body(self.pool(image))


POOLS = ("avg", "flatten", "keypoints", "spatial")

CLASSIFIERS = {"conv4": LetterClassifier, "res": ResClassifier}


def template_tensors(alphabet: str, kind: str, c_max: int, directory=None):
    """Per character: template points (L, C, 2, 2), next index (L, C), mask (L, C)."""
    from glyphvec.model.templates import letter_templates, load_templates, simple_for
    letters = letter_templates(directory)
    allt = load_templates(directory)
    P = np.full((len(alphabet), c_max, 2, 2), 0.5, np.float32)
    N = np.zeros((len(alphabet), c_max), np.int64)
    M = np.zeros((len(alphabet), c_max), bool)
    for i, ch in enumerate(alphabet):
        if ch not in letters:
            raise GlyphvecError(f"no template for {ch!r}: make one with glyphvec templates fit")
        t = letters[ch]
        if kind == "simple":
            t = simple_for(t, allt)
        n = t.topology.n_curves
        if n > c_max:
            raise GlyphvecError(f"template {t.name} has {n} curves, more than max_curves={c_max}")
        P[i, :n] = t.curves.points
        nxt, mask = t.topology.padded(c_max)
        N[i], M[i] = nxt, mask
    return torch.tensor(P), torch.tensor(N), torch.tensor(M)


SECONDS = ("shared", "own")


class GlyphNet(nn.Module):
    def __init__(self, cfg: ModelConfig, template_dir=None, drawn_input: bool | None = None):
        """``drawn_input``: the stem takes the drawing channel (default: with two passes
        sharing the weights); the second network of ``second="own"`` is built with it."""
        super().__init__()
        self.cfg = cfg
        #: the first pass held fixed (training sets it: ``freeze_first``): its modules stay
        #: in eval mode and it runs without gradients
        self.frozen_first = False
        #: the local correction's first layer on its whole input, not in parts (``_local``)
        self.local_reference = False
        L = len(cfg.alphabet)
        if cfg.pool not in POOLS:
            raise GlyphvecError(f"pool {cfg.pool!r}: one of {', '.join(POOLS)}")
        if cfg.condition not in ("onehot", "film"):
            raise GlyphvecError(f"condition {cfg.condition!r}: one of onehot, film")
        film = cfg.condition == "film"
        if cfg.passes not in (1, 2):
            raise GlyphvecError(f"passes {cfg.passes}: 1 or 2")
        if cfg.second not in SECONDS:
            raise GlyphvecError(f"second {cfg.second!r}: one of {', '.join(SECONDS)}")
        own = cfg.passes == 2 and cfg.second == "own"
        if drawn_input is None:
            drawn_input = cfg.passes == 2 and not own
        cin0 = 1 + (0 if film else L) + (2 if cfg.coords else 0) + int(drawn_input)
        self.stem = nn.Sequential(nn.Conv2d(cin0, cfg.stem, 3, 2, 1, bias=False),
                                  nn.BatchNorm2d(cfg.stem), nn.ReLU())
        cin, stages = cfg.stem, []
        for w, nb in zip(cfg.widths, cfg.blocks):
            blocks = []
            for b in range(nb):
                blocks.append(Block(cin, w, 2 if b == 0 else 1))
                cin = w
            stages.append(nn.Sequential(*blocks))
        self.stages = nn.ModuleList(stages)
        if film:
            # per stage a scale and shift of its output from the letter's embedding; zero
            # at the start, so an untrained network is the unconditioned one
            self.letter_embed = nn.Embedding(L, cfg.embed)
            self.film = nn.ModuleList(nn.Linear(cfg.embed, 2 * w) for w in cfg.widths)
            for lin in self.film:
                nn.init.zeros_(lin.weight)
                nn.init.zeros_(lin.bias)
        side = cfg.res // 2 ** (1 + len(cfg.widths))
        n_in = cin * (side * side if cfg.pool == "flatten" else 1)
        if cfg.pool == "keypoints":
            self.heat = nn.Conv2d(cfg.widths[-2], cfg.keypoints, 1)
            n_in += 2 * cfg.keypoints
        if film:
            n_in += cfg.embed
        if cfg.pool == "spatial":
            # last in the fully connected layer's input, so that a model grown from an
            # "avg" one (`grow_from`) keeps its columns and starts as that model
            self.reduce = nn.Conv2d(cin, cfg.spatial, 1)
            n_in += cfg.spatial * side * side
        self.fc = nn.Linear(n_in, cfg.hidden)
        self.head_points = nn.Linear(cfg.hidden, cfg.max_curves * 4)
        self.head_strokes = nn.Linear(cfg.hidden, cfg.max_curves)
        nn.init.zeros_(self.head_points.weight)
        nn.init.zeros_(self.head_points.bias)
        nn.init.zeros_(self.head_strokes.weight)
        nn.init.constant_(self.head_strokes.bias, -4.0)  # thin strokes at the start
        if cfg.local:
            if cfg.passes != 1:
                raise GlyphvecError("a local correction is for one-pass models")
            if len(cfg.widths) < 2:
                raise GlyphvecError("a local correction samples the first two stages' maps")
            if cfg.local_far and (not cfg.local_patch or cfg.local_far % 2 == 0):
                raise GlyphvecError("local_far is an odd spacing of a second image patch, "
                                    "with local_patch")
            if cfg.local_mid not in ALONG:
                raise GlyphvecError(f"local_mid is a number of points along each curve: "
                                    f"one of {', '.join(map(str, ALONG))}")
            if cfg.local_mid and not cfg.local_patch:
                raise GlyphvecError("local_mid samples the image on a patch: with local_patch")
            for name in ("local_mid_other", "local_mid_maps", "local_mid_other_maps"):
                if getattr(cfg, name) and not cfg.local_mid:
                    raise GlyphvecError(f"{name} samples at the local_mid points: with "
                                        f"local_mid")
            # what the point is (its slot: curve and start or control point) and what the
            # glyph is (the fully connected layer, reduced), beside the samples; the last
            # layer starts at zero, so an untrained correction moves nothing
            self.local_slot = nn.Embedding(2 * cfg.max_curves, 32)
            self.local_glyph = nn.Linear(cfg.hidden, 64)
            self.local_mlp = nn.Sequential(
                nn.Linear(sum(w for _, w in local_layout(cfg)), cfg.local_hidden),
                nn.ReLU(), nn.Linear(cfg.local_hidden, cfg.local_hidden), nn.ReLU(),
                nn.Linear(cfg.local_hidden, 2))
            nn.init.zeros_(self.local_mlp[-1].weight)
            nn.init.zeros_(self.local_mlp[-1].bias)
            #: which of the first layer's columns hear what (``_local``; built once)
            self.local_cols = local_columns(cfg)
        P, N, M = template_tensors(cfg.alphabet, cfg.templates, cfg.max_curves, template_dir)
        if cfg.classifier and cfg.classifier_arch not in CLASSIFIERS:
            raise GlyphvecError(f"classifier {cfg.classifier_arch!r}: one of "
                                f"{', '.join(CLASSIFIERS)}")
        self.classifier = CLASSIFIERS[cfg.classifier_arch](L, cfg.res) if cfg.classifier \
            else None
        self.register_buffer("tpl_points", P)
        self.register_buffer("tpl_next", N)
        self.register_buffer("tpl_mask", M)
        # the second pass's own network: the same design, the drawing as one more input;
        # its point head starts at zero, so an untrained one returns the first pass
        self.second = GlyphNet(replace(cfg, passes=1, second="shared", classifier=False),
                               template_dir, drawn_input=True) if own else None

    def first_modules(self) -> list[nn.Module]:
        """The first pass's modules: all but the classifier, the second network and the
        local correction."""
        return [m for n, m in self.named_children()
                if n not in ("classifier", "second") and not n.startswith("local_")]

    def train(self, mode: bool = True):
        super().train(mode)
        if self.frozen_first:
            for m in self.first_modules():
                m.eval()
        return self

    def freeze_first(self) -> None:
        """Hold the first pass fixed: no gradients, its batch norms in eval mode (a second
        pass of its own, or the local correction, is trained on top of it)."""
        if self.second is None and not self.cfg.local:
            raise GlyphvecError("only a model with a second pass of its own (passes 2, "
                                "second own) or a local correction (local > 0) can hold "
                                "its first pass fixed")
        for m in self.first_modules():
            for p in m.parameters():
                p.requires_grad_(False)
        self.frozen_first = True
        self.train(self.training)

    def _load_from_state_dict(self, state, prefix, *args, **kwargs):
        # model files from before the encoder was split into stem and stages (for FiLM and
        # the keypoint head) name it one Sequential: encoder.0-2 the stem, then one entry
        # per residual block
        old = [k for k in state if k.startswith(prefix + "encoder.")]
        if old:
            where, i = {}, 3
            for s, nb in enumerate(self.cfg.blocks):
                for b in range(nb):
                    where[i] = f"stages.{s}.{b}"
                    i += 1
            for k in old:
                idx, rest = k[len(prefix) + 8:].split(".", 1)
                idx = int(idx)
                new = f"stem.{idx}" if idx < 3 else where[idx]
                state[f"{prefix}{new}.{rest}"] = state.pop(k)
        super()._load_from_state_dict(state, prefix, *args, **kwargs)

    @staticmethod
    def _soft_argmax(logits):
        """(B, K, H, W) → (B, 2K): the expected x, y in [-1, 1] of each map's softmax."""
        B, K, H, W = logits.shape
        p = torch.softmax(logits.float().flatten(2), -1).view(B, K, H, W)
        xs = torch.linspace(-1, 1, W, device=logits.device)
        ys = torch.linspace(-1, 1, H, device=logits.device)
        return torch.cat([(p.sum(2) * xs).sum(-1), (p.sum(3) * ys).sum(-1)], 1)

    def forward(self, image, letter, classify: bool | None = None, local: bool = True):
        """``image`` (B, 1, R, R) ink in [0, 1]; ``letter`` (B,) index into the alphabet;
        ``classify``: also the letter classifier's logits (default: while training);
        ``local=False``: the points of the network beneath a local correction, without it
        (where a polish follows, and ``repair``'s passes: docs/model-card.md).

        Returns a dict: ``points`` (B, C, 2, 2), ``strokes`` (B, C), ``segments``
        (B, C, 3, 2), ``mask`` (B, C), ``template`` (B, C, 2, 2); with two passes also
        ``first``, the first pass's dict (the training loss scores both).
        """
        tpl = self.tpl_points[letter]
        base = torch.logit(tpl.clamp(1e-3, 1 - 1e-3))
        if self.cfg.passes == 1:
            with torch.set_grad_enabled(torch.is_grad_enabled() and not self.frozen_first):
                out = self._pass(image, None, letter, tpl, base)
            if self.cfg.local:
                inputs = out.pop("_local_in")  # the samples' sources, kept by _pass
                if local:
                    out = self._local(out, *inputs)
        else:
            own = self.second is not None
            with torch.set_grad_enabled(torch.is_grad_enabled() and not self.frozen_first):
                first = self._pass(image, None if own else torch.zeros_like(image), letter,
                                   tpl, base)
            with torch.no_grad():
                drawn = self.drawing(first["segments"].detach().float(), first["mask"],
                                     image.shape[-1]).to(image.dtype)
                start = torch.logit(first["points"].detach().float().clamp(1e-4, 1 - 1e-4))
            out = (self.second if own else self)._pass(image, drawn, letter, tpl,
                                                       start.to(base.dtype))
            out["first"] = first
        if self.classifier is not None and (self.training if classify is None else classify):
            out["letter_logits"] = self.classifier(image)
        return out

    @staticmethod
    def drawing(segments, mask, res: int, width_px: float = 1.5):
        """(B, 1, res, res): the curves drawn as lines ``width_px`` wide (1 within half the
        width of them, falling to 0 one pixel further), from their distance field on a grid
        of half the resolution."""
        from glyphvec.geometry.fields import distance_field
        from glyphvec.geometry.frame import pixel_grid
        half = max(res // 2, 1)
        grid = torch.as_tensor(pixel_grid(half), device=segments.device)
        d = distance_field(segments, grid, valid=mask) * res  # px
        ink = (1.0 - (d - 0.5 * width_px)).clamp(0, 1).view(-1, 1, half, half)
        return F.interpolate(ink, size=(res, res), mode="bilinear", align_corners=False)

    def _pass(self, image, drawn, letter, tpl, base):
        """One pass: the points ``sigmoid(base + Δ)`` (``base``: the template's logits, or a
        first pass's); ``drawn``: the extra input channel of a second pass, or None."""
        B, _, H, W = image.shape
        film = self.cfg.condition == "film"
        chans = [image]
        if drawn is not None:
            chans.append(drawn)
        if not film:
            onehot = F.one_hot(letter.long(), len(self.cfg.alphabet)).to(image.dtype)
            chans.append(onehot[:, :, None, None].expand(-1, -1, H, W))
        if self.cfg.coords:
            ys = torch.linspace(-1, 1, H, device=image.device, dtype=image.dtype)
            xs = torch.linspace(-1, 1, W, device=image.device, dtype=image.dtype)
            chans += [xs[None, None, None, :].expand(B, 1, H, W),
                      ys[None, None, :, None].expand(B, 1, H, W)]
        f = self.stem(torch.cat(chans, 1))
        emb = self.letter_embed(letter.long()) if film else None
        maps = []
        for i, stage in enumerate(self.stages):
            f = stage(f)
            if film:
                g, b = self.film[i](emb).to(f.dtype)[:, :, None, None].chunk(2, 1)
                f = f * (1 + g) + b
            maps.append(f)
        h = f.flatten(1) if self.cfg.pool == "flatten" else f.mean((2, 3))
        extra = []
        if self.cfg.pool == "keypoints":
            extra.append(self._soft_argmax(self.heat(maps[-2])).to(h.dtype))
        if film:
            extra.append(emb.to(h.dtype))
        if self.cfg.pool == "spatial":
            extra.append(self.reduce(f).flatten(1))
        if extra:
            h = torch.cat([h] + extra, 1)
        h = F.relu(self.fc(h))
        delta = self.head_points(h).view(B, self.cfg.max_curves, 2, 2)
        points = torch.sigmoid(base + delta)
        strokes = torch.sigmoid(self.head_strokes(h)) * self.cfg.max_stroke
        nxt = self.tpl_next[letter]
        mask = self.tpl_mask[letter]
        out = {"points": points, "strokes": strokes, "mask": mask, "template": tpl,
               "segments": segments_from_points(points, nxt), "next": nxt}
        if self.cfg.local:
            out["_local_in"] = (image, maps[0], maps[1], h)
        return out

    def _local(self, out: dict, image, m0, m1, h) -> dict:
        """The local correction (``cfg.local`` rounds): each point's logit moved by a small
        network of the first two stages' maps sampled where the point lies (and, with
        ``local_patch``, the image on a patch around it; with ``local_far``, on a wider
        patch of the averaged image; with ``local_neighbours``, its offsets to the points
        before and after it on its contour; with ``local_mid``, the image on a patch around
        the middle of its curve, and the quarter points with 3: both points of curve c, its
        start and its control, see where B_c(1/2) lies; with ``local_mid_other``, also
        those of the curve beside: the one before for a start point, whose end it is, the
        one after for a control point; with ``local_mid_maps``, the two maps at its own
        curve's points too; with ``local_mid_other_maps``, the maps at the curve beside's),
        its slot and the glyph's fully connected layer.
        The inputs added by the later options come last, so a model grown with them
        (zero weights for the new inputs) starts where its source was.

        The first layer is computed in parts (:func:`local_layout`): the samples at the
        point for each point, those along a curve once for the curve (both of its points
        and the points beside it share them), the slot's and the glyph's once. That is
        the layer on the whole input, summed in another order; ``local_reference = True``
        computes it on the whole input (the tests compare the two).
        ``out["beneath"]`` keeps the points it started from."""
        B, C = out["points"].shape[:2]
        m0, m1 = m0.float(), m1.float()
        cfg = self.cfg
        k, far = cfg.local_patch, cfg.local_far
        R = image.shape[-1]
        if k:  # offsets a pixel apart, in grid_sample's units (2 / R a pixel)
            o = (torch.arange(k, device=image.device, dtype=torch.float32) - (k - 1) / 2) * 2 / R
            patch = torch.stack(torch.meshgrid(o, o, indexing="xy"), -1).reshape(1, 1, k * k, 2)
            if far:
                blurred = F.avg_pool2d(image.float(), far, stride=1, padding=far // 2,
                                       count_include_pad=True)
        if cfg.local_neighbours:
            before, after = neighbour_index(out["next"])
        other = beside_index(out["next"]) \
            if cfg.local_mid_other or cfg.local_mid_other_maps else None
        slot = self.local_slot.weight  # (2C, 32)
        glyph = self.local_glyph(h.float())  # (B, 64)
        first, rest = self.local_mlp[0], self.local_mlp[1:]
        cols = self.local_cols
        if not self.local_reference:
            # the first layer's weight split by what its inputs are sampled for; a column
            # of zeros (index D) where a curve's sample is not heard by one of the two
            Wz = F.pad(first.weight, (0, 1))
            w_point = Wz[:, cols["point"].to(image.device)]
            if cfg.local_mid:  # (H or 2H, ·): the own curve's rows, then the beside's
                w_curve = torch.cat([Wz[:, c.to(image.device)]
                                     for c in (cols["own"], cols["beside"]) if len(c)], 0)
            n_hidden = first.weight.shape[0]
            # the same for every round: the bias, the slot's and the glyph's parts
            fixed = (first.bias + F.linear(slot, Wz[:, cols["slot"].to(image.device)]))[None] \
                + F.linear(glyph, Wz[:, cols["glyph"].to(image.device)])[:, None]
        logit = torch.logit(out["points"].float().reshape(B, 2 * C, 2).clamp(1e-4, 1 - 1e-4))
        for _ in range(cfg.local):
            pts = torch.sigmoid(logit)
            at_point = _maps_at((m0, m1), pts)  # (B, 2C, ·) each
            if k:
                at_point.append(_patch_at(image, pts, patch))
            if far:
                at_point.append(_patch_at(blurred, pts, patch * far))
            if cfg.local_neighbours:  # in units of NEIGHBOUR_PX pixels
                at_point += [(_take(pts, before) - pts) * (R / NEIGHBOUR_PX),
                             (_take(pts, after) - pts) * (R / NEIGHBOUR_PX)]
            along = []  # (B, C, ·) each: sampled once a curve
            if cfg.local_mid:
                seg = segments_from_points(pts.view(B, C, 2, 2), out["next"])
                mids = [bezier_at(seg, t) for t in ALONG[cfg.local_mid]]  # (B, C, 2)
                along += [_patch_at(image, mid, patch) for mid in mids]  # (B, C, k²)
                if cfg.local_mid_maps or cfg.local_mid_other_maps:
                    along += [f for mid in mids for f in _maps_at((m0, m1), mid)]
            if self.local_reference:
                x = _local_input(cfg, at_point, along, other, slot[None].expand(B, -1, -1),
                                 glyph[:, None].expand(-1, 2 * C, -1))
                move = self.local_mlp(x)
            else:
                y = F.linear(torch.cat(at_point, -1), w_point) + fixed
                if along:
                    both = F.linear(torch.cat(along, -1), w_curve)  # (B, C, 2H)
                    y = y + both[..., :n_hidden].repeat_interleave(2, 1)
                    if other is not None:
                        y = y + _take(both[..., n_hidden:], other)
                move = rest(y)
            logit = logit + move
        points = torch.sigmoid(logit).view(B, C, 2, 2)
        out["beneath"] = out["points"].detach()  # for training's order loss
        out["points"] = points
        out["segments"] = segments_from_points(points, out["next"])
        return out

    def recognise(self, image):
        """(B, 1, R, R) ink in [0, 1] → letter probabilities (B, L)."""
        if self.classifier is None:
            raise GlyphvecError("this model has no letter classifier; give the letter")
        return torch.softmax(self.classifier(image), -1)


#: the local correction's offsets to a point's neighbours are given in units of this many pixels
NEIGHBOUR_PX = 8.0


def neighbour_index(nxt):
    """(B, C) next curve of each curve → (before, after): (B, 2C) index of the point before
    and after each of the 2C points (curve c's start is point 2c, its control 2c + 1)
    along its contour."""
    B, C = nxt.shape
    c = torch.arange(C, device=nxt.device).expand(B, C)
    prev = previous_curve(nxt)
    before = torch.stack([2 * prev + 1, 2 * c], -1).reshape(B, 2 * C)
    after = torch.stack([2 * c + 1, 2 * nxt], -1).reshape(B, 2 * C)
    return before, after


def beside_index(nxt):
    """(B, C) next curve of each curve → (B, 2C): for each of the 2C points (curve c's
    start 2c, its control 2c + 1) the other curve beside it along its contour: the curve
    before c for its start (which that curve ends at), the curve after c for its control."""
    B, C = nxt.shape
    return torch.stack([previous_curve(nxt), nxt], -1).reshape(B, 2 * C)


def previous_curve(nxt):
    """(B, C) next curve of each curve → (B, C) the curve whose next is each curve."""
    B, C = nxt.shape
    c = torch.arange(C, device=nxt.device).expand(B, C)
    return torch.empty_like(nxt).scatter_(1, nxt, c)


#: local_mid → the points along each curve whose patches a point sees, the middle first (so
#: a correction grown from the middle alone to the quarter points starts where it was)
ALONG = {0: (), 1: (0.5,), 3: (0.5, 0.25, 0.75)}


def bezier_at(seg, t: float):
    """(B, C, 3, 2) quadratics → (B, C, 2) each one's point at ``t`` (at 1/2: a quarter of
    each end and half the control)."""
    return (1 - t) ** 2 * seg[:, :, 0] + 2 * (1 - t) * t * seg[:, :, 1] + t ** 2 * seg[:, :, 2]


def _maps_at(maps, q):
    """Each (B, ch, h, w) map sampled (bilinear, edges held) at (B, N, 2) canvas points
    → a list of (B, N, ch)."""
    g = (q * 2 - 1)[:, :, None]  # grid_sample's [-1, 1], pixel edges at ±1
    return [F.grid_sample(m, g, mode="bilinear", padding_mode="border",
                          align_corners=False)[..., 0].transpose(1, 2) for m in maps]


def _patch_at(image, q, offsets):
    """(B, 1, R, R) image sampled (bilinear, zero outside) at (B, N, 2) canvas points
    plus (1, 1, K, 2) offsets in grid units → (B, N, K)."""
    return F.grid_sample(image.float(), (q * 2 - 1)[:, :, None] + offsets, mode="bilinear",
                         padding_mode="zeros", align_corners=False)[:, 0]


def _take(pts, idx):
    """(B, N, F) points (or anything per point), (B, M) index → (B, M, F) those at the
    index."""
    return torch.gather(pts, 1, idx[..., None].expand(-1, -1, pts.shape[-1]))


def local_layout(cfg: ModelConfig) -> list[tuple[str, int]]:
    """The local correction's first-layer input, in order: (part, width) for each part
    the options give (the later options' parts last, for growth)."""
    maps, k, n = cfg.widths[0] + cfg.widths[1], cfg.local_patch, len(ALONG[cfg.local_mid])
    parts = [("maps", maps), ("patch", k * k), ("slot", 32), ("glyph", 64),
             ("far", k * k if cfg.local_far else 0),
             ("neighbours", 4 if cfg.local_neighbours else 0),
             ("mid_patches", k * k * n), ("mid_patches_beside", k * k * n
                                          if cfg.local_mid_other else 0),
             ("mid_maps", maps * n if cfg.local_mid_maps else 0),
             ("mid_maps_beside", maps * n if cfg.local_mid_other_maps else 0)]
    return [(name, w) for name, w in parts if w]


def local_columns(cfg: ModelConfig) -> dict[str, torch.Tensor]:
    """Index of the first layer's columns for each kind of input: ``point`` (the samples
    at the point, in the order ``_local`` concatenates them), ``slot``, ``glyph``, and for
    the samples along a curve (patches, then maps, as ``_local`` concatenates them)
    ``own`` and ``beside``: the columns that hear them for the point's own curve and for
    the curve beside; D (one past the last column) where no column does."""
    at, D = {}, 0
    for name, w in local_layout(cfg):
        at[name] = list(range(D, D + w))
        D += w
    n = len(ALONG[cfg.local_mid])
    k2, maps = cfg.local_patch ** 2, cfg.widths[0] + cfg.widths[1]
    along_maps = maps * n if cfg.local_mid_maps or cfg.local_mid_other_maps else 0

    def curve(patches, mid_maps):
        return (at.get(patches) or [D] * (k2 * n)) + (at.get(mid_maps) or [D] * along_maps)

    cols = {"point": at["maps"] + at.get("patch", []) + at.get("far", [])
            + at.get("neighbours", []),
            "slot": at["slot"], "glyph": at["glyph"],
            "own": curve("mid_patches", "mid_maps") if cfg.local_mid else [],
            "beside": curve("mid_patches_beside", "mid_maps_beside")
            if cfg.local_mid_other or cfg.local_mid_other_maps else []}
    return {name: torch.tensor(c, dtype=torch.long) for name, c in cols.items()}


def _local_input(cfg, at_point, along, other, slot, glyph):
    """The local correction's whole first-layer input (B, 2C, D) in :func:`local_layout`'s
    order, from the samples at each point and those along each curve (``_local``)."""
    n = len(ALONG[cfg.local_mid])
    n_point = 1 + 1 + int(bool(cfg.local_patch))  # the two maps and the patch
    parts = at_point[:n_point] + [slot, glyph] + at_point[n_point:]
    patches, mid_maps = along[:n], along[n:]
    parts += [p.repeat_interleave(2, 1) for p in patches]
    if cfg.local_mid_other:
        parts += [_take(p, other) for p in patches]
    if cfg.local_mid_maps:
        parts += [f.repeat_interleave(2, 1) for f in mid_maps]
    if cfg.local_mid_other_maps:
        parts += [_take(f, other) for f in mid_maps]
    return torch.cat(parts, -1)


def n_params(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


def weights_bytes(model: GlyphNet, extra: dict | None = None, half: bool = False) -> bytes:
    """The safetensors bytes of a model: weights, config (and ``extra``) as JSON metadata.
    ``half``: the convolution and matrix weights stored as fp16 (half the file; loading
    turns them back into fp32, and the shipped model's one-pass figures moved by at most
    0.001 px a face: docs/model-card.md); biases, norms and templates stay fp32."""
    from safetensors.torch import save
    m = model.module if hasattr(model, "module") else model
    meta = {"format": "glyphvec-model/1", "config": m.cfg.to_json()}
    for k, v in (extra or {}).items():
        meta[k] = v if isinstance(v, str) else json.dumps(v)
    state = {k: v.detach().cpu().contiguous() for k, v in m.state_dict().items()}
    if half:
        state = {k: v.half() if v.is_floating_point() and v.dim() >= 2
                 and not k.startswith("tpl_") else v for k, v in state.items()}
    return _canonical_header(save(state, metadata=meta))


def _canonical_header(blob: bytes) -> bytes:
    """The same safetensors file with its header's metadata keys sorted, so that the same
    weights and metadata always give the same bytes (and the model card's SHA-256 can be
    reproduced): safetensors 0.8 writes ``__metadata__`` in a random order from one save to
    the next (safetensors/safetensors#584, open). The tensor entries (in the order of
    their data), their offsets and the data are kept as they are; the header is padded
    with spaces to a multiple of 8 bytes, as safetensors pads it."""
    n = int.from_bytes(blob[:8], "little")
    header = json.loads(blob[8:8 + n])
    meta = header.pop("__metadata__", None)
    out = {"__metadata__": dict(sorted(meta.items()))} if meta is not None else {}
    out.update(sorted(header.items(), key=lambda kv: kv[1]["data_offsets"]))
    text = json.dumps(out, separators=(",", ":"), ensure_ascii=False).encode()
    text += b" " * (-len(text) % 8)
    return len(text).to_bytes(8, "little") + text + blob[8 + n:]


def save_weights(model: GlyphNet, path, extra: dict | None = None, half: bool = False) -> None:
    """Weights in safetensors (atomically), config as JSON metadata (``half``:
    :func:`weights_bytes`)."""
    from glyphvec.files import atomic_write_bytes
    atomic_write_bytes(path, weights_bytes(model, extra, half))


def load_weights(path, device="cpu") -> GlyphNet:
    """Load a model from safetensors (never executes code from the file)."""
    from safetensors import safe_open
    from safetensors.torch import load_file
    try:
        with safe_open(str(path), framework="pt") as f:
            meta = f.metadata() or {}
        state = load_file(str(path), device="cpu")
    except Exception as e:
        raise GlyphvecError(f"not a glyphvec model file ({str(e)[:120]})", path) from None
    if meta.get("format") != "glyphvec-model/1" or "config" not in meta:
        raise GlyphvecError("not a glyphvec model file (no glyphvec metadata)", path)
    cfg = ModelConfig.from_json(meta["config"])
    if cfg.placement != PLACEMENT:
        raise GlyphvecError(f"model was trained with placement {cfg.placement}, this "
                            f"glyphvec uses {PLACEMENT}", path)
    model = GlyphNet(cfg)
    model.load_state_dict(state)  # the file's templates (buffers) win over glyphvec/data/templates/
    return model.to(device).eval()


def pick_device(name: str = "auto") -> torch.device:
    """``auto``: CUDA when available, else CPU; ``cpu``/``cuda``/``cuda:1`` force it."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    dev = torch.device(name)
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise GlyphvecError(f"--device {name}: CUDA is not available on this machine")
    return dev


#: settings a model grown from another must share with it (the rest may only add to it)
GROW_SAME = ("res", "alphabet", "templates", "max_curves", "max_stroke", "coords", "condition",
             "embed", "passes", "placement")


def grow_from(model: GlyphNet, source: GlyphNet) -> list[str]:
    """Load ``source``'s weights into ``model``, a model of the same design with parts
    added, so that it computes what ``source`` does (issue 19, lever e without starting over):

    - tensors of the same name and shape are copied;
    - a fully connected layer with more inputs keeps its columns and gets zero weights for
      the new ones (an "avg" model grown to "spatial", whose flattened map comes last); one
      with more outputs keeps its rows, the new ones initialised as usual, and the layer
      after it gets zero columns for them (a wider ``hidden``);
    - parts the source lacks keep their initialisation, except a new residual block, whose
      last batch norm starts at zero: the block passes its input through.

    A one-pass source grown to a model with a second pass of its own (``passes=2,
    second="own"``) gives its weights to both passes: the second network's drawing input
    and its point head start at zero, so the model returns the source's points.

    The source's letter classifier is left out where the model's is of another kind or
    absent (the shipped file's ``res`` classifier, trained by ``train-classifier``, under a
    run that trains a ``conv4`` beside the points): it does not touch the points.
    Anything else (a source part the model lacks, a convolution of another width, another
    letter set) is refused.  Returns a line per tensor that was not copied as it was."""
    to_own = source.cfg.passes == 1 and model.second is not None
    for key in GROW_SAME:
        a, b = getattr(source.cfg, key), getattr(model.cfg, key)
        if a != b and not (key == "passes" and to_own):
            raise GlyphvecError(f"the model to start from has {key} {a!r}, this one {b!r}")
    src, dst = source.state_dict(), model.state_dict()
    notes = []
    if source.classifier is not None and (model.classifier is None or source.cfg.classifier_arch
                                          != model.cfg.classifier_arch):
        # the letter classifier is a network of its own, beside the points: a model with
        # another kind (the shipped file's "res", from train-classifier) trains its own
        src = {k: v for k, v in src.items() if not k.startswith("classifier.")}
        notes.append(f"classifier: the source's ({source.cfg.classifier_arch}) not taken")
    missing = sorted(set(src) - set(dst))
    if missing:
        raise GlyphvecError(f"the model to start from has parts this one lacks "
                            f"({', '.join(missing[:4])}{' …' if len(missing) > 4 else ''})")
    if to_own:  # the second network's tensors from the source's own
        src = dict(src)
        for key in dst:
            if key.startswith("second.") and key[7:] in src:
                src[key] = src[key[7:]]
    out = {}
    for key, t in dst.items():
        if to_own and key.startswith("second.head_points."):
            out[key] = torch.zeros_like(t)  # the correction starts at zero
            notes.append(f"{key}: zero")
            continue
        if to_own and key == "second.stem.0.weight" and key in src:
            s = src[key]  # the drawing is input channel 1, after the image: unheard at first
            out[key] = torch.cat([s[:, :1], torch.zeros_like(s[:, :1]), s[:, 1:]], 1)
            notes.append(f"{key}: {tuple(s.shape)} → {tuple(out[key].shape)}, the drawing's "
                         f"channel zero")
            continue
        if key not in src:
            t = t.clone()
            if key.startswith("stages.") and key.endswith(".b2.weight"):
                t.zero_()
            notes.append(f"{key}: new")
            out[key] = t
            continue
        s = src[key]
        if s.shape == t.shape:
            out[key] = s.clone()
            continue
        grows = s.dim() == t.dim() and all(a <= b for a, b in zip(s.shape, t.shape))
        if not grows or s.dim() > 2:
            raise GlyphvecError(f"{key}: cannot grow {tuple(s.shape)} to {tuple(t.shape)} "
                                f"(only fully connected layers can)")
        t = t.clone()
        if s.dim() == 2:
            t[:, s.shape[1]:] = 0  # new inputs start unheard
            t[:s.shape[0], :s.shape[1]] = s
        else:
            t[:s.shape[0]] = s
        notes.append(f"{key}: {tuple(s.shape)} → {tuple(t.shape)}")
        out[key] = t
    model.load_state_dict(out)
    return notes


def design_difference(a, b) -> str:
    """The config fields in which two GlyphNets differ, comma-separated ('' when none)."""
    da, db = asdict(a.cfg), asdict(b.cfg)
    return ", ".join(sorted(k for k in da.keys() | db.keys() if da.get(k) != db.get(k)))


def average(models, paths=None):
    """A model whose every floating-point tensor is the mean of ``models``' (GlyphNet, all
    of one design: the same config); integer buffers (batch-norm counters) are the first
    model's. Meant for runs continued from one file, whose weights stay close
    (docs/training.md, twenty-first session). ``paths``, the models' files, name the file
    at fault in an error."""
    paths = list(paths) if paths else [None] * len(models)
    if len(models) < 2:
        raise GlyphvecError("averaging needs two models or more", paths[0] if paths else None)
    first = models[0]
    for m, p in zip(models[1:], paths[1:]):
        diff = design_difference(first, m)
        if diff:
            since = f" from {paths[0].name}" if paths[0] is not None else ""
            raise GlyphvecError(f"differs in design{since} ({diff})", p)
    states = [m.state_dict() for m in models]
    mean = {}
    for k, v in states[0].items():
        if v.is_floating_point():
            mean[k] = torch.stack([s[k].double() for s in states]).mean(0).to(v.dtype)
        else:
            mean[k] = v.clone()
    out = GlyphNet(first.cfg)
    out.load_state_dict(mean)
    return out.eval()


def combine(predictor, classifier):
    """A model with the predictor (encoder, heads, templates) of ``predictor`` and the
    letter classifier of ``classifier`` (both GlyphNet); they must share alphabet and
    raster size."""
    if classifier.classifier is None:
        raise GlyphvecError("the classifier model has no letter classifier")
    for key in ("alphabet", "res"):
        a, b = getattr(predictor.cfg, key), getattr(classifier.cfg, key)
        if a != b:
            raise GlyphvecError(f"the two models differ in {key} ({a!r} and {b!r})")
    mc = replace(predictor.cfg, classifier=True,
                 classifier_arch=classifier.cfg.classifier_arch)
    out = GlyphNet(mc)
    state = {k: v for k, v in predictor.state_dict().items() if not k.startswith("classifier.")}
    state.update({k: v for k, v in classifier.state_dict().items()
                  if k.startswith("classifier.")})
    out.load_state_dict(state)
    return out.eval()
