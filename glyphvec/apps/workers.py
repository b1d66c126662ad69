"""Many inputs, one model per process: a batch runs in this process, or in ``jobs`` spawned
worker processes that each load the model once (with one torch thread each, so the workers
share the cores instead of fighting over them).  ``vectorize`` and ``index`` use it."""
from __future__ import annotations

import functools

_state: dict = {}


def _init(model, device, shifts=1) -> None:
    from glyphvec.apps.predict import Predictor
    from glyphvec.geometry.fields import set_threads
    set_threads(1)
    _state["pred"] = Predictor(model, device, shifts=shifts)


def _call(fn, extra, item):
    return fn(_state["pred"], extra, item)


def map_inputs(fn, items, pred, model, device, extra, jobs: int = 1):
    """Yield ``fn(pred, extra, item)`` for each of ``items``, in order.  ``pred`` is this
    process's predictor (loaded by the caller, before any input is read, so a missing model
    is one error, not one per input); with ``jobs`` > 1 and more than one item the work goes
    to a pool of processes that load ``model`` on ``device`` themselves.  ``fn`` must be a
    module-level function (it is sent to the workers); closing the generator ends the pool.
    The workers' predictors run the network on as many moves of each picture as ``pred``
    (``pred.shifts``)."""
    items = list(items)
    if jobs <= 1 or len(items) <= 1:
        for it in items:
            yield fn(pred, extra, it)
        return
    import multiprocessing as mp
    with mp.get_context("spawn").Pool(jobs, initializer=_init,
                                      initargs=(model, device, pred.shifts)) as pool:
        yield from pool.imap(functools.partial(_call, fn, extra), items)
