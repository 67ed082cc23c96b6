"""``build_report(study_dir)``: figures, tables, claims, animations and the HTML page.

Output layout (under ``STUDY/report/``)::

    report.html            self-contained page (PNGs embedded as base64)
    claims.json            the claims table: a list of rows (id, claim, paper, ours, verdict,
                           why, figure, n_min); verdict ∈ claims.VERDICTS
    figures/<id>.png       every figure
    tables/<name>.csv      every plotted series, plus runs.csv, quality.csv, claims.csv,
                           decisions.csv
    animations/<run>.mp4   one per analysed constriction run (complete or incomplete; .gif when
                           ffmpeg is unavailable)
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import time
from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mechanopore.analysis.transit import ANCHOR, KBT, SCALAR_KEYS, load_run
from mechanopore.analysis.units import Cell, physical_flow
from mechanopore.io.atomic import write_json
from mechanopore.processes import sigint_ignored, spawn_pool, stop_resource_tracker
from mechanopore.report.animation import animate_run, ffmpeg_available
from mechanopore.report.claims import build_claims, claims_frame
from mechanopore.report.data import USABLE_STATUSES, RunRecord, Study, load_study, run_folder
from mechanopore.report.figures import make_figures
from mechanopore.report.html import render_html
from mechanopore.report.provenance import c_decisions, report_provenance

__all__ = ["build_report", "groups_table", "quality_table", "runs_table"]

RUN_COLUMNS = (
    "name",
    "series",
    "status",
    "width",
    "body_force",
    "seed",
    "n_frames",
    "complete_transit",
    "eps_pos_peak",
    "eps_pos_entry",
    "max_strain_peak",
    "max_strain_entry",
    "rho_entry",
    "rho_peak",
    "rho_integral",
    "frac_beyond_fit",
    "persistence_length",
    "transit_time",
    "u_entering",
    "u_exit",
    "shape_entry",
    "shape_middle",
    "shape_exit",
    "shape_steady",
    "Re",
    "Ca_R",
    "error",
)
CROSSING_LIMIT = 1e-6
AREA_DRIFT_LIMIT = 0.05
TEMP_TOL = 0.10


def runs_table(study: Study) -> pd.DataFrame:
    """One row per study.json entry: every scalar metric (NaN/None when unavailable)."""
    rows = []
    for r in study.records:
        row = {k: None for k in SCALAR_KEYS}
        row.update(r.scalars)
        row.update(
            {
                "name": r.name,
                "series": r.series,
                "status": r.status,
                "seed": r.seed,
                "width": r.width,
                "body_force": r.force,
                "error": r.error,
            }
        )
        rows.append(row)
    cols = [*SCALAR_KEYS, "error"]
    return pd.DataFrame(rows, columns=cols)


def quality_table(study: Study) -> pd.DataFrame:
    rows = []
    for r in study.records:
        s = r.scalars
        summ = r.run.summary if r.run is not None else {}
        flags = []
        if r.status != "complete":
            flags.append(f"status {r.status}")
        if r.error:
            flags.append(r.error)
        wc = s.get("wall_crossings_per_particle_step")
        if wc is not None and math.isfinite(wc) and wc > CROSSING_LIMIT:
            flags.append("wall crossings")
        ad = s.get("area_drift_max")
        if ad is not None and math.isfinite(ad) and ad > AREA_DRIFT_LIMIT:
            flags.append("area drift > 5 %")
        for key in ("T_mean", "T_core"):
            t = s.get(key)
            if t is not None and math.isfinite(t) and abs(t / KBT - 1.0) > TEMP_TOL:
                flags.append(f"{key} off by > 10 %")
        l0s = None
        if r.run is not None:
            l0_spring = 2.0 * r.run.R0 * math.sin(math.pi / max(r.run.nc, 3))
            l0s = r.run.l0_q / l0_spring - 1.0
        warns = summ.get("warnings")
        rows.append(
            {
                "run": r.name,
                "status": r.status,
                "wall_crossings_per_particle_step": wc,
                "area_drift_max": ad,
                "perimeter_drift_max": s.get("perimeter_drift_max"),
                "T_mean": s.get("T_mean"),
                "T_core": s.get("T_core"),
                "T_spin": s.get("T_spin"),
                "exchange_rate": s.get("exchange_rate"),
                "n_inside_net_rate": s.get("n_inside_net_rate"),
                "l0_q_vs_spring_rest": l0s,
                "transit_wall_time_s": summ.get("wall_time_s"),
                "wall_time_s": s.get("wall_time_s", summ.get("wall_time_s")),
                "warnings": len(warns) if isinstance(warns, list) else (warns or 0),
                "flags": "; ".join(flags) if flags else "ok",
            }
        )
    return pd.DataFrame(rows)


def _decisions(study: Study) -> pd.DataFrame:
    acc: dict[str, dict[str, Any]] = {}
    for r in study.records:
        if r.run is None:
            continue
        summ = r.run.summary
        for d in c_decisions(summ.get("config")):
            e = acc.setdefault(
                d["field"],
                {
                    "field": d["field"],
                    "values": set(),
                    "runs": 0,
                    "source": set(),
                    "description": d["description"],
                },
            )
            e["values"].add(json.dumps(d["value"], default=str))
            e["source"].add(d["source"])
            e["runs"] += 1
        extra = summ.get("decisions")
        items = extra.items() if isinstance(extra, dict) else enumerate(extra or [])
        for k, v in items:
            key = f"summary.decisions.{k}"
            e = acc.setdefault(
                key,
                {
                    "field": key,
                    "values": set(),
                    "runs": 0,
                    "source": set(),
                    "description": "from the run's summary.json",
                },
            )
            e["values"].add(json.dumps(v, default=str))
            e["source"].add("summary.json")
            e["runs"] += 1
    rows = [
        dict(e, values=" | ".join(sorted(e["values"])), source=", ".join(sorted(e["source"])))
        for e in acc.values()
    ]
    return pd.DataFrame(rows, columns=["field", "values", "runs", "source", "description"])


def _csv(df: pd.DataFrame, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(path, index=False)


def _json_safe(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, np.generic):
        return _json_safe(v.item())
    return v


def build_report(
    study_dir: str | Path,
    *,
    window: float = 2.0,
    min_seeds: int = 2,
    animate: bool = True,
    animation_frames: int = 160,
    fps: int = 20,
    dpi: int = 110,
    jobs: int | None = None,
) -> Path:
    """Builds ``STUDY/report/`` (see the module docstring) and returns the path of report.html.

    ``window``: centroid travel per strain window (rc); ``min_seeds``: seeds needed before a
    verdict other than "inconclusive"; ``animation_frames``: drawn frames per animation;
    ``dpi``: figure resolution; ``jobs``: processes that draw the animations while this one
    makes the figures (default: one per CPU this process may use; 1 draws them here, after
    the figures).  Robust to failed, missing and incomplete runs: failed and missing ones are
    listed and left out of aggregates, incomplete ones enter up to where they got
    (``RunRecord.ok``).
    """
    t0 = time.perf_counter()
    root = Path(study_dir)
    out = root / "report"
    for sub in ("figures", "tables", "animations"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    with _Animations(
        root,
        out / "animations",
        frames=animation_frames,
        fps=fps,
        jobs=_cpus() if jobs is None else jobs,
        animate=animate,
    ) as animations:
        study = load_study(root, window=window)
        t_load = time.perf_counter() - t0
        return _build(study, root, out, animations, t0, t_load, window, min_seeds, dpi)


def _cpus() -> int:
    """The CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _animate_folder(folder: Path, meta: dict[str, Any], path: Path, frames: int, fps: int) -> Path:
    """A worker's animation: the run loaded from its folder, as ``load_study`` loads it."""
    return animate_run(load_run(folder, meta=meta), path, max_frames=frames, fps=fps)


