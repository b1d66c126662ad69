"""``python -m glyphvec.cli``: the command line (used by torchrun)."""
from glyphvec.cli import main

main()
