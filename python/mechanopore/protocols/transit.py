"""One capsule transit (physics.md §6.1), resumable, with its outputs in one folder.

Protocol:

1. **Quiescent reference** [C]: the capsule at rest in a periodic fluid box of side
   ``protocol.quiescent_box`` (no walls, f = 0): equilibrate ``quiescent_equilibrate`` steps, then
   average every bond length over ``quiescent_average`` steps → l0_q, the strain reference of
   eq. 15 (physics.md §6.2), plus the rest area and the fluid inside. Cached and shared by every
   run with the same capsule, fluid and integrator.
2. **Flow development** (fluid only): fill the channel, soft start, body force on; run windows of
   ``develop_window`` steps until the mean flow velocity changes by less than
   ``develop_tolerance`` between windows (T-23). Cached and shared across run seeds and capsule
   settings (seeded by ``protocol.develop_seed``); its binned fields are the Fig. 4 maps. A
   straight channel may develop in one periodic segment of ``length / protocol.develop_tiles``
   that is then tiled along x and confirmed in the whole channel (its flow does not depend on x),
   in windows of ``protocol.develop_confirm_window`` steps where set.
3. **Insertion** (``mechanopore.model.insert_capsules``): the capsule at ``capsule.centres``
   into the developed flow; bead velocities = the local mean fluid velocity, spins 0; the
   interior filled at the local fluid density (``capsule.interior = "density"``) or kept as
   found (``"kept"``); the interior particles are the membrane's labels.
4. **Transit**: run until the area centroid of the membrane reaches ``protocol.target_x``,
   sampling bead positions every ``protocol.sample_every`` steps; checkpoint every
   ``run.checkpoint_every`` steps so an interrupted run resumes bitwise.

Folder: ``config.toml``, ``quiescent.npz``, ``flow_fields.npz``, ``capsule.npz`` (time, step,
beads (F, Nc, 2) unwrapped in x, centre (F, 2), n_inside (F,), l0_q, area_q, R0, A0, lx, ly,
constriction_width, body_force, regions, wall_bottom, wall_top, dt), ``transit_checkpoint.npz``,
``progress.json`` (the stage, "develop" or "transit", and the fraction of it done, for
study-wide progress) and ``summary.json``.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import math
import os
import time
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from mechanopore.analysis.fields import field_means
from mechanopore.config import (
    RunConfig,
    RunSettings,
    dump_config,
    hash_view,
    load_config,
    parse_config,
    run_identity,
)
from mechanopore.engine import (
    CHECKPOINT_KEYS,
    Driver,
    SimulationError,
    interrupt_flag,
    make_engine,
    run_steps,
    soft_start,
    state_of,
)
from mechanopore.io.atomic import atomic_savez, write_json
from mechanopore.io.layout import RunFolder
from mechanopore.io.progress import ProgressBar
from mechanopore.io.provenance import (
    engine_mismatch,
    provenance,
    trajectory_version,
    write_engine_stamp,
)
from mechanopore.model import (
    engine_model,
    insert_capsules,
    interior_counts,
    model_warnings,
    polygon_area,
)
from mechanopore.model import ring as ring_points
from mechanopore.observers import CAPSULE_SERIES, CapsuleSamples, CapsuleTracker, Checkpoint
from mechanopore.simulation import initial_state

__all__ = [
    "CapsuleTracker",
    "developed_flow",
    "finished_summary",
    "polygon_centroid",
    "quiescent_reference",
    "regions",
    "run_transit",
]


# ------------------------------------------------------------------------------- helpers
def _hash(data: Any) -> str:
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


@contextmanager
def _locked(path: Path):
    """An exclusive file lock, so parallel runs develop a shared flow once. The lock file is
    removed on release (no leftovers in the cache): whoever waited on the removed file finds
    that the path no longer names it and locks the path's new file instead."""
    path.parent.mkdir(parents=True, exist_ok=True)
    while True:
        fh = open(path, "a+")  # noqa: SIM115 (held across the yield)
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            same = os.fstat(fh.fileno()).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        fh.close()
    try:
        yield
    finally:
        try:
            path.unlink()
        except FileNotFoundError:
            pass
        fcntl.flock(fh, fcntl.LOCK_UN)
        fh.close()