class _Animations:
    """The constriction runs' animations (``animate_run``). With ``jobs`` > 1, worker processes
    start at once on the runs that ``study.json`` lists as constriction runs of a usable status,
    each loading its own run, so that they are drawn while the report's process loads the study
    and makes the figures; otherwise, and for a run the study kept that was not foreseen, they
    are drawn here when asked for. ``results(runs)`` gives, in the order of ``runs`` (the
    study's complete constriction runs), ``{"run", "path"}`` or ``{"run", "error"}`` (an
    animation that fails is reported, not fatal); a foreseen run the study did not keep (its
    loading or its metrics failed) is cancelled, or its file removed. A context manager:
    leaving it stops the pool (cancelling what has not started if the report failed or was
    interrupted) and its resource-tracker helper."""

    def __init__(
        self, root: Path, folder: Path, *, frames: int, fps: int, jobs: int, animate: bool
    ) -> None:
        if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
            raise ValueError(f"jobs must be an integer >= 1, got {jobs!r}")
        self.folder, self.frames, self.fps, self.animate = folder, frames, fps, animate
        self.pool: ProcessPoolExecutor | None = None
        # worker processes drawing the animations (0: drawn in this process)
        self.processes = 0
        self.futures: dict[str, Future[Path]] = {}
        self.seconds = 0.0
        self.t0 = time.perf_counter()
        if not animate or jobs == 1:
            return
        info = json.loads((root / "study.json").read_text(encoding="utf-8"))
        foreseen = [RunRecord(dict(m)) for m in info.get("runs", [])]
        foreseen = [
            r for r in foreseen if r.series == "constriction" and r.status in USABLE_STATUSES
        ]
        if len(foreseen) < 2:
            return
        self.processes = min(jobs, len(foreseen))
        # the workers start (at the submits) ignoring SIGINT: a Ctrl-C is this process's,
        # which cancels what has not started and waits for the running animations
        with sigint_ignored():
            self.pool = spawn_pool(self.processes)
            for r in foreseen:
                self.futures[r.name] = self.pool.submit(
                    _animate_folder, run_folder(root, r.meta), r.meta, folder / r.name, frames, fps
                )

    def results(self, runs: list[RunRecord]) -> list[dict[str, str]]:
        """Waits for (or draws) the animation of every run of ``runs``; ``seconds``: from the
        pool's start (or from this call, drawn here) to the last one's end."""
        if self.pool is None:
            self.t0 = time.perf_counter()
        kept = {r.name for r in runs}
        unkept = {n: f for n, f in self.futures.items() if n not in kept and not f.cancel()}
        made = []
        for r in runs if self.animate else []:
            try:
                f = self.futures.get(r.name)
                p = (
                    f.result()
                    if f is not None
                    else animate_run(
                        r.run, self.folder / r.name, max_frames=self.frames, fps=self.fps
                    )
                )
                made.append({"run": r.name, "path": f"animations/{p.name}"})
            except Exception as exc:
                made.append({"run": r.name, "error": f"{type(exc).__name__}: {exc}"})
        for f in unkept.values():
            with contextlib.suppress(Exception):
                f.result().unlink(missing_ok=True)
        self.seconds = time.perf_counter() - self.t0
        return made

    def __enter__(self) -> _Animations:
        return self

    def __exit__(self, exc_type: Any, *exc: object) -> None:
        if self.pool is None:
            return
        self.pool.shutdown(wait=True, cancel_futures=exc_type is not None)
        stop_resource_tracker()


