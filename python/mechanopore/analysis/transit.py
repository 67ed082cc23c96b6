"""Metrics of one capsule-transit run folder (physics.md §6.1–§6.5; the paper's Figs. 8–14).

A transit run folder holds (contract with ``mechanopore.studies``)::

    capsule.npz       time (F,), step (F,), beads (F, Nc, 2) unwrapped in x, centre (F, 2),
                      n_inside (F,), scalars l0_q, area_q, R0, A0, lx, ly, constriction_width
                      (NaN = straight channel), body_force, dt, regions (6,) (x of the region
                      boundaries inlet | converging | constriction | diverging | outlet), and the
                      wall polylines wall_bottom (n, 2), wall_top (n, 2)
    flow_fields.npz   the developed fluid-only flow: x (nx,), y (ny,), density, vx, vy, temp_x,
                      temp_y, spin, temp_spin each (1, nx, ny) (NaN in empty bins)
    summary.json      status, seed, wall-crossing rate, wall time, provenance, config, ...

:func:`load_run` reads a folder into a :class:`TransitRun`; :func:`transit_metrics` turns it into
the series and scalars used by the report, a :class:`TransitMetrics` (one field per metric group,
also readable as a mapping: ``m["scalars"]``).  Each group has its own step function —
:func:`centroid_x`, :func:`strain_windows`, :func:`strain_series`, :func:`transit_events`,
:func:`event_strain_windows`, :func:`event_strains`, :func:`capsule_shapes`,
:func:`speed_series`, :func:`speed_vs_x`, :func:`transit_zone_speeds`, :func:`drift_series`,
:func:`run_flow_estimates`, :func:`scalar_metrics`, :func:`metric_settings` — which
:func:`transit_metrics` chains.  Everything is NaN/None-safe: a run that never reaches an event
(it failed, or stopped early) gives NaN or None for that event, never an exception.

Conventions and choices (all lengths in rc, 1 rc = 0.5 µm; times in τ)
---------------------------------------------------------------------
* Strain windows: :func:`~mechanopore.analysis.strain.windowed_strain` with windows of
  ``window`` = 2 rc of centroid travel on the grid of multiples of ``window/2`` (common to every
  run, so seeds can be averaged window by window), front-anchored, ``anchor="angle"``: bead 1 is
  the bead nearest the +x ray from the area centroid.  The max-x rule of physics.md §6.2 picks the
  bead that thermal noise pushes out furthest and biases the front bonds by ≈ +1.5 % on a blunt
  front; the angle rule is insensitive to radial noise (see ``front_anchored_order``).
* Events (physics.md §6.2), scaled with ``regions`` r0..r5 (paper: 0, 70, 140, 160, 230, 300):
  ``entry``  centroid x = r2 (Figs. 8–9), ``front_entry`` front reaches r2,
  ``middle`` centroid x = (r2 + r3)/2, ``exit`` rear passes r3.  The strain window of an event is
  centred on the centroid x of its first frame.
* Transit = centroid between r1 (end of the inlet) and r4 (start of the outlet).  Peaks of the
  strain and pore-density series are taken over windows whose centre lies in [r1, r4].
* ε̄₊ (Fig. 11) = (1/Nc) Σ_k max(ε_k, 0) of the window-averaged strains (primary), with the
  conditional mean (bonds with ε > 0) and the fraction of such bonds; ρ_p (Fig. 13) = ρ_p(ε̄₊ in %)
  (paper metric), plus the mean of the bond-resolved ρ_p(ε_k); both carry the >20 % extrapolation
  flag of :mod:`mechanopore.analysis.pores`.
* ∫ρ_p dt: ρ_p(x_c(t)) interpolated from the window series at every frame with r1 ≤ x_c ≤ r4,
  trapezoidal in time (pores/mm² · τ); NaN unless the capsule started before r1 and reached it;
  ``rho_integral_complete`` says whether it also reached r4 (the quick study stops earlier, so
  its integral covers r1 … end of the run).
* Steady shape and constant-speed check (straight channel): over [r1, r4] clipped to the travelled
  range — one long window for the contour, four segments for its steadiness, ~10-rc segments
  (scaled with lx) for the speed's coefficient of variation and relative linear trend.
* ``n_inside`` entries < 0 mark frames where the count was not taken; they are read as NaN.
* Capsule speed vs x: first-passage speed Δx / Δt between successive x bins, where the passage time
  of a level is the first time the (running maximum of the) centroid x reaches it (exact for
  uniform motion, insensitive to thermal back-steps).  Zone speeds use the same rule over the
  zones inlet [r0 + 0.6 (r1 − r0), r1] (after the insertion transient), converging
  [r1, x_c(front_entry)], entering [x_c(front_entry), r2], constriction [r2, r3], exit
  [r3, x_c(exit)], diverging [x_c(exit), r4].
* Strain persistence length: the x-extent of the contiguous run of windows around the transit peak
  where ε̄₊ − baseline > ½ (peak − baseline) (full width at half maximum), with the baseline the
  median ε̄₊ of the windows in [(r0+r1)/2, r1] (0 if there are none).
* Fluid exchange: only the count n_inside(t) is saved (not the ids), so the report gives the mean
  |Δn_inside| per τ between saved frames — a lower bound on the gross exchange rate — and the net
  drift rate.
* Flow estimates from the developed flow: number flux J (per column, averaged over x), mean fluid
  density ρ̄ = N / fluid area, volume flux Q = J/ρ̄, apparent viscosity from lubrication theory
  η_app = ρ̄ f L / (12 Q ∫H⁻³ dx) (exact plane Poiseuille for the straight channel, physics.md
  §8.3: η_app = ρ f H²/(12 ū)), Re = ρ̄ m Q / η_app (= ρ ū H/η at every section), Ca_R, Ca_η, Ma
  via :func:`~mechanopore.analysis.strain.dimensionless_groups` (physics.md §6.5).  The fluid is
  strongly shear-thinning (§8.2), so η_app and Re are flux-based estimates.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mechanopore.analysis.pores import pore_density, pore_density_of_windows
from mechanopore.analysis.shapes import classify_contour
from mechanopore.analysis.strain import (
    WindowedStrain,
    area_centroid,
    area_drift,
    capsule_speed,
    dimensionless_groups,
    event_windows,
    perimeter_drift,
    transit_time,
    windowed_strain,
)

__all__ = [
    "ANCHOR",
    "CONTRACT_ALIASES",
    "METRIC_GROUPS",
    "PAPER_REGIONS",
    "RC_UM",
    "SCALAR_KEYS",
    "TransitMetrics",
    "TransitRun",
    "beyond_fit_fraction",
    "capsule_shapes",
    "capsule_steady_shape",
    "centroid_x",
    "channel_height",
    "drift_series",
    "event_strain_windows",
    "event_strains",
    "event_thresholds",
    "exchange_rates",
    "first_passage_speed",
    "flow_estimates",
    "load_run",
    "metric_settings",
    "persistence_length",
    "pore_density_integral",
    "run_flow_estimates",
    "scalar_metrics",
    "sector_means",
    "speed_series",
    "speed_steadiness",
    "speed_vs_x",
    "strain_persistence",
    "strain_series",
    "strain_windows",
    "transit_events",
    "transit_metrics",
    "transit_zone_speeds",
    "zone_speeds",
]

#: Length of the DPD unit rc in µm (Dc = 12 µm = 24 rc, physics.md §1).
RC_UM = 0.5
#: Region boundaries of the paper's channel (physics.md §1.2), used when a file has none.
PAPER_REGIONS = np.array([0.0, 70.0, 140.0, 160.0, 230.0, 300.0])
#: Front-bead rule used for every front-anchored quantity (see the module docstring).
ANCHOR = "angle"
#: Paper fluid density (physics.md §1.1), the fallback when no flow field is available.
RHO = 3.0
#: Equilibrium temperature kBT (physics.md §1.1).
KBT = 0.1

#: The scalar metrics (keys of ``transit_metrics(...)["scalars"]``), in table order.
SCALAR_KEYS = (
    "name",
    "series",
    "status",
    "width",
    "body_force",
    "seed",
    "n_frames",
    "duration",
    "x_start",
    "x_end",
    "complete_transit",
    "l0_q",
    "eps_pos_peak",
    "eps_pos_peak_x",
    "eps_pos_entry",
    "eps_pos_cond_entry",
    "frac_pos_entry",
    "max_strain_peak",
    "max_strain_entry",
    "min_strain_entry",
    "strain_front_entry",
    "strain_top_entry",
    "strain_rear_entry",
    "strain_bottom_entry",
    "rho_entry",
    "rho_peak",
    "rho_bond_mean_entry",
    "rho_bond_mean_peak",
    "rho_integral",
    "rho_integral_complete",
    "rho_mean_transit",
    "rho_extrapolated",
    "frac_beyond_fit",
    "eps_pos_baseline",
    "persistence_length",
    "transit_time",
    "u_inlet",
    "u_converging",
    "u_entering",
    "u_constriction",
    "u_exit",
    "u_diverging",
    "u_transit",
    "speed_cv",
    "speed_trend",
    "shape_entry",
    "shape_middle",
    "shape_exit",
    "shape_end",
    "shape_steady",
    "steady_class_fraction",
    "taylor_entry",
    "taylor_exit",
    "taylor_steady",
    "area_drift_max",
    "area_drift_end",
    "perimeter_drift_max",
    "n_inside_mean",
    "exchange_rate",
    "n_inside_net_rate",
    "flux_Q",
    "rho_fluid",
    "eta_app",
    "Re",
    "Ca_R",
    "Ca_eta",
    "K_s",
    "inlet_height",
    "Ma",
    "T_mean",
    "T_core",
    "T_spin",
    "wall_crossings_per_particle_step",
    "wall_time_s",
    "peak_avg_positive_strain",
    "avg_positive_strain_entry",
    "peak_max_strain",
    "pore_density_entry",
    "peak_pore_density",
    "integrated_pore_density",
    "exit_shape",
)

#: The sweep contract's names (``mechanopore.studies.sweep``) for the headline scalars; they are
#: also present under these names in ``scalars``.
CONTRACT_ALIASES = {
    "peak_avg_positive_strain": "eps_pos_peak",
    "avg_positive_strain_entry": "eps_pos_entry",
    "peak_max_strain": "max_strain_peak",
    "pore_density_entry": "rho_entry",
    "peak_pore_density": "rho_peak",
    "integrated_pore_density": "rho_integral",
    "exit_shape": "shape_exit",
}

_NAN = math.nan


# --------------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------------


@dataclass
class TransitRun:
    """One transit run folder in memory (see the module docstring for the file contract).

    ``width`` is NaN for a straight channel; ``regions`` always has 6 finite entries (the
    paper's, scaled to ``lx``, where the file lacks them or has NaN — a straight channel).
    ``flow`` is the developed-flow field dict or None.  ``meta`` is the run's entry of
    ``study.json`` when loaded through a study (else {}).
    """

    name: str
    folder: Path
    time: np.ndarray
    step: np.ndarray
    beads: np.ndarray
    centre: np.ndarray
    n_inside: np.ndarray
    l0_q: float
    area_q: float
    R0: float
    A0: float
    lx: float
    ly: float
    width: float
    body_force: float
    dt: float
    regions: np.ndarray
    wall_bottom: np.ndarray
    wall_top: np.ndarray
    summary: dict[str, Any] = field(default_factory=dict)
    flow: dict[str, np.ndarray] | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return int(self.beads.shape[0])

    @property
    def nc(self) -> int:
        return int(self.beads.shape[1])

    @property
    def straight(self) -> bool:
        return not math.isfinite(self.width)

    @property
    def series(self) -> str:
        return str(self.meta.get("series") or ("straight" if self.straight else "constriction"))

    @property
    def seed(self) -> int | None:
        s = self.meta.get("params", {}).get("seed", self.summary.get("seed"))
        return None if s is None else int(s)

    @property
    def status(self) -> str:
        return str(self.meta.get("status") or self.summary.get("status") or "unknown")

    def centroid(self) -> np.ndarray:
        """Area centroid (F, 2) of the membrane polygon (unwrapped x)."""
        if self.n_frames == 0:
            return np.empty((0, 2))
        return area_centroid(self.beads)


def _scalar(z: Any, key: str, default: float = _NAN) -> float:
    if key not in z:
        return default
    v = np.asarray(z[key], dtype=np.float64)
    return float(v.reshape(-1)[0]) if v.size else default


def _read_json(path: Path) -> dict[str, Any]:
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
        return data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        return {}


def load_run(folder: str | Path, meta: dict[str, Any] | None = None) -> TransitRun:
    """Reads ``capsule.npz`` (required), ``summary.json`` and ``flow_fields.npz`` (optional).

    Raises FileNotFoundError when ``capsule.npz`` is missing (a run that never started).
    """
    folder = Path(folder)
    path = folder / "capsule.npz"
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found")
    with np.load(path, allow_pickle=False) as z:
        beads = np.asarray(z["beads"], dtype=np.float64)
        if beads.ndim != 3 or beads.shape[-1] != 2:
            raise ValueError(f"{path}: beads must have shape (F, Nc, 2), got {beads.shape}")
        f = beads.shape[0]
        time = np.asarray(z["time"], np.float64) if "time" in z else np.arange(f, dtype=float)
        step = np.asarray(z["step"], np.int64) if "step" in z else np.arange(f)
        centre = np.asarray(z["centre"], np.float64) if "centre" in z else np.full((f, 2), _NAN)
        n_in = np.asarray(z["n_inside"], np.float64) if "n_inside" in z else np.full(f, _NAN)
        n_in = np.where(n_in < 0, _NAN, n_in)  # -1 marks frames where it was not counted
        lx = _scalar(z, "lx", 300.0)
        ly = _scalar(z, "ly", 40.0)
        regions = (
            np.asarray(z["regions"], np.float64).reshape(-1)
            if "regions" in z
            else PAPER_REGIONS * (lx / 300.0)
        )
        if regions.size != 6:
            regions = PAPER_REGIONS * (lx / 300.0)
        # a straight channel has no region boundaries (NaN): use the paper's, scaled to lx, so
        # that its transit span, events and peaks are comparable with the constricted runs
        regions = np.where(np.isfinite(regions), regions, PAPER_REGIONS * (lx / 300.0))
        wb = np.asarray(z["wall_bottom"], np.float64) if "wall_bottom" in z else None
        wt = np.asarray(z["wall_top"], np.float64) if "wall_top" in z else None
        if wb is None or wb.ndim != 2 or wb.shape[0] < 2:
            wb = np.array([[0.0, 0.0], [lx, 0.0]])
        if wt is None or wt.ndim != 2 or wt.shape[0] < 2:
            wt = np.array([[lx, ly], [0.0, ly]])
        nc = beads.shape[1]
        r0 = _scalar(z, "R0", 12.0)
        l0 = _scalar(z, "l0_q", 2.0 * r0 * math.sin(math.pi / max(nc, 3)))
        run = TransitRun(
            name=str((meta or {}).get("name") or folder.name),
            folder=folder,
            time=time,
            step=step,
            beads=beads,
            centre=centre,
            n_inside=n_in,
            l0_q=l0,
            area_q=_scalar(z, "area_q", math.pi * r0**2),
            R0=r0,
            A0=_scalar(z, "A0", math.pi * r0**2),
            lx=lx,
            ly=ly,
            width=_scalar(z, "constriction_width"),
            body_force=_scalar(z, "body_force"),
            dt=_scalar(z, "dt", 0.005),
            regions=regions,
            wall_bottom=wb,
            wall_top=wt,
        )
    run.summary = _read_json(folder / "summary.json")
    run.meta = dict(meta or {})
    fpath = folder / "flow_fields.npz"
    if fpath.is_file():
        try:
            with np.load(fpath, allow_pickle=False) as z:
                run.flow = {k: np.asarray(z[k]) for k in z.files}
        except (OSError, ValueError):
            run.flow = None
    return run


# --------------------------------------------------------------------------------------------
# Helpers (public: the report and the tests use them)
# --------------------------------------------------------------------------------------------


def event_thresholds(regions: np.ndarray) -> dict[str, tuple[float, str]]:
    """The §6.2 events scaled with ``regions`` (name -> (threshold x, mode))."""
    r = np.asarray(regions, dtype=np.float64)
    return {
        "entry": (float(r[2]), "centroid"),
        "front_entry": (float(r[2]), "front"),
        "middle": (float(0.5 * (r[2] + r[3])), "centroid"),
        "exit": (float(r[3]), "rear"),
    }


def channel_height(
    wall_bottom: np.ndarray, wall_top: np.ndarray, x: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(y_bottom(x), y_top(x)) of x-monotonic wall polylines, linear between vertices."""
    wb = np.asarray(wall_bottom, dtype=np.float64)
    wt = np.asarray(wall_top, dtype=np.float64)
    ob, ot = np.argsort(wb[:, 0], kind="stable"), np.argsort(wt[:, 0], kind="stable")
    x = np.asarray(x, dtype=np.float64)
    return np.interp(x, wb[ob, 0], wb[ob, 1]), np.interp(x, wt[ot, 0], wt[ot, 1])


def first_passage_times(times: np.ndarray, x: np.ndarray, levels: np.ndarray) -> np.ndarray:
    """First time the centroid x reaches each level (linear interpolation between frames);
    NaN for levels outside the travelled range."""
    t = np.asarray(times, dtype=np.float64)
    xs = np.asarray(x, dtype=np.float64)
    lv = np.asarray(levels, dtype=np.float64)
    out = np.full(lv.shape, _NAN)
    ok = np.isfinite(xs) & np.isfinite(t)
    if ok.sum() < 2:
        return out
    t, xs = t[ok], np.maximum.accumulate(xs[ok])
    inside = (lv >= xs[0]) & (lv <= xs[-1])
    if not inside.any():
        return out
    # strictly increasing knots: keep the first frame of every new maximum
    keep = np.concatenate([[True], np.diff(xs) > 0])
    out[inside] = np.interp(lv[inside], xs[keep], t[keep])
    return out


def first_passage_speed(
    times: np.ndarray, x: np.ndarray, edges: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(bin centres, speeds) with speed = Δx / Δt of the first passages of successive edges."""
    e = np.asarray(edges, dtype=np.float64)
    tp = first_passage_times(times, x, e)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.diff(e) / np.diff(tp)
    return 0.5 * (e[1:] + e[:-1]), u


def zone_speeds(
    times: np.ndarray,
    x: np.ndarray,
    regions: np.ndarray,
    x_front_entry: float | None,
    x_exit: float | None,
) -> dict[str, float]:
    """Mean first-passage speed in each zone of the module docstring (NaN if not traversed)."""
    r = np.asarray(regions, dtype=np.float64)
    xf = _NAN if x_front_entry is None else float(x_front_entry)
    xe = _NAN if x_exit is None else float(x_exit)
    zones = {
        "inlet": (r[0] + 0.6 * (r[1] - r[0]), r[1]),
        "converging": (r[1], xf),
        "entering": (xf, r[2]),
        "constriction": (r[2], r[3]),
        "exit": (r[3], xe),
        "diverging": (xe, r[4]),
    }
    out = {}
    for name, (a, b) in zones.items():
        if not (math.isfinite(a) and math.isfinite(b)) or b - a < 1e-9:
            out[name] = _NAN
            continue
        ta, tb = first_passage_times(times, x, np.array([a, b]))
        out[name] = float((b - a) / (tb - ta)) if tb > ta else _NAN
    return out


def sector_means(eps: np.ndarray, half_width: int | None = None) -> dict[str, float]:
    """Mean front-anchored bond strain in the front, top, rear and bottom sectors.

    Bond k (0-based, joining beads k+1 and k+2 in the paper's 1-based numbering) has the index
    angle 2π(k + ½)/Nc; each sector holds the bonds within ± ``half_width`` (default Nc/16, i.e.
    ±22.5°) of 0 (front), Nc/4 (top), Nc/2 (rear), 3Nc/4 (bottom).
    """
    e = np.asarray(eps, dtype=np.float64)
    nc = e.size
    if nc == 0 or not np.isfinite(e).any():
        return {k: _NAN for k in ("front", "top", "rear", "bottom")}
    hw = max(1, nc // 16) if half_width is None else int(half_width)
    pos = np.arange(nc) + 0.5
    out = {}
    for name, c in (("front", 0.0), ("top", nc / 4), ("rear", nc / 2), ("bottom", 3 * nc / 4)):
        d = np.abs((pos - c + nc / 2) % nc - nc / 2)
        out[name] = float(np.nanmean(e[d <= hw]))
    return out


def persistence_length(
    centres: np.ndarray,
    values: np.ndarray,
    lo: float,
    hi: float,
    baseline: float = 0.0,
) -> float:
    """FWHM-type extent (x units) of the contiguous run of windows around the peak in [lo, hi]
    where values − baseline > ½ (peak − baseline); NaN if no positive peak."""
    c = np.asarray(centres, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64) - baseline
    sel = np.flatnonzero((c >= lo) & (c <= hi) & np.isfinite(v))
    if sel.size == 0:
        return _NAN
    ip = sel[int(np.argmax(v[sel]))]
    peak = v[ip]
    if not peak > 0:
        return _NAN
    above = np.isfinite(v) & (v > 0.5 * peak)
    i0 = i1 = ip
    while i0 - 1 >= 0 and above[i0 - 1]:
        i0 -= 1
    while i1 + 1 < v.size and above[i1 + 1]:
        i1 += 1
    spacing = float(np.median(np.diff(c))) if c.size > 1 else 0.0
    return float(c[i1] - c[i0] + spacing)


def flow_estimates(
    flow: dict[str, np.ndarray] | None,
    wall_bottom: np.ndarray,
    wall_top: np.ndarray,
    lx: float,
    body_force: float,
    R0: float = 12.0,
    *,
    nc: int = 80,
    kbt: float = 0.1,
    ks: float = 800.0,
) -> dict[str, float]:
    """Flux, apparent viscosity, dimensionless groups and temperatures of the developed flow.

    ``nc``, ``kbt`` and ``ks`` give the ring's stretching modulus K_s = kBT ks / l0 with
    l0 = 2 R0 sin(π/nc) (the run's own: the quick study's ring has 32 beads, sweeps vary ks).

    Keys: ``flux_Q``, ``rho_fluid``, ``eta_app``, ``Re``, ``Ca_R``, ``Ca_eta``, ``Ma``, ``K_s``,
    ``tau_w``, ``u_inlet_mean``, ``h_inlet`` (the widest section), ``T_mean`` (density-weighted
    kBT_y of all bins), ``T_core`` (bins within ±¼ H of the local centreline), ``T_spin``; NaN
    where not computable.
    """
    xs = np.linspace(0.0, lx, 3001)
    yb, yt = channel_height(wall_bottom, wall_top, xs)
    h = yt - yb
    h_inlet = float(np.max(h))
    area = float(np.trapezoid(h, xs))
    int_h3 = float(np.trapezoid(1.0 / np.maximum(h, 1e-9) ** 3, xs))
    out = {
        k: _NAN
        for k in ("flux_Q", "rho_fluid", "eta_app", "u_inlet_mean", "T_mean", "T_core", "T_spin")
    }
    out["h_inlet"] = h_inlet
    rho = RHO
    if flow is not None and {"x", "y", "density", "vx"} <= set(flow):
        try:
            x = np.asarray(flow["x"], np.float64).reshape(-1)
            y = np.asarray(flow["y"], np.float64).reshape(-1)
            dens = np.asarray(flow["density"], np.float64).reshape(-1, x.size, y.size)[0]
            rho_fluid = _flow_flux(
                flow, x, y, dens, lx=lx, body_force=body_force, area=area, int_h3=int_h3, out=out
            )
            rho = rho if rho_fluid is None else rho_fluid
            _flow_temperatures(flow, x, y, dens, wall_bottom, wall_top, out)
        except (ValueError, IndexError):
            pass
    groups = dimensionless_groups(
        body_force if math.isfinite(body_force) else _NAN,
        rho=rho,
        height=h_inlet,
        R0=R0,
        kBT=kbt,
        ks=ks,
        l0=2.0 * R0 * math.sin(math.pi / nc),
        u_mean=None if not math.isfinite(out["u_inlet_mean"]) else out["u_inlet_mean"],
        eta_app=None if not math.isfinite(out["eta_app"]) else out["eta_app"],
    )
    out.update({k: float(v) for k, v in groups.items()})
    return out


def _flow_flux(
    flow: dict[str, np.ndarray],
    x: np.ndarray,
    y: np.ndarray,
    dens: np.ndarray,
    *,
    lx: float,
    body_force: float,
    area: float,
    int_h3: float,
    out: dict[str, float],
) -> float | None:
    """Part of :func:`flow_estimates`: sets ``flux_Q`` (volume flux, rc²/τ), ``rho_fluid``
    (N / fluid area, rc⁻²), ``u_inlet_mean`` (Q / h_inlet, rc/τ) and ``eta_app`` (lubrication
    estimate) in ``out`` from the binned density ``dens`` (nx, ny) and vx; returns the fluid
    density, or None when there is no fluid (``out`` unchanged)."""
    vx = np.asarray(flow["vx"], np.float64).reshape(-1, x.size, y.size)[0]
    dx = float(np.median(np.diff(x))) if x.size > 1 else lx
    dy = float(np.median(np.diff(y))) if y.size > 1 else 1.0
    flux_col = np.nansum(dens * vx, axis=1) * dy
    has = np.isfinite(dens).any(axis=1)
    n_tot = float(np.nansum(dens) * dx * dy)
    if not (has.any() and n_tot > 0 and area > 0):
        return None
    rho = n_tot / area
    q = float(np.mean(flux_col[has])) / rho
    out["flux_Q"], out["rho_fluid"] = q, rho
    out["u_inlet_mean"] = q / out["h_inlet"]
    if q > 0 and body_force > 0:
        out["eta_app"] = rho * body_force * lx / (12.0 * q * int_h3)
    return rho


def _flow_temperatures(
    flow: dict[str, np.ndarray],
    x: np.ndarray,
    y: np.ndarray,
    dens: np.ndarray,
    wall_bottom: np.ndarray,
    wall_top: np.ndarray,
    out: dict[str, float],
) -> None:
    """Part of :func:`flow_estimates`: sets the density-weighted temperatures (kBT units)
    ``T_mean`` (temp_y over all bins), ``T_core`` (temp_y of the bins within ±¼ H of the local
    centreline) and ``T_spin`` (temp_spin) in ``out``, where the flow has those fields."""
    w = np.where(np.isfinite(dens), dens, 0.0)
    ybx, ytx = channel_height(wall_bottom, wall_top, x)
    mid, half = 0.5 * (ybx + ytx), 0.5 * (ytx - ybx)
    core = np.abs(y[None, :] - mid[:, None]) < 0.5 * half[:, None]
    for key, name, mask in (
        ("temp_y", "T_mean", np.ones_like(core)),
        ("temp_y", "T_core", core),
        ("temp_spin", "T_spin", np.ones_like(core)),
    ):
        if key in flow:
            tv = np.asarray(flow[key], np.float64).reshape(-1, x.size, y.size)[0]
            ok = np.isfinite(tv) & mask & (w > 0)
            if ok.any():
                out[name] = float(np.sum(tv[ok] * w[ok]) / np.sum(w[ok]))


# --------------------------------------------------------------------------------------------
# Metric helpers (private)
# --------------------------------------------------------------------------------------------


def _shape(contour: np.ndarray | None, R0: float) -> dict[str, Any]:
    if contour is None or not np.isfinite(contour).all():
        return {"class": None, "metrics": None, "contour": None}
    try:
        label, m = classify_contour(contour, R0=R0)
    except Exception:  # degenerate contour: scipy's QhullError, ValueError, ZeroDivisionError
        return {"class": None, "metrics": None, "contour": np.asarray(contour)}
    return {"class": label, "metrics": m.as_dict(), "contour": np.asarray(contour)}


def _window_table(ws: WindowedStrain, time: np.ndarray) -> pd.DataFrame:
    pd_w = pore_density_of_windows(ws)
    df = ws.to_frame().rename(columns={"centre": "x"})
    df.insert(1, "x_um", df["x"] * RC_UM)
    df.insert(2, "time", [float(np.mean(time[f])) if len(f) else _NAN for f in ws.frames])
    df["n_frames"] = [len(f) for f in ws.frames]
    pdf = pd_w.to_frame()
    for col in ("rho_paper", "rho_paper_extrapolated", "rho_bond_mean", "n_bonds_extrapolated"):
        df[col] = pdf[col].to_numpy()
    return df


def _empty_windows(nc: int, window: float) -> WindowedStrain:
    z = np.empty(0)
    return WindowedStrain(
        centres=z,
        n_frames=np.empty(0, np.int64),
        mean_length=np.empty((0, nc)),
        strain=np.empty((0, nc)),
        avg_positive=z,
        mean_positive=z,
        frac_positive=z,
        max_strain=z,
        min_strain=z,
        contour=np.empty((0, nc, 2)),
        centroid=np.empty((0, 2)),
        l0=_NAN,
        window=window,
        front_anchored=True,
        anchor=ANCHOR,
    )


def _at(df: pd.DataFrame, row: int | None, col: str) -> float:
    if row is None or df.empty:
        return _NAN
    v = df[col].iloc[row]
    return float(v) if v is not None else _NAN


def _peak(df: pd.DataFrame, col: str, lo: float, hi: float) -> tuple[float, float]:
    if df.empty:
        return _NAN, _NAN
    sel = df[(df["x"] >= lo) & (df["x"] <= hi)]
    vals = sel[col].to_numpy(dtype=np.float64)
    if vals.size == 0 or not np.isfinite(vals).any():
        return _NAN, _NAN
    i = int(np.nanargmax(vals))
    return float(vals[i]), float(sel["x"].iloc[i])


# --------------------------------------------------------------------------------------------
# The typed result
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class TransitMetrics(Mapping[str, Any]):
    """All metrics of one run, one field per metric group (what :func:`transit_metrics` returns).

    It is also a read-only :class:`~collections.abc.Mapping` of its field names to their values
    (``m["scalars"]``, ``m.get("events")``, ``"drift" in m``, ``m.keys()`` in field order), so code
    written for the former plain dict keeps working; :meth:`as_dict` gives that dict.  The groups
    themselves are the same mutable objects as before (dicts, DataFrames, arrays).

    Fields (lengths in rc, times in τ, strains as fractions, pore densities in pores/mm²):

    * ``name`` — the run's name.
    * ``windows`` — :class:`WindowedStrain` of the strain windows (:func:`strain_windows`).
    * ``strain_series`` — DataFrame, one row per window (:func:`strain_series`).
    * ``events`` — event name -> dict threshold, mode, frame, time, centroid_x
      (:func:`transit_events`).
    * ``event_strain`` — event name -> (Nc,) bond strains of its window (:func:`event_strains`).
    * ``entry_strain`` — ``event_strain["entry"]`` (the same array).
    * ``shapes`` — entry / middle / exit / end / steady -> dict class, metrics, contour
      (:func:`capsule_shapes`).
    * ``speed`` — DataFrame time, x, x_um, speed (:func:`speed_series`).
    * ``speed_vs_x`` — DataFrame x, x_um, speed (:func:`speed_vs_x`).
    * ``zones`` — zone -> mean first-passage speed (:func:`transit_zone_speeds`).
    * ``drift`` — DataFrame time, area_drift, perimeter_drift, n_inside (:func:`drift_series`).
    * ``flow`` — flow estimates of the developed flow (:func:`run_flow_estimates`).
    * ``scalars`` — dict whose keys are exactly :data:`SCALAR_KEYS`, in that order
      (:func:`scalar_metrics`).
    * ``settings`` — window, anchor and regions used (:func:`metric_settings`).
    """

    name: str
    windows: WindowedStrain
    strain_series: pd.DataFrame
    events: dict[str, dict[str, Any]]
    event_strain: dict[str, np.ndarray]
    entry_strain: np.ndarray
    shapes: dict[str, dict[str, Any]]
    speed: pd.DataFrame
    speed_vs_x: pd.DataFrame
    zones: dict[str, float]
    drift: pd.DataFrame
    flow: dict[str, float]
    scalars: dict[str, Any]
    settings: dict[str, Any]

    def __getitem__(self, key: str) -> Any:
        if key not in _METRIC_SET:
            raise KeyError(key)
        return getattr(self, key)

    def __iter__(self) -> Iterator[str]:
        return iter(METRIC_GROUPS)

    def __len__(self) -> int:
        return len(METRIC_GROUPS)

    def as_dict(self) -> dict[str, Any]:
        """The groups as a plain dict (field order; the values are not copied)."""
        return {k: getattr(self, k) for k in METRIC_GROUPS}


#: The metric groups: the field names of :class:`TransitMetrics` (its mapping keys), in order.
METRIC_GROUPS = tuple(f.name for f in fields(TransitMetrics))
_METRIC_SET = frozenset(METRIC_GROUPS)


# --------------------------------------------------------------------------------------------
# Metrics: one function per step
# --------------------------------------------------------------------------------------------


def transit_metrics(run: TransitRun, window: float = 2.0) -> TransitMetrics:
    """All metrics of one run (see the module docstring), as a :class:`TransitMetrics`.

    ``windows`` (:class:`WindowedStrain`, front-anchored, anchor "angle"), ``strain_series``
    (DataFrame per window: x, x_um, time, n_frames, avg_positive, mean_positive, frac_positive,
    max_strain, min_strain, mean_strain, rho_paper, rho_paper_extrapolated, rho_bond_mean,
    n_bonds_extrapolated, taylor_D, D_xy of the window contour; strains as fractions),
    ``events`` (name -> dict frame, time, centroid_x, threshold, mode; None-valued when not
    reached), ``event_strain`` (name ->
    (Nc,) front-anchored bond strains of the event window, NaN if not reached), ``entry_strain``
    (the same for "entry"), ``shapes`` (entry / middle / exit / end / steady -> dict class,
    metrics, contour; None-valued when not available), ``speed`` (DataFrame time, x, speed),
    ``speed_vs_x`` (DataFrame x, x_um, speed), ``zones`` (zone -> speed), ``drift`` (DataFrame
    time, area_drift, perimeter_drift, n_inside), ``flow`` (flow estimates), ``scalars`` (the
    :data:`SCALAR_KEYS`), and ``settings``.  Each group is also available as ``m["group"]``.
    """
    cx = centroid_x(run)
    windows = strain_windows(run, window)
    series = strain_series(run, windows)
    events = transit_events(run)
    ev_windows = event_strain_windows(run, events, window)
    event_strain = event_strains(ev_windows, run.nc)
    shapes = capsule_shapes(run, windows, ev_windows, cx=cx)
    zones = transit_zone_speeds(run, events, cx=cx)
    drift = drift_series(run)
    flow = run_flow_estimates(run)
    scalars = scalar_metrics(
        run,
        cx=cx,
        series=series,
        entry=ev_windows.get("entry"),
        event_strain=event_strain,
        shapes=shapes,
        zones=zones,
        drift=drift,
        flow=flow,
    )
    return TransitMetrics(
        name=run.name,
        windows=windows,
        strain_series=series,
        events=events,
        event_strain=event_strain,
        entry_strain=event_strain["entry"],
        shapes=shapes,
        speed=speed_series(run, cx=cx),
        speed_vs_x=speed_vs_x(run, window, cx=cx),
        zones=zones,
        drift=drift,
        flow=flow,
        scalars=scalars,
        settings=metric_settings(run, window),
    )


def _finite_frames(run: TransitRun) -> bool:
    """True when the run has frames and every bead coordinate is finite."""
    return bool(run.n_frames > 0 and np.isfinite(run.beads).all())


def _times(run: TransitRun) -> np.ndarray:
    return np.asarray(run.time, dtype=np.float64)


def _regions(run: TransitRun) -> np.ndarray:
    return np.asarray(run.regions, dtype=np.float64)


def centroid_x(run: TransitRun) -> np.ndarray:
    """Area-centroid x (F,) of the membrane polygon in every frame (rc, unwrapped); all NaN
    when some bead coordinate is not finite."""
    cen = run.centroid() if _finite_frames(run) else np.full((run.n_frames, 2), _NAN)
    return cen[:, 0]


def strain_windows(run: TransitRun, window: float = 2.0) -> WindowedStrain:
    """Front-anchored (:data:`ANCHOR`) window-averaged bond strains (fractions) over windows of
    ``window`` rc of centroid travel on the grid of multiples of ``window/2`` (centres in rc);
    no windows when the run has no (finite) frames."""
    if _finite_frames(run):
        return windowed_strain(run.beads, run.l0_q, window=window, anchor=ANCHOR)
    return _empty_windows(run.nc, window)


def strain_series(run: TransitRun, windows: WindowedStrain) -> pd.DataFrame:
    """The per-window table of ``windows`` (:func:`strain_windows`): x (rc), x_um (µm), time
    (mean τ of the window's frames), n_frames, the strain statistics (fractions), the pore
    densities rho_paper and rho_bond_mean (pores/mm²) with their extrapolation flags, and the
    Taylor deformation taylor_D and D_xy (dimensionless) of the window contour."""
    series = _window_table(windows, _times(run)) if windows.centres.size else _empty_series()
    if not series.empty:
        series["taylor_D"], series["D_xy"] = _taylor_dxy(windows.contour)
    return series


def transit_events(run: TransitRun) -> dict[str, dict[str, Any]]:
    """The §6.2 events (:func:`event_thresholds`): name -> threshold (x in rc), mode, frame
    (first frame index), time (τ) and centroid_x (rc) of that frame; frame, time and centroid_x
    are None when the event is not reached."""
    t = _times(run)
    ev_def = event_thresholds(_regions(run))
    raw = event_windows(run.beads, events=ev_def) if _finite_frames(run) else {}
    events: dict[str, dict[str, Any]] = {}
    for name, (thr, mode) in ev_def.items():
        e = raw.get(name)
        fr = None if e is None else e.frame
        events[name] = {
            "threshold": thr,
            "mode": mode,
            "frame": fr,
            "time": None if fr is None else float(t[fr]),
            "centroid_x": None if fr is None else float(e.centroid_x),
        }
    return events


def event_strain_windows(
    run: TransitRun, events: dict[str, dict[str, Any]], window: float = 2.0
) -> dict[str, WindowedStrain | None]:
    """The strain window (``window`` rc wide, centred on the event's centroid x) of every event
    of :func:`transit_events`, as a one-window :class:`WindowedStrain`; None for an event not
    reached (or whose window would not hold its own frame)."""
    # one windowed_strain call for all event windows (windows may overlap: fine)
    found = [k for k, e in events.items() if e["frame"] is not None]
    out: dict[str, WindowedStrain | None] = dict.fromkeys(events)
    if found:
        wev = windowed_strain(
            run.beads,
            run.l0_q,
            window=window,
            centres=[events[k]["centroid_x"] for k in found],
            anchor=ANCHOR,
        )
        if wev.centres.size == len(found):  # every event window holds its own event frame
            for i, k in enumerate(found):
                out[k] = _pick(wev, i)
    return out


def event_strains(ev_windows: dict[str, WindowedStrain | None], nc: int) -> dict[str, np.ndarray]:
    """Event name -> (Nc,) front-anchored bond strains (fractions) of its window
    (:func:`event_strain_windows`), all NaN for an event without a window."""
    nan_eps = np.full(nc, _NAN)
    return {
        k: (w.strain[0].copy() if w is not None else nan_eps.copy()) for k, w in ev_windows.items()
    }


def capsule_shapes(
    run: TransitRun,
    windows: WindowedStrain,
    ev_windows: dict[str, WindowedStrain | None],
    *,
    cx: np.ndarray | None = None,
) -> dict[str, dict[str, Any]]:
    """Classified window-averaged contours (rc): entry / middle / exit (the event windows),
    end (the last strain window) and steady (:func:`capsule_steady_shape`), each a dict with
    class (label or None), metrics (§6.4 shape metrics or None) and contour ((Nc, 2) or None)."""
    shapes: dict[str, dict[str, Any]] = {}
    for k in ("entry", "middle", "exit"):
        w = ev_windows.get(k)
        shapes[k] = _shape(None if w is None else w.contour[0], run.R0)
    shapes["end"] = _shape(windows.contour[-1] if windows.centres.size else None, run.R0)
    shapes["steady"] = capsule_steady_shape(run, cx=cx)
    return shapes


def capsule_steady_shape(run: TransitRun, *, cx: np.ndarray | None = None) -> dict[str, Any]:
    """The steady shape (meaningful for the straight channel): the contour averaged over one
    long window spanning [r1, r4] clipped to the travelled range, classified as in
    :func:`capsule_shapes`, plus ``segment_classes``: the classes of its four equal segments
    (empty when the span is under 2 R0)."""
    cx = centroid_x(run) if cx is None else cx
    steady, seg_classes = None, []
    s_lo, s_hi = _steady_span(cx, _regions(run), run.R0)
    if _finite_frames(run) and s_hi > s_lo:
        span = s_hi - s_lo
        wsteady = windowed_strain(
            run.beads, run.l0_q, window=span, centres=[0.5 * (s_lo + s_hi)], anchor=ANCHOR
        )
        if wsteady.centres.size:
            steady = wsteady.contour[0]
        seg = span / 4.0
        wseg = windowed_strain(
            run.beads,
            run.l0_q,
            window=seg,
            centres=s_lo + seg * (np.arange(4) + 0.5),
            anchor=ANCHOR,
        )
        seg_classes = [_shape(c, run.R0)["class"] for c in wseg.contour]
    out = _shape(steady, run.R0)
    out["segment_classes"] = seg_classes
    return out


def speed_series(run: TransitRun, *, cx: np.ndarray | None = None) -> pd.DataFrame:
    """Capsule speed vs time: DataFrame time (τ), x (rc), x_um (µm) and speed (rc/τ) from
    :func:`~mechanopore.analysis.strain.capsule_speed` over max(5, 10 frame intervals) τ;
    speed NaN with fewer than two frames or a non-finite centroid."""
    cx = centroid_x(run) if cx is None else cx
    t = _times(run)
    f = run.n_frames
    if f >= 2 and np.isfinite(cx).all():
        tw = max(5.0, 10.0 * float(np.median(np.diff(t)))) if f > 2 else None
        u_t = capsule_speed(t, cx, window=tw)
    else:
        u_t = np.full(f, _NAN)
    return pd.DataFrame({"time": t, "x": cx, "x_um": cx * RC_UM, "speed": u_t})


def speed_vs_x(
    run: TransitRun, window: float = 2.0, *, cx: np.ndarray | None = None
) -> pd.DataFrame:
    """Capsule speed vs x: first-passage speed (rc/τ, :func:`first_passage_speed`) between
    successive edges ``window`` rc apart covering the travelled range; DataFrame x (bin centre,
    rc), x_um (µm), speed (empty with fewer than two frames)."""
    cx = centroid_x(run) if cx is None else cx
    t = _times(run)
    xb, ub = np.empty(0), np.empty(0)
    if run.n_frames >= 2 and np.isfinite(cx).any():
        lo = window * math.floor(np.nanmin(cx) / window)
        hi = window * math.ceil(np.nanmax(cx) / window)
        edges = np.arange(lo, hi + 0.5 * window, window)
        if edges.size > 1:
            xb, ub = first_passage_speed(t, cx, edges)
    return pd.DataFrame({"x": xb, "x_um": xb * RC_UM, "speed": ub})


def transit_zone_speeds(
    run: TransitRun, events: dict[str, dict[str, Any]], *, cx: np.ndarray | None = None
) -> dict[str, float]:
    """Mean first-passage speed (rc/τ) in each zone of the module docstring (inlet, converging,
    entering, constriction, exit, diverging; :func:`zone_speeds`), the zones bounded by the
    regions and the centroid x of the front_entry and exit events; NaN if not traversed."""
    cx = centroid_x(run) if cx is None else cx
    return zone_speeds(
        _times(run),
        cx,
        _regions(run),
        events["front_entry"]["centroid_x"],
        events["exit"]["centroid_x"],
    )


def drift_series(run: TransitRun) -> pd.DataFrame:
    """Conservation and exchange vs time: DataFrame time (τ), area_drift and perimeter_drift
    (relative to area_q and Nc·l0_q, dimensionless; NaN without finite frames) and n_inside
    (fluid particles inside the membrane; NaN where not counted)."""
    if _finite_frames(run):
        ad = area_drift(run.beads, run.area_q)
        pdr = perimeter_drift(run.beads, run.nc * run.l0_q)
    else:
        ad = pdr = np.full(run.n_frames, _NAN)
    return pd.DataFrame(
        {"time": _times(run), "area_drift": ad, "perimeter_drift": pdr, "n_inside": run.n_inside}
    )


def run_flow_estimates(run: TransitRun) -> dict[str, float]:
    """:func:`flow_estimates` of the run's developed flow, with the ring's kBT and spring
    constant from the run's config (defaults 0.1 and 800)."""
    conf = run.summary.get("config") or {}
    return flow_estimates(
        run.flow,
        run.wall_bottom,
        run.wall_top,
        run.lx,
        run.body_force,
        run.R0,
        nc=run.nc,
        kbt=float((conf.get("system") or {}).get("kbt", 0.1)),
        ks=float((conf.get("capsule") or {}).get("spring_constant", 800.0)),
    )


def metric_settings(run: TransitRun, window: float = 2.0) -> dict[str, Any]:
    """The analysis settings: window (rc), anchor rule and the regions r0..r5 (rc) used."""
    return {"window": window, "anchor": ANCHOR, "regions": _regions(run).tolist()}


def speed_steadiness(run: TransitRun, *, cx: np.ndarray | None = None) -> tuple[float, float]:
    """Constant-speed check over the steady span ([r1, r4] clipped to the travelled range):
    (coefficient of variation, relative linear trend over the span) of the first-passage
    speeds of ~10-rc segments (scaled with lx); both dimensionless, NaN when not computable."""
    cx = centroid_x(run) if cx is None else cx
    t = _times(run)
    s_lo, s_hi = _steady_span(cx, _regions(run), run.R0)
    nseg = max(2, int(round((s_hi - s_lo) / (10.0 * (run.lx / 300.0))))) if s_hi > s_lo else 2
    seg_edges = np.linspace(s_lo, s_hi, nseg + 1) if s_hi > s_lo else np.array([0.0, 1.0, 2.0])
    if run.n_frames >= 2:
        sc, su = first_passage_speed(t, cx, seg_edges)
    else:
        sc, su = seg_edges[1:], np.full(nseg, _NAN)
    if s_hi > s_lo and np.isfinite(su).all() and su.size >= 2 and np.mean(su) > 0:
        speed_cv = float(np.std(su, ddof=1) / np.mean(su))
        slope = float(np.polyfit(sc, su, 1)[0])
        speed_trend = float(slope * (s_hi - s_lo) / np.mean(su))
    else:
        speed_cv = speed_trend = _NAN
    return speed_cv, speed_trend


def exchange_rates(run: TransitRun) -> tuple[float, float]:
    """(mean |Δn_inside| per τ between the counted frames — a lower bound on the gross fluid
    exchange rate —, net drift of n_inside per τ); NaN with fewer than two counted frames."""
    t = _times(run)
    n_in = np.asarray(run.n_inside, dtype=np.float64)
    valid = np.flatnonzero(np.isfinite(n_in))
    if valid.size >= 2 and t[valid[-1]] > t[valid[0]]:
        nv = n_in[valid]
        dur = float(t[valid[-1]] - t[valid[0]])
        return float(np.abs(np.diff(nv)).sum() / dur), float((nv[-1] - nv[0]) / dur)
    return _NAN, _NAN


def pore_density_integral(
    run: TransitRun, series: pd.DataFrame, *, cx: np.ndarray | None = None
) -> tuple[float, float]:
    """(∫ρ_p dt in pores/mm² · τ, its time mean in pores/mm²) over the frames with
    r1 ≤ x_c ≤ r4, ρ_p(x_c(t)) interpolated from the window series' rho_paper, trapezoidal in
    time; NaN unless the capsule started before r1 and reached it."""
    cx = centroid_x(run) if cx is None else cx
    t, r, f = _times(run), _regions(run), run.n_frames
    rho_integral = rho_mean = _NAN
    reached_r1 = bool(f and np.isfinite(cx).any() and cx[0] <= r[1] <= np.nanmax(cx))
    if not series.empty and reached_r1:
        fr = np.flatnonzero((cx >= r[1]) & (cx <= r[4]))
        if fr.size >= 2:
            rho_f = np.interp(cx[fr], series["x"].to_numpy(), series["rho_paper"].to_numpy())
            rho_integral = float(np.trapezoid(rho_f, t[fr]))
            span_t = float(t[fr[-1]] - t[fr[0]])
            rho_mean = rho_integral / span_t if span_t > 0 else _NAN
    return rho_integral, rho_mean


def strain_persistence(series: pd.DataFrame, regions: np.ndarray) -> tuple[float, float]:
    """(baseline ε̄₊, persistence length in rc): the baseline is the median avg_positive of the
    windows in [(r0+r1)/2, r1] (0 if none), the length the FWHM extent around the transit peak
    (:func:`persistence_length`; NaN without a positive peak)."""
    r = np.asarray(regions, dtype=np.float64)
    base_sel = (
        series[(series["x"] >= 0.5 * (r[0] + r[1])) & (series["x"] <= r[1])]
        if not series.empty
        else series
    )
    baseline = float(np.median(base_sel["avg_positive"])) if len(base_sel) else 0.0
    persist = (
        persistence_length(series["x"], series["avg_positive"], r[1], r[4], baseline)
        if not series.empty
        else _NAN
    )
    return baseline, persist


def beyond_fit_fraction(series: pd.DataFrame, regions: np.ndarray, nc: int) -> float:
    """The share (0–1) of the membrane — bonds x time, the windows in [r1, r4] weighted by their
    frames — whose strain lies beyond the pore fit's 20 %, where ρ_p is an extrapolation; NaN
    without such windows."""
    r = np.asarray(regions, dtype=np.float64)
    tr = series[(series["x"] >= r[1]) & (series["x"] <= r[4])] if not series.empty else series
    w = tr["n_frames"].to_numpy(dtype=float) if len(tr) else np.zeros(0)
    return (
        float((tr["n_bonds_extrapolated"].to_numpy() * w).sum() / (nc * w.sum()))
        if w.sum() > 0
        else _NAN
    )


def scalar_metrics(
    run: TransitRun,
    *,
    cx: np.ndarray,
    series: pd.DataFrame,
    entry: WindowedStrain | None,
    event_strain: dict[str, np.ndarray],
    shapes: dict[str, dict[str, Any]],
    zones: dict[str, float],
    drift: pd.DataFrame,
    flow: dict[str, float],
) -> dict[str, Any]:
    """The scalar metrics of one run: a dict whose keys are exactly :data:`SCALAR_KEYS`, in that
    order (the sweep contract's :data:`CONTRACT_ALIASES` included), from the other steps'
    results: ``cx`` (:func:`centroid_x`), ``series`` (:func:`strain_series`), ``entry`` (the
    entry window of :func:`event_strain_windows`), ``event_strain``, ``shapes``, ``zones``,
    ``drift`` and ``flow``.  Units as in the module docstring (rc, τ, strains as fractions,
    pore densities in pores/mm²)."""
    scal: dict[str, Any] = {
        **_run_scalars(run, cx),
        **_strain_scalars(run, series, entry, event_strain["entry"]),
        **_pore_scalars(run, series, entry, cx),
        **_motion_scalars(run, zones, cx),
        **_shape_scalars(shapes),
        **_conservation_scalars(run, drift),
        **_flow_scalars(flow),
    }
    scal.update({alias: scal[key] for alias, key in CONTRACT_ALIASES.items()})
    return {k: scal.get(k) for k in SCALAR_KEYS}


def _run_scalars(run: TransitRun, cx: np.ndarray) -> dict[str, Any]:
    """Identity, parameters, extent and bookkeeping of the run."""
    t, r, f = _times(run), _regions(run), run.n_frames
    summ = run.summary
    return {
        "name": run.name,
        "series": run.series,
        "status": run.status,
        "width": run.width,
        "body_force": run.body_force,
        "seed": run.seed,
        "n_frames": f,
        "duration": float(t[-1] - t[0]) if f >= 2 else _NAN,
        "x_start": float(cx[0]) if f else _NAN,
        "x_end": float(cx[-1]) if f else _NAN,
        "complete_transit": bool(f and np.isfinite(cx).any() and np.nanmax(cx) >= r[4]),
        "l0_q": run.l0_q,
        "wall_crossings_per_particle_step": _num(summ.get("wall_crossings_per_particle_step")),
        "wall_time_s": _num(summ.get("total_wall_time_s", summ.get("wall_time_s"))),
    }


def _strain_scalars(
    run: TransitRun, series: pd.DataFrame, entry: WindowedStrain | None, entry_eps: np.ndarray
) -> dict[str, Any]:
    """Strain peaks over the transit, the entry window's statistics and sector means, the
    baseline and the persistence length."""
    r = _regions(run)
    irow = 0 if entry is not None else None
    ent = entry.to_frame() if entry is not None else pd.DataFrame()
    eps_peak, eps_peak_x = _peak(series, "avg_positive", r[1], r[4])
    sect = sector_means(entry_eps)
    baseline, persist = strain_persistence(series, r)
    return {
        "eps_pos_peak": eps_peak,
        "eps_pos_peak_x": eps_peak_x,
        "eps_pos_entry": _at(ent, irow, "avg_positive"),
        "eps_pos_cond_entry": _at(ent, irow, "mean_positive"),
        "frac_pos_entry": _at(ent, irow, "frac_positive"),
        "max_strain_peak": _peak(series, "max_strain", r[1], r[4])[0],
        "max_strain_entry": _at(ent, irow, "max_strain"),
        "min_strain_entry": _at(ent, irow, "min_strain"),
        "strain_front_entry": sect["front"],
        "strain_top_entry": sect["top"],
        "strain_rear_entry": sect["rear"],
        "strain_bottom_entry": sect["bottom"],
        "eps_pos_baseline": baseline,
        "persistence_length": persist,
    }


def _pore_scalars(
    run: TransitRun, series: pd.DataFrame, entry: WindowedStrain | None, cx: np.ndarray
) -> dict[str, Any]:
    """Pore densities at the entry and at the transit peak, their integral and time mean, and
    the extrapolation flags."""
    r = _regions(run)
    entry_rho = pore_density(float(entry.avg_positive[0])) if entry is not None else None
    entry_bond_rho = (
        float(pore_density(entry.strain[0]).values.mean()) if entry is not None else _NAN
    )
    rho_integral, rho_mean = pore_density_integral(run, series, cx=cx)
    extrap = bool(series["rho_paper_extrapolated"].any()) if not series.empty else False
    return {
        "rho_entry": entry_rho.values if entry_rho is not None else _NAN,
        "rho_peak": _peak(series, "rho_paper", r[1], r[4])[0],
        "rho_bond_mean_entry": entry_bond_rho,
        "rho_bond_mean_peak": _peak(series, "rho_bond_mean", r[1], r[4])[0],
        "rho_integral": rho_integral,
        "rho_integral_complete": bool(math.isfinite(rho_integral) and np.nanmax(cx) >= r[4]),
        "rho_mean_transit": rho_mean,
        "rho_extrapolated": extrap,
        "frac_beyond_fit": beyond_fit_fraction(series, r, run.nc),
    }


def _motion_scalars(run: TransitRun, zones: dict[str, float], cx: np.ndarray) -> dict[str, Any]:
    """Transit time, zone speeds, mean transit speed and the constant-speed check."""
    t, r = _times(run), _regions(run)
    ttime = float(transit_time(t, cx, r[1], r[4])) if run.n_frames >= 2 else _NAN
    speed_cv, speed_trend = speed_steadiness(run, cx=cx)
    return {
        "transit_time": ttime,
        **{f"u_{k}": v for k, v in zones.items()},
        "u_transit": (r[4] - r[1]) / ttime if math.isfinite(ttime) and ttime > 0 else _NAN,
        "speed_cv": speed_cv,
        "speed_trend": speed_trend,
    }


def _shape_scalars(shapes: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Shape classes, the steady segments' agreement and the Taylor deformations."""
    st = shapes["steady"]
    seg_classes = st["segment_classes"]
    seg_major = None
    if seg_classes:
        vals = [c for c in seg_classes if c is not None]
        seg_major = max(set(vals), key=vals.count) if vals else None
    return {
        "shape_entry": shapes["entry"]["class"],
        "shape_middle": shapes["middle"]["class"],
        "shape_exit": shapes["exit"]["class"],
        "shape_end": shapes["end"]["class"],
        "shape_steady": st["class"],
        "steady_class_fraction": (
            float(np.mean([c == seg_major for c in seg_classes])) if seg_classes else _NAN
        ),
        "taylor_entry": _metric(shapes["entry"], "taylor_D"),
        "taylor_exit": _metric(shapes["exit"], "taylor_D"),
        "taylor_steady": _metric(st, "taylor_D"),
    }


def _conservation_scalars(run: TransitRun, drift: pd.DataFrame) -> dict[str, Any]:
    """Area and perimeter drift extremes and the fluid-exchange rates."""
    ad = drift["area_drift"].to_numpy()
    pdr = drift["perimeter_drift"].to_numpy()
    n_in = np.asarray(run.n_inside, dtype=np.float64)
    exchange_rate, net_rate = exchange_rates(run)
    return {
        "area_drift_max": float(np.nanmax(np.abs(ad))) if np.isfinite(ad).any() else _NAN,
        "area_drift_end": float(ad[-1]) if run.n_frames else _NAN,
        "perimeter_drift_max": float(np.nanmax(np.abs(pdr))) if np.isfinite(pdr).any() else _NAN,
        "n_inside_mean": float(np.nanmean(n_in)) if np.isfinite(n_in).any() else _NAN,
        "exchange_rate": exchange_rate,
        "n_inside_net_rate": net_rate,
    }


def _flow_scalars(flow: dict[str, float]) -> dict[str, Any]:
    """The flow estimates that enter the scalar table."""
    keys = ("flux_Q", "rho_fluid", "eta_app", "Re", "Ca_R", "Ca_eta", "K_s", "Ma")
    return {
        **{k: flow[k] for k in keys},
        "inlet_height": flow.get("h_inlet", _NAN),
        "T_mean": flow["T_mean"],
        "T_core": flow["T_core"],
        "T_spin": flow["T_spin"],
    }


def _steady_span(cx: np.ndarray, r: np.ndarray, R0: float) -> tuple[float, float]:
    """[r1, r4] clipped to the travelled range (the quick study stops before r4); an empty span
    (hi <= lo) when less than 2 R0 of it was travelled."""
    if cx.size == 0 or not np.isfinite(cx).any():
        return _NAN, _NAN
    lo = max(float(r[1]), float(np.nanmin(cx[: max(1, cx.size // 20)])))
    hi = min(float(r[4]), float(np.nanmax(cx)))
    return (lo, hi) if hi - lo >= 2.0 * R0 else (_NAN, _NAN)


def _pick(ws: WindowedStrain, i: int) -> WindowedStrain:
    """Window ``i`` of ``ws`` as a one-window :class:`WindowedStrain`."""
    sl = slice(i, i + 1)
    return WindowedStrain(
        centres=ws.centres[sl],
        n_frames=ws.n_frames[sl],
        mean_length=ws.mean_length[sl],
        strain=ws.strain[sl],
        avg_positive=ws.avg_positive[sl],
        mean_positive=ws.mean_positive[sl],
        frac_positive=ws.frac_positive[sl],
        max_strain=ws.max_strain[sl],
        min_strain=ws.min_strain[sl],
        contour=ws.contour[sl],
        centroid=ws.centroid[sl],
        l0=ws.l0,
        window=ws.window,
        front_anchored=ws.front_anchored,
        anchor=ws.anchor,
        frames=ws.frames[sl],
    )


def _taylor_dxy(contours: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Taylor deformation D and D_xy (physics.md §6.4 items 2–3) of contours (W, Nc, 2)."""
    c = np.asarray(contours, dtype=np.float64)
    if c.size == 0:
        return np.empty(0), np.empty(0)
    q = c - c.mean(axis=1, keepdims=True)
    qn = np.roll(q, -1, axis=1)
    x0, y0, x1, y1 = q[..., 0], q[..., 1], qn[..., 0], qn[..., 1]
    cr = x0 * y1 - x1 * y0
    area = 0.5 * cr.sum(axis=1)
    cx = ((x0 + x1) * cr).sum(axis=1) / (6 * area)
    cy = ((y0 + y1) * cr).sum(axis=1) / (6 * area)
    # second moments about the bead mean, shifted to the area centroid (parallel axes)
    jxx = (cr * (x0 * x0 + x0 * x1 + x1 * x1)).sum(axis=1) / 12 - area * cx**2
    jyy = (cr * (y0 * y0 + y0 * y1 + y1 * y1)).sum(axis=1) / 12 - area * cy**2
    jxy = (cr * (x0 * y1 + 2 * x0 * y0 + 2 * x1 * y1 + x1 * y0)).sum(axis=1) / 24 - area * cx * cy
    tr, det = jxx + jyy, jxx * jyy - jxy**2
    disc = np.sqrt(np.maximum(0.25 * tr**2 - det, 0.0))
    lmax, lmin = 0.5 * tr + disc, np.maximum(0.5 * tr - disc, 0.0)
    a, b = np.sqrt(lmax), np.sqrt(lmin)
    lx = c[..., 0].max(axis=1) - c[..., 0].min(axis=1)
    ly = c[..., 1].max(axis=1) - c[..., 1].min(axis=1)
    return (a - b) / (a + b), (lx - ly) / (lx + ly)


def _metric(shape: dict[str, Any], key: str) -> float:
    m = shape.get("metrics")
    return float(m[key]) if m else _NAN


def _num(v: Any) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return _NAN


def _empty_series() -> pd.DataFrame:
    cols = [
        "x",
        "x_um",
        "time",
        "n_frames",
        "avg_positive",
        "mean_positive",
        "frac_positive",
        "max_strain",
        "min_strain",
        "mean_strain",
        "rho_paper",
        "rho_paper_extrapolated",
        "rho_bond_mean",
        "n_bonds_extrapolated",
        "taylor_D",
        "D_xy",
    ]
    return pd.DataFrame({c: pd.Series(dtype=float) for c in cols})
