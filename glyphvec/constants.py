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
