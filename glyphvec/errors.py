"""Errors that the command line reports as one line and exit status 1."""
from __future__ import annotations


class GlyphvecError(Exception):
    """A domain error about one input: shown as ``file[: glyph]: message``."""

    def __init__(self, message: str, path: object = None, glyph: str | None = None):
        super().__init__(message)
        self.message = message
        self.path = path
        self.glyph = glyph

    def __str__(self) -> str:
        where = []
        if self.path is not None:
            where.append(str(self.path))
        if self.glyph is not None:
            where.append(f"glyph {self.glyph!r}")
        return ": ".join(where + [self.message])


class FontError(GlyphvecError):
    """A whole font cannot be used (unreadable, no outlines, no cmap)."""


class GlyphError(GlyphvecError):
    """One glyph cannot be used (missing from the cmap, empty outline)."""


class ImageError(GlyphvecError):
    """An image cannot be used (unreadable, empty, too large)."""