def _being_made(cache: Path, name: str) -> bool:
    """Whether another process holds the lock of ``cache/NAME.npz`` now (:func:`_locked`), that
    is, is making it. A probe only: the answer may be stale at once, which costs a wait or
    an order, never a result."""
    try:
        fh = open(cache / f".{name}.lock", "rb")  # noqa: SIM115 (closed below)
    except FileNotFoundError:
        return False
    with fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        fcntl.flock(fh, fcntl.LOCK_UN)
        return False


def _soft_start(engine: Any, cfg: RunConfig) -> None:
    r = cfg.run
    soft_start(engine, cfg.integrator.dt, r.soft_start_dt_factor, r.soft_start_steps)


def polygon_centroid(p: np.ndarray) -> np.ndarray:
    """Area centroid of a closed polygon (Nc, 2)."""
    x, y = p[:, 0], p[:, 1]
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    cross = x * y1 - x1 * y
    a = 0.5 * cross.sum()
    return np.array([((x + x1) * cross).sum(), ((y + y1) * cross).sum()]) / (6.0 * a)


def regions(cfg: RunConfig) -> np.ndarray:
    """x of the region boundaries: inlet, converging, constriction, diverging, outlet."""
    ch = cfg.channel
    if ch.kind != "constriction":
        return np.array([0.0, np.nan, np.nan, np.nan, np.nan, ch.length])
    lengths = [
        ch.inlet_length,
        ch.converging_length,
        ch.constriction_length,
        ch.diverging_length,
        ch.outlet_length,
    ]
    return np.concatenate([[0.0], np.cumsum(lengths)])


# ------------------------------------------------------------------- 1. quiescent reference
def quiescent_cache_key(cfg: RunConfig) -> str:
    """The cache name's hash of a quiescent reference: everything it is made from, and the
    engine's trajectory version."""
    p = cfg.protocol
    box = p.quiescent_box
    return _hash(
        {
            "system": cfg.system.model_dump(),
            "fluid": cfg.fluid.model_dump(),
            "integrator": hash_view(cfg.integrator.model_dump(by_alias=True), "integrator"),
            "capsule": cfg.capsule.model_dump(exclude={"centres", "enabled"}),
            "box": box,
            "eq": p.quiescent_equilibrate,
            "avg": p.quiescent_average,
            "every": p.sample_every,
            "protocol": 2,
            "seed": p.develop_seed,
            "soft": [cfg.run.soft_start_steps, cfg.run.soft_start_dt_factor],
            "trajectory_version": trajectory_version(),
        }
    )


def _cached(cache: Path, name: str, make: Callable[[], dict[str, Any]]) -> dict[str, Any]:
    """The arrays of ``cache/NAME.npz``, made by ``make()`` under an exclusive lock when missing,
    so that parallel runs make a shared reference once. ``computed_here`` says whether this
    call made it (the study's time by stage counts it once); ``wall_time_s`` is what making it
    took."""
    path = cache / f"{name}.npz"
    with _locked(cache / f".{name}.lock"):
        if path.exists():
            with np.load(path) as z:
                return {k: z[k] for k in z.files} | {"computed_here": False}
        t0 = time.perf_counter()
        out = make()
        out["wall_time_s"] = time.perf_counter() - t0
        atomic_savez(path, **out)
        return out | {"computed_here": True}


def _quiescent_name(cfg: RunConfig) -> str:
    return f"quiescent_{quiescent_cache_key(cfg)}"


def quiescent_reference(cfg: RunConfig, cache: Path, threads: int = 1) -> dict[str, Any]:
    """l0_q, rest area and fluid inside of the capsule at rest (cached in ``cache``)."""
    return _cached(cache, _quiescent_name(cfg), lambda: _quiescent(cfg, threads))


