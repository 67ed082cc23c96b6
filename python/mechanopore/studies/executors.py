"""Executors for parameter sweeps: local worker processes or a Dask cluster.

A sweep (:mod:`mechanopore.studies.sweep`) turns every (parameter point, seed) pair into a
:class:`RunTask`, a small picklable record holding the fully resolved run configuration (a plain
dict) and the dotted names of the functions to call. :func:`execute_run` does one task wherever
it lands: it calls the runner, then the loader and the metrics function, and returns an
*outcome* dict; it never raises, so one failing run cannot stop the others.

Two executors drive the tasks, both from the calling (main) thread:

* :class:`LocalExecutor`: a ``concurrent.futures.ProcessPoolExecutor`` with ``jobs`` worker
  processes (``spawn`` start method, so no thread state is forked). Every worker sets
  ``RAYON_NUM_THREADS`` to the per-run thread count (1 by default) and every run gets
  ``run.threads = 1``, so ``jobs`` simulations use ``jobs`` cores and do not oversubscribe
  them. At most ``jobs`` tasks are in flight; the rest wait in the coordinator, so stopping
  means simply not submitting them.
* :class:`DaskExecutor`: a ``distributed.Client`` connected to a scheduler address
  (``tcp://host:port``), to a cluster started here (``"slurm"`` and the other dask-jobqueue
  kinds, or ``"local"``), or given ready-made. Every task is submitted at once with
  ``client.submit(execute_run, task, pure=False)`` (the scheduler queues them and an adaptive
  cluster sees the whole backlog) and gathered with ``distributed.as_completed``. The workers
  import :mod:`mechanopore` and the runner by name, so both must be importable there, and the
  sweep's output folder must be on a file system the workers share with the coordinator.
  "Running" counts the tasks the scheduler has assigned to workers (a worker may hold one or
  two more than it has threads: Dask's ``worker-saturation``), and a stop lets those finish.

Ctrl-C (see :class:`Interrupt`): the first press stops new runs from starting and lets the
running ones come back (local workers are sent one SIGINT, on which a simulation writes a
checkpoint and returns ``status = "interrupted"``; Dask tasks cannot be signalled and run to
their end); every row that has finished stays recorded. A second press abandons the running
ones at once (local workers are terminated, Dask futures cancelled); their folders are left
as they are, and the run resumes from its last checkpoint on the next sweep.

Local worker processes are put in their own process group so that a Ctrl-C typed in the
terminal reaches only the coordinator, which forwards exactly one SIGINT: a simulation that
received two would abort without its final checkpoint.
"""

from __future__ import annotations

import contextlib
import importlib
import inspect
import json
import os
import signal
import socket
import threading
import time
import traceback
import uuid
from collections import deque
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from mechanopore.io.layout import RunFolder
from mechanopore.processes import sigint_ignored, spawn_pool, stop_resource_tracker

__all__ = [
    "CLUSTER_KINDS",
    "DaskExecutor",
    "Executor",
    "ExecutorError",
    "Interrupt",
    "LocalExecutor",
    "RunTask",
    "execute_run",
    "make_executor",
    "resolve_callable",
    "scalar_metrics",
]

#: Cluster kinds accepted by ``cluster=``: dask-jobqueue class names, and a local Dask cluster.
CLUSTER_KINDS: dict[str, str] = {
    "slurm": "SLURMCluster",
    "pbs": "PBSCluster",
    "sge": "SGECluster",
    "lsf": "LSFCluster",
    "htcondor": "HTCondorCluster",
    "local": "LocalCluster",
}

#: Longest error message kept in a result row (the full traceback goes to the run folder).
ERROR_CHARS = 2000
#: File, in the run folder, holding the traceback of a failed run.
ERROR_FILE = "sweep_error.txt"

#: Polling interval of the coordinator loops (s): how fast Ctrl-C is noticed.
_POLL_S = 0.2


class ExecutorError(RuntimeError):
    """An executor could not be set up (bad arguments, missing package, unreachable scheduler)."""


# --------------------------------------------------------------------------------- one task