def _build(
    study: Study,
    root: Path,
    out: Path,
    animations: _Animations,
    t0: float,
    t_load: float,
    window: float,
    min_seeds: int,
    dpi: int,
) -> Path:
    """``build_report`` with its study loaded and its animations under way."""

    # figures and their tables
    fig_items = []
    for fr in make_figures(study):
        png = out / "figures" / f"{fr.id}.png"
        fr.fig.savefig(png, dpi=dpi)
        tabs = []
        for name, df in fr.tables.items():
            _csv(df, out / "tables" / f"{name}.csv")
            tabs.append(f"tables/{name}.csv")
        fig_items.append(
            {
                "id": fr.id,
                "title": fr.title,
                "caption": fr.caption,
                "png": f"figures/{fr.id}.png",
                "tables": tabs,
                "available": fr.available,
            }
        )
        fr.fig.clear()

    # claims
    claims = build_claims(study, min_seeds=min_seeds)
    cdf = claims_frame(claims)
    _csv(cdf, out / "tables" / "claims.csv")
    # a list of rows (id, claim, paper, ours, verdict ∈ VERDICTS, why, figure, n_min)
    write_json(
        out / "claims.json", [{k: _json_safe(v) for k, v in c.as_dict().items()} for c in claims]
    )

    runs = runs_table(study)
    _csv(runs, out / "tables" / "runs.csv")
    quality = quality_table(study)
    groups = groups_table(study)
    _csv(groups, out / "tables" / "groups.csv")
    _csv(quality, out / "tables" / "quality.csv")
    decisions = _decisions(study)
    _csv(decisions, out / "tables" / "decisions.csv")
    zone_rows = [
        dict(run=r.name, width=r.width, seed=r.seed, **r.metrics["zones"])
        for r in study.complete("constriction")
    ]
    _csv(pd.DataFrame(zone_rows), out / "tables" / "zone_speeds.csv")

    # animations (drawn by now in the pool's workers, if there is one)
    anims = animations.results(study.complete("constriction"))
    t_anim = animations.seconds

    wall = (
        [x for x in quality["wall_time_s"].tolist() if x is not None and math.isfinite(x)]
        if len(quality)
        else []
    )
    statuses = pd.Series([r.status for r in study.records]).value_counts().to_dict()
    summary = {
        "study": study.name,
        "capsule membrane": study.info.get("membrane", "permeable"),
        "ring bending constant k_b": study.info.get("bending_constant", 0.0),
        "folder": str(root.resolve()),
        "created": study.info.get("created"),
        "runs": len(study.records),
        "run status": ", ".join(f"{k}: {v}" for k, v in statuses.items()),
        "constriction widths (complete)": ", ".join(f"{w:g}" for w in study.widths()) or "none",
        "straight-channel forces (complete)": ", ".join(f"{f:g}" for f in study.forces()) or "none",
        "seeds per group": _seeds_text(study),
        "measured simulation wall time, sum over runs (s)": float(np.sum(wall)) if wall else None,
        "longest run wall time (s)": float(np.max(wall)) if wall else None,
        "strain window (rc of centroid travel)": window,
        "front-anchor rule": ANCHOR,
        "seeds needed for a verdict": min_seeds,
        "animation format": "mp4 (imageio-ffmpeg)" if ffmpeg_available() else "gif (Pillow)",
    }
    if (study.info.get("provenance") or {}).get("synthetic"):
        summary["NOTE"] = "synthetic study (test data, not a simulation)"
    if study.info.get("name") == "quick" or any(r.meta.get("quick") for r in study.records):
        summary["NOTE (quick)"] = (
            "quick study: scaled channel, short protocol, strong forcing — qualitative only; "
            "the paper's widths are matched by rank and its body forces only where equal"
        )
    prov = {"report": report_provenance(), "study": study.info.get("provenance", {})}
    run_cfgs = []
    for r in study.records:
        summ = dict(r.run.summary) if r.run is not None else {}
        run_cfgs.append(
            {
                "run": r.name,
                "data": {"study.json entry": r.meta, "summary.json": summ, "error": r.error},
            }
        )
    t_build = time.perf_counter() - t0
    summary["report build time (s)"] = round(t_build, 2)
    summary["of which loading + metrics / animations (s)"] = f"{t_load:.2f} / {t_anim:.2f}" + (
        f" (in {animations.processes} processes, beside the loading and the figures)"
        if animations.processes
        else ""
    )
    run_view = runs[[c for c in RUN_COLUMNS if c in runs.columns]]
    page = render_html(
        title=f"mechanopore study report — {study.name}",
        summary=summary,
        claims=cdf,
        figures=fig_items,
        animations=anims,
        runs=run_view,
        quality=quality,
        groups=groups,
        cell=Cell().describe(),
        provenance=prov,
        decisions=decisions,
        run_configs=run_cfgs,
        report_dir=out,
    )
    path = out / "report.html"
    path.write_text(page, encoding="utf-8")
    return path


