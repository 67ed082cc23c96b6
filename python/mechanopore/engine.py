"""The one engine driver: every run of the engine (``mechanopore run``, a transit, a shear run,
the bench) goes through this module.

- :func:`make_engine` builds a ``_core.Engine`` from an engine model (``mechanopore.model``) and
  a state, and turns the engine's refusals into :class:`SimulationError` (one line each);
- :func:`run_steps` and :func:`soft_start` run it, a blow-up becoming a :class:`SimulationError`
  that says what was running;
- :class:`Driver` runs it in chunks to the next step any :class:`Observer` wants, with the GIL
  released inside each chunk, and stops cleanly between chunks on Ctrl-C or SIGTERM
  (:func:`interrupt_flag`). A blow-up raises :class:`BlowUp`, its step counted in the run's own
  steps.

Observers (``mechanopore.observers``) are the outputs: each says at which step it next wants the
state (``next_step``) and is called there (``observe``), in the manner of OpenMM's reporters. An
observer may end the run (a transit's capsule reached its target). Chunk boundaries never change a
trajectory: ``run(a); run(b)`` is bitwise ``run(a + b)``.
"""

from __future__ import annotations

import json
import signal
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any, Literal, Protocol

import numpy as np

from mechanopore import _core

#: The engine's state arrays, in the order ``_core.Engine`` takes them.
STATE_KEYS = ("x", "y", "vx", "vy", "spin", "id", "kind")
#: What a checkpoint keeps of the engine: the state, the forces of the last step (the
#: modified velocity-Verlet scheme starts a step from them) and the positions of the last
#: neighbour-list rebuild (``x_ref``, ``y_ref``: the engine rebuilds that very list from them),
#: so a resume is bitwise.
CHECKPOINT_KEYS = (
    "x",
    "y",
    "vx",
    "vy",
    "spin",
    "fx",
    "fy",
    "torque",
    "id",
    "kind",
    "x_ref",
    "y_ref",
)
#: The reference positions of the neighbour list (optional: without them the engine rebuilds
#: its list from the positions, e.g. after capsules were inserted).
REF_KEYS = ("x_ref", "y_ref")
#: Longest chunk between two returns to Python, in particle-steps (keeps Ctrl-C responsive).
CHUNK_PARTICLE_STEPS = 4_000_000


class SimulationError(RuntimeError):
    """A run failed (blow-up, inconsistent resume); the message says where and why."""


class BlowUp(SimulationError):
    """The engine stopped on a non-finite or runaway particle.

    Attributes: ``step`` (the run's own step count), ``engine_step``, ``particle`` (its id) and
    ``detail`` (the engine's words)."""

    def __init__(self, step: int, engine_step: int, particle: int, detail: str):
        self.step, self.engine_step, self.particle, self.detail = (
            step,
            engine_step,
            particle,
            detail,
        )
        super().__init__(
            f"blow-up at step {step}, particle {particle}: {detail} (engine step {engine_step})"
        )


def make_engine(
    model: dict[str, Any],
    state: dict[str, np.ndarray],
    *,
    step: int = 0,
    threads: int = 1,
    forces: bool = False,
) -> Any:
    """A ``_core.Engine`` of ``model`` (the engine-model dict) at ``state``.

    ``forces``: start from the state's ``fx``, ``fy``, ``torque`` (a checkpoint's) instead of
    computing them, which a bitwise resume needs. The state's ``x_ref``, ``y_ref`` (a
    checkpoint's, the positions of the last neighbour-list rebuild) are passed when it has both,
    which a bitwise resume also needs; a state without them gets a list of its positions."""
    kw = {}
    if forces:
        kw = {"fx": state["fx"], "fy": state["fy"], "torque": state["torque"]}
    if all(k in state for k in REF_KEYS):
        kw.update({k: np.asarray(state[k], dtype=np.float64) for k in REF_KEYS})
    try:
        return _core.Engine(
            json.dumps(model),
            state["x"],
            state["y"],
            state["vx"],
            state["vy"],
            state["spin"],
            np.asarray(state["id"], dtype=np.uint32),
            np.asarray(state["kind"], dtype=np.uint8),
            step=int(step),
            threads=int(threads),
            **kw,
        )
    except (_core.ModelError, _core.StateError) as exc:
        raise SimulationError(str(exc.args[0]) if exc.args else str(exc)) from exc


def state_of(engine: Any, keys: Sequence[str] = STATE_KEYS) -> dict[str, np.ndarray]:
    """The engine's state arrays named by ``keys`` (default: those a new engine takes)."""
    snap = engine.snapshot()
    return {k: snap[k] for k in keys}


