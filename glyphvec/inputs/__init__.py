"""Inputs: font files, glyph images, the training corpus, and a glyph placed on the canvas.
Imports geometry and the base."""
