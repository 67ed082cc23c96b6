"""The report's figures: equivalents of the paper's Figs. 4–14 plus speed and quality panels.

Every figure function takes a :class:`~mechanopore.report.data.Study` and returns a
:class:`FigureResult` (a matplotlib ``Figure`` built without pyplot — rendered by the Agg
canvas, no global backend state — a caption, and the DataFrames of every plotted series, which
the report writes as CSV).  A figure whose data are missing becomes a placeholder that says why.

Conventions: lengths in rc with a secondary axis (or a scale bar) in µm (1 rc = 0.5 µm); strains
in %; seed statistics are the mean and the Student-t 95 % CI (bands), see ``report.data``;
front-anchored bead numbering uses the angle rule (bead 1 nearest the +x ray from the centroid).
"""

from __future__ import annotations

import math
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from matplotlib.collections import LineCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

from mechanopore.analysis.pores import UNITS, pore_density
from mechanopore.analysis.transit import RC_UM, channel_height
from mechanopore.report.data import RunRecord, Study, aggregate_arrays, aggregate_series, mean_ci

__all__ = ["FIGURES", "FigureResult", "make_figures", "width_label"]

#: Layout engine of every figure ("constrained" looks best; see make_figures).
LAYOUT = "constrained"
REGION_NAMES = ("inlet", "converging", "constriction", "diverging", "outlet")
_PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#17becf")
_EVENT_TITLES = {"entry": "entry (x_c = r2)", "middle": "middle", "exit": "exit (rear passes r3)"}


@dataclass
class FigureResult:
    id: str
    title: str
    caption: str
    fig: Figure
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    available: bool = True


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------


def width_label(w: float) -> str:
    return f"W = {w:g} rc ({w * RC_UM:g} µm)"


def _colors(keys: list[float]) -> dict[float, str]:
    return {k: _PALETTE[i % len(_PALETTE)] for i, k in enumerate(keys)}


def _um_axes(ax, x: bool = True, y: bool = False) -> None:
    fwd = (lambda v: v * RC_UM, lambda v: v / RC_UM)
    if x:
        sec = ax.secondary_xaxis("top", functions=fwd)
        sec.set_xlabel("x (µm)", fontsize=8)
        sec.tick_params(labelsize=7)
    if y:
        sec = ax.secondary_yaxis("right", functions=fwd)
        sec.set_ylabel("y (µm)", fontsize=8)
        sec.tick_params(labelsize=7)


def _scale_bar(ax, length_rc: float | None = None, R0: float = 12.0) -> None:
    """A horizontal bar of a round length in µm (about 0.8 R0 unless given)."""
    if length_rc is None:
        um = min((1.0, 2.0, 2.5, 5.0, 10.0), key=lambda v: abs(v - 0.4 * R0))
        length_rc = um / RC_UM
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    xs = x0 + 0.06 * (x1 - x0)
    ys = y0 + 0.07 * (y1 - y0)
    ax.plot([xs, xs + length_rc], [ys, ys], color="k", lw=2.5, solid_capstyle="butt")
    ax.text(
        xs + 0.5 * length_rc,
        ys + 0.03 * (y1 - y0),
        f"{length_rc * RC_UM:g} µm",
        ha="center",
        va="bottom",
        fontsize=7,
    )


def _walls(ax, rec: RunRecord, zorder: float = 0.0) -> None:
    run = rec.run
    xs = np.unique(np.concatenate([run.wall_bottom[:, 0], run.wall_top[:, 0], [0.0, run.lx]]))
    yb, yt = channel_height(run.wall_bottom, run.wall_top, xs)
    lo = min(0.0, float(yb.min())) - 2.0
    hi = max(run.ly, float(yt.max())) + 2.0
    ax.fill_between(xs, lo, yb, color="0.82", lw=0, zorder=zorder)
    ax.fill_between(xs, yt, hi, color="0.82", lw=0, zorder=zorder)
    ax.plot(xs, yb, color="0.35", lw=0.8, zorder=zorder + 1)
    ax.plot(xs, yt, color="0.35", lw=0.8, zorder=zorder + 1)


def _regions(ax, rec: RunRecord | None, regions: np.ndarray | None = None, names: bool = True):
    r = np.asarray(regions if regions is not None else rec.run.regions, dtype=float)
    for v in r[1:5]:
        ax.axvline(v, color="0.5", ls="--", lw=0.7, zorder=0)
    if names:
        tr = ax.get_xaxis_transform()
        for a, b, n in zip(r[:-1], r[1:], REGION_NAMES, strict=True):
            ax.text(
                0.5 * (a + b),
                0.02,
                n,
                transform=tr,
                ha="center",
                va="bottom",
                fontsize=6,
                color="0.4",
            )


def _closed(c: np.ndarray) -> np.ndarray:
    return np.vstack([c, c[:1]])


def _placeholder(fid: str, title: str, reason: str) -> FigureResult:
    fig = Figure(figsize=(7, 2.2))
    ax = fig.add_subplot()
    ax.axis("off")
    ax.text(0.5, 0.6, title, ha="center", va="center", fontsize=11, weight="bold")
    ax.text(0.5, 0.3, f"not available: {reason}", ha="center", va="center", fontsize=9, wrap=True)
    return FigureResult(fid, title, f"Not available: {reason}", fig, {}, available=False)


def _first(recs: list[RunRecord]) -> RunRecord | None:
    return recs[0] if recs else None