def groups_table(study: Study, cell: Cell = Cell()) -> pd.DataFrame:
    """Per constriction width and straight-channel force: the dimensionless groups (means over
    the usable runs) and the physical flow they correspond to for ``cell``
    (``mechanopore.analysis.units``)."""
    rows = []
    groups = [("constriction", w, study.by_width(w)) for w in study.widths()]
    groups += [("straight", f, study.by_force(f)) for f in study.forces()]
    for series, value, recs in groups:
        if not recs:
            continue

        def mean(key: str, recs=recs) -> float:
            vals = [float(r.scalars.get(key, math.nan)) for r in recs]
            vals = [v for v in vals if math.isfinite(v)]
            return float(np.mean(vals)) if vals else math.nan

        r0 = float(recs[0].run.R0) if recs[0].run is not None else 12.0
        width = float(value) if series == "constriction" else None
        phys = physical_flow(
            ca_eta=mean("Ca_eta"),
            eta_app=mean("eta_app"),
            k_s=mean("K_s"),
            r0=r0,
            height=mean("inlet_height"),
            width=width,
            transit_time=mean("transit_time"),
            cell=cell,
        )
        rows.append(
            {
                "series": series,
                "W (rc)" if series == "constriction" else "f": value,
                "runs": len(recs),
                "W/Dc": phys["W/Dc"],
                "Re": mean("Re"),
                "Ca_R": mean("Ca_R"),
                "Ca_eta": mean("Ca_eta"),
                "eta_app": mean("eta_app"),
                "inlet speed (mm/s)": phys["u_inlet_mm_s"],
                "constriction speed (mm/s)": phys["u_constriction_mm_s"],
                "inlet wall shear rate (1/s)": phys["wall_shear_rate_inlet_per_s"],
                "transit time (ms)": phys["transit_time_ms"],
                "tau (s)": phys["tau_s"],
            }
        )
    return pd.DataFrame(rows)


def _seeds_text(study: Study) -> str:
    parts = [f"W={w:g}: {len(study.by_width(w))}" for w in study.widths()]
    parts += [f"f={f:g}: {len(study.by_force(f))}" for f in study.forces()]
    return ", ".join(parts) or "none"
