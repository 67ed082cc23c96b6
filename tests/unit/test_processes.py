"""The package's worker pools (``mechanopore.processes``): their workers run one OpenBLAS
thread unless the environment says otherwise."""

from __future__ import annotations

import os

from mechanopore.processes import spawn_pool, stop_resource_tracker


def _blas_threads() -> str | None:
    return os.environ.get("OPENBLAS_NUM_THREADS")


def test_a_pools_workers_run_one_blas_thread_unless_told_otherwise(monkeypatch):
    for given, want in ((None, "1"), ("3", "3")):
        # set first, so that monkeypatch restores the variable (or its absence) afterwards
        monkeypatch.setenv("OPENBLAS_NUM_THREADS", given or "unset")
        if given is None:
            monkeypatch.delenv("OPENBLAS_NUM_THREADS")
        with spawn_pool(1) as pool:
            assert pool.submit(_blas_threads).result(timeout=120) == want
    stop_resource_tracker()
