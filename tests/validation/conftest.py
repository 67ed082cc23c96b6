"""Fixture factories for the physics validation tests (docs/physics.md §9).

``build_engine(config, ...)`` turns a config dict (the TOML layout) into a running engine with
the project's initial state (physics.md §6.1): uniform random positions from
``geometry.fill_fluid``, Maxwell velocities at kBT with zero total momentum, spins at kBT/I, then
a soft start at dt = 0.0005 (random starts overlap strongly) and optional equilibration at the
configured dt.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

import numpy as np
import pytest

from mechanopore import geometry
from mechanopore._core import Engine
from mechanopore.config import RunConfig, parse_config

SOFT_DT = 0.0005


def build_engine(
    config: Mapping[str, Any],
    *,
    seed: int = 1,
    threads: int = 1,
    model: Mapping[str, Any] | None = None,
    soft_steps: int = 1000,
    eq_steps: int = 0,
) -> tuple[Engine, RunConfig]:
    """An engine for ``config`` after ``soft_steps`` at dt = 0.0005, then ``eq_steps`` at dt.

    ``model`` entries replace those of ``cfg.engine_model(seed)`` (e.g. ``{"lambda": 0.65}``).
    Returns ``(engine, cfg)``.
    """
    cfg = parse_config(dict(config))
    md = cfg.engine_model(seed=seed)
    md.update(model or {})
    rng = np.random.default_rng(seed)
    pos = geometry.fill_fluid(cfg.channel.to_geometry(), cfg.system.density, rng)
    n = pos.shape[0]
    kbt, mass, inertia = md["kbt"], md["mass"], md["inertia"]
    vel = rng.normal(0.0, np.sqrt(kbt / mass), (n, 2))
    vel -= vel.mean(axis=0)
    spin = rng.normal(0.0, np.sqrt(kbt / inertia), n)
    engine = Engine(
        json.dumps(md),
        np.ascontiguousarray(pos[:, 0]),
        np.ascontiguousarray(pos[:, 1]),
        np.ascontiguousarray(vel[:, 0]),
        np.ascontiguousarray(vel[:, 1]),
        spin,
        np.arange(n, dtype=np.uint32),
        np.zeros(n, dtype=np.uint8),
        step=0,
        threads=threads,
    )
    if soft_steps:
        engine.set_dt(SOFT_DT)
        engine.run(soft_steps)
    engine.set_dt(md["dt"])
    if eq_steps:
        engine.run(eq_steps)
    return engine, cfg


@pytest.fixture(scope="session")
def make_engine():
    """The :func:`build_engine` factory (session scope, so module-scoped fixtures can use it)."""
    return build_engine