def _quiescent(cfg: RunConfig, threads: int) -> dict[str, Any]:
    p = cfg.protocol
    box = p.quiescent_box
    qcfg = parse_config(
        dict(
            cfg.model_dump(by_alias=True),
            channel={"kind": "periodic", "length": box, "height": box},
            flow={"body_force": 0.0},
            capsule=dict(cfg.capsule.model_dump(), centres=[[box / 2, box / 2]]),
            protocol=dict(cfg.protocol.model_dump(), target_x=box),
            # the list's defaults whatever the run's (they change the bits, never the physics),
            # so that runs differing only in them share one reference (its key leaves them out)
            run=dict(cfg.run.model_dump(), **_defaults(LIST_FIELDS)),
        )
    )
    # physics.md §6.1: fill and soft-start the fluid first, then place the capsule in the
    # relaxed fluid (placing it before the soft start lets the explosive relaxation of the
    # random start expel interior fluid through the membrane: -1 % area instead of +2 %)
    fluid = make_engine(
        qcfg.engine_model(p.develop_seed), initial_state(qcfg, p.develop_seed), threads=threads
    )
    _soft_start(fluid, qcfg)
    ins = insert_capsules(qcfg, state_of(fluid), seed=p.develop_seed, velocity_field=False)
    caps = ins.capsules
    e = make_engine(
        engine_model(qcfg, p.develop_seed, ins), ins.state, step=fluid.step, threads=threads
    )
    run_steps(e, p.quiescent_equilibrate, "quiescent equilibration")
    track = CapsuleTracker(caps[0][0], caps[0][1], box)
    lengths, areas, inside, wrong, iso, radial = [], [], [], [], [], []
    done = 0
    while done < p.quiescent_average:
        n = min(p.sample_every, p.quiescent_average - done)
        run_steps(e, n, "quiescent average")
        done += n
        beads, centre = track.sample(e)
        bonds = np.linalg.norm(np.roll(beads, -1, axis=0) - beads, axis=1)
        lengths.append(bonds)
        x, y = beads[:, 0], beads[:, 1]
        area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
        areas.append(area)
        iso.append(4.0 * np.pi * area / bonds.sum() ** 2)
        radial.append(np.linalg.norm(beads - centre, axis=1).std())
        if len(lengths) % 50 == 1:
            n_in, n_wrong = interior_counts(e, ins.interior, [caps[0][0]])
            inside.append(n_in)
            wrong.append(n_wrong)
    lengths = np.array(lengths)
    out = {
        "l0_q": float(lengths.mean()),
        "bond_std": float(lengths.std()),
        "area_q": float(np.mean(areas)),
        "area_series": np.array(areas),
        "mean_bond_series": lengths.mean(axis=1),
        "n_inside": np.array(inside),
        "n_wrong_side": np.array(wrong),
        "n_inserted": len(ins.interior[0]),
        "fill_change": ins.filled[0],
        "ring_area_at_insertion": polygon_area(ring_points(qcfg, qcfg.capsule.centres[0])),
        "isoperimetric": float(np.mean(iso)),
        "radial_std": float(np.mean(radial)),
        "spring_rest": qcfg.capsule.rest_length(),
        "A0": qcfg.capsule.reference_area(),
        "particle_steps": e.n * e.step,  # the fluid's soft start counted at this n
    }
    return out


# -------------------------------------------------------------------- 2. flow development
def flow_cache_key(cfg: RunConfig) -> str:
    """The cache name's hash of a developed flow: everything it is made from, and the engine's
    trajectory version."""
    p = cfg.protocol
    return _hash(
        {
            k: hash_view(getattr(cfg, k).model_dump(by_alias=True), k)
            for k in ("system", "fluid", "wall", "channel", "integrator", "flow")
        }
        | {
            "window": p.develop_window,
            "tol": p.develop_tolerance,
            "min": p.develop_min_windows,
            "max": p.develop_max_windows,
            "seed": p.develop_seed,
            # only when tiled, so that the caches of untiled flows keep their names, and the
            # confirming window only when set
            **({"tiles": p.develop_tiles} if p.develop_tiles > 1 else {}),
            **(
                {"confirm": p.develop_confirm_window}
                if p.develop_confirm_window is not None
                else {}
            ),
            "field_bin": cfg.run.field_bin,
            "soft": [cfg.run.soft_start_steps, cfg.run.soft_start_dt_factor],
            # the list's parameters change the bits (the cell order), not the physics, and
            # fields_every the binned fields; only when not the defaults, so that the caches
            # of default runs keep their names
            **_late_key(cfg.run),
            "trajectory_version": trajectory_version(),
        }
    )


#: The neighbour list's fields of ``[run]``: speed only, but the trajectory's bits depend on them.
LIST_FIELDS = ("sort_every", "skin")

#: The fields of ``[run]`` a developed flow depends on that its cache key once left out: the
#: list's, and the fields' sampling interval.
LATE_KEY_FIELDS = (*LIST_FIELDS, "fields_every")


def _defaults(keys: tuple[str, ...]) -> dict[str, Any]:
    """The defaults of the ``[run]`` fields ``keys``."""
    defaults = RunSettings()
    return {key: getattr(defaults, key) for key in keys}


