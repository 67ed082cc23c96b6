"""Worker processes: the one way this package starts a pool of them, and the one way it stops
what such a pool leaves behind.

Pools use the ``spawn`` start method, so that no thread state (OpenBLAS's, rayon's, a
progress bar's) is forked into a worker. Workers started inside :func:`sigint_ignored` ignore
SIGINT from their first instruction (an ignored signal stays ignored across ``exec``), so that
a Ctrl-C typed while they import cannot print their tracebacks. A ``spawn`` pool also starts
multiprocessing's resource-tracker helper process; :func:`stop_resource_tracker` stops it and
waits for it, so that nothing is left once the work returns (where a container's init reaps
no orphans, an orphaned tracker stays a zombie). It is started again if another pool needs
it.

A pool's workers start with one OpenBLAS thread (``OPENBLAS_NUM_THREADS=1``, unless the
environment sets it): a pool already fills the cores with one worker each, and the BLAS
threads that numpy and scipy start in every worker woke for the small products of a transit's
sampling and spun on the cores the other workers need (0.65 % of a W = 8 transit's CPU samples,
2026-12-24). The variable is set in this process, which spawns the workers as the work needs
them; numpy here has read it already, so it changes nothing in this process.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from typing import Any

__all__ = ["sigint_ignored", "spawn_pool", "stop_resource_tracker"]


def spawn_pool(
    workers: int,
    initializer: Callable[..., None] | None = None,
    initargs: tuple[Any, ...] = (),
) -> ProcessPoolExecutor:
    """A pool of ``workers`` (at least 1) ``spawn``-started processes, each running
    ``initializer(*initargs)`` first, with one OpenBLAS thread (module docs)."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    return ProcessPoolExecutor(
        max_workers=max(1, workers),
        mp_context=multiprocessing.get_context("spawn"),
        initializer=initializer,
        initargs=initargs,
    )


def stop_resource_tracker() -> None:
    """Stops multiprocessing's resource-tracker helper process, if one runs, and waits for it."""
    from multiprocessing import resource_tracker

    stop = getattr(resource_tracker._resource_tracker, "_stop", None)
    if stop is not None:
        with contextlib.suppress(Exception):
            stop()


@contextlib.contextmanager
def sigint_ignored() -> Iterator[None]:
    """Ignore SIGINT in the main thread for the duration (elsewhere nothing changes)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
