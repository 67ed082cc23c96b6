"""The outputs of a run, as observers of :class:`mechanopore.engine.Driver`.

Each observer says at which step it next wants the state (``next_step``) and is called there
(``observe``); the driver calls them in the order given, so an observer that writes what another
recorded (a checkpoint of the thermo rows) goes after it. To add an output, write a class here
with those two methods and append it where the protocol builds its list (``Simulation.run``,
``protocols.transit.run_transit``).

- :class:`Thermo`: a row of thermodynamic averages every ``every`` steps (``thermo.csv``);
- :class:`Trajectory`: a GSD frame every ``every`` steps (``trajectory.gsd``);
- :class:`Checkpoint`: calls ``save`` every ``every`` steps, and also after ``wall_seconds`` of
  wall time at the next step that is a multiple of ``poll``;
- :class:`Progress`: the progress bar, at every chunk;
- :class:`CapsuleSamples`: one capsule's bead positions, unwrapped across the periodic seam, with
  the interior counts of the membrane (``capsule.npz`` of a transit); an ``until`` predicate ends
  the run (the capsule reached its target).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from mechanopore.engine import CHUNK_PARTICLE_STEPS, Driver, next_multiple
from mechanopore.io.progress import ProgressBar
from mechanopore.io.trajectory import TrajectoryWriter

#: The columns of ``thermo.csv``.
THERMO_COLUMNS = (
    "step",
    "time",
    "kin_x",
    "kin_y",
    "kin_rot",
    "pressure",
    "px",
    "py",
    "wall_crossings",
)


class Thermo:
    """Rows of (step, time, m⟨v_x²⟩, m⟨v_y²⟩, I⟨ω²⟩, virial pressure, momentum, wall crossings)
    every ``every`` steps and at step ``end``. ``crossings`` maps the engine's count to the
    run's (the engine counts from its last build)."""

    def __init__(
        self,
        every: int,
        end: int,
        dt: float,
        area: float,
        crossings: Callable[[Any], int],
        rows: list[list[float]] | None = None,
    ):
        self.every, self.end, self.dt, self.area = every, end, dt, area
        self.crossings = crossings
        self.rows: list[list[float]] = rows if rows is not None else []

    def next_step(self, step: int) -> int | None:
        n = next_multiple(step, self.every)
        return min(n, self.end) if n is not None and step < self.end else n

    def observe(self, driver: Driver) -> None:
        self.record(driver.engine, driver.step)

    def record(self, engine: Any, step: int) -> None:
        t = engine.thermo()
        p = (t["kinetic_sum"] + t["virial_sum"]) / (2.0 * self.area)
        self.rows.append(
            [
                step,
                step * self.dt,
                t["kin_x"],
                t["kin_y"],
                t["kin_rot"],
                p,
                t["px"],
                t["py"],
                self.crossings(engine),
            ]
        )

    def table(self) -> np.ndarray:
        return np.array(self.rows, dtype=np.float64).reshape(-1, len(THERMO_COLUMNS))

    def csv(self) -> str:
        """The rows as ``thermo.csv`` text (step and crossings as integers, floats as repr)."""
        lines = [",".join(THERMO_COLUMNS)]
        for row in self.rows:
            lines.append(
                ",".join(f"{int(v)}" if k in (0, 8) else repr(float(v)) for k, v in enumerate(row))
            )
        return "\n".join(lines) + "\n"


class Trajectory:
    """A GSD frame every ``every`` steps."""

    def __init__(self, writer: TrajectoryWriter, every: int):
        self.writer, self.every = writer, every

    def next_step(self, step: int) -> int | None:
        return next_multiple(step, self.every)

    def observe(self, driver: Driver) -> None:
        self.writer.append(driver.engine.snapshot(), driver.step)