def _late_key(run: RunSettings) -> dict[str, Any]:
    """``LATE_KEY_FIELDS`` of ``run`` for :func:`flow_cache_key`, where not the defaults."""
    return {
        k: getattr(run, k) for k, v in _defaults(LATE_KEY_FIELDS).items() if getattr(run, k) != v
    }


def developed_flow(
    cfg: RunConfig,
    cache: Path,
    threads: int = 1,
    on_sample: Callable[[float], None] | None = None,
) -> dict[str, Any]:
    """The developed fluid-only flow of the channel (state, fields, flux history; cached);
    ``on_sample`` follows the development where this call makes it (:func:`_windows`)."""
    return _cached(cache, f"flow_{flow_cache_key(cfg)}", lambda: _develop(cfg, threads, on_sample))


def _fluid_model(cfg: RunConfig) -> dict[str, Any]:
    """The fluid-only engine model of a flow development (body force off until the soft start
    is over)."""
    model = cfg.engine_model(cfg.protocol.develop_seed)
    model["body_force"] = [0.0, 0.0]
    return model


def segment_config(cfg: RunConfig) -> RunConfig:
    """The periodic segment a tiled development runs in: the channel ``length / develop_tiles``
    long, fluid only, every other setting the same."""
    data = cfg.model_dump(by_alias=True)
    data["channel"]["length"] = cfg.channel.length / cfg.protocol.develop_tiles
    data["capsule"]["enabled"] = False
    data["protocol"]["develop_tiles"] = 1
    data["protocol"]["develop_confirm_window"] = None
    return parse_config(data)


def tile_state(state: dict[str, np.ndarray], k: int, length: float) -> dict[str, np.ndarray]:
    """``k`` copies of a periodic segment's fluid state (length ``length``) side by side along
    x, ids renumbered. The copies start identical and separate at once: the pair noise is keyed
    on the particles' ids."""
    n = len(state["x"])
    out = {key: np.ascontiguousarray(np.tile(v, k)) for key, v in state.items()}
    out["x"] = np.ascontiguousarray(np.tile(state["x"], k) + np.repeat(np.arange(k) * length, n))
    out["id"] = np.arange(k * n, dtype=np.uint32)
    return out


