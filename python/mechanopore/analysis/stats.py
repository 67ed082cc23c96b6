"""The project's statistics: the mean over seeds with its Student-t confidence interval
(:func:`mean_ci`, :class:`Stat`; every report, claim and sweep table uses it) and the mean of a
time series with its standard error from block averages (:func:`block_means`,
:func:`block_mean_error`; the shear protocol and the physics tests use it).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats as _st

__all__ = ["Stat", "block_mean_error", "block_means", "mean_ci"]


@dataclass(frozen=True)
class Stat:
    """Mean, spread and 95 % CI of one quantity over seeds (NaN entries are dropped)."""

    mean: float
    std: float
    half: float
    n: int
    values: tuple[float, ...] = ()

    @property
    def lo(self) -> float:
        return self.mean - self.half if self.n >= 2 else math.nan

    @property
    def hi(self) -> float:
        return self.mean + self.half if self.n >= 2 else math.nan

    def text(self, scale: float = 1.0, unit: str = "", digits: int = 3) -> str:
        """'m ± h unit (n=…)' with ``digits`` significant digits; single seed and no data said."""
        if self.n == 0:
            return "no data"
        u = f" {unit}" if unit else ""
        if self.n == 1 or not math.isfinite(self.half):
            return f"{_fmt(self.mean * scale, digits)}{u} (n={self.n}, single seed: no CI)"
        half = self.half * scale
        if half > 0 and math.isfinite(half):
            dec = max(0, 1 - math.floor(math.log10(half)))  # CI to 2 significant digits
            return f"{self.mean * scale:.{dec}f} ± {half:.{dec}f}{u} (n={self.n})"
        return f"{_fmt(self.mean * scale, digits)} ± 0{u} (n={self.n})"


def _fmt(v: float, digits: int) -> str:
    if not math.isfinite(v):
        return "nan"
    if v == 0:
        return "0"
    mag = math.floor(math.log10(abs(v)))
    if -3 <= mag < 5:
        dec = max(0, digits - 1 - mag)
        return f"{v:.{dec}f}"
    return f"{v:.{digits - 1}e}"


@functools.lru_cache(maxsize=256)
def _t_quantile(q: float, dof: int) -> float:
    return float(_st.t.ppf(q, dof))


def mean_ci(values: Iterable[Any], level: float = 0.95) -> Stat:
    """:class:`Stat` of the finite values (t-based CI at ``level``)."""
    arr = []
    for v in values:
        try:
            fv = float(v)
        except (TypeError, ValueError):
            continue
        if math.isfinite(fv):
            arr.append(fv)
    n = len(arr)
    if n == 0:
        return Stat(math.nan, math.nan, math.nan, 0)
    a = np.asarray(arr)
    if n == 1:
        return Stat(float(a[0]), math.nan, math.nan, 1, tuple(arr))
    s = float(a.std(ddof=1))
    t = _t_quantile(0.5 + level / 2, n - 1)
    return Stat(float(a.mean()), s, t * s / math.sqrt(n), n, tuple(arr))


def block_means(values: Any, blocks: int = 5) -> tuple[np.ndarray, int]:
    """The means of ``blocks`` consecutive blocks of a series (along axis 0; fewer when the
    series is shorter), and their number."""
    arr = np.asarray(values)
    parts = np.array_split(arr, max(1, min(blocks, len(arr))), axis=0)
    return np.array([p.mean(axis=0) for p in parts]), len(parts)


def block_mean_error(values: Any, blocks: int = 10) -> tuple[float, float]:
    """The mean of a series and its standard error from the scatter of its block means (the
    blocks must be longer than the series' correlation time; NaN error for one block)."""
    arr = np.asarray(values, dtype=float)
    means, n = block_means(arr, blocks)
    err = float(means.std(ddof=1) / math.sqrt(n)) if n > 1 else math.nan
    return float(arr.mean()), err
