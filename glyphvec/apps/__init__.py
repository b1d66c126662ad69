"""Applications on the curve representation: prediction, refinement, vectorize, eval, the
index and its search, explore, queries, interpolation, mixing, repair.  Import every
lower layer, never the command line or the training loop."""
