"""The paper's whole study in one command (Rajkamal & Vedantam 2021, Figs. 4–14).

Series:

- **straight**: capsule in the straight 300 × 40 channel at f^E = 0.04, 0.08, 0.2, 0.5 (Fig. 5
  shapes) and 0.06 (Fig. 6, the constant-speed check);
- **constriction**: W = 8, 12, 16 rc, each with several seeds (Figs. 7–14).

Every run is a task of the sweeps' executor (one engine thread each, ``jobs`` local processes
at a time, or a Dask cluster), resumable:
a finished run is not redone and an interrupted one resumes from its checkpoint. The developed
flows and quiescent references are shared through ``STUDY/cache`` (file locks keep parallel runs
from developing the same flow twice). The workers get the runs longest first by their expected
particle-steps (:mod:`mechanopore.studies.schedule`), so that they finish together.

``quick`` is the same study on a channel scaled by 0.4 (120 × 16, W = 3.2, 4.8, 6.4, a capsule of
diameter 9.6 with 32 beads, so the bead spacing stays ≈ 0.94 rc), with a stronger body force and
short protocol phases, and a transit from just upstream of the converging section until the
capsule has left the constriction: minutes, not hours, and qualitative only.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mechanopore.config import ProtocolConfig, parse_config
from mechanopore.engine import SimulationError
from mechanopore.io.atomic import write_json
from mechanopore.io.layout import RunFolder
from mechanopore.io.provenance import provenance
from mechanopore.protocols.transit import finished_summary, flow_cache_key
from mechanopore.studies.executors import (
    Executor,
    Interrupt,
    LocalExecutor,
    RunTask,
    scalar_metrics,
)
from mechanopore.studies.progress import RunsProgress
from mechanopore.studies.rows import RowSpec, RowStore, StoreError, config_hash
from mechanopore.studies.schedule import expected_cost, longest_first

PAPER_WIDTHS = (8.0, 12.0, 16.0)
PAPER_STRAIGHT = (0.04, 0.08, 0.2, 0.5)
PAPER_CHECK = 0.06
#: The straight series' ``protocol.develop_tiles``: segments of 60 × 40 (1.5 heights long).
TILES = 5
#: The fastest straight flows: their skin is ``FAST_SKIN`` and their development runs in halves
#: (``FAST_TILES``). At f = 0.5 the mean flow is 23–29 rc/τ and never steady (a limit cycle,
#: docs/decisions.md). In the 60 × 40 segment it blew up, a particle moving 0.25 rc in one step
#: (at step 50 098 with engine version 1, at 53 109 with version 4), while in the 150 × 40 one
#: it ran its six windows through the whole channel's cycle, window means within 3 % of the
#: whole channel's (2026-12-24).
FAST_FORCE = 0.5
FAST_TILES = 2
#: The fastest straight flows' most development windows (``protocol.develop_max_windows``).
#: Their flow is a limit cycle from the second window on (the f = 0.5 flux went 14.4, 28.8,
#: 22.8, 29.0, 22.8, 28.9 rc²/τ in six windows, 2026-12-24), so the 2 % criterion is never met
#: and the windows after the third only cost time: a tenth of the study's development work.
FAST_WINDOWS = 3
#: The straight series' confirming window (``protocol.develop_confirm_window``), as a part of
#: ``develop_window``: 20 τ of the full study's 100 τ. The segment has met the criterion by then;
#: the whole channel's 100 τ windows after the tiling moved the mean flow by 0.09–0.4 % and cost
#: as much as the five segment windows before them (docs/decisions.md).
CONFIRM_PARTS = 5


#: The Verlet skin (rc) of the straight runs at ``FAST_FORCE`` and above, where the default
#: 0.3 is rebuilt every second step: at f = 0.5 the developed flow's list lasted 2.0 steps at
#: 0.3 and 4.4 at 0.7, and a step took 0.84–0.90 times as long (alternated 2 000-step runs
#: from the developed flow, 2026-12-24; docs/decisions.md). Speed only: the forces do not
#: depend on it, the bits of the trajectory do.
FAST_SKIN = 0.7


def _fastest(width: float | None, force: float) -> bool:
    """Whether a run is one of the fastest straight flows (``FAST_FORCE`` and above)."""
    return width is None and force >= FAST_FORCE


def _run_section(run: dict[str, Any], width: float | None, force: float) -> dict[str, Any]:
    """``run`` of a study run: ``FAST_SKIN`` for the fastest straight flows."""
    return dict(run, skin=FAST_SKIN) if _fastest(width, force) else run


def _tiles(width: float | None, force: float) -> int:
    """``protocol.develop_tiles`` of a run: a straight channel's flow is developed in a
    periodic fifth of it (a half for the fastest flows), tiled and confirmed in the whole
    channel (docs/decisions.md); a constriction's depends on x and is developed whole."""
    if width is not None:
        return 1
    return FAST_TILES if _fastest(width, force) else TILES


