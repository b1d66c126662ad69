"""Geometry: outlines, the canvas frame, rasters, curve sets, distance fields and their
kernel, tracing of grey images, the metric.  Imports only the base modules (errors,
files, constants)."""