@dataclass(frozen=True)
class RunTask:
    """One (parameter point, seed) run, as sent to a worker.

    Attributes:
        run_id: the run's name, ``<point-slug>_s<seed>`` (also its folder name).
        folder: absolute path of the run's folder.
        seed: the run's random seed.
        config: the fully resolved and validated run configuration, as a plain dict
            (``RunConfig.model_dump(by_alias=True)``); it is validated again on the worker.
        runner: dotted name ``"package.module:function"`` of the runner,
            ``runner(cfg, out_dir, *, seed, progress=False, flow_cache=None) -> summary dict``.
        loader: dotted name of ``loader(folder) -> run``; ``None`` passes the folder itself to
            the metrics function.
        metrics: dotted name of ``metrics(run) -> dict`` of scalar metrics.
        threads: threads of this simulation (``run.threads`` and ``RAYON_NUM_THREADS``).
        flow_cache: folder shared by the runs for developed flow fields (``None``: no cache).
    """

    run_id: str
    folder: str
    seed: int
    config: dict[str, Any]
    runner: str
    loader: str | None
    metrics: str
    threads: int = 1
    flow_cache: str | None = None


#: Modules that moved, by their old name: a sweep file or folder written before the move still
#: names its runner by the old name.
MOVED_MODULES = {"mechanopore.studies.transit": "mechanopore.protocols.transit"}


def resolve_callable(spec: str) -> Callable[..., Any]:
    """The function named ``"package.module:attr"`` (or ``"package.module.attr"``); a module
    of :data:`MOVED_MODULES` is found under its new name.

    Raises:
        ValueError: the name is malformed, the module cannot be imported, or the attribute is
            missing or not callable (the message says which).
    """
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError(f"expected 'package.module:function', got {spec!r}")
    spec = spec.strip()
    if ":" in spec:
        module_name, _, attr = spec.partition(":")
    else:
        module_name, _, attr = spec.rpartition(".")
    if not module_name or not attr:
        raise ValueError(f"expected 'package.module:function', got {spec!r}")
    module_name = MOVED_MODULES.get(module_name, module_name)
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ValueError(f"cannot import module {module_name!r} (from {spec!r}): {exc}") from None
    target: Any = module
    for part in attr.split("."):
        try:
            target = getattr(target, part)
        except AttributeError:
            raise ValueError(f"module {module_name!r} has no attribute {attr!r}") from None
    if not callable(target):
        raise ValueError(f"{spec!r} is not callable (it is a {type(target).__name__})")
    return target


def _accepted(fn: Callable[..., Any], **optional: Any) -> dict[str, Any]:
    """The subset of ``optional`` keyword arguments that ``fn`` accepts."""
    try:
        params = inspect.signature(fn).parameters
    except (TypeError, ValueError):  # builtins without a signature: pass nothing optional
        return {}
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return dict(optional)
    return {k: v for k, v in optional.items() if k in params}


def _scalar(value: Any) -> tuple[bool, Any]:
    """``(True, value)`` for a scalar metric (numpy scalars unwrapped), else ``(False, None)``."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return True, value
    item = getattr(value, "item", None)
    if callable(item) and getattr(value, "ndim", None) == 0:
        return True, item()
    return False, None


def scalar_metrics(values: Mapping[str, Any]) -> dict[str, Any]:
    """The scalar entries of a metrics dict; a nested ``"scalars"`` table (the layout of
    :func:`mechanopore.analysis.transit.transit_metrics`) is merged in, other non-scalar
    entries (arrays, tables, nested dicts) are dropped."""
    kept: dict[str, Any] = {}
    nested = values.get("scalars")
    sources = [values, nested] if isinstance(nested, Mapping) else [values]
    for source in sources:
        for key, value in source.items():
            ok, plain = _scalar(value)
            if ok:
                kept[str(key)] = plain
    return kept


def _describe(exc: BaseException) -> str:
    text = f"{type(exc).__name__}: {exc}".strip()
    return text if len(text) <= ERROR_CHARS else text[: ERROR_CHARS - 3] + "..."


@contextlib.contextmanager
def _interruptible() -> Iterator[None]:
    """In a local worker (which ignores SIGINT while idle), let SIGINT raise KeyboardInterrupt
    during the run. A runner that installs its own handler (``Simulation``) takes precedence."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.getsignal(signal.SIGINT)
    if old is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        if old is signal.SIG_IGN:
            signal.signal(signal.SIGINT, signal.SIG_IGN)


