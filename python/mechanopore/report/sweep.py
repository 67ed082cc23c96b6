"""Sweep results: ensemble statistics, the best design under a strain limit, an HTML report.

Statistics (:func:`aggregate`). For every parameter point and numeric metric, over the seeds
whose run completed (missing values dropped): mean x̄, sample standard deviation s
(ddof = 1) and the Student-t confidence interval

    x̄ ± t_{(1+c)/2, n-1} · s / √n        (c = 0.95 by default)

(:func:`mechanopore.report.data.mean_ci`, the study report's seed statistics). With one seed
the interval is undefined: it is NaN and the point's ``note`` says so. Text
metrics (e.g. ``exit_shape``) get the most common value and the fraction of seeds that agree.

Design choice (:func:`best_point`). Among the points whose strain satisfies the limit, the one
with the largest mean of the objective (``integrated_pore_density`` by default, else
``peak_pore_density``). The constraint is conservative by default: the *upper* bound of the
95 % confidence interval of ``peak_max_strain``, x̄ + t·s/√n, must not exceed ``max_strain``
(so a point whose strain is within the limit only by luck of the seeds is not chosen); where
the bound is undefined (one seed) the mean is used and the choice is flagged. With
``conservative=False`` the mean alone is compared. ``max_strain`` is in the units of the
``peak_max_strain`` column (a fraction: 0.2 = 20 %).

Report (:func:`build_sweep_report`): ``SWEEP_DIR/report.html``, one self-contained file (PNG
figures inlined as base64; the page style and HTML helpers of :mod:`mechanopore.report.html`):
each metric against the swept parameter with its 95 % band and the seeds' values (several
parameters: one line per combination of the others), the best value under the limit, failed
runs, and the table. The figures and the HTML table show the sweep's
``outputs``, or, when every metric is kept, the :data:`HEADLINE_METRICS` present (all numeric
metrics if none is); ``SWEEP_DIR/summary.csv`` has the statistics of every metric.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mechanopore.io.results import META_COLUMNS
from mechanopore.report.data import mean_ci
from mechanopore.report.html import _CSS, _e, figure_png, png_img, table_html

__all__ = [
    "CONFIDENCE",
    "HEADLINE_METRICS",
    "OBJECTIVES",
    "STRAIN_METRIC",
    "STRAIN_METRICS",
    "BestPoint",
    "aggregate",
    "best_point",
    "best_points",
    "build_sweep_report",
    "load_results",
    "metric_names",
    "parameter_names",
    "summary_rows",
    "t_interval",
]

CONFIDENCE = 0.95
#: Objectives tried in this order when none is named: integrated, then peak pore density
#: (the names of the sweep contract, then those of ``analysis.transit``'s ``scalars``).
OBJECTIVES = ("integrated_pore_density", "peak_pore_density", "rho_integral", "rho_peak")
#: Strain metrics tried in this order when none is named (the maximum bond strain's peak).
STRAIN_METRICS = ("peak_max_strain", "max_strain_peak")
STRAIN_METRIC = STRAIN_METRICS[0]
#: Metrics shown in the report's figures and table when the sweep keeps every metric
#: (``outputs`` not set): the sweep contract's names and ``analysis.transit``'s equivalents.
#: With none of them present, every numeric metric is shown. summary.csv always has all.
HEADLINE_METRICS = (
    "peak_avg_positive_strain",
    "avg_positive_strain_entry",
    "peak_max_strain",
    "pore_density_entry",
    "peak_pore_density",
    "integrated_pore_density",
    "transit_time",
    "exit_shape",
    "eps_pos_peak",
    "eps_pos_entry",
    "max_strain_peak",
    "rho_entry",
    "rho_peak",
    "rho_integral",
    "shape_exit",
)

#: Columns of results.csv that are neither parameters nor metrics.
_META = {*META_COLUMNS, "pid"}
#: Columns added by :func:`aggregate` besides the parameters and ``<metric>.<stat>``.
_AGG_COLUMNS = ("point", "n_runs", "n_complete", "n_failed", "note")


# ------------------------------------------------------------------------------ statistics


def t_interval(values: Sequence[float], confidence: float = CONFIDENCE) -> dict[str, float]:
    """Mean, standard deviation and Student-t interval of ``values`` (NaNs dropped).

    Returns ``{"mean", "std", "ci_half", "ci_low", "ci_high", "n"}``; with fewer than two
    values ``std`` and the interval are NaN (and with none, the mean too). The numbers are
    those of :func:`mechanopore.report.data.mean_ci` (values that are not finite numbers, such
    as None, NaN or ±inf, are dropped), here as a dict.
    """
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    stat = mean_ci(values, level=confidence)
    return {
        "mean": stat.mean,
        "std": stat.std,
        "ci_half": stat.half,
        "ci_low": stat.lo,
        "ci_high": stat.hi,
        "n": stat.n,
    }


def parameter_names(table: pd.DataFrame) -> list[str]:
    """The parameter columns of a results or summary table: dotted field paths
    (``channel.constriction_width``), i.e. columns with a dot that are not ``metric.stat``."""
    stats = (".mean", ".std", ".ci_half", ".ci_low", ".ci_high", ".n", ".mode", ".agreement")
    return [
        c for c in table.columns if "." in str(c) and c not in _META and not str(c).endswith(stats)
    ]


def metric_names(table: pd.DataFrame, params: Sequence[str] | None = None) -> list[str]:
    """The metric columns of a results table: everything but parameters and bookkeeping."""
    params = list(params) if params is not None else parameter_names(table)
    return [c for c in table.columns if c not in _META and c not in params]


def _is_numeric(col: pd.Series) -> bool:
    values = col.dropna()
    if values.empty:
        return True
    if pd.api.types.is_bool_dtype(values) or pd.api.types.is_numeric_dtype(values):
        return True
    converted = pd.to_numeric(values, errors="coerce")
    return bool(converted.notna().all())


def aggregate(
    table: pd.DataFrame,
    params: Sequence[str] | None = None,
    metrics: Sequence[str] | None = None,
    confidence: float = CONFIDENCE,
) -> pd.DataFrame:
    """One row per parameter point: counts and, per metric, ``<m>.mean``, ``<m>.std``,
    ``<m>.ci_low``, ``<m>.ci_high``, ``<m>.ci_half``, ``<m>.n`` (text metrics: ``<m>.mode``,
    ``<m>.agreement``).

    Only rows with ``status == "complete"`` enter the statistics (a table without a ``status``
    column counts every row). Columns ``n_runs``, ``n_complete``, ``n_failed`` count the rows
    of each point (``n_failed``: failed or incomplete); ``note`` flags points with one complete
    seed ("1 seed: no CI") or none.
    Points keep the order in which they first appear. ``DataFrame.attrs`` records the
    parameters, metrics and confidence level.

    Args:
        table: ``results.csv`` as a DataFrame (or any table with parameter and metric columns).
        params: the parameter columns (default: :func:`parameter_names`).
        metrics: the metric columns (default: :func:`metric_names`).
        confidence: confidence level of the intervals (default 0.95).
    """
    params = list(params) if params is not None else parameter_names(table)
    if not params:
        raise ValueError("no parameter columns: name them with params=[...] (dotted field paths)")
    missing = [p for p in params if p not in table.columns]
    if missing:
        raise ValueError(f"parameter column(s) {missing} not in the table")
    metrics = list(metrics) if metrics is not None else metric_names(table, params)
    table = table.reset_index(drop=True)
    status = table["status"] if "status" in table.columns else pd.Series("complete", table.index)
    numeric = {m: _is_numeric(table.loc[status == "complete", m]) for m in metrics}
    records = []
    for key, group in table.groupby(params, sort=False, dropna=False):
        key = key if isinstance(key, tuple) else (key,)
        rec: dict[str, Any] = dict(zip(params, key, strict=True))
        if "point" in group.columns:
            rec["point"] = group["point"].iloc[0]
        st = status.loc[group.index]
        done = group.loc[st == "complete"]
        rec["n_runs"] = len(group)
        rec["n_complete"] = len(done)
        # an incomplete run (a transit that reached its step limit) did not finish: counted
        # with the failed ones, as before the executor kept "incomplete" apart
        rec["n_failed"] = int(st.isin(("failed", "incomplete")).sum())
        if len(done) == 0:
            rec["note"] = "no complete runs"
        elif len(done) == 1:
            rec["note"] = "1 seed: no CI"
        else:
            rec["note"] = ""
        for m in metrics:
            if numeric[m]:
                values = pd.to_numeric(done[m], errors="coerce").astype(float).tolist()
                stats = t_interval(values, confidence)
                for name in ("mean", "std", "ci_low", "ci_high", "ci_half", "n"):
                    rec[f"{m}.{name}"] = stats[name]
            else:
                values = done[m].dropna().astype(str)
                if values.empty:
                    rec[f"{m}.mode"], rec[f"{m}.agreement"] = None, float("nan")
                else:
                    counts = values.value_counts()
                    rec[f"{m}.mode"] = counts.index[0]
                    rec[f"{m}.agreement"] = float(counts.iloc[0] / len(values))
        records.append(rec)
    out = pd.DataFrame.from_records(records)
    if "point" not in out.columns:
        out.insert(0, "point", range(len(out)))
    front = [*params, *[c for c in _AGG_COLUMNS if c in out.columns]]
    out = out[front + [c for c in out.columns if c not in front]]
    out.attrs = {
        "params": params,
        "metrics": metrics,
        "numeric_metrics": [m for m in metrics if numeric[m]],
        "confidence": confidence,
    }
    return out


def _is_aggregated(table: pd.DataFrame) -> bool:
    return "n_complete" in table.columns and any(str(c).endswith(".mean") for c in table.columns)


def _aggregated(table: pd.DataFrame, params: Sequence[str] | None) -> pd.DataFrame:
    if _is_aggregated(table):
        return table
    return aggregate(table, params=params)


def _params_of(agg: pd.DataFrame, params: Sequence[str] | None) -> list[str]:
    if params is not None:
        return list(params)
    return list(agg.attrs.get("params") or parameter_names(agg))


# ----------------------------------------------------------------------------- best design


@dataclass(frozen=True)
class BestPoint:
    """The chosen design point (see :func:`best_point`).

    Attributes:
        param, value: the design parameter and its best value.
        point: every parameter's value at that point.
        objective: the metric maximised; objective_mean and objective_ci its mean and interval.
        strain: the constrained metric; strain_mean its mean; strain_bound the value compared
            with ``max_strain`` (the CI upper bound, or the mean: see ``bound``).
        max_strain: the limit (``None``: unconstrained).
        bound: ``"ci_high"`` or ``"mean"``; n_seeds: complete seeds at the point;
        n_feasible / n_points: points within the limit / points with results;
        note: caveats (single seed, fallback objective).
    """

    param: str
    value: Any
    point: dict[str, Any]
    objective: str
    objective_mean: float
    objective_ci: tuple[float, float]
    strain: str
    strain_mean: float
    strain_bound: float
    max_strain: float | None
    bound: str
    n_seeds: int
    n_feasible: int
    n_points: int
    note: str = ""


def _objective_column(agg: pd.DataFrame, objective: str | None) -> tuple[str, str]:
    names = [objective] if objective else list(OBJECTIVES)
    for name in names:
        if f"{name}.mean" in agg.columns:
            note = ""
            if not objective and name != OBJECTIVES[0]:
                note = f"{OBJECTIVES[0]} not available; maximised {name}"
            return name, note
    available = sorted(str(c)[: -len(".mean")] for c in agg.columns if str(c).endswith(".mean"))
    raise ValueError(
        f"objective {' / '.join(names)} not in the table; numeric metrics: {available}"
    )


def _strain_column(agg: pd.DataFrame, strain: str | None, needed: bool) -> str:
    names = [strain] if strain else list(STRAIN_METRICS)
    for name in names:
        if f"{name}.mean" in agg.columns:
            return name
    if needed:
        raise ValueError(
            f"strain metric {' / '.join(names)} not in the table (needed for max_strain)"
        )
    return names[0]


def _candidates(
    agg: pd.DataFrame,
    param: str,
    max_strain: float | None,
    objective: str | None,
    strain: str | None,
    conservative: bool,
    fixed: Mapping[str, Any] | None,
    params: Sequence[str] | None,
) -> tuple[pd.DataFrame, str, str, str, list[str]]:
    params = _params_of(agg, params)
    if param not in params:
        raise ValueError(f"{param!r} is not a parameter of the sweep; parameters: {params}")
    if max_strain is not None and not (isinstance(max_strain, (int, float)) and max_strain > 0):
        raise ValueError(f"max_strain must be a positive number, got {max_strain!r}")
    obj, note = _objective_column(agg, objective)
    strain = _strain_column(agg, strain, needed=max_strain is not None)
    sel = agg
    for name, value in (fixed or {}).items():
        if name not in params:
            raise ValueError(f"fixed parameter {name!r} is not a parameter; parameters: {params}")
        sel = sel.loc[sel[name] == value]
    sel = sel.loc[np.isfinite(sel[f"{obj}.mean"].astype(float))].copy()
    if max_strain is not None:
        mean = sel[f"{strain}.mean"].astype(float)
        upper = sel[f"{strain}.ci_high"].astype(float)
        use_upper = conservative & np.isfinite(upper)
        sel["_bound"] = np.where(use_upper, upper, mean)
        sel["_bound_kind"] = np.where(use_upper, "ci_high", "mean")
        sel = sel.loc[np.isfinite(sel["_bound"])]
    else:
        sel["_bound"] = (
            sel[f"{strain}.mean"].astype(float) if f"{strain}.mean" in sel.columns else np.nan
        )
        sel["_bound_kind"] = "mean"
    return sel, obj, strain, note, params


def best_point(
    table: pd.DataFrame,
    param: str,
    max_strain: float | None,
    *,
    objective: str | None = None,
    strain: str | None = None,
    conservative: bool = True,
    fixed: Mapping[str, Any] | None = None,
    params: Sequence[str] | None = None,
) -> BestPoint | None:
    """The point maximising the mean objective subject to the strain limit.

    The constraint (module docstring): with ``conservative=True`` (default) the upper bound of
    the strain's confidence interval, ``<strain>.ci_high`` = mean + t·s/√n, must be
    ``<= max_strain``; where that bound is NaN (one seed) the mean is used and ``note`` says
    so; with ``conservative=False`` the mean is compared. ``max_strain=None`` means no limit.
    Ties in the objective go to the lower strain bound, then to the earlier point.

    Args:
        table: a results table (aggregated here) or the output of :func:`aggregate`.
        param: the design parameter whose best value is wanted (e.g.
            ``"channel.constriction_width"``).
        max_strain: limit on ``strain`` in that column's units, or ``None``.
        objective: metric to maximise (default: the first of :data:`OBJECTIVES` in the table,
            i.e. ``integrated_pore_density``, else ``peak_pore_density``, ...).
        strain: constrained metric (default: the first of :data:`STRAIN_METRICS` in the
            table, i.e. ``peak_max_strain``).
        conservative: compare the CI upper bound (True) or the mean (False).
        fixed: restrict to points with these values of other parameters.
        params: parameter columns, if they cannot be inferred.

    Returns:
        The :class:`BestPoint`, or ``None`` if no point satisfies the limit.
    """
    agg = _aggregated(table, params)
    sel, obj, strain, note, params = _candidates(
        agg, param, max_strain, objective, strain, conservative, fixed, params
    )
    n_points = len(sel)
    feasible = sel if max_strain is None else sel.loc[sel["_bound"] <= max_strain]
    if feasible.empty:
        return None
    bound_sort = feasible["_bound"].astype(float).fillna(np.inf)
    order = np.lexsort(
        (np.arange(len(feasible)), bound_sort.to_numpy(), -feasible[f"{obj}.mean"].to_numpy())
    )
    row = feasible.iloc[int(order[0])]
    notes = [note] if note else []
    if int(row.get("n_complete", 0)) == 1:
        notes.append("single seed: no confidence interval")
        if max_strain is not None and conservative:
            notes.append("strain limit checked on the mean")
    point = {p: _plain(row[p]) for p in params}
    return BestPoint(
        param=param,
        value=point[param],
        point=point,
        objective=obj,
        objective_mean=float(row[f"{obj}.mean"]),
        objective_ci=(
            float(row.get(f"{obj}.ci_low", np.nan)),
            float(row.get(f"{obj}.ci_high", np.nan)),
        ),
        strain=strain,
        strain_mean=float(row[f"{strain}.mean"]) if f"{strain}.mean" in row.index else np.nan,
        strain_bound=float(row["_bound"]),
        max_strain=None if max_strain is None else float(max_strain),
        bound=str(row["_bound_kind"]),
        n_seeds=int(row.get("n_complete", 0)),
        n_feasible=len(feasible),
        n_points=n_points,
        note="; ".join(notes),
    )


def best_points(
    table: pd.DataFrame,
    param: str,
    max_strain: float | None,
    **kwargs: Any,
) -> pd.DataFrame:
    """:func:`best_point` for every combination of the other parameters: one row each with
    those values, the best ``param`` value (NaN if none is feasible), objective and strain."""
    agg = _aggregated(table, kwargs.get("params"))
    params = _params_of(agg, kwargs.get("params"))
    others = [p for p in params if p != param]
    groups = [()] if not others else list(agg[others].drop_duplicates().itertuples(index=False))
    rows = []
    for values in groups:
        fixed = dict(zip(others, values, strict=True))
        best = best_point(agg, param, max_strain, fixed=fixed, **kwargs)
        rec: dict[str, Any] = {k: _plain(v) for k, v in fixed.items()}
        rec[param] = None if best is None else best.value
        for name in ("objective", "objective_mean", "strain_mean", "strain_bound", "n_seeds"):
            rec[name] = None if best is None else getattr(best, name)
        rec["note"] = "no point within the limit" if best is None else best.note
        rows.append(rec)
    return pd.DataFrame.from_records(rows)


def _plain(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    return value


# ---------------------------------------------------------------------------------- loading


def load_results(sweep_dir: str | os.PathLike) -> tuple[pd.DataFrame, dict[str, Any]]:
    """``(results table, sweep description)`` of a sweep folder (``results.csv`` and
    ``sweep.json``; the description is ``{}`` when ``sweep.json`` is missing)."""
    folder = Path(sweep_dir)
    csv = folder / "results.csv"
    if not csv.is_file():
        raise FileNotFoundError(
            f"no results.csv in {folder}: run `mechanopore sweep SWEEP.toml --out {folder}` first"
        )
    try:
        table = pd.read_csv(csv, keep_default_na=True)
    except pd.errors.EmptyDataError:
        table = pd.DataFrame()
    info: dict[str, Any] = {}
    meta = folder / "sweep.json"
    if meta.is_file():
        info = json.loads(meta.read_text(encoding="utf-8"))
    if "error" in table.columns:
        table["error"] = table["error"].astype(object).where(table["error"].notna(), "")
    return table, info


# ----------------------------------------------------------------------------------- report


def _fmt(value: Any, digits: int = 4) -> str:
    if value is None:
        return "–"
    if isinstance(value, (float, np.floating)):
        if not np.isfinite(value):
            return "–"
        return f"{value:.{digits}g}"
    return str(value)


def _shown_metrics(agg: pd.DataFrame, outputs: Sequence[str] | None) -> list[str]:
    metrics = list(agg.attrs["metrics"])
    if outputs:
        return [m for m in metrics if m in outputs]
    headline = [m for m in HEADLINE_METRICS if m in metrics]
    return headline or metrics


#: The sweep contract's names among :data:`HEADLINE_METRICS` (the rest are equivalents).
_CONTRACT_METRICS = HEADLINE_METRICS[:8]


def summary_rows(
    agg: pd.DataFrame,
    params: Sequence[str] | None = None,
    outputs: Sequence[str] | None = None,
) -> tuple[list[str], list[list[str]]]:
    """A compact per-point table for a terminal: the parameters, complete / total runs, and each
    headline metric as ``mean ± CI half-width`` (categorical ones as ``mode (agreement)``).

    With ``outputs`` set, those metrics; else the sweep contract's names present, or their
    ``analysis.transit`` equivalents, or every metric.
    """
    params = _params_of(agg, params)
    shown = _shown_metrics(agg, outputs)
    if not outputs:  # the contract's names alone where present (not their equivalents too)
        shown = [m for m in shown if m in _CONTRACT_METRICS] or shown
    headers = [*params, "runs", *shown]
    rows = []
    for _, r in agg.iterrows():
        row = [str(_plain(r[p])) for p in params]  # exact: nearby points must not look alike
        row.append(f"{int(r['n_complete'])}/{int(r['n_runs'])}")
        row.extend(_metric_cell(r, m, agg.columns, half_digits=2) for m in shown)
        rows.append(row)
    return headers, rows


def _metric_cell(r: pd.Series, m: str, columns: pd.Index, half_digits: int = 4) -> str:
    """One point's metric: ``mean ± CI half-width`` (the mean alone without an interval), or
    ``mode (agreement)`` for a categorical metric; "–" when there is no value."""
    if f"{m}.mean" in columns:
        cell = _fmt(r[f"{m}.mean"])
        half = r.get(f"{m}.ci_half")
        if half is not None and np.isfinite(half) and cell != "–":
            cell += f" ± {_fmt(half, half_digits)}"
        return cell
    if f"{m}.mode" in columns:
        cell = _fmt(r[f"{m}.mode"])
        agree = r.get(f"{m}.agreement")
        if cell != "–" and agree is not None and np.isfinite(agree):
            cell += f" ({agree:.0%})"
        return cell
    return "–"


def _x_param(agg: pd.DataFrame, params: list[str]) -> str:
    for p in params:
        if agg[p].nunique(dropna=False) > 1:
            return p
    return params[0]


def _positions(values: pd.Series) -> tuple[np.ndarray, list[str] | None]:
    numeric = pd.to_numeric(values, errors="coerce")
    if numeric.notna().all():
        return numeric.to_numpy(dtype=float), None
    labels = list(dict.fromkeys(values.astype(str)))
    return np.array([labels.index(str(v)) for v in values], dtype=float), labels


def _metric_figure(
    agg: pd.DataFrame,
    raw: pd.DataFrame,
    metric: str,
    xparam: str,
    others: list[str],
    confidence: float,
    limit: float | None,
    best: BestPoint | None,
    strain: str,
    xlabel: str | None = None,
) -> str:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.0))
    ax = fig.add_subplot(1, 1, 1)
    groups = [((), agg)] if not others else list(agg.groupby(others, sort=False, dropna=False))
    _, all_labels = _positions(agg[xparam])
    for color_index, (key, sub) in enumerate(groups):
        key = key if isinstance(key, tuple) else (key,)
        color = f"C{color_index % 10}"
        label = ", ".join(f"{p}={_fmt(v)}" for p, v in zip(others, key, strict=True)) or None
        sub = sub.copy()
        if all_labels is None:
            sub["_x"] = pd.to_numeric(sub[xparam]).astype(float)
        else:
            sub["_x"] = [all_labels.index(str(v)) for v in sub[xparam]]
        sub = sub.sort_values("_x")
        x = sub["_x"].to_numpy(dtype=float)
        mean = sub[f"{metric}.mean"].to_numpy(dtype=float)
        low = sub[f"{metric}.ci_low"].to_numpy(dtype=float)
        high = sub[f"{metric}.ci_high"].to_numpy(dtype=float)
        # points without complete runs are left out (no marker), the line joins the others
        ok = np.isfinite(mean)
        single = (sub["n_complete"].to_numpy() == 1) & ok
        ax.plot(x[ok], mean[ok], "-", color=color, label=label)
        ax.plot(x[ok & ~single], mean[ok & ~single], "o", color=color)
        if single.any():
            ax.plot(x[single], mean[single], "o", mfc="none", color=color)
        band = np.isfinite(low) & np.isfinite(high)
        if band.any():
            ax.fill_between(x[ok], low[ok], high[ok], where=band[ok], color=color, alpha=0.2, lw=0)
        # individual seeds
        if metric in raw.columns and xparam in raw.columns:
            done = raw
            if "status" in raw.columns:
                done = raw.loc[raw["status"] == "complete"]
            for p, v in zip(others, key, strict=True):
                done = done.loc[done[p] == v]
            y = pd.to_numeric(done[metric], errors="coerce").to_numpy(dtype=float)
            if all_labels is None:
                xs = pd.to_numeric(done[xparam], errors="coerce").to_numpy(dtype=float)
            else:
                xs = np.array([all_labels.index(str(v)) for v in done[xparam]], dtype=float)
            ax.plot(xs, y, ".", color=color, alpha=0.35, ms=5)
    if all_labels is not None:
        ax.set_xticks(range(len(all_labels)), all_labels, rotation=30, ha="right")
    if limit is not None and metric == strain:
        ax.axhline(limit, color="crimson", ls="--", lw=1.2, label=f"limit {limit:g}")
    if best is not None and metric == best.objective:
        bx = best.value if all_labels is None else all_labels.index(str(best.value))
        ax.plot(
            [bx],
            [best.objective_mean],
            "*",
            ms=16,
            color="gold",
            mec="k",
            zorder=5,
            label=f"best {best.param} = {_fmt(best.value)}",
        )
    ax.set_xlabel(xlabel or xparam)
    ax.set_ylabel(metric)
    ax.set_title(f"{metric}: mean and {confidence:.0%} CI over seeds", fontsize=10)
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    return figure_png(fig, dpi=110)


def _table_html(headers: Sequence[Any], rows: Sequence[Sequence[Any]], left: int = 0) -> str:
    """``rows`` as a table of the report's page style, every cell written by :func:`_fmt`; the
    first ``left`` columns left-aligned, the others right-aligned."""
    frame = pd.DataFrame(
        [[_fmt(v) for v in r] for r in rows], columns=[_fmt(h) for h in headers], dtype=object
    )
    return table_html(frame, max_rows=max(len(frame), 1), left=left)


def _best_html(
    best: BestPoint | None,
    agg: pd.DataFrame,
    xparam: str,
    limit: float | None,
    confidence: float,
    params: list[str],
    objective: str | None,
    strain: str,
    zipped: bool = False,
) -> str:
    level = f"{confidence:.0%}"
    if limit is None:
        head = (
            "<p>No strain limit given (set <code>max_strain</code> in the sweep file or pass "
            "<code>--max-strain X</code>); the best point by the objective alone:</p>"
        )
    else:
        head = (
            f"<p>Criterion: maximise the mean of the objective over the points whose "
            f"<code>{_e(strain)}</code> upper {level} confidence bound (mean + t·s/√n) is "
            f"&le; {limit:g} (the mean where only one seed completed).</p>"
        )
    if best is None:
        body = f"<p class='flag'>No point satisfies {_e(strain)} &le; {limit:g}."
        col = f"{strain}.ci_high"
        if col in agg.columns and agg[col].notna().any():
            i = agg[col].astype(float).idxmin()
            body += (
                f" The smallest upper bound is {_fmt(agg.loc[i, col])} at "
                f"{_e(xparam)} = {_e(_fmt(agg.loc[i, xparam]))}."
            )
        body += "</p>"
    else:
        lo, hi = best.objective_ci
        ci = f" ({level} CI {_fmt(lo)} – {_fmt(hi)})" if np.isfinite(lo) else ""
        strain_text = ""
        if np.isfinite(best.strain_mean):
            strain_text = (
                f"; {best.strain} mean {_fmt(best.strain_mean)}, "
                f"{'upper bound' if best.bound == 'ci_high' else 'mean'} "
                f"{_fmt(best.strain_bound)}"
            )
        point = ", ".join(f"{k} = {_fmt(v)}" for k, v in best.point.items() if k != best.param)
        note = f"<br><span class='flag'>{_e(best.note)}</span>" if best.note else ""
        body = (
            f"<div class='box'><b>Best {_e(best.param)} = "
            f"{_e(_fmt(best.value))}</b>"
            f"{(' (with ' + _e(point) + ')') if point else ''}: "
            f"{_e(best.objective)} = {_fmt(best.objective_mean)}{ci}"
            f"{_e(strain_text)}; {best.n_seeds} seed(s); {best.n_feasible} of "
            f"{best.n_points} points within the limit."
            f"{note}</div>"
        )
    extra = ""
    if len(params) > 1 and not zipped:
        table = best_points(agg, xparam, limit, objective=objective, strain=strain, params=params)
        extra = f"<p>Best {_e(xparam)} for each combination of the other parameters:</p>"
        extra += _table_html(list(table.columns), table.values.tolist(), left=len(params) - 1)
    return head + body + extra


def build_sweep_report(
    sweep_dir: str | os.PathLike,
    max_strain: float | None = None,
    *,
    confidence: float = CONFIDENCE,
    objective: str | None = None,
) -> Path:
    """Write ``sweep_dir/report.html`` (self-contained) and ``sweep_dir/summary.csv``.

    Args:
        sweep_dir: a folder written by :func:`mechanopore.studies.sweep.run_sweep`.
        max_strain: strain limit for the design choice (default: the sweep file's
            ``max_strain``; none: the best point by the objective alone).
        confidence: confidence level of the intervals and bands (default 0.95).
        objective: metric to maximise (default: the sweep file's ``objective``, i.e.
            ``integrated_pore_density``, falling back to ``peak_pore_density``).

    Returns:
        The path of ``report.html``.
    """
    folder = Path(sweep_dir)
    raw, info = load_results(folder)
    params = list(info.get("parameter_order") or parameter_names(raw))
    limit = max_strain if max_strain is not None else info.get("max_strain")
    if objective is None:
        objective = info.get("objective") or None
    strain_name = info.get("strain_metric") or None
    sections: list[str] = []
    title = "mechanopore sweep report"
    n_runs = int(info.get("n_runs") or len(raw))
    statuses = raw["status"].value_counts().to_dict() if "status" in raw.columns else {}
    complete = int(statuses.get("complete", 0))
    overview = [
        ["folder", str(folder.resolve())],
        ["sweep file", info.get("source") or "–"],
        ["base config", info.get("base") or "–"],
        ["mode", info.get("mode") or "–"],
        ["seeds", ", ".join(map(str, info.get("seeds") or [])) or "–"],
        [
            "runs",
            f"{complete} complete, {statuses.get('failed', 0)} failed, "
            f"{statuses.get('incomplete', 0)} incomplete, "
            f"{statuses.get('interrupted', 0)} interrupted, "
            f"{max(n_runs - len(raw), 0)} not run, of {n_runs}",
        ],
        ["strain limit", "–" if limit is None else f"{limit:g}"],
        ["confidence level", f"{confidence:.0%} (Student t over seeds)"],
    ]
    for name, values in (info.get("parameters") or {}).items():
        overview.append([f"parameter {name}", ", ".join(_fmt(v) for v in values)])
    if info.get("description"):
        overview.insert(0, ["description", info["description"]])
    sections.append("<h2>Sweep</h2>" + _table_html(["", ""], overview, left=2))

    agg = None
    if params and len(raw) and all(p in raw.columns for p in params):
        agg = aggregate(raw, params=params, confidence=confidence)
    summary_csv = folder / "summary.csv"
    from mechanopore.io.atomic import atomic_write_text

    if agg is not None:
        atomic_write_text(summary_csv, agg.to_csv(index=False))
    else:
        atomic_write_text(summary_csv, "")

    best = None
    if agg is not None and complete:
        xparam = _x_param(agg, params)
        # zipped parameters move together: one curve along the first, no per-combination split
        zipped = info.get("mode") == "zip"
        others = [] if zipped else [p for p in params if p != xparam]
        along = [p for p in params if p != xparam]
        xlabel = f"{xparam} (with {', '.join(along)})" if zipped and along else xparam
        shown = _shown_metrics(agg, info.get("outputs"))
        numeric = [
            m for m in shown if m in agg.attrs["numeric_metrics"] and agg[f"{m}.n"].sum() > 0
        ]
        strain = _strain_column(agg, strain_name, needed=False)
        try:
            best = best_point(agg, xparam, limit, objective=objective, strain=strain, params=params)
            sections.append(
                "<h2>Design choice</h2>"
                + _best_html(
                    best, agg, xparam, limit, confidence, params, objective, strain, zipped
                )
            )
        except ValueError as exc:
            sections.append(f"<h2>Design choice</h2><p class='flag'>{_e(str(exc))}</p>")
        figures = []
        for m in numeric:
            png = _metric_figure(
                agg, raw, m, xparam, others, confidence, limit, best, strain, xlabel
            )
            figures.append(f"<figure>{png_img(png, m)}</figure>")
        sections.append(
            f"<h2>Metrics vs {_e(xparam)}</h2>"
            f"<p class='small'>Line: mean over complete seeds; band: {confidence:.0%} CI; "
            "small dots: individual seeds; hollow markers: one seed (no CI).</p>" + "".join(figures)
        )
    else:
        sections.append("<h2>Design choice</h2><p class='flag'>No complete runs yet.</p>")

    if "status" in raw.columns:
        bad = raw.loc[raw["status"] != "complete"]
        if len(bad):
            sections.append(
                "<h2>Runs that did not complete</h2>"
                + _table_html(
                    ["run", "status", "error"],
                    bad[["run_id", "status", "error"]].values.tolist(),
                    left=3,
                )
                + "<p class='small'>Run the sweep again into the same folder to retry them; "
                "finished runs are not redone.</p>"
            )

    if agg is not None:
        metrics = _shown_metrics(agg, info.get("outputs"))
        headers = [*params, "seeds"] + list(metrics) + ["note"]
        rows = []
        for _, r in agg.iterrows():
            row = [_plain(r[p]) for p in params]
            row.append(f"{int(r['n_complete'])}/{int(r['n_runs'])}")
            row.extend(_metric_cell(r, m, agg.columns) for m in metrics)
            row.append(r["note"])
            rows.append(row)
        sections.append(
            f"<h2>Summary (mean ± {confidence:.0%} CI half-width)</h2>"
            + _table_html(headers, rows, left=len(params))
            + "<p class='small'>Also in summary.csv (every statistic) and results.csv "
            "(every run).</p>"
        )

    stamp = datetime.now(UTC).isoformat(timespec="seconds")
    page = (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        f"<title>{_e(title)}</title><style>{_CSS}</style></head><body>"
        f"<h1>{_e(title)}</h1><p class='small'>generated {stamp}</p>"
        + "".join(sections)
        + "</body></html>\n"
    )
    out = folder / "report.html"
    atomic_write_text(out, page)
    return out