def _development(protocol: dict[str, Any], width: float | None, force: float) -> dict[str, Any]:
    """The development fields of a run's ``protocol``: its tiles, for a tiled one the
    confirming window (``CONFIRM_PARTS``), and for the fastest flows at most
    ``FAST_WINDOWS`` windows."""
    defaults = ProtocolConfig()
    tiles = _tiles(width, force)
    fields: dict[str, Any] = {"develop_tiles": tiles}
    if tiles > 1:
        window = protocol.get("develop_window", defaults.develop_window)
        fields["develop_confirm_window"] = window // CONFIRM_PARTS
    if _fastest(width, force):
        most = protocol.get("develop_max_windows", defaults.develop_max_windows)
        fields["develop_max_windows"] = min(most, FAST_WINDOWS)
    return fields


class StudyError(RuntimeError):
    """A study cannot run in the folder given (the message says why)."""


@dataclass
class StudyRun:
    """One run of a study: its name, series, swept values and resolved configuration."""

    name: str
    series: str
    params: dict[str, Any]
    config: dict[str, Any] = field(repr=False)
    #: the hash of its physics (:func:`mechanopore.studies.rows.config_hash`): the row store's
    #: check that a finished row is of this configuration
    config_hash: str = ""

    @property
    def seed(self) -> int:
        return int(self.params["seed"])


def _scaled_channel(scale: float, width: float | None) -> dict[str, Any]:
    lengths = {
        "inlet_length": 70,
        "converging_length": 70,
        "constriction_length": 20,
        "diverging_length": 70,
        "outlet_length": 70,
    }
    ch: dict[str, Any] = {"length": 300.0 * scale, "height": 40.0 * scale}
    if width is None:
        ch["kind"] = "straight"
    else:
        ch.update(
            kind="constriction",
            constriction_width=width,
            **{k: v * scale for k, v in lengths.items()},
        )
    return ch


#: The capsule membranes a study can use (``capsule.membrane``).
MEMBRANES = ("permeable", "impermeable")


