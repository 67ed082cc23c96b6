"""Study loading and seed statistics shared by the figures, the claims and the HTML.

Seed statistics: for n values x_i (one per seed), the mean x̄, the sample standard deviation s
(ddof = 1) and the 95 % confidence half-width t_{0.975, n−1} s / √n (Student t).  With a single
seed there is no spread: the half-width is NaN and every text says "single seed".
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mechanopore.analysis.stats import Stat, mean_ci
from mechanopore.analysis.transit import TransitRun, load_run, transit_metrics

__all__ = [
    "USABLE_STATUSES",
    "RunRecord",
    "Stat",
    "Study",
    "aggregate_arrays",
    "aggregate_series",
    "load_study",
    "mean_ci",
    "run_folder",
]


#: Run statuses whose data enter figures, aggregates and claims.
USABLE_STATUSES = ("complete", "incomplete")


@dataclass
class RunRecord:
    """One entry of ``study.json`` with its loaded run and metrics (None when unavailable)."""

    meta: dict[str, Any]
    run: TransitRun | None = None
    metrics: dict[str, Any] | None = None
    error: str | None = None

    @property
    def name(self) -> str:
        return str(self.meta.get("name", "?"))

    @property
    def series(self) -> str:
        if self.meta.get("series"):
            return str(self.meta["series"])
        return self.run.series if self.run is not None else "unknown"

    @property
    def status(self) -> str:
        return str(self.meta.get("status") or (self.run.status if self.run else "unknown"))

    @property
    def params(self) -> dict[str, Any]:
        return dict(self.meta.get("params") or {})

    @property
    def width(self) -> float:
        w = self.params.get("constriction_width")
        if w is None and self.run is not None:
            return self.run.width
        return float(w) if w is not None else math.nan

    @property
    def force(self) -> float:
        f = self.params.get("body_force")
        if f is None and self.run is not None:
            return self.run.body_force
        return float(f) if f is not None else math.nan

    @property
    def seed(self) -> int | None:
        s = self.params.get("seed")
        if s is None and self.run is not None:
            return self.run.seed
        return None if s is None else int(s)

    @property
    def ok(self) -> bool:
        """Finished and analysed: the runs that enter figures, aggregates and claims.

        "incomplete" runs (the capsule did not reach the target within the step limit, e.g.
        blocked by a narrow constriction) are included up to where they got — their missing
        events are NaN/None — because leaving them out would hide that outcome."""
        return self.status in USABLE_STATUSES and self.metrics is not None

    @property
    def scalars(self) -> dict[str, Any]:
        return dict(self.metrics["scalars"]) if self.metrics else {}


@dataclass
class Study:
    path: Path
    info: dict[str, Any]
    records: list[RunRecord] = field(default_factory=list)
    window: float = 2.0

    @property
    def name(self) -> str:
        return str(self.info.get("name", self.path.name))

    def complete(self, series: str | None = None) -> list[RunRecord]:
        out = [r for r in self.records if r.ok and (series is None or r.series == series)]
        return sorted(out, key=lambda r: (_key(r.width), _key(r.force), r.seed or 0, r.name))

    def widths(self) -> list[float]:
        return sorted({r.width for r in self.complete("constriction") if math.isfinite(r.width)})

    def forces(self, series: str = "straight") -> list[float]:
        return sorted({r.force for r in self.complete(series) if math.isfinite(r.force)})

    def by_width(self, width: float) -> list[RunRecord]:
        return [r for r in self.complete("constriction") if _close(r.width, width)]

    def by_force(self, force: float, series: str = "straight") -> list[RunRecord]:
        return [r for r in self.complete(series) if _close(r.force, force)]

    def nearest_force(self, force: float, series: str = "straight", rtol: float = 0.05):
        """The study force within ``rtol`` of ``force`` (None if there is none)."""
        best = [f for f in self.forces(series) if abs(f - force) <= rtol * abs(force)]
        return best[0] if best else None

    def middle_width(self) -> float | None:
        ws = self.widths()
        if not ws:
            return None
        if any(_close(w, 12.0) for w in ws):
            return 12.0
        return ws[len(ws) // 2]


def _key(v: float) -> float:
    return v if math.isfinite(v) else -1.0


def _close(a: float, b: float) -> bool:
    return math.isfinite(a) and math.isfinite(b) and abs(a - b) <= 1e-6 * max(1.0, abs(b))


def run_folder(root: Path, meta: dict[str, Any]) -> Path:
    """The folder of the run that ``study.json`` entry ``meta`` describes, in study ``root``."""
    return root / str(meta.get("folder", f"runs/{meta.get('name', '')}"))


def load_study(path: str | Path, window: float = 2.0) -> Study:
    """Reads study.json, loads every run folder that exists and computes its metrics.

    Runs that cannot be read keep ``run = None`` and an ``error``; failed and pending runs are
    loaded when their folder exists (shown in tables) but are not aggregated; incomplete runs
    are aggregated up to where they got (``RunRecord.ok``).
    """
    root = Path(path)
    info = json.loads((root / "study.json").read_text(encoding="utf-8"))
    study = Study(root, info, window=window)
    for meta in info.get("runs", []):
        rec = RunRecord(dict(meta))
        folder = run_folder(root, meta)
        try:
            rec.run = load_run(folder, meta=meta)
        except (FileNotFoundError, OSError, ValueError, KeyError) as exc:
            rec.error = f"{type(exc).__name__}: {exc}"
        if rec.run is not None:
            try:
                rec.metrics = transit_metrics(rec.run, window=window)
            except Exception as exc:  # a broken run must not stop the report; it is listed
                rec.error = f"metrics failed: {type(exc).__name__}: {exc}"
        study.records.append(rec)
    return study


def aggregate_series(
    records: Sequence[RunRecord], column: str, table: str = "strain_series", x: str = "x"
) -> pd.DataFrame:
    """Seed mean and 95 % CI of ``column`` per x (windows are on a common grid).

    Columns: x, x_um, mean, lo, hi, std, n (lo/hi NaN where fewer than two seeds)."""
    parts = []
    for r in records:
        df = r.metrics[table] if r.metrics else None
        if df is None or df.empty or column not in df:
            continue
        parts.append(pd.DataFrame({"x": np.round(df[x].to_numpy(float), 6), r.name: df[column]}))
    if not parts:
        return pd.DataFrame(columns=["x", "x_um", "mean", "lo", "hi", "std", "n"])
    merged = parts[0]
    for p in parts[1:]:
        merged = merged.merge(p, on="x", how="outer")
    merged = merged.sort_values("x").reset_index(drop=True)
    vals = merged.drop(columns="x").to_numpy(float)
    rows = [mean_ci(v) for v in vals]
    return pd.DataFrame(
        {
            "x": merged["x"],
            "x_um": merged["x"] * 0.5,
            "mean": [s.mean for s in rows],
            "lo": [s.lo for s in rows],
            "hi": [s.hi for s in rows],
            "std": [s.std for s in rows],
            "n": [s.n for s in rows],
        }
    )


def aggregate_arrays(arrays: Sequence[np.ndarray]) -> pd.DataFrame:
    """Seed mean and 95 % CI per index of equal-length arrays (NaN arrays are dropped)."""
    arrs = [np.asarray(a, float) for a in arrays if np.isfinite(np.asarray(a, float)).any()]
    if not arrs:
        return pd.DataFrame(columns=["index", "mean", "lo", "hi", "std", "n"])
    m = np.vstack(arrs)
    rows = [mean_ci(m[:, k]) for k in range(m.shape[1])]
    return pd.DataFrame(
        {
            "index": np.arange(1, m.shape[1] + 1),
            "mean": [s.mean for s in rows],
            "lo": [s.lo for s in rows],
            "hi": [s.hi for s in rows],
            "std": [s.std for s in rows],
            "n": [s.n for s in rows],
        }
    )
