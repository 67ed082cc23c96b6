"""The files of a run folder, named in one place.

A run of ``mechanopore run`` (:class:`mechanopore.simulation.Simulation`) writes ``config.toml``,
``thermo.csv``, ``trajectory.gsd``, ``fields.npz``, ``checkpoint.npz`` and ``summary.json``; a
transit (:mod:`mechanopore.protocols.transit`) writes ``config.toml``, ``quiescent.npz``,
``flow_fields.npz``, ``capsule.npz``, ``transit_checkpoint.npz``, ``progress.json`` and
``summary.json``. Every file is written atomically (:mod:`mechanopore.io.atomic`), and every
folder also holds the engine stamp (:mod:`mechanopore.io.provenance`) before its config.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class RunFolder:
    """The paths of one run folder (a run's or a transit's)."""

    root: Path

    @property
    def config(self) -> Path:
        return self.root / "config.toml"

    @property
    def summary(self) -> Path:
        return self.root / "summary.json"

    # ``mechanopore run``
    @property
    def thermo(self) -> Path:
        return self.root / "thermo.csv"

    @property
    def trajectory(self) -> Path:
        return self.root / "trajectory.gsd"

    @property
    def fields(self) -> Path:
        return self.root / "fields.npz"

    @property
    def checkpoint(self) -> Path:
        return self.root / "checkpoint.npz"

    # a transit
    @property
    def quiescent(self) -> Path:
        return self.root / "quiescent.npz"

    @property
    def flow_fields(self) -> Path:
        return self.root / "flow_fields.npz"

    @property
    def capsule(self) -> Path:
        return self.root / "capsule.npz"

    @property
    def transit_checkpoint(self) -> Path:
        return self.root / "transit_checkpoint.npz"

    @property
    def progress(self) -> Path:
        return self.root / "progress.json"