def study_runs(
    quick: bool = False, seeds: int = 3, membrane: str = "permeable", bending: float = 0.0
) -> list[StudyRun]:
    """The runs of the paper study (or its quick version), with the paper's permeable capsule
    or the impermeable membrane of physics.md §5.5, and the ring's bending constant k_b
    (``capsule.bending_constant``; the paper's 0), every other setting the same."""
    if membrane not in MEMBRANES:
        raise ValueError(f"membrane must be one of {MEMBRANES}, got {membrane!r}")
    if not (bending >= 0.0 and math.isfinite(bending)):
        raise ValueError(f"bending must be a finite k_b >= 0, got {bending!r}")
    if quick:
        scale, beads = 0.4, 32
        widths = tuple(round(w * scale, 3) for w in PAPER_WIDTHS)
        straight, check, f_con = (0.1, 0.5), 0.2, 0.2
        # start just upstream of the converging section, stop once the capsule has left the
        # constriction: the part of the transit the strain figures are about
        start_x, target_x = 22.0, 71.0
        protocol = {
            "quiescent_box": 20.0,
            "quiescent_equilibrate": 1000,
            "quiescent_average": 2000,
            "develop_window": 2000,
            "develop_min_windows": 2,
            "develop_max_windows": 3,
            "target_x": target_x,
            # W = 3.2 needs about 78 000 steps (400 tau; at 0.1 rc/tau through the inlet, then
            # slower): 60 000 stopped it at x = 55.8, just inside the constriction
            "max_transit_steps": 150000,
        }
        run = {"soft_start_steps": 500, "checkpoint_every": 5000, "threads": 1}
    else:
        scale, beads = 1.0, 80
        widths, straight, check, f_con = PAPER_WIDTHS, PAPER_STRAIGHT, PAPER_CHECK, 0.06
        start_x = 35.0
        # at most 6 development windows of 100 tau each (the flux history and whether it met
        # the 2 %-per-100-tau criterion are reported per run)
        protocol, run = {"develop_max_windows": 6}, {"threads": 1}
    height = 40.0 * scale
    capsule = {
        "enabled": True,
        "diameter": 24.0 * scale,
        "beads": beads,
        "centres": [[start_x, height / 2]],
        "membrane": membrane,
        "bending_constant": bending,
    }
    runs: list[StudyRun] = []

    def add(name: str, series: str, width: float | None, force: float, seed: int) -> None:
        data = {
            "channel": _scaled_channel(scale, width),
            "flow": {"body_force": force},
            "capsule": capsule,
            "protocol": dict(protocol, **_development(protocol, width, force)),
            "run": dict(_run_section(run, width, force), seed=seed),
        }
        cfg = parse_config(data)
        runs.append(
            StudyRun(
                name,
                series,
                {"constriction_width": width, "body_force": force, "seed": seed},
                cfg.model_dump(by_alias=True),
                config_hash(cfg.model_dump(mode="json", by_alias=True)),
            )
        )

    # seeds outer (the order of results.csv and the report; the workers get them longest first,
    # `_longest_first`)
    for s in range(1, seeds + 1):
        for w in widths:
            add(f"W{w:g}_s{s}", "constriction", w, f_con, s)
        if s == 1:
            for f in sorted(set(straight) | {check}):
                add(f"straight_f{f:g}_s1", "straight", None, f, 1)
    return runs


#: The runner of every study run (the sweeps' default too).
RUNNER = "mechanopore.protocols.transit:run_transit"
#: What the executor reports of a finished run: the scalars of its summary.
METRICS = "mechanopore.studies.paper:summary_scalars"


def summary_scalars(folder: str | Path) -> dict[str, Any]:
    """The scalar values of a run folder's ``summary.json`` (frames, transit steps, area drift,
    wall time, …): what the executor sends back of each study run."""
    summary = json.loads((Path(folder) / "summary.json").read_text())
    return {k: v for k, v in summary.items() if isinstance(v, int | float | bool)}


#: The parameter columns of a study's ``results.csv`` (the seed has a column of its own).
PARAMETERS = ("series", "constriction_width", "body_force")


def _row_specs(runs: list[StudyRun]) -> list[RowSpec]:
    """The row store's view of the runs: a point per (series, width, force), in run order."""
    points: dict[tuple[Any, ...], int] = {}
    specs = []
    for r in runs:
        values = {"series": r.series, **{k: r.params[k] for k in PARAMETERS[1:]}}
        point = points.setdefault(tuple(values.values()), len(points))
        specs.append(RowSpec(r.name, point, values, r.seed, r.config_hash))
    return specs


def _longest_first(runs: list[StudyRun], out: Path, jobs: int) -> list[StudyRun]:
    """``runs`` in the order to hand them to ``jobs`` workers (:mod:`.schedule`): the longest
    first by their expected particle-steps, a run that reuses a flow that another of them
    develops (the first in study order of those that share it, when the cache does not hold it
    yet) at least ``jobs`` places after that one."""
    costs, waits = _expected_costs(runs, out)
    return [runs[k] for k in longest_first(costs, waits, max(1, jobs))]