def _summary_complete(folder: Path) -> bool:
    """Whether the run folder's ``summary.json`` says ``"status": "complete"``."""
    try:
        return json.loads(RunFolder(folder).summary.read_text()).get("status") == "complete"
    except (OSError, ValueError, AttributeError):
        return False


def _take_metrics(task: RunTask, folder: Path, outcome: dict[str, Any], stage: list[str]) -> None:
    """Loader and metrics of a complete run into ``outcome`` (then ``complete``), SIGINT ignored
    meanwhile: the run is complete on disk, and a Ctrl-C that arrived here used to record it as
    interrupted, against its folder. ``stage[0]`` names the stage running."""
    with sigint_ignored():
        stage[0] = "loader"
        run: Any = folder
        if task.loader:
            run = resolve_callable(task.loader)(folder)
        stage[0] = "metrics"
        values = resolve_callable(task.metrics)(run)
        if not isinstance(values, Mapping):
            raise TypeError(f"{task.metrics} returned {type(values).__name__}, expected a dict")
        outcome["metrics"] = scalar_metrics(values)
        outcome["status"] = "complete"


def _interrupted(task: RunTask, folder: Path, outcome: dict[str, Any], stage: list[str]) -> None:
    """The outcome of a SIGINT during ``stage[0]``: complete if the run had already finished
    (its ``summary.json`` says so: the signal came between the runner's return and the metrics,
    which are then taken), else interrupted (the folder resumes)."""
    if outcome["status"] == "complete":
        return
    if stage[0] == "runner" and _summary_complete(folder):
        with contextlib.suppress(Exception):
            _take_metrics(task, folder, outcome, stage)
            return
    outcome["status"] = "interrupted"
    outcome["error"] = f"interrupted (SIGINT) during the {stage[0]}"


def execute_run(task: RunTask) -> dict[str, Any]:
    """Run one task: runner, then loader and metrics. Never raises.

    Returns the outcome: ``{"run_id", "status", "error", "metrics", "wall_time_s", "host",
    "pid", "finished_at"}`` where ``status`` is ``"complete"``, ``"failed"`` (``error`` says
    which stage failed and why; the traceback is written to ``<folder>/sweep_error.txt``) or
    ``"interrupted"`` (the runner returned that status, or SIGINT arrived; the folder is
    resumable) or ``"incomplete"`` (the runner returned that status: it ran to its step limit
    without reaching its goal; ``error`` gives its warnings). ``metrics`` keeps only the scalar
    values of the metrics dict (see :func:`scalar_metrics`).
    """
    os.environ["RAYON_NUM_THREADS"] = str(task.threads)
    t0 = time.perf_counter()
    outcome: dict[str, Any] = {
        "run_id": task.run_id,
        "status": "failed",
        "error": "",
        "metrics": {},
        "host": socket.gethostname(),
        "pid": os.getpid(),
    }
    folder = Path(task.folder)
    stage = ["setup"]
    try:
        with _interruptible():
            try:
                folder.mkdir(parents=True, exist_ok=True)
                from mechanopore.config import parse_config

                cfg = parse_config(task.config)
                stage[0] = "runner"
                runner = resolve_callable(task.runner)
                flow_cache = Path(task.flow_cache) if task.flow_cache else None
                kwargs = _accepted(runner, progress=False, flow_cache=flow_cache)
                summary = runner(cfg, folder, seed=task.seed, **kwargs)
                status = summary.get("status") if isinstance(summary, Mapping) else None
                if status != "complete":
                    # an interrupted or incomplete run keeps its status (an incomplete transit:
                    # the capsule did not reach its target); anything else is a failure
                    kept = status if status in ("interrupted", "incomplete") else "failed"
                    outcome["status"] = kept
                    detail = summary.get("error") if isinstance(summary, Mapping) else None
                    if not detail and isinstance(summary, Mapping) and summary.get("warnings"):
                        # e.g. an incomplete transit: "the capsule did not reach x = ..."
                        detail = f"status {status!r}: " + "; ".join(map(str, summary["warnings"]))
                    outcome["error"] = str(
                        detail or f"runner returned status {status!r} (expected 'complete')"
                    )[:ERROR_CHARS]
                else:
                    _take_metrics(task, folder, outcome, stage)
            except KeyboardInterrupt:
                _interrupted(task, folder, outcome, stage)
    except KeyboardInterrupt:  # a second SIGINT between the inner handler and the restore
        _interrupted(task, folder, outcome, stage)
    except Exception as exc:
        outcome["error"] = f"{stage[0]} failed: {_describe(exc)}"
        with contextlib.suppress(OSError):
            folder.mkdir(parents=True, exist_ok=True)
            (folder / ERROR_FILE).write_text(
                f"{task.run_id}: {stage[0]} failed\n\n{traceback.format_exc()}", encoding="utf-8"
            )
    outcome["wall_time_s"] = time.perf_counter() - t0
    outcome["finished_at"] = datetime.now(UTC).isoformat(timespec="seconds")
    return outcome