def _windows(
    e: Any,
    cfg: RunConfig,
    flux: list[float],
    most: int,
    *,
    fields: bool,
    judged: bool = False,
    window: int | None = None,
    on_sample: Callable[[float], None] | None = None,
) -> bool:
    """Development windows of ``window`` steps (``cfg.protocol.develop_window`` where None) on
    ``e``, at most ``most``, until the mean flow velocity changes by less than
    ``develop_tolerance`` between two windows (T-23), appending each window's mean to
    ``flux``; ``fields``: bin the fields of each window (the last one's are kept); ``judged``:
    the first window is judged against the last of ``flux`` already there (a tiled segment's);
    ``on_sample``: called after each sample with the windows done in all (``flux``'s earlier
    ones included, the running one in part). Returns whether the criterion was met."""
    p = cfg.protocol
    if fields:
        nx = max(1, round(cfg.channel.length / cfg.run.field_bin))
        ny = max(1, round(cfg.channel.height / cfg.run.field_bin))
        e.enable_fields(nx, ny, max(1, cfg.run.fields_every))
    steps = p.develop_window if window is None else window
    samples = max(1, steps // 100)
    fewest = 1 if judged else max(2, p.develop_min_windows)
    for w in range(most):
        if fields:
            e.reset_fields()
        acc = 0.0
        for k in range(samples):
            run_steps(e, steps // samples, "flow development")
            t = e.thermo()
            acc += t["px"] / (cfg.system.mass * t["n"])
            if on_sample is not None:
                on_sample(len(flux) + (k + 1) / samples)
        flux.append(acc / samples)
        if w + 1 >= fewest and len(flux) >= 2:
            change = abs(flux[-1] - flux[-2]) / max(abs(flux[-1]), 1e-12)
            if change < p.develop_tolerance:
                return True
    return False


def _develop(
    cfg: RunConfig, threads: int, on_sample: Callable[[float], None] | None = None
) -> dict[str, Any]:
    """Fill, soft start, body force on, windows until steady (T-23). With
    ``protocol.develop_tiles`` = k > 1 the windows run first in one periodic segment of length
    L/k (:func:`segment_config`), whose state is then tiled k times along x
    (:func:`tile_state`) and confirmed in the whole channel: at least one more window, judged
    against the segment's last, the fields binned there. ``on_sample``: as in
    :func:`_windows`, the windows done in all."""
    p = cfg.protocol
    k = p.develop_tiles
    first = segment_config(cfg) if k > 1 else cfg
    e = make_engine(_fluid_model(first), initial_state(first, p.develop_seed), threads=threads)
    _soft_start(e, first)
    e.set_body_force(cfg.flow.body_force, cfg.flow.body_force_y)
    flux: list[float] = []
    steady = _windows(e, first, flux, p.develop_max_windows, fields=k == 1, on_sample=on_sample)
    particle_steps, crossings, tiled_at, segment_windows = 0, 0, 0, 0
    if k > 1:
        particle_steps, crossings = e.n * e.step, int(e.thermo()["wall_crossings"])
        tiled_at, segment_windows = e.step, len(flux)
        state = tile_state(state_of(e), k, first.channel.length)
        e = make_engine(_fluid_model(cfg), state, step=e.step, threads=threads)
        e.set_body_force(cfg.flow.body_force, cfg.flow.body_force_y)
        steady = _windows(
            e,
            cfg,
            flux,
            max(1, p.develop_max_windows - len(flux)),
            fields=True,
            judged=True,
            window=p.confirming_window,
            on_sample=on_sample,
        )
    f = e.fields()
    sums = np.asarray(f["sums"]).reshape(f["n_kinds"], 7, f["nx"], f["ny"])
    s, ch = cfg.system, cfg.channel
    means = field_means(sums, int(f["samples"]), ch.length, ch.height, s.mass, s.inertia)
    return {
        **state_of(e, CHECKPOINT_KEYS),
        "engine_step": e.step,
        "flux_history": np.array(flux),
        # how many of the windows ran in the periodic segment (0: none, not tiled)
        "segment_windows": segment_windows,
        "steady": steady,
        "crossings": crossings + int(e.thermo()["wall_crossings"]),
        "field_sums": sums,
        "field_samples": int(f["samples"]),
        **{f"field_{key}": v for key, v in means.items()},
        "particle_steps": particle_steps + e.n * (e.step - tiled_at),
    }


# ------------------------------------------------------------------------------ 3+4. transit
def run_transit(
    cfg: RunConfig,
    out_dir: str | Path,
    *,
    seed: int,
    progress: bool = False,
    flow_cache: str | Path | None = None,
) -> dict[str, Any]:
    """Runs (or resumes, or returns the finished) transit of one capsule into ``out_dir``.

    Returns the summary (also ``summary.json``). ``flow_cache`` holds the shared quiescent
    references and developed flows (default: ``out_dir/cache``). Ctrl-C or SIGTERM stops it
    between two chunks with a checkpoint, then raises ``KeyboardInterrupt``; run again, it
    resumes bitwise.
    """
    folder = RunFolder(Path(out_dir))
    folder.root.mkdir(parents=True, exist_ok=True)
    if not cfg.capsule.enabled:
        cfg = parse_config(
            dict(
                cfg.model_dump(by_alias=True), capsule=dict(cfg.capsule.model_dump(), enabled=True)
            )
        )
    cfg = cfg.with_overrides(seed=seed)
    cache = Path(flow_cache) if flow_cache is not None else folder.root / "cache"
    finished = finished_summary(cfg, folder)
    if finished is not None:
        return finished
    write_engine_stamp(folder.root)  # before the config: a folder with a config has its stamp
    dump_config(cfg, folder.config)
    t_start = time.perf_counter()
    q, flow, warnings = _references(cfg, folder, cache)
    transit = _Transit(cfg, folder, flow, seed)
    try:
        status = transit.run(progress, warnings)
    except SimulationError as exc:
        write_json(
            folder.summary,
            {"status": "failed", "error": str(exc), "seed": seed, "provenance": provenance()},
        )
        raise
    return transit.finish(status, q, flow, warnings, time.perf_counter() - t_start)


def finished_summary(cfg: RunConfig, folder: RunFolder) -> dict[str, Any] | None:
    """The summary of a complete transit of this configuration in ``folder`` (None when it
    holds none yet); a folder of another configuration or engine is refused."""
    if not folder.config.exists():
        return None
    saved = load_config(folder.config)
    if run_identity(saved) != run_identity(cfg):  # another field or another seed
        raise SimulationError(
            f"{folder.root} holds a transit of another configuration; use a new folder"
        )
    mismatch = engine_mismatch(folder.root)
    if mismatch:  # its checkpoint and results are another engine's trajectory
        raise SimulationError(
            f"{folder.root} holds a transit of {mismatch}, which would not reproduce it (its "
            "results would mix two engines); use a new folder"
        )
    if folder.summary.exists():
        summary = json.loads(folder.summary.read_text())
        if summary.get("status") == "complete":
            return summary
    return None


def _references(
    cfg: RunConfig, folder: RunFolder, cache: Path
) -> tuple[dict[str, Any], dict[str, Any], list[str]]:
    """The quiescent reference and the developed flow (from the cache or made now), copied
    into the folder, with the model's warnings. The quiescent reference comes first, unless
    another run is making it now: then the flow does, so that this run does not wait on the
    lock (at a study's start every worker needs the one reference; one makes it, 5 s, while
    the others develop their flows). Either order gives the same references."""
    threads = cfg.run.threads
    if _being_made(cache, _quiescent_name(cfg)):
        flow = _flow_reference(cfg, folder, cache)
        q = quiescent_reference(cfg, cache, threads)
    else:
        q = quiescent_reference(cfg, cache, threads)
        flow = _flow_reference(cfg, folder, cache)
    atomic_savez(folder.quiescent, **{k: v for k, v in q.items() if k != "computed_here"})
    warnings = model_warnings(cfg)
    if not bool(flow["steady"]):
        warnings.append(
            "flow development did not reach the steadiness criterion "
            f"({len(flow['flux_history'])} windows)"
        )
    return q, flow, warnings


def _flow_reference(cfg: RunConfig, folder: RunFolder, cache: Path) -> dict[str, Any]:
    """The developed flow (cached), its fields and flux history copied into the folder; the
    development's progress goes to the folder's ``progress.json``."""
    most = max(1, cfg.protocol.develop_max_windows)
    written = [-math.inf]

    def developing(windows: float) -> None:
        # the fraction of the most windows the development may take (it may stop sooner)
        now = time.monotonic()
        if now - written[0] >= PROGRESS_EVERY_S:
            written[0] = now
            _write_progress(folder.root, windows / most, stage="develop")

    flow = developed_flow(cfg, cache, cfg.run.threads, on_sample=developing)
    atomic_savez(
        folder.flow_fields,
        **{
            k: flow[f"field_{k}"]
            for k in ("x", "y", "density", "vx", "vy", "temp_x", "temp_y", "spin", "temp_spin")
        },
        flux_history=flow["flux_history"],
        segment_windows=int(flow.get("segment_windows", 0)),
        steady=flow["steady"],
    )
    return flow


class _Transit:
    """The capsule inserted into the developed flow (or restored from the folder's checkpoint),
    its engine's driver and the capsule sampler."""

    def __init__(self, cfg: RunConfig, folder: RunFolder, flow: dict[str, Any], seed: int):
        self.cfg, self.folder, self.seed = cfg, folder, seed
        p = cfg.protocol
        fluid = {k: flow[k] for k in ("x", "y", "vx", "vy", "spin", "id", "kind")}
        self.ins = ins = insert_capsules(cfg, fluid, seed=seed, velocity_field=True)
        model = engine_model(cfg, seed, ins)
        centre, beads = ins.capsules[0]
        tracker = CapsuleTracker(centre, beads, cfg.channel.length)
        records = None
        # reflections off the membrane before the last resume (the engine counts from its build)
        self.bounce_offset = np.zeros(3, dtype=np.int64)
        wall_time = 0.0
        if folder.transit_checkpoint.exists():
            with np.load(folder.transit_checkpoint) as z:
                st = {k: z[k] for k in CHECKPOINT_KEYS}
                start_step = int(z["engine_step"])
                records = {k: list(z[k]) for k in CAPSULE_SERIES}
                tracker.shift, tracker.last_cx = float(z["shift"]), float(z["last_cx"])
                t0_step = int(z["t0_step"])
                wall_time = float(z["wall_time"])
                self.bounce_offset = np.asarray(z["membrane_bounces"], dtype=np.int64)
            e = make_engine(model, st, step=start_step, threads=cfg.run.threads, forces=True)
        else:
            e = make_engine(
                model, ins.state, step=int(flow["engine_step"]), threads=cfg.run.threads
            )
            t0_step = e.step
        self.driver = Driver(e, step=e.step - t0_step, offset=t0_step, wall_time=wall_time)
        centre_ids = [c for c, _ in ins.capsules]
        self.samples = CapsuleSamples(
            tracker,
            p.sample_every,
            cfg.integrator.dt,
            counts=lambda eng: interior_counts(eng, ins.interior, centre_ids),
            count_every=max(1, 200 // p.sample_every),
            until=self._reached,
            records=records,
        )
        self.x_start = float(cfg.capsule.centres[0][0])
        self.status = "complete"
        self.warnings: list[str] = []
        self.bar: ProgressBar | None = None
        # when progress.json was last written (monotonic seconds; -inf: the first sample writes)
        self.progress_at = -math.inf

    def _reached(self, samples: CapsuleSamples) -> bool:
        """True when the centroid reached the target, or the transit ran out of steps."""
        p = self.cfg.protocol
        cx = polygon_centroid(samples.last_beads)[0]
        if self.bar is not None:
            self.bar.update(cx - self.x_start)
        now = time.monotonic()
        if now - self.progress_at >= PROGRESS_EVERY_S:
            self.progress_at = now
            _write_progress(self.folder.root, (cx - self.x_start) / (p.target_x - self.x_start))
        if cx >= p.target_x:
            return True
        if self.driver.step >= p.max_transit_steps:
            self.status = "incomplete"
            self.warnings.append(
                f"the capsule did not reach x = {p.target_x} within "
                f"{p.max_transit_steps} steps (centroid at {cx:.1f})"
            )
            return True
        return False

    def run(self, progress: bool, warnings: list[str]) -> str:
        """Samples and runs until the capsule reaches ``protocol.target_x`` (or the step
        limit); returns "complete" or "incomplete". Interrupted, it saves the checkpoint and
        raises ``KeyboardInterrupt``."""
        p = self.cfg.protocol
        self.bar = ProgressBar(
            progress,
            p.target_x - self.x_start,
            "[bold]transit[/] centroid",
            "{task.completed:.1f}/{task.total:.1f} rc",
        )
        observers = [
            self.samples,
            Checkpoint(
                self.save, self.cfg.run.checkpoint_every, wall_seconds=120, poll=p.sample_every
            ),
        ]
        with interrupt_flag(second="ignore") as interrupted, self.bar:
            if not self.samples.records["step"]:
                self.samples.sample(self.driver)
            done = self._reached(self.samples)
            if not done and self.driver.run(None, observers, interrupted) == "interrupted":
                self.save()
                raise KeyboardInterrupt
        warnings.extend(self.warnings)
        return self.status

    def bounces(self) -> np.ndarray:
        return np.add(self.bounce_offset, self.driver.engine.membrane_bounces())

    def save(self) -> None:
        """The transit checkpoint: engine state, sampler series and unwrapping, timings."""
        d, t = self.driver, self.samples.tracker
        atomic_savez(
            self.folder.transit_checkpoint,
            **state_of(d.engine, CHECKPOINT_KEYS),
            engine_step=d.engine.step,
            shift=t.shift,
            last_cx=t.last_cx,
            t0_step=d.offset,
            wall_time=d.wall_time,
            membrane_bounces=self.bounces(),
            **{k: np.array(v) for k, v in self.samples.records.items()},
        )

    def finish(
        self,
        status: str,
        q: dict[str, Any],
        flow: dict[str, Any],
        warnings: list[str],
        total_wall: float,
    ) -> dict[str, Any]:
        """Writes ``capsule.npz`` and ``summary.json`` and returns the summary."""
        cfg, ins, e = self.cfg, self.ins, self.driver.engine
        self.save()
        records = self.samples.records
        beads = np.array(records["beads"])
        ch = cfg.channel
        walls = ch.to_geometry().walls
        x, y = beads[..., 0], beads[..., 1]
        areas = 0.5 * np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1)
        atomic_savez(
            self.folder.capsule,
            **{k: np.array(records[k]) for k in CAPSULE_SERIES if k != "beads"},
            beads=beads,
            n_inserted=len(ins.interior[0]),
            membrane=cfg.capsule.membrane,
            l0_q=q["l0_q"],
            area_q=q["area_q"],
            R0=cfg.capsule.radius,
            A0=cfg.capsule.reference_area(),
            lx=ch.length,
            ly=ch.height,
            constriction_width=ch.constriction_width if ch.kind == "constriction" else np.nan,
            body_force=cfg.flow.body_force,
            regions=regions(cfg),
            wall_bottom=walls[0].points if walls else np.zeros((0, 2)),
            wall_top=walls[1].points if len(walls) > 1 else np.zeros((0, 2)),
            dt=cfg.integrator.dt,
        )
        n_steps = self.driver.step
        rate = e.thermo()["wall_crossings"] / max(e.n * max(n_steps, 1), 1)
        if rate > 1e-6:
            warnings.append(f"wall crossings: {rate:.2e} per particle-step exceeds 1e-6")
        sampled = [int(v) for v in records["n_wrong_side"] if v >= 0]
        wrong_max = max(sampled, default=0)
        reflections, fallbacks, failures = (int(v) for v in self.bounces())
        if cfg.capsule.membrane == "impermeable" and (wrong_max or failures):
            warnings.append(
                f"impermeable membrane: up to {wrong_max} particles on the wrong side "
                f"({failures} reflections could not restore a side)"
            )
        summary = {
            "status": status,
            "seed": self.seed,
            "l0_q": q["l0_q"],
            "quiescent_bond_vs_spring_rest": q["l0_q"] / q["spring_rest"] - 1.0,
            "quiescent_area_vs_A0": q["area_q"] / q["A0"] - 1.0,
            "n_particles": int(e.n),
            "frames": len(records["step"]),
            "transit_steps": int(n_steps),
            "transit_time": float(n_steps * cfg.integrator.dt),
            "area_drift_max": float(np.max(np.abs(areas / q["area_q"] - 1.0))),
            "membrane": cfg.capsule.membrane,
            "interior_at_insertion": len(ins.interior[0]),
            "interior_fill_change": int(ins.filled[0]),
            "wrong_side_max": wrong_max,
            "membrane_reflections": int(reflections),
            "membrane_reflection_fallbacks": int(fallbacks),
            "wall_crossings_per_particle_step": rate,
            "flow_steady": bool(flow["steady"]),
            "flux_history": [float(v) for v in flow["flux_history"]],
            # the first so many of those windows ran in a tiled periodic segment
            "flux_segment_windows": int(flow.get("segment_windows", 0)),
            "wall_time_s": self.driver.wall_time,
            "total_wall_time_s": total_wall,
            "stages": _stages(q, flow, self.driver, e.n),
            "warnings": warnings,
            "config": cfg.model_dump(by_alias=True),
            "provenance": provenance(),
        }
        write_json(self.folder.summary, summary)
        _write_progress(self.folder.root, 1.0)
        return summary


def _stages(
    q: dict[str, Any], flow: dict[str, Any], driver: Driver, n: int
) -> dict[str, dict[str, float]]:
    """Seconds and particle-steps of each stage this run computed: the quiescent reference and
    the developed flow count only for the run that made them (the others read the cache), the
    transit for every run (its engine time, over all resumes)."""

    def made(ref: dict[str, Any]) -> dict[str, float]:
        if not bool(ref.get("computed_here", False)):
            return {"seconds": 0.0, "particle_steps": 0.0}
        return {
            "seconds": float(ref.get("wall_time_s", 0.0)),
            "particle_steps": float(ref.get("particle_steps", 0.0)),
        }

    return {
        "quiescent": made(q),
        "flow_development": made(flow),
        "transit": {"seconds": driver.wall_time, "particle_steps": float(n * driver.step)},
    }


#: The shortest interval between two writes of ``progress.json`` (wall seconds). Written at
#: every sample (20 steps), its rename was 2 % of a W = 12 transit's wall time (cProfile,
#: 2026-12-24); the study's bar reads it at most twice a second.
PROGRESS_EVERY_S = 1.0


def _write_progress(out: Path, fraction: float, stage: str = "transit") -> None:
    """``progress.json``: the ``fraction`` done of ``stage`` ("develop": of the most windows
    the flow's development may take; "transit": of the capsule's way to the target; 1 with
    the summary)."""
    tmp = out / ".progress.json.tmp"
    data = {"stage": stage, "fraction": float(min(max(fraction, 0.0), 1.0)), "time": time.time()}
    tmp.write_text(json.dumps(data))
    os.replace(tmp, out / "progress.json")
