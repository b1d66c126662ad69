"""Stopping a training loop cleanly: SIGTERM and Ctrl-C between steps."""
from __future__ import annotations

import signal
import sys


class StopSignals:
    """SIGTERM and a first Ctrl-C ask a training loop to stop after the step it is taking,
    so the checkpoint it then writes is exact; a second Ctrl-C leaves at once (the last
    checkpoint written stays).  A SIGINT that the process was started ignoring (``nohup``,
    a background job) stays ignored.  ``restore()`` puts the previous handlers back."""

    def __init__(self):
        self.now = False
        sigs = [signal.SIGTERM]
        if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:
            sigs.append(signal.SIGINT)
        self._old = {s: signal.signal(s, self._on) for s in sigs}

    def _on(self, signum, frame):
        if signum == signal.SIGINT and self.now:
            raise KeyboardInterrupt
        if signum == signal.SIGINT:
            print("\nstopping after this step (Ctrl-C again to leave now)", file=sys.stderr)
        self.now = True

    def restore(self):
        for s, h in self._old.items():
            signal.signal(s, h)