def _tally(recs: list[RunRecord], key: str) -> tuple[str | None, str]:
    """(majority class, 'class (k/n)' text) of a shape key over seeds."""
    vals = [r.scalars.get(key) for r in recs]
    vals = [v for v in vals if v]
    if not vals:
        return None, "n/a"
    best = max(set(vals), key=vals.count)
    return best, f"{best} ({vals.count(best)}/{len(recs)})"


def _series_long(recs: list[RunRecord], cols: list[str], table: str = "strain_series"):
    parts = []
    for r in recs:
        df = r.metrics[table]
        if df.empty:
            continue
        sub = df[[c for c in ["x", "x_um", "time", *cols] if c in df]].copy()
        sub.insert(0, "seed", r.seed)
        sub.insert(0, "run", r.name)
        parts.append(sub)
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()


def _snap_frames(rec: RunRecord, n: int) -> np.ndarray:
    t = rec.run.time
    if t.size == 0:
        return np.empty(0, dtype=int)
    want = np.linspace(t[0], t[-1], n)
    return np.unique(np.clip(np.searchsorted(t, want), 0, t.size - 1))


# --------------------------------------------------------------------------------------------
# Fig. 4 — developed flow
# --------------------------------------------------------------------------------------------


def fig04_flow(study: Study) -> FigureResult:
    fid, title = "fig04_flow", "Fig. 4 — developed flow in the constricted channel"
    w = study.middle_width()
    recs = [r for r in (study.by_width(w) if w is not None else []) if r.run.flow]
    recs = recs or [r for r in study.complete("constriction") if r.run.flow]
    rec = _first(recs)
    if rec is None:
        return _placeholder(fid, title, "no constriction run with flow_fields.npz")
    fl = rec.run.flow
    x, y = np.asarray(fl["x"], float), np.asarray(fl["y"], float)
    vx = np.asarray(fl["vx"], float).reshape(-1, x.size, y.size)[0]
    vy = np.asarray(fl["vy"], float).reshape(-1, x.size, y.size)[0]
    dens = np.asarray(fl["density"], float).reshape(-1, x.size, y.size)[0]
    fig = Figure(figsize=(12, 4.6), layout=LAYOUT)
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    sx, sy = max(1, x.size // 60), max(1, y.size // 16)
    xx, yy = np.meshgrid(x[::sx], y[::sy], indexing="ij")
    u, v = vx[::sx, ::sy], vy[::sx, ::sy]
    sp = np.hypot(u, v)
    _walls(ax1, rec)
    q = ax1.quiver(xx, yy, u, v, sp, cmap="viridis", angles="xy", pivot="mid", width=0.0016)
    umax = float(np.nanmax(sp)) if np.isfinite(sp).any() else 1.0
    ax1.quiverkey(q, 0.93, 1.07, umax, f"{umax:.2g} rc/τ", labelpos="E", fontproperties={"size": 7})
    fig.colorbar(q, ax=ax1, label="|v| (rc/τ)", shrink=0.9)
    ax1.set_title(f"(a) time-averaged velocity vectors, {width_label(rec.width)}", fontsize=9)
    xe = np.concatenate([x - 0.5 * np.diff(x)[0], [x[-1] + 0.5 * np.diff(x)[0]]])
    ye = np.concatenate([y - 0.5 * np.diff(y)[0], [y[-1] + 0.5 * np.diff(y)[0]]])
    # bins whose centre is outside the fluid are masked; the colour range is set by the bins
    # that lie wholly inside (partial bins at the walls read low: part of their area is solid)
    wb, wt = rec.run.wall_bottom, rec.run.wall_top
    ybx, ytx = channel_height(wb, wt, x)
    hx, hy = 0.5 * np.diff(xe).mean(), 0.5 * np.diff(ye).mean()
    yb_lo, yt_lo = channel_height(wb, wt, x - hx)
    yb_hi, yt_hi = channel_height(wb, wt, x + hx)
    ybe, yte = np.maximum(yb_lo, yb_hi), np.minimum(yt_lo, yt_hi)
    inside = (y[None, :] > ybx[:, None]) & (y[None, :] < ytx[:, None])
    whole = (y[None, :] - hy >= ybe[:, None]) & (y[None, :] + hy <= yte[:, None])
    dmask = np.where(inside, dens, np.nan)
    core = dmask[whole & np.isfinite(dmask)]
    vmin, vmax = np.percentile(core, [1, 99]) if core.size else (None, None)
    pm = ax2.pcolormesh(
        xe, ye, dmask.T, cmap="magma", shading="flat", vmin=vmin, vmax=vmax, zorder=1
    )
    _walls(ax2, rec, zorder=2)
    fig.colorbar(pm, ax=ax2, label="number density (rc⁻²)", shrink=0.9)
    ax2.set_title("(b) density", fontsize=9)
    for ax in (ax1, ax2):
        ax.set_xlim(0, rec.run.lx)
        ax.set_ylim(-1, rec.run.ly + 1)
        ax.set_aspect("equal")
        ax.set_ylabel("y (rc)")
        _regions(ax, rec, names=False)
        _um_axes(ax, x=ax is ax1, y=True)
    ax2.set_xlabel("x (rc)")
    xg, yg = np.meshgrid(x, y, indexing="ij")
    table = pd.DataFrame(
        {
            "x": xg.ravel(),
            "y": yg.ravel(),
            "vx": vx.ravel(),
            "vy": vy.ravel(),
            "density": dens.ravel(),
        }
    )
    for k in ("temp_x", "temp_y", "spin", "temp_spin"):
        if k in fl:
            table[k] = np.asarray(fl[k], float).reshape(-1, x.size, y.size)[0].ravel()
    fs = rec.scalars
    cap = (
        f"Developed fluid-only flow (before the capsule is inserted) of run {rec.name} "
        f"({width_label(rec.width)}), binned on the simulation's field grid. (a) mean velocity "
        "vectors (every few bins), coloured by speed; (b) number density (bins cut by a wall read "
        "low since part of their area is solid; colour range from the bins wholly in the fluid). "
        "Walls grey; dashed lines "
        f"mark the region boundaries. Flux Q = {fs.get('flux_Q', math.nan):.3g} rc²/τ, apparent "
        f"viscosity η_app = {fs.get('eta_app', math.nan):.3g}, Re = {fs.get('Re', math.nan):.3g} "
        "(lubrication estimate, see Methods)."
    )
    return FigureResult(fid, title, cap, fig, {"fig04_flow_field": table})


# --------------------------------------------------------------------------------------------
# Fig. 5 — straight channel shapes vs body force
# --------------------------------------------------------------------------------------------


def _shape_contour(rec: RunRecord, key: str) -> np.ndarray | None:
    s = rec.metrics["shapes"].get(key) or {}
    c = s.get("contour")
    return None if c is None else np.asarray(c)


def fig05_straight_shapes(study: Study) -> FigureResult:
    fid, title = "fig05_straight_shapes", "Fig. 5 — capsule shapes in the straight channel"
    forces = [f for f in study.forces("straight")]
    if not forces:
        return _placeholder(fid, title, "no complete straight-channel runs")
    forces = forces[:6]
    fig = Figure(figsize=(2.6 * len(forces) + 0.4, 3.2), layout=LAYOUT)
    axes = np.atleast_1d(fig.subplots(1, len(forces)))
    rows = []
    for ax, f in zip(axes, forces, strict=True):
        recs = study.by_force(f)
        _, tally = _tally(recs, "shape_steady")
        for i, r in enumerate(recs):
            c = _shape_contour(r, "steady")
            if c is None:
                c = _shape_contour(r, "end")
            if c is None:
                continue
            c = c - c.mean(axis=0)
            ax.plot(*_closed(c).T, color="C0" if i == 0 else "0.6", lw=1.6 if i == 0 else 0.8)
            ax.plot(c[0, 0], c[0, 1], "o", color="k", ms=3)
            rows += [
                {
                    "body_force": f,
                    "run": r.name,
                    "seed": r.seed,
                    "class": r.scalars.get("shape_steady"),
                    "bead": k + 1,
                    "x": p[0],
                    "y": p[1],
                }
                for k, p in enumerate(c)
            ]
        car = recs[0].scalars.get("Ca_R", math.nan) if recs else math.nan
        ax.set_title(f"f = {f:g} (Ca_R = {car:.2g})\n{tally}", fontsize=9)
        r0 = recs[0].run.R0 if recs else 12.0
        ax.set_aspect("equal")
        ax.set_xlim(-1.7 * r0, 1.7 * r0)
        ax.set_ylim(-1.4 * r0, 1.4 * r0)
        ax.set_xticks([])
        ax.set_yticks([])
        _scale_bar(ax, R0=r0)
    cap = (
        "Steady capsule shapes in the straight channel (H = 40 rc) for each body force: the "
        "front-anchored contour averaged over the whole transit between r1 and r4 (coloured: first "
        "seed; grey: other seeds; dot: bead 1, the front), with the automatic class (§6.4) and how "
        "many seeds share it. Flow is to the right. Paper: circular (f = 0.04), egg (0.08), "
        "triangular (0.2), arrowhead/bullet (0.5)."
    )
    return FigureResult(fid, title, cap, fig, {"fig05_straight_shapes": pd.DataFrame(rows)})


# --------------------------------------------------------------------------------------------
# Fig. 6 — straight channel snapshots and speed
# --------------------------------------------------------------------------------------------


def _snapshots(ax, rec: RunRecord, n: int) -> list[dict]:
    idx = _snap_frames(rec, n)
    t = rec.run.time
    cmap = _viridis()
    norm = Normalize(t[idx[0]], t[idx[-1]]) if idx.size else Normalize(0, 1)
    rows = []
    for i in idx:
        c = rec.run.beads[i]
        ax.plot(*_closed(c).T, color=cmap(norm(t[i])), lw=1.0)
        rows += [
            {"run": rec.name, "time": t[i], "frame": int(i), "bead": k + 1, "x": p[0], "y": p[1]}
            for k, p in enumerate(c)
        ]
    return rows


def _viridis():
    from matplotlib import colormaps

    return colormaps["viridis"]


def fig06_straight_snapshots(study: Study) -> FigureResult:
    fid, title = "fig06_straight_snapshots", "Fig. 6 — straight channel: snapshots and speed"
    f = study.nearest_force(0.06)
    if f is None:
        fs = study.forces("straight")
        f = fs[len(fs) // 2] if fs else None
    if f is None:
        return _placeholder(fid, title, "no complete straight-channel runs")
    recs = study.by_force(f)
    rec = recs[0]
    fig = Figure(figsize=(12, 5.6), layout=LAYOUT)
    ax1, ax2 = fig.subplots(2, 1, height_ratios=[1.1, 1])
    _walls(ax1, rec)
    snaps = _snapshots(ax1, rec, 9)
    dt_snap = (rec.run.time[-1] - rec.run.time[0]) / 8 if rec.run.n_frames else math.nan
    ax1.set_xlim(0, rec.run.lx)
    ax1.set_ylim(-1, rec.run.ly + 1)
    ax1.set_aspect("equal")
    ax1.set_xlabel("x (rc)")
    ax1.set_ylabel("y (rc)")
    _um_axes(ax1, x=True, y=True)
    ax1.set_title(
        f"(a) run {rec.name}, f = {f:g}: snapshots every {dt_snap:.3g} τ (colour: time)", fontsize=9
    )
    rows = []
    for i, r in enumerate(recs):
        sp = r.metrics["speed"]
        ax2.plot(
            sp["time"],
            sp["speed"],
            lw=0.9,
            color=_PALETTE[i % len(_PALETTE)],
            label=f"seed {r.seed}",
        )
        d = sp.copy()
        d.insert(0, "run", r.name)
        rows.append(d)
    cv = mean_ci([r.scalars.get("speed_cv") for r in recs])
    tr = mean_ci([r.scalars.get("speed_trend") for r in recs])
    um = mean_ci([r.scalars.get("u_transit") for r in recs])
    if math.isfinite(um.mean):
        ax2.axhline(um.mean, color="k", ls="--", lw=0.8, label="mean transit speed")
        ax2.axhspan(0.95 * um.mean, 1.05 * um.mean, color="0.85", zorder=0, label="±5 %")
    ax2.set_xlabel("t (τ)")
    ax2.set_ylabel("centroid speed (rc/τ)")
    ax2.legend(fontsize=7, ncol=4, loc="lower right")
    ax2.set_title(
        f"(b) speed vs time; CV of 10-rc segment speeds {cv.text(100, '%')}, "
        f"trend over the transit {tr.text(100, '%')}",
        fontsize=9,
    )
    cap = (
        f"Capsule in the straight channel at f = {f:g}. (a) instantaneous contours at equal time "
        "intervals (equal spacing = constant speed). (b) centroid speed (finite difference over a "
        "sliding time window) for each seed; the constant-speed check uses first-passage speeds "
        "of 10-rc segments between r1 and r4 (coefficient of variation and relative linear trend)."
    )
    tables = {
        "fig06_snapshots": pd.DataFrame(snaps),
        "fig06_speed": pd.concat(rows, ignore_index=True) if rows else pd.DataFrame(),
    }
    return FigureResult(fid, title, cap, fig, tables)


# --------------------------------------------------------------------------------------------
# Fig. 7 — constricted channel snapshots
# --------------------------------------------------------------------------------------------


def fig07_constricted_snapshots(study: Study) -> FigureResult:
    fid, title = "fig07_constricted_snapshots", "Fig. 7 — snapshots in the constricted channel"
    widths = study.widths()
    if not widths:
        return _placeholder(fid, title, "no complete constriction runs")
    fig = Figure(figsize=(12, 2.0 * len(widths) + 0.5), layout=LAYOUT)
    axes = np.atleast_1d(fig.subplots(len(widths), 1, sharex=True))
    rows = []
    for ax, w in zip(axes, widths, strict=True):
        rec = study.by_width(w)[0]
        _walls(ax, rec)
        rows += [dict(d, width=w) for d in _snapshots(ax, rec, 12)]
        t = rec.run.time
        dts = (t[-1] - t[0]) / 11 if t.size else math.nan
        ax.set_title(f"{width_label(w)}, run {rec.name}: snapshots every {dts:.3g} τ", fontsize=9)
        ax.set_xlim(0, rec.run.lx)
        ax.set_ylim(-1, rec.run.ly + 1)
        ax.set_aspect("equal")
        ax.set_ylabel("y (rc)")
        _regions(ax, rec, names=False)
        _um_axes(ax, x=ax is axes[0], y=True)
    axes[-1].set_xlabel("x (rc)")
    cap = (
        "Instantaneous capsule contours at equal time intervals (colour: time, early = dark) for "
        "the first seed of each width. Close spacing = slow capsule (paper: close together at the "
        "entry of the narrow section, wider at the exit)."
    )
    return FigureResult(fid, title, cap, fig, {"fig07_snapshots": pd.DataFrame(rows)})


# --------------------------------------------------------------------------------------------
# Fig. 8 — strain-coloured capsules at the entry
# --------------------------------------------------------------------------------------------


def _strain_line(ax, contour: np.ndarray, eps: np.ndarray, norm, cmap, lw: float = 3.0):
    c = np.asarray(contour)
    seg = np.stack([c, np.roll(c, -1, axis=0)], axis=1)
    lc = LineCollection(seg, cmap=cmap, norm=norm, linewidths=lw, zorder=3)
    lc.set_array(np.asarray(eps) * 100.0)
    ax.add_collection(lc)
    return lc


def fig08_entry_strain(study: Study) -> FigureResult:
    fid, title = "fig08_entry_strain", "Fig. 8 — membrane strain at the constriction entry"
    widths = study.widths()
    picks = []
    for w in widths:
        recs = [r for r in study.by_width(w) if _shape_contour(r, "entry") is not None]
        if recs:
            picks.append((w, recs[0]))
    if not picks:
        return _placeholder(fid, title, "no run reached the constriction entry")
    from matplotlib import colormaps

    vmax = max(
        float(np.nanmax(np.abs(r.metrics["event_strain"]["entry"]))) * 100.0 for _, r in picks
    )
    vmax = max(vmax, 1.0)
    norm, cmap = Normalize(-vmax, vmax), colormaps["RdBu_r"]
    fig = Figure(figsize=(4.0 * len(picks) + 1.0, 2.9), layout=LAYOUT)
    axes = np.atleast_1d(fig.subplots(1, len(picks)))
    rows = []
    lc = None
    for ax, (w, r) in zip(axes, picks, strict=True):
        c = _shape_contour(r, "entry")
        eps = r.metrics["event_strain"]["entry"]
        _walls(ax, r)
        lc = _strain_line(ax, c, eps, norm, cmap)
        nc = c.shape[0]
        for k in (0, nc // 4, nc // 2, 3 * nc // 4):
            ax.plot(*c[k], "o", color="k", ms=2.5, zorder=4)
            ax.annotate(str(k + 1), c[k], textcoords="offset points", xytext=(3, 3), fontsize=7)
        cx = float(c[:, 0].mean())
        ax.set_xlim(cx - 2.7 * r.run.R0, cx + 2.7 * r.run.R0)
        ax.set_ylim(-1, r.run.ly + 1)
        ax.set_aspect("equal")
        ax.set_xlabel("x (rc)")
        _um_axes(ax, x=True, y=ax is axes[-1])
        ax.set_title(
            f"{width_label(w)} — run {r.name}\nε̄₊ = {100 * r.scalars['eps_pos_entry']:.2f} %,"
            f" max ε = {100 * r.scalars['max_strain_entry']:.2f} %",
            fontsize=8,
        )
        rows += [
            {
                "width": w,
                "run": r.name,
                "seed": r.seed,
                "bead": k + 1,
                "x": p[0],
                "y": p[1],
                "bond_strain": float(e),
            }
            for k, (p, e) in enumerate(zip(c, eps, strict=True))
        ]
    axes[0].set_ylabel("y (rc)")
    fig.colorbar(lc, ax=list(axes), label="bond strain ε (%)", shrink=0.85)
    cap = (
        "Window-averaged, front-anchored membrane contour at the constriction entry (centroid at "
        "r2, window of 2 rc of centroid travel) for the first seed of each width, each bond "
        "coloured by its time-averaged strain ε = (l̄ − l0_q)/l0_q (red: stretched, blue: "
        "compressed; common colour scale). Bead numbers 1, 21, 41, 61 show the numbering "
        "(1 = front, counter-clockwise)."
    )
    return FigureResult(fid, title, cap, fig, {"fig08_entry_contours": pd.DataFrame(rows)})


# --------------------------------------------------------------------------------------------
# Fig. 9 — strain vs bead index at the entry
# --------------------------------------------------------------------------------------------


def fig09_strain_vs_index(study: Study) -> FigureResult:
    fid, title = "fig09_strain_vs_index", "Fig. 9 — strain around the capsule at the entry"
    widths = study.widths()
    if not widths:
        return _placeholder(fid, title, "no complete constriction runs")
    cols = _colors(widths)
    fig = Figure(figsize=(8.5, 4.2), layout=LAYOUT)
    ax = fig.add_subplot()
    aggs, runs = [], []
    nc = 0
    for w in widths:
        recs = study.by_width(w)
        arrs = [r.metrics["entry_strain"] for r in recs]
        agg = aggregate_arrays(arrs)
        if agg.empty:
            continue
        nc = max(nc, len(agg))
        ax.plot(
            agg["index"],
            100 * agg["mean"],
            color=cols[w],
            lw=1.6,
            label=f"{width_label(w)} (n={int(agg['n'].max())})",
        )
        ax.fill_between(
            agg["index"], 100 * agg["lo"], 100 * agg["hi"], color=cols[w], alpha=0.2, lw=0
        )
        for r, a in zip(recs, arrs, strict=True):
            ax.plot(np.arange(1, a.size + 1), 100 * a, color=cols[w], lw=0.5, alpha=0.35)
            runs.append(
                pd.DataFrame(
                    {
                        "width": w,
                        "run": r.name,
                        "seed": r.seed,
                        "bead_index": np.arange(1, a.size + 1),
                        "strain": a,
                    }
                )
            )
        aggs.append(agg.assign(width=w))
    if not aggs:
        return _placeholder(fid, title, "no run reached the constriction entry")
    ax.axhline(0, color="k", lw=0.6)
    for k, name in (
        (1, "front"),
        (nc // 4 + 1, "top"),
        (nc // 2 + 1, "rear"),
        (3 * nc // 4 + 1, "bottom"),
        (nc, "front"),
    ):
        ax.axvline(k, color="0.7", lw=0.5, ls=":")
        ax.text(k, 1.01, name, transform=ax.get_xaxis_transform(), ha="center", fontsize=7)
    ax.set_xlim(1, nc)
    ax.set_xlabel("front-anchored bead index i (1 = front, counter-clockwise; bond i joins i, i+1)")
    ax.set_ylabel("bond strain ε (%)")
    ax.legend(fontsize=8)
    cap = (
        "Time-averaged bond strain around the membrane at the constriction entry vs the "
        "front-anchored bead index, for each width: seed mean (thick), 95 % CI band over seeds "
        "(Student t; no band with one seed), individual seeds (thin). Paper: negative at the front "
        "and rear, positive at top and bottom, largest positive strain for W = 12."
    )
    tables = {
        "fig09_strain_vs_index": pd.concat(aggs, ignore_index=True),
        "fig09_strain_vs_index_runs": pd.concat(runs, ignore_index=True),
    }
    return FigureResult(fid, title, cap, fig, tables)


# --------------------------------------------------------------------------------------------
# Fig. 10 — shapes at entry, middle, exit
# --------------------------------------------------------------------------------------------


def fig10_shapes_events(study: Study) -> FigureResult:
    fid, title = "fig10_shapes_events", "Fig. 10 — shape evolution through the constriction"
    widths = study.widths()
    if not widths:
        return _placeholder(fid, title, "no complete constriction runs")
    events = ("entry", "middle", "exit")
    fig = Figure(figsize=(3.6 * len(widths) + 0.4, 7.4), layout=LAYOUT)
    axes = np.asarray(fig.subplots(len(events), len(widths), squeeze=False))
    rows, classes = [], []
    for j, w in enumerate(widths):
        recs = study.by_width(w)
        for i, ev in enumerate(events):
            ax = axes[i, j]
            _, tally = _tally(recs, f"shape_{ev}")
            rec = next((r for r in recs if _shape_contour(r, ev) is not None), None)
            for r in recs:
                classes.append(
                    {
                        "width": w,
                        "event": ev,
                        "run": r.name,
                        "seed": r.seed,
                        "class": r.scalars.get(f"shape_{ev}"),
                    }
                )
            if rec is None:
                ax.axis("off")
                ax.set_title(f"{width_label(w)}\n{ev}: not reached", fontsize=8)
                continue
            c = _shape_contour(rec, ev)
            _walls(ax, rec)
            ax.fill(*_closed(c).T, color="#f4a582", alpha=0.6, zorder=2)
            ax.plot(*_closed(c).T, color="#b2182b", lw=1.2, zorder=3)
            cx = float(c[:, 0].mean())
            ax.set_xlim(cx - 2.5 * rec.run.R0, cx + 2.5 * rec.run.R0)
            ax.set_ylim(-1, rec.run.ly + 1)
            ax.set_aspect("equal")
            ax.tick_params(labelsize=7)
            _scale_bar(ax, R0=rec.run.R0)
            head = f"{width_label(w)}\n" if i == 0 else ""
            ax.set_title(f"{head}{_EVENT_TITLES[ev]}: {tally}", fontsize=8)
            rows += [
                {
                    "width": w,
                    "event": ev,
                    "run": rec.name,
                    "seed": rec.seed,
                    "bead": k + 1,
                    "x": p[0],
                    "y": p[1],
                }
                for k, p in enumerate(c)
            ]
    cap = (
        "Window-averaged front-anchored contours (first seed) at the entry (centroid at r2), the "
        "middle of the constriction and the exit (rear passes r3), one column per width, with the "
        "automatic shape class and the number of seeds that share it. Paper: W = 8 exits as a "
        "parachute, W = 12 as a mushroom, W = 16 as a bullet."
    )
    tables = {
        "fig10_shape_contours": pd.DataFrame(rows),
        "fig10_shape_classes": pd.DataFrame(classes),
    }
    return FigureResult(fid, title, cap, fig, tables)


# --------------------------------------------------------------------------------------------
# Figs. 11, 13, 14, 15 — series along the channel
# --------------------------------------------------------------------------------------------


def _series_figure(
    study: Study,
    fid: str,
    title: str,
    column: str,
    ylabel: str,
    scale: float,
    caption: str,
    table: str = "strain_series",
    extra: str | None = None,
    extra_label: str = "",
) -> FigureResult:
    widths = study.widths()
    if not widths:
        return _placeholder(fid, title, "no complete constriction runs")
    cols = _colors(widths)
    fig = Figure(figsize=(10, 4.4), layout=LAYOUT)
    ax = fig.add_subplot()
    aggs = []
    longs = []
    for w in widths:
        recs = study.by_width(w)
        agg = aggregate_series(recs, column, table=table)
        if agg.empty:
            continue
        n = int(agg["n"].max())
        ax.plot(
            agg["x"], scale * agg["mean"], color=cols[w], lw=1.4, label=f"{width_label(w)} (n={n})"
        )
        ax.fill_between(
            agg["x"], scale * agg["lo"], scale * agg["hi"], color=cols[w], alpha=0.2, lw=0
        )
        aggs.append(agg.assign(width=w, quantity=column))
        if extra:
            ag2 = aggregate_series(recs, extra, table=table)
            if not ag2.empty:
                ax.plot(ag2["x"], scale * ag2["mean"], color=cols[w], lw=0.9, ls="--")
                aggs.append(ag2.assign(width=w, quantity=extra))
        lg = _series_long(recs, [column] + ([extra] if extra else []), table=table)
        if not lg.empty:
            longs.append(lg.assign(width=w))
        if column == "rho_paper":
            for r in recs:
                df = r.metrics[table]
                ex = df[df["rho_paper_extrapolated"].astype(bool)]
                if len(ex):
                    ax.plot(ex["x"], ex["rho_paper"], "x", color=cols[w], ms=4)
    f = study.nearest_force(0.06)
    if f is not None:
        ref = aggregate_series(study.by_force(f), column, table=table)
        if not ref.empty:
            ax.plot(
                ref["x"],
                scale * ref["mean"],
                color="0.55",
                lw=0.8,
                ls=":",
                label=f"straight channel, f = {f:g} (reference)",
            )
            aggs.append(ref.assign(width=math.nan, quantity=column))
    rec0 = study.by_width(widths[0])[0]
    _regions(ax, rec0)
    ax.set_xlim(0, rec0.run.lx)
    ax.set_xlabel("capsule centroid x (rc)")
    ax.set_ylabel(ylabel)
    _um_axes(ax)
    handles, labels = ax.get_legend_handles_labels()
    if extra:
        from matplotlib.lines import Line2D

        handles.append(Line2D([], [], color="0.3", ls="--", lw=0.9))
        labels.append(extra_label)
    ax.legend(handles, labels, fontsize=7, loc="upper left")
    tables = {f"{fid}": pd.concat(aggs, ignore_index=True) if aggs else pd.DataFrame()}
    if longs:
        tables[f"{fid}_runs"] = pd.concat(longs, ignore_index=True)
    return FigureResult(fid, title, caption, fig, tables)


def fig11_avg_positive_strain(study: Study) -> FigureResult:
    return _series_figure(
        study,
        "fig11_avg_positive_strain",
        "Fig. 11 — average positive strain along the channel",
        "avg_positive",
        "ε̄₊ = ⟨max(ε, 0)⟩ (%)",
        100.0,
        "Average positive strain ε̄₊ = (1/Nc) Σ max(ε_k, 0) of the window-averaged bond strains "
        "(windows of 2 rc of centroid travel) vs the capsule centroid position: seed mean and 95 % "
        "CI band; dashed: the conditional mean over stretched bonds only. Region boundaries dashed "
        "grey; dotted grey: straight channel at the same body force. Paper: highest for W = 12, "
        "maintained over a longer part of the channel for the wider constrictions.",
        extra="mean_positive",
        extra_label="conditional mean (stretched bonds)",
    )


def fig13_pore_density(study: Study) -> FigureResult:
    return _series_figure(
        study,
        "fig13_pore_density",
        "Fig. 13 — pore density along the channel",
        "rho_paper",
        f"ρ_p ({UNITS})",
        1.0,
        "Pore density ρ_p(ε̄₊) from the paper's piecewise-linear fit to Braakman et al. (2014) "
        "(the paper's metric: the fit applied to the average positive strain, in %), seed mean "
        "and 95 % CI; dashed: the mean of the bond-resolved ρ_p(ε_k) (extension; identical to "
        "the paper metric while no bond exceeds 10 %, since the map is linear there and "
        "compression maps to the 0 % value); × marks windows with ε̄₊ > 20 % (extrapolated, "
        "clamped at 68). Units inferred (physics.md §6.3).",
        extra="rho_bond_mean",
        extra_label="bond-resolved mean ρ_p(ε_k)",
    )


def fig14_max_strain(study: Study) -> FigureResult:
    return _series_figure(
        study,
        "fig14_max_strain",
        "Fig. 14 — maximum strain along the channel",
        "max_strain",
        "max_k ε_k (%)",
        100.0,
        "Largest window-averaged bond strain vs the capsule centroid position: seed mean and 95 % "
        "CI band.",
    )


def fig15_speed(study: Study) -> FigureResult:
    return _series_figure(
        study,
        "fig15_speed",
        "Capsule speed along the channel",
        "speed",
        "centroid speed (rc/τ)",
        1.0,
        "Capsule centroid speed vs position (first-passage speed Δx/Δt over 2-rc bins): seed "
        "mean and 95 % CI. Paper: slowest when entering the constriction, fastest at the exit.",
        table="speed_vs_x",
    )


# --------------------------------------------------------------------------------------------
# Fig. 12 — pore-density fit
# --------------------------------------------------------------------------------------------


def fig12_pore_fit(study: Study) -> FigureResult:
    fid, title = "fig12_pore_fit", "Fig. 12 — pore density vs strain (Braakman fit)"
    eps = np.linspace(-2.0, 25.0, 541)
    clamp = pore_density(eps, percent=True).values
    linear = pore_density(eps, percent=True, out_of_range="linear").values
    fig = Figure(figsize=(7.5, 4.4), layout=LAYOUT)
    ax = fig.add_subplot()
    ax.axvspan(-2, 0, color="0.92", lw=0)
    ax.axvspan(20, 25, color="#fde0dd", lw=0)
    ax.plot(eps, clamp, color="k", lw=1.5, label="fit: 5.75ε + 6.5 (0–10 %), 0.4ε + 60 (10–20 %)")
    ax.plot(
        eps[eps > 20],
        linear[eps > 20],
        color="k",
        lw=1.0,
        ls=":",
        label="linear extension > 20 % (alternative)",
    )
    anchors = pd.DataFrame({"strain_pct": [0.0, 10.0, 20.0], "rho_p": [6.5, 64.0, 68.0]})
    ax.plot(
        anchors["strain_pct"],
        anchors["rho_p"],
        "s",
        color="#b2182b",
        ms=7,
        label="anchor points at the measured strains 0, 10, 20 %",
    )
    ax.text(-1.0, 40, "ε < 0:\nbaseline", fontsize=7, ha="center", color="0.4")
    ax.text(22.5, 20, "> 20 %:\nextrapolated\n(clamped)", fontsize=7, ha="center", color="#b2182b")
    obs = []
    widths = study.widths()
    cols = _colors(widths)
    for w in widths:
        s = mean_ci([r.scalars.get("eps_pos_peak") for r in study.by_width(w)])
        if s.n == 0:
            continue
        e = 100 * s.mean
        rho = pore_density(e, percent=True).values
        xerr = None if s.n < 2 else [[100 * s.half], [100 * s.half]]
        ax.errorbar(
            [e],
            [rho],
            xerr=xerr,
            fmt="o",
            color=cols[w],
            ms=5,
            capsize=3,
            label=f"peak ε̄₊, {width_label(w)}",
        )
        obs.append(
            {"width": w, "eps_pos_peak_pct": e, "ci_half_pct": 100 * s.half, "n": s.n, "rho_p": rho}
        )
    ax.set_xlim(-2, 25)
    ax.set_ylim(0, 75)
    ax.set_xlabel("strain ε (%)")
    ax.set_ylabel(f"ρ_p ({UNITS})")
    ax.legend(fontsize=7, loc="lower right")
    cap = (
        "The paper's piecewise-linear fit of the mean intracellular (I-) pore density of three "
        "Schlemm's canal cell lines vs equibiaxial strain (Braakman et al. 2014), with its values "
        "at the three measured strains; grey: compression (held at the 0 % value), pink: beyond "
        "the data (held at 68 and flagged). Dots: the peak ε̄₊ of our runs per width "
        "(mean ± 95 % CI). The model strain is uniaxial along the 2D contour, the experiment's "
        "equibiaxial; the map is applied one-to-one, as in the paper."
    )
    tables = {
        "fig12_pore_fit_curve": pd.DataFrame(
            {"strain_pct": eps, "rho_clamp": clamp, "rho_linear": linear}
        ),
        "fig12_pore_fit_anchors": anchors,
        "fig12_observed_peaks": pd.DataFrame(obs),
    }
    return FigureResult(fid, title, cap, fig, tables)


# --------------------------------------------------------------------------------------------
# Quality
# --------------------------------------------------------------------------------------------


def fig16_quality(study: Study) -> FigureResult:
    fid, title = "fig16_quality", "Quality: area, perimeter and interior fluid over time"
    recs = study.complete()
    if not recs:
        return _placeholder(fid, title, "no complete runs")
    fig = Figure(figsize=(10, 6.6), layout=LAYOUT)
    axes = fig.subplots(3, 1, sharex=False)
    parts = []
    ws = study.widths()
    cols = _colors(ws)
    for r in recs:
        d = r.metrics["drift"]
        col = cols.get(r.width, "0.5") if r.series == "constriction" else "0.6"
        lab = f"{r.name}"
        axes[0].plot(d["time"], 100 * d["area_drift"], color=col, lw=0.7, label=lab)
        axes[1].plot(d["time"], 100 * d["perimeter_drift"], color=col, lw=0.7)
        ok = d["n_inside"].notna()
        axes[2].plot(d["time"][ok], d["n_inside"][ok], color=col, lw=0.7)
        parts.append(d.assign(run=r.name, series=r.series))
    axes[0].set_ylabel("(A − A_q)/A_q (%)")
    axes[1].set_ylabel("(P − Nc l0_q)/(Nc l0_q) (%)")
    axes[2].set_ylabel("fluid particles inside")
    axes[2].set_xlabel("t (τ)")
    if len(recs) <= 16:
        axes[0].legend(fontsize=6, ncol=4)
    cap = (
        "Capsule area relative to the quiescent area, perimeter relative to Nc·l0_q, and the "
        "number of fluid particles inside the membrane, for every complete run (colour: width; "
        "grey: straight channel)."
    )
    return FigureResult(
        fid, title, cap, fig, {"fig16_quality": pd.concat(parts, ignore_index=True)}
    )


#: (id, function) in report order.
FIGURES: tuple[tuple[str, Callable[[Study], FigureResult]], ...] = (
    ("fig04_flow", fig04_flow),
    ("fig05_straight_shapes", fig05_straight_shapes),
    ("fig06_straight_snapshots", fig06_straight_snapshots),
    ("fig07_constricted_snapshots", fig07_constricted_snapshots),
    ("fig08_entry_strain", fig08_entry_strain),
    ("fig09_strain_vs_index", fig09_strain_vs_index),
    ("fig10_shapes_events", fig10_shapes_events),
    ("fig11_avg_positive_strain", fig11_avg_positive_strain),
    ("fig12_pore_fit", fig12_pore_fit),
    ("fig13_pore_density", fig13_pore_density),
    ("fig14_max_strain", fig14_max_strain),
    ("fig15_speed", fig15_speed),
    ("fig16_quality", fig16_quality),
)


def make_figures(study: Study) -> list[FigureResult]:
    """All figures; one that raises becomes a placeholder carrying the error (the report goes
    on)."""
    out = []
    for fid, fn in FIGURES:
        try:
            out.append(fn(study))
        except Exception as exc:  # report the failure in the figure itself
            tb = traceback.format_exception_only(type(exc), exc)[-1].strip()
            out.append(_placeholder(fid, fid, f"figure failed: {tb}"))
    return out