def _expected_costs(
    runs: list[StudyRun], out: Path, develops: bool = True
) -> tuple[list[float], list[int | None]]:
    """Each run's expected particle-steps (:func:`.schedule.expected_cost`, its flow's
    development counted for the first in study order of the runs that share it, when the cache
    does not hold it yet; none with ``develops`` false) and the index of the run it waits for
    (None: none)."""
    cfgs = [parse_config(r.config) for r in runs]
    keys = [flow_cache_key(c) for c in cfgs]
    developer: dict[str, int] = {}
    for k, key in enumerate(keys):
        if key not in developer and not (out / "cache" / f"flow_{key}.npz").exists():
            developer[key] = k
    waits = [None if developer.get(key, k) == k else developer[key] for k, key in enumerate(keys)]
    costs = [
        expected_cost(c, develops=develops and developer.get(key) == k)
        for k, (c, key) in enumerate(zip(cfgs, keys, strict=True))
    ]
    return costs, waits


def _reconcile(store: RowStore, runs: list[StudyRun], out: Path) -> None:
    """Makes the rows agree with the run folders, which hold the results the report reads: a
    run counts as complete only when its folder holds a complete transit of its configuration
    by this engine (what a rerun of the transit would return without running).

    * A folder made before studies kept rows gets the row of its finished run from its
      summary (nothing finished is run again).
    * A complete row whose folder no longer confirms it (deleted, or another engine's) is
      dropped, and the run goes to the executor again (whose transit then says why it
      cannot use the folder, if it cannot)."""
    for r in runs:
        folder = out / "runs" / r.name
        try:
            summary = finished_summary(parse_config(r.config), RunFolder(folder))
        except (SimulationError, OSError, ValueError):
            summary = None
        if summary is None:
            if store.is_complete(r.name):
                store.forget(r.name)
        elif not store.is_complete(r.name):
            store.record(
                r.name,
                {
                    "status": "complete",
                    "metrics": scalar_metrics(summary_scalars(folder)),
                    "wall_time_s": summary.get("wall_time_s"),
                },
            )


