"""The numbers and names every layer shares, each named once (docs/design.md, Contracts)."""
from __future__ import annotations

import string

#: The reference canvas: rasters, the metric and every "px" in messages and docs are
#: pixels of a RES × RES canvas (the glyph's longest side 0.8 of it).
RES = 128

#: The default alphabet: one template per character; the mechanism takes any characters.
ALPHABET = string.ascii_uppercase

#: File suffixes read as fonts, and as glyph images.
FONT_SUFFIXES = (".ttf", ".otf", ".ttc", ".otc", ".woff", ".woff2", ".pfb", ".pfa")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".gif", ".webp", ".bmp", ".tif", ".tiff")

#: ``shifts``: the whole-pixel moves (x, y) of the picture the network is run on.  Its
#: points are moved back by as much and averaged (the same curve is the same part of the
#: letter in each, so they can be): the network is not quite shift-invariant (its stride-2
#: layers see each move at another phase), and the mean is closer than any one of them.
#: Only along x: the frame puts a capital's top and bottom (its longer side) at the same
#: rows in every training picture, and a picture moved along y loses corners (on the 10
#: held-out sans, 52 % of them on a point → 46 % for five moves along y, 54.5 % along x);
#: adding moves of three pixels and more makes the mean further (docs/accuracy.md, Shifts).
#: The keys are what ``--shifts`` accepts (glyphvec.cli.common.shifts_option).
SHIFTS = {1: ((0, 0),),
          3: ((0, 0), (-1, 0), (1, 0)),
          5: ((0, 0), (-1, 0), (1, 0), (-2, 0), (2, 0))}
