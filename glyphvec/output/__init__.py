"""Output: SVG, UFO and JSON export, TTF/OTF font files, preview images.  Imports inputs,
geometry and the base; never model or apps."""