def _lost(task: RunTask, status: str, error: str) -> dict[str, Any]:
    """The outcome of a task whose worker did not report back."""
    return {
        "run_id": task.run_id,
        "status": status,
        "error": error[:ERROR_CHARS],
        "metrics": {},
        "wall_time_s": float("nan"),
        "host": "",
        "pid": None,
        "finished_at": datetime.now(UTC).isoformat(timespec="seconds"),
    }


# ------------------------------------------------------------------------------- interrupts


class Interrupt:
    """Ctrl-C as two flags: ``stop`` (first press: start nothing new) and ``abort`` (second).
    SIGTERM (what a cluster scheduler sends) counts as a press.

    :meth:`installed` puts the handler in place for the duration of a sweep when called from
    the main thread (elsewhere the flags can only be set by :meth:`request`); a third press
    raises ``KeyboardInterrupt`` as usual.
    """

    def __init__(self) -> None:
        self.stop = threading.Event()
        self.abort = threading.Event()

    def request(self) -> None:
        """Same as one Ctrl-C."""
        if self.stop.is_set():
            self.abort.set()
        else:
            self.stop.set()

    @contextlib.contextmanager
    def installed(self) -> Iterator[Interrupt]:
        if threading.current_thread() is not threading.main_thread():
            yield self
            return

        def handler(signum: int, frame: Any) -> None:  # noqa: ARG001
            if self.abort.is_set():
                raise KeyboardInterrupt
            self.request()

        old = signal.signal(signal.SIGINT, handler)
        old_term = signal.signal(signal.SIGTERM, handler)  # a cluster scheduler's stop
        try:
            yield self
        finally:
            signal.signal(signal.SIGINT, old)
            signal.signal(signal.SIGTERM, old_term)


#: ``on_result(task, outcome)``: called in the coordinator's thread as each run finishes.
ResultCallback = Callable[[RunTask, dict[str, Any]], None]
#: ``on_running(n)``: the number of runs in progress changed (or was re-polled).
RunningCallback = Callable[[int], None]