def run_study(
    out_dir: str | Path,
    *,
    quick: bool = False,
    seeds: int | None = None,
    jobs: int = 1,
    progress: bool = True,
    report: bool = True,
    console: Any = None,
    membrane: str = "permeable",
    bending: float = 0.0,
    executor: Executor | None = None,
) -> dict[str, Any]:
    """Runs the study into ``out_dir`` (resumable) and builds its report. A folder holds one
    model's study (membrane and bending constant): another is refused (StudyError).

    The runs go through the sweeps' executor (:mod:`mechanopore.studies.executors`): ``jobs``
    local worker processes by default, or the ``executor`` given (a Dask cluster), and their
    rows into the sweeps' row store (:mod:`mechanopore.studies.rows`: ``rows/<run>.json`` and
    ``results.csv``), which is what a rerun resumes from. ``study.json`` describes the study
    and lists its runs with the status of their rows. Ctrl-C or SIGTERM stops it: no queued
    run starts, the running ones checkpoint and stop, and the result has ``interrupted``
    set."""
    out = Path(out_dir)
    index = out / "study.json"
    if index.exists():
        info = json.loads(index.read_text())
        held = info.get("membrane", "permeable")
        held_kb = float(info.get("bending_constant", 0.0))
        if held != membrane or held_kb != bending:
            raise StudyError(
                f"{out} holds the study of the {held} membrane with k_b = {held_kb:g}, not the "
                f"{membrane} one with k_b = {bending:g}; use another --out"
            )
    (out / "runs").mkdir(parents=True, exist_ok=True)
    seeds = seeds if seeds is not None else (1 if quick else 3)
    runs = study_runs(quick=quick, seeds=seeds, membrane=membrane, bending=bending)
    t0 = time.perf_counter()
    try:
        store = RowStore(out, _row_specs(runs), PARAMETERS)
    except StoreError as exc:
        raise StudyError(str(exc)) from None
    _reconcile(store, runs, out)

    def write_index() -> None:
        write_json(
            index,
            {
                "name": "quick" if quick else "paper",
                "membrane": membrane,
                "bending_constant": bending,
                "seeds": seeds,
                "jobs": jobs,
                "executor": ex.describe(),
                "wall_time_s": time.perf_counter() - t0,
                "results": "results.csv",
                "runs": [
                    {
                        "name": r.name,
                        "series": r.series,
                        "params": r.params,
                        "folder": f"runs/{r.name}",
                        "quick": quick,
                        "status": store.status(r.name) or "pending",
                        "error": (store.rows.get(r.name) or {}).get("error") or None,
                    }
                    for r in runs
                ],
                "provenance": provenance(),
            },
        )

    def on_result(task: RunTask, outcome: dict[str, Any]) -> None:
        row = store.record(task.run_id, outcome)
        write_index()
        bar.finished(task.run_id, row["status"])

    tasks = [
        RunTask(
            run_id=r.name,
            folder=str((out / "runs" / r.name).resolve()),
            seed=r.seed,
            config=r.config,
            runner=RUNNER,
            loader=None,
            metrics=METRICS,
            threads=1,
            flow_cache=str((out / "cache").resolve()),
        )
        for r in _longest_first([r for r in runs if not store.is_complete(r.name)], out, jobs)
    ]
    ex = executor if executor is not None else LocalExecutor(max(1, jobs), threads=1)
    write_index()
    store.write_csv()
    done = {r.name: "complete" for r in runs if store.is_complete(r.name)}
    # the bar weighs each run by its expected cost (developments counted where the cache
    # does not hold them yet), the development apart
    names = [r.name for r in runs]
    weights = dict(zip(names, _expected_costs(runs, out)[0], strict=True))
    transits = dict(zip(names, _expected_costs(runs, out, develops=False)[0], strict=True))
    bar = RunsProgress(
        progress and bool(tasks),
        "study",
        out / "runs",
        names,
        done,
        weights,
        {n: weights[n] - transits[n] for n in names},
    )
    interrupt = Interrupt()
    try:
        with interrupt.installed(), bar:
            ex.execute(tasks, on_result=on_result, on_running=bar.set_running, interrupt=interrupt)
    finally:
        if executor is None:
            ex.close()
        write_index()
    interrupted = interrupt.stop.is_set()
    status = {r.name: store.status(r.name) for r in runs}
    result = {
        "study_dir": str(out),
        "wall_time_s": time.perf_counter() - t0,
        "failed": [n for n, s in status.items() if s == "failed"],
        "incomplete": [n for n, s in status.items() if s == "incomplete"],
        "runs": len(runs),
        "complete": sum(1 for s in status.values() if s == "complete"),
        "interrupted": interrupted,
    }
    if interrupted:
        return result
    if report:
        from mechanopore.report import build_report

        t_report = time.perf_counter()
        result["report"] = str(build_report(out))
        report_s = time.perf_counter() - t_report
    else:
        report_s = 0.0
    result["stages"] = study_stages(out, [r.name for r in runs], report_s)
    # the whole call (the runs, then the report); the runs' part is kept beside it
    result["runs_wall_time_s"] = result["wall_time_s"]
    result["wall_time_s"] = time.perf_counter() - t0
    info = json.loads(index.read_text())
    write_json(
        index,
        info
        | {
            "stages": result["stages"],
            "wall_time_s": result["wall_time_s"],
            "runs_wall_time_s": result["runs_wall_time_s"],
        },
    )
    return result


def study_stages(out: Path, names: list[str], report_s: float = 0.0) -> dict[str, Any]:
    """Where a study's time went: seconds and particle-steps of the quiescent references, the
    flow developments and the transits (summed over the runs' ``summary.json`` stages; a
    shared cache counts once, for the run that made it), and the report. Seconds are each
    worker's own, so with ``jobs`` workers they add up to about ``jobs`` × the wall time."""
    stages = {k: {"seconds": 0.0, "particle_steps": 0.0} for k in STAGES}
    for name in names:
        try:
            summary = json.loads((out / "runs" / name / "summary.json").read_text())
        except (OSError, ValueError):
            continue
        for k, v in summary.get("stages", {}).items():
            if k in stages:
                stages[k]["seconds"] += float(v.get("seconds", 0.0))
                stages[k]["particle_steps"] += float(v.get("particle_steps", 0.0))
    for v in stages.values():
        ps = v["particle_steps"]
        v["ns_per_particle_step"] = v["seconds"] * 1e9 / ps if ps else None
    return {**stages, "report": {"seconds": report_s}}


#: The stages of a study run, in the order they happen (``protocols.transit``'s summary).
STAGES = ("quiescent", "flow_development", "transit")