def run_steps(engine: Any, n: int, what: str) -> None:
    """``n`` steps of ``engine``; a blow-up raises :class:`SimulationError` naming ``what``."""
    try:
        engine.run(int(n))
    except _core.BlowUpError as exc:
        raise SimulationError(f"{what}: {exc.args[0]}") from exc


def soft_start(engine: Any, dt: float, factor: float, steps: int) -> None:
    """``steps`` steps at ``dt · factor`` (a random start's overlaps relax), then ``dt``."""
    if steps:
        engine.set_dt(dt * factor)
        run_steps(engine, steps, "soft start")
    engine.set_dt(dt)


@contextmanager
def interrupt_flag(second: Literal["raise", "ignore"] = "raise") -> Iterator[threading.Event]:
    """Turns SIGINT (Ctrl-C) and SIGTERM (a cluster scheduler's stop) into a flag that the
    driver checks between chunks, so that a run stops at a consistent step and saves its
    checkpoint. A second signal raises ``KeyboardInterrupt`` (``second="raise"``, an
    interactive run's hard stop) or is ignored (``"ignore"``: a study worker's checkpoint must
    not be broken by the signal a terminal sends to every process). Off the main thread no
    signal arrives, and the flag is never set."""
    flag = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return

    def handler(signum: int, frame: Any) -> None:  # noqa: ARG001
        if flag.is_set() and second == "raise":
            raise KeyboardInterrupt
        flag.set()

    old = signal.signal(signal.SIGINT, handler)
    old_term = signal.signal(signal.SIGTERM, handler)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, old)
        signal.signal(signal.SIGTERM, old_term)


class Observer(Protocol):
    """An output of a run. ``next_step(step)`` is the first step after ``step`` at which it
    wants the state (or ``None``: never again); ``observe(driver)`` is called there, after the
    engine reached that step. ``observe`` returns True to end the run."""

    def next_step(self, step: int) -> int | None: ...

    def observe(self, driver: Driver) -> bool | None: ...


def next_multiple(step: int, every: int) -> int | None:
    """The first multiple of ``every`` after ``step`` (None when ``every`` is 0: never)."""
    return (step // every + 1) * every if every else None


RunStatus = Literal["complete", "stopped", "interrupted"]


class Driver:
    """Runs one engine in chunks, calling the observers at the steps they ask for.

    ``step`` counts the run's own steps (a production run's, a transit's); the engine's step is
    ``step + offset`` (the soft start and flow development came before; by default the run
    starts at the engine's current step). ``wall_time`` accumulates the seconds spent inside the
    engine."""

    def __init__(
        self, engine: Any, *, step: int = 0, offset: int | None = None, wall_time: float = 0.0
    ):
        self.engine = engine
        self.step = int(step)
        self.offset = int(engine.step) - self.step if offset is None else int(offset)
        self.wall_time = float(wall_time)
        if self.engine.step != self.step + self.offset:
            raise SimulationError(
                f"the engine is at step {self.engine.step}, not {self.step} + {self.offset}"
            )

    @property
    def n(self) -> int:
        return int(self.engine.n)

    def advance(self, n: int) -> None:
        """``n`` steps; a blow-up raises :class:`BlowUp` (its step in this run's count)."""
        t0 = time.perf_counter()
        try:
            self.engine.run(int(n))
        except _core.BlowUpError as exc:
            self.wall_time += time.perf_counter() - t0
            text, engine_step, pid = exc.args
            detail = str(text).split(": ", 1)[-1]
            raise BlowUp(
                int(engine_step) - self.offset, int(engine_step), int(pid), detail
            ) from exc
        self.wall_time += time.perf_counter() - t0
        self.step += int(n)

    def run(
        self,
        until: int | None,
        observers: Sequence[Observer],
        interrupted: threading.Event | None = None,
    ) -> RunStatus:
        """Runs to step ``until`` (None: until an observer ends the run), calling each observer,
        in the order given, at the steps it asks for. Returns "complete" (``until`` reached),
        "stopped" (an observer ended it) or "interrupted" (the flag was set; checked between
        chunks, after the observers of the step reached)."""
        chunk = max(1, CHUNK_PARTICLE_STEPS // max(self.n, 1))
        while until is None or self.step < until:
            if interrupted is not None and interrupted.is_set():
                return "interrupted"
            wants = [o.next_step(self.step) for o in observers]
            stops = [s for s in wants if s is not None] + [self.step + chunk]
            if until is not None:
                stops.append(until)
            target = min(stops)
            self.advance(target - self.step)
            stop = False
            for o, s in zip(observers, wants, strict=True):
                if s == self.step and o.observe(self):
                    stop = True
            if stop:
                return "stopped"
        return "complete"