class Executor:
    """Interface of the sweep executors (a context manager; :meth:`close` releases resources)."""

    name = "executor"

    def describe(self) -> str:
        return self.name

    def execute(
        self,
        tasks: Sequence[RunTask],
        *,
        on_result: ResultCallback,
        on_running: RunningCallback,
        interrupt: Interrupt,
    ) -> None:
        """Run ``tasks``, calling ``on_result`` for each one that reports back; return when all
        are done, or when stopped by ``interrupt`` (then unstarted tasks are not reported)."""
        raise NotImplementedError

    def close(self) -> None:
        """Release the executor's resources."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ------------------------------------------------------------------------------------ local


def _init_local_worker(threads: int) -> None:
    """Initializer of the local worker processes."""
    os.environ["RAYON_NUM_THREADS"] = str(threads)
    # Own process group: a terminal Ctrl-C reaches only the coordinator, which forwards one.
    setpgrp = getattr(os, "setpgrp", None)  # POSIX only
    if setpgrp is not None:
        with contextlib.suppress(OSError):
            setpgrp()
    # Idle workers ignore SIGINT; execute_run re-enables it around the run.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # Linux: a worker dies with its coordinator (the parent-death signal), so that none
    # outlives a sweep or study that was killed outright.
    with contextlib.suppress(OSError, AttributeError):
        import ctypes

        ctypes.CDLL(None).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG


class LocalExecutor(Executor):
    """``jobs`` local worker processes (``spawn``), one run each at a time.

    Args:
        jobs: number of worker processes (concurrent runs), >= 1.
        threads: threads per run (sets ``RAYON_NUM_THREADS`` in every worker); the sweep also
            sets ``run.threads`` of every run to this value.
    """

    name = "local"

    def __init__(self, jobs: int = 1, *, threads: int = 1) -> None:
        if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
            raise ExecutorError(f"jobs must be an integer >= 1, got {jobs!r}")
        self.jobs = jobs
        self.threads = threads

    def describe(self) -> str:
        return f"local: {self.jobs} worker process{'es' if self.jobs > 1 else ''}"

    def close(self) -> None:
        """Also stops the helper process that ``spawn`` pools start
        (:func:`mechanopore.processes.stop_resource_tracker`)."""
        stop_resource_tracker()

    def _pool(self, n_tasks: int) -> ProcessPoolExecutor:
        return spawn_pool(min(self.jobs, n_tasks), _init_local_worker, (self.threads,))

    @staticmethod
    def _workers(pool: ProcessPoolExecutor) -> list[Any]:
        # CPython keeps the worker processes in ``_processes`` (pid -> Process) since 3.2.
        procs = getattr(pool, "_processes", None) or {}
        return list(procs.values())

    def _signal_workers(self, pool: ProcessPoolExecutor) -> None:
        for proc in self._workers(pool):
            if proc.pid is not None and proc.is_alive():
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.kill(proc.pid, signal.SIGINT)

    def _terminate(self, pool: ProcessPoolExecutor) -> None:
        procs = self._workers(pool)
        for proc in procs:
            with contextlib.suppress(Exception):
                proc.terminate()
        deadline = time.monotonic() + 5.0
        for proc in procs:
            with contextlib.suppress(Exception):
                proc.join(max(0.0, deadline - time.monotonic()))
                if proc.is_alive():
                    proc.kill()
                    proc.join(1.0)
        pool.shutdown(wait=False, cancel_futures=True)

    def execute(
        self,
        tasks: Sequence[RunTask],
        *,
        on_result: ResultCallback,
        on_running: RunningCallback,
        interrupt: Interrupt,
    ) -> None:
        pending = deque(tasks)
        in_flight: dict[Future, RunTask] = {}
        pool: ProcessPoolExecutor | None = self._pool(len(pending))
        stopping = False
        try:
            while pending or in_flight:
                if interrupt.abort.is_set():
                    self._terminate(pool)
                    pool = None
                    on_running(0)
                    return
                if interrupt.stop.is_set() and not stopping:
                    stopping = True
                    pending.clear()
                    self._signal_workers(pool)
                while not stopping and pending and len(in_flight) < self.jobs:
                    task = pending.popleft()
                    in_flight[pool.submit(execute_run, task)] = task
                on_running(len(in_flight))
                if not in_flight:
                    continue
                done, _ = wait(list(in_flight), timeout=_POLL_S, return_when=FIRST_COMPLETED)
                broken = False
                for fut in done:
                    task = in_flight.pop(fut)
                    try:
                        outcome = fut.result()
                    except BrokenProcessPool:
                        broken = True
                        outcome = self._lost_outcome(task, stopping)
                    except Exception as exc:  # e.g. the task could not be pickled
                        outcome = _lost(task, "failed", f"executor: {_describe(exc)}")
                    on_result(task, outcome)
                if broken:
                    # Every other task in flight died with the pool: report them, start afresh.
                    for task in in_flight.values():
                        on_result(task, self._lost_outcome(task, stopping))
                    in_flight.clear()
                    pool.shutdown(wait=False, cancel_futures=True)
                    pool = None
                    if stopping or not pending:
                        break
                    pool = self._pool(len(pending))
        finally:
            if pool is not None:
                if in_flight:  # an unexpected exception in a callback: do not leave workers
                    self._terminate(pool)
                else:
                    pool.shutdown(wait=True)
            on_running(0)

    @staticmethod
    def _lost_outcome(task: RunTask, stopping: bool) -> dict[str, Any]:
        if stopping:
            return _lost(task, "interrupted", "interrupted: the worker process exited")
        return _lost(
            task,
            "failed",
            "worker process died while this run was in flight (killed for memory, crashed, or "
            "killed by a signal); rerun the sweep to retry it",
        )


# ------------------------------------------------------------------------------------- dask


def _import_distributed() -> Any:
    try:
        import distributed
    except ImportError:  # pragma: no cover - dask is an optional dependency
        raise ExecutorError(
            "the Dask executor needs dask.distributed: pip install 'dask[distributed]' "
            "(or pip install 'mechanopore[cluster]')"
        ) from None
    return distributed


class DaskExecutor(Executor):
    """Runs tasks on a Dask cluster through a ``distributed.Client``.

    Build it with :meth:`connect` (a scheduler address), :meth:`start_cluster` (a cluster
    kind), or directly from a client you own (``DaskExecutor(client)``, left open on close).
    """

    name = "dask"

    def __init__(self, client: Any, *, owns_client: bool = False, cluster: Any = None) -> None:
        self.client = client
        self._owns_client = owns_client
        self._cluster = cluster

    @classmethod
    def connect(cls, address: str, *, timeout: float = 30.0) -> DaskExecutor:
        """Connect to a running scheduler, e.g. ``"tcp://10.0.0.5:8786"``."""
        distributed = _import_distributed()
        try:
            client = distributed.Client(address, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise ExecutorError(
                f"cannot reach the Dask scheduler at {address!r} within {timeout:g} s: {exc}"
            ) from None
        return cls(client, owns_client=True)

    @classmethod
    def start_cluster(cls, kind: str, *, jobs: int = 1) -> DaskExecutor:
        """Start a cluster of ``kind`` (see :data:`CLUSTER_KINDS`) and connect to it.

        For the batch-system kinds (``"slurm"``, ...) the cluster is configured from Dask's
        configuration (``jobqueue.<kind>`` in ``~/.config/dask/jobqueue.yaml``: cores, memory,
        queue, walltime, ...) and scaled to ``jobs`` batch jobs; each job runs as many runs at
        once as it has worker threads. ``"local"`` starts ``jobs`` single-threaded local
        worker processes.
        """
        distributed = _import_distributed()
        key = str(kind).lower()
        if key not in CLUSTER_KINDS:
            raise ExecutorError(
                f"unknown cluster kind {kind!r}; known kinds: {', '.join(CLUSTER_KINDS)}"
            )
        if key == "local":
            cluster = distributed.LocalCluster(
                n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=None
            )
        else:
            try:
                import dask_jobqueue
            except ImportError:
                raise ExecutorError(
                    f"--cluster {key} needs dask-jobqueue, which is not installed: "
                    "pip install dask-jobqueue, then describe the queue in "
                    f"~/.config/dask/jobqueue.yaml (jobqueue.{key}: cores, memory, walltime)"
                ) from None
            try:
                cluster = getattr(dask_jobqueue, CLUSTER_KINDS[key])()
            except Exception as exc:
                raise ExecutorError(
                    f"could not start a {key} cluster: {exc} (configure jobqueue.{key} in "
                    "~/.config/dask/jobqueue.yaml: cores, memory, queue, walltime)"
                ) from None
            cluster.scale(jobs=jobs)
        client = distributed.Client(cluster, set_as_default=False)
        return cls(client, owns_client=True, cluster=cluster)

    def describe(self) -> str:
        address = getattr(getattr(self.client, "scheduler", None), "address", None)
        return f"dask: {address or self.client}"

    def _processing(self, keys: set[str]) -> int:
        try:
            processing = self.client.processing()
        except Exception:
            return -1
        return sum(1 for ks in processing.values() for k in ks if k in keys)

    def execute(
        self,
        tasks: Sequence[RunTask],
        *,
        on_result: ResultCallback,
        on_running: RunningCallback,
        interrupt: Interrupt,
    ) -> None:
        distributed = _import_distributed()
        futures: dict[str, tuple[Any, RunTask]] = {}
        for task in tasks:
            key = f"mechanopore-run-{task.run_id}-{uuid.uuid4().hex[:8]}"
            fut = self.client.submit(execute_run, task, key=key, pure=False)
            futures[fut.key] = (fut, task)
        remaining = set(futures)
        completed = distributed.as_completed(
            [f for f, _ in futures.values()], loop=self.client.loop
        )
        stopping = False
        last_poll = 0.0
        try:
            while remaining:
                if interrupt.abort.is_set():
                    self.client.cancel([futures[k][0] for k in remaining])
                    return
                if interrupt.stop.is_set() and not stopping:
                    stopping = True
                    self._cancel_queued(futures, remaining)
                for fut in completed.next_batch(block=False):
                    if fut.key not in remaining:
                        continue
                    remaining.discard(fut.key)
                    task = futures[fut.key][1]
                    if fut.status == "cancelled":
                        continue
                    try:
                        outcome = fut.result()
                    except Exception as exc:  # KilledWorker, serialisation errors, ...
                        outcome = _lost(task, "failed", f"dask: {_describe(exc)}")
                    on_result(task, outcome)
                    fut.release()
                now = time.monotonic()
                if remaining and now - last_poll > 1.0:
                    last_poll = now
                    running = self._processing(remaining)
                    if running >= 0:
                        on_running(running)
                    if stopping:  # tasks queued after the first poll: cancel them too
                        self._cancel_queued(futures, remaining)
                if remaining:
                    time.sleep(_POLL_S / 2)
        finally:
            on_running(0)

    def _cancel_queued(self, futures: dict[str, tuple[Any, RunTask]], remaining: set[str]) -> None:
        try:
            processing = {k for ks in self.client.processing().values() for k in ks}
        except Exception:
            processing = set()
        queued = [k for k in remaining if k not in processing]
        if queued:
            self.client.cancel([futures[k][0] for k in queued])
            remaining.difference_update(queued)

    def close(self) -> None:
        if self._owns_client:
            with contextlib.suppress(Exception):
                self.client.close()
        if self._cluster is not None:
            with contextlib.suppress(Exception):
                self._cluster.close()


# ---------------------------------------------------------------------------------- factory


def make_executor(
    jobs: int = 1,
    scheduler: str | Any | None = None,
    cluster: str | Any | None = None,
    *,
    threads: int = 1,
) -> Executor:
    """The executor for the sweep options.

    Args:
        jobs: local worker processes; with ``cluster`` the number of workers (batch jobs) to
            start; not used with ``scheduler`` (its workers set the capacity).
        scheduler: a Dask scheduler address (``"tcp://host:port"``) or a ``distributed.Client``.
        cluster: a cluster kind (``"slurm"``, ... see :data:`CLUSTER_KINDS`) or a Dask cluster
            object.
        threads: threads per run (local workers' ``RAYON_NUM_THREADS``).
    """
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ExecutorError(f"jobs must be an integer >= 1, got {jobs!r}")
    if scheduler is not None and cluster is not None:
        raise ExecutorError("give either a scheduler address or a cluster, not both")
    if scheduler is not None:
        if jobs != 1:
            raise ExecutorError(
                "jobs applies to the local executor and to a cluster started here; with a "
                "scheduler the number of concurrent runs is the number of worker threads"
            )
        if isinstance(scheduler, str):
            return DaskExecutor.connect(scheduler)
        return DaskExecutor(scheduler)
    if cluster is not None:
        if isinstance(cluster, str):
            return DaskExecutor.start_cluster(cluster, jobs=jobs)
        distributed = _import_distributed()
        return DaskExecutor(distributed.Client(cluster, set_as_default=False), owns_client=True)
    return LocalExecutor(jobs, threads=threads)