class Checkpoint:
    """Calls ``save()`` every ``every`` steps; with ``wall_seconds``, also at the first multiple
    of ``poll`` after that much wall time since the last save (long chunks between two
    step-count checkpoints lose no more than that)."""

    def __init__(
        self,
        save: Callable[[], None],
        every: int,
        wall_seconds: float | None = None,
        poll: int | None = None,
    ):
        self.save, self.every = save, every
        self.wall_seconds, self.poll = wall_seconds, poll
        self.last = time.perf_counter()

    def next_step(self, step: int) -> int | None:
        stops = [next_multiple(step, self.every)]
        if self.wall_seconds is not None and self.poll:
            stops.append(next_multiple(step, self.poll))
        known = [s for s in stops if s is not None]
        return min(known) if known else None

    def observe(self, driver: Driver) -> None:
        due = self.every and driver.step % self.every == 0
        late = self.wall_seconds is not None and time.perf_counter() - self.last > self.wall_seconds
        if due or late:
            self.save()
            self.last = time.perf_counter()


class Progress:
    """Moves a progress bar at every chunk: to the step, or to ``value(driver)``."""

    def __init__(self, bar: ProgressBar, n: int, value: Callable[[Driver], float] | None = None):
        self.bar, self.value = bar, value
        self.every = max(1, CHUNK_PARTICLE_STEPS // max(n, 1))

    def next_step(self, step: int) -> int | None:
        return next_multiple(step, self.every)

    def observe(self, driver: Driver) -> None:
        self.bar.update(driver.step if self.value is None else self.value(driver))


class CapsuleTracker:
    """Follows one capsule's beads with x unwrapped continuously across the periodic seam."""

    def __init__(self, centre_id: int, bead_ids: list[int], lx: float):
        self.ids = np.array(list(bead_ids) + [centre_id], dtype=np.uint32)
        self.lx = lx
        self.shift = 0.0
        self.last_cx: float | None = None

    def sample(self, engine: Any) -> tuple[np.ndarray, np.ndarray]:
        x, y, _, _ = engine.particles_by_id(self.ids)
        cx = x[-1]
        if self.last_cx is not None:
            jump = cx + self.shift - self.last_cx
            self.shift -= self.lx * np.round(jump / self.lx)
        cxu = cx + self.shift
        self.last_cx = cxu
        bx = x[:-1] + self.shift
        bx -= self.lx * np.round((bx - cxu) / self.lx)
        return np.stack([bx, y[:-1]], axis=1), np.array([cxu, y[-1]])


#: The series :class:`CapsuleSamples` records, one entry per sample.
CAPSULE_SERIES = ("time", "step", "beads", "centre", "n_inside", "n_wrong_side")


class CapsuleSamples:
    """One capsule's beads every ``every`` steps, and every ``count_every``-th sample the
    membrane's interior count and wrong-side particles (``counts(engine)``; −1 between).

    ``until(self)`` is asked after each sample; True ends the run. ``records`` may be given to
    continue a resumed run's series."""

    def __init__(
        self,
        tracker: CapsuleTracker,
        every: int,
        dt: float,
        counts: Callable[[Any], tuple[int, int]],
        count_every: int,
        until: Callable[[CapsuleSamples], bool],
        records: dict[str, list[Any]] | None = None,
    ):
        self.tracker, self.every, self.dt = tracker, every, dt
        self.counts, self.count_every, self.until = counts, max(1, count_every), until
        self.records: dict[str, list[Any]] = records or {k: [] for k in CAPSULE_SERIES}

    def next_step(self, step: int) -> int | None:
        return next_multiple(step, self.every)

    def observe(self, driver: Driver) -> bool:
        self.sample(driver)
        return self.until(self)

    def sample(self, driver: Driver) -> None:
        """Records the state at the driver's step (the series stay of one length)."""
        beads, centre = self.tracker.sample(driver.engine)
        r = self.records
        k = len(r["step"]) + 1
        n, wrong = self.counts(driver.engine) if (k - 1) % self.count_every == 0 else (-1, -1)
        for key, v in zip(
            CAPSULE_SERIES,
            (driver.step * self.dt, driver.step, beads, centre, n, wrong),
            strict=True,
        ):
            r[key].append(v)

    def truncate(self) -> None:
        """Drops a half-appended sample (an interrupt inside :meth:`sample`)."""
        n = min(len(v) for v in self.records.values())
        for v in self.records.values():
            del v[n:]

    @property
    def last_beads(self) -> np.ndarray:
        return np.asarray(self.records["beads"][-1])
