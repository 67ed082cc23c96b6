"""Strain → pore-density map (physics.md §6.3; ambiguity register #19, #20; check T-19).

The paper's piecewise-linear fit to Braakman et al. (2014), with the strain ε in **percent**::

    ρ_p(ε) = 5.75 ε + 6.5      0 ≤ ε ≤ 10
    ρ_p(ε) = 0.4 ε + 60        10 < ε ≤ 20

continuous at 10 % (64.0); ρ_p(0, 5, 10, 15, 20) = 6.5, 35.25, 64, 66, 68.

Out-of-range rule [C]:

- ε < 0: ρ_p = ρ_p(0) = 6.5 (baseline; there are no data for compression).  Flagged as
  ``below_range``, *not* as extrapolated.
- ε > 20: ``out_of_range="clamp"`` (default) holds 68 (the saturation seen in the data);
  ``"linear"`` continues 0.4 ε + 60.  Either way the value is flagged ``extrapolated``.

Units (inferred, §6.3): I-pores per mm² of cell monolayer (:data:`UNITS`).  Caveat for results:
the model strain is a uniaxial line strain of a 2D contour, the experiment's equibiaxial; the map
is applied one-to-one, as in the paper.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

__all__ = [
    "UNITS",
    "PoreDensity",
    "WindowPoreDensity",
    "pore_density",
    "pore_density_of_windows",
]

UNITS = "pores/mm² (I-pores, Braakman fit)"

_BREAK = 10.0  # percent
_MAX = 20.0  # percent


class PoreDensity(tuple):
    """``(values, extrapolated)`` pair (unpacks as two) with a third flag as an attribute.

    Attributes ``values`` (ρ_p in :data:`UNITS`), ``extrapolated`` (ε > 20 %) and ``below_range``
    (ε < 0 %, mapped to the 6.5 baseline).
    """

    values: np.ndarray
    extrapolated: np.ndarray
    below_range: np.ndarray

    def __new__(cls, values, extrapolated, below_range):
        obj = super().__new__(cls, (values, extrapolated))
        obj.values = values
        obj.extrapolated = extrapolated
        obj.below_range = below_range
        return obj

    def __getnewargs__(self):  # pickling
        return (self.values, self.extrapolated, self.below_range)


def pore_density(strain, *, percent: bool = False, out_of_range: str = "clamp") -> PoreDensity:
    """ρ_p(ε) of §6.3 for a scalar or an array of strains.

    ``strain`` is a fraction (0.05 = 5 %) unless ``percent=True``.  Returns
    :class:`PoreDensity` ``(values, extrapolated)`` with ``.below_range``; scalars in give Python
    scalars out.  NaN strains give NaN with both flags False.
    """
    if out_of_range not in ("clamp", "linear"):
        raise ValueError(f"out_of_range must be 'clamp' or 'linear', got {out_of_range!r}")
    e = np.asarray(strain, dtype=np.float64)
    scalar = e.ndim == 0
    eps = e if percent else e * 100.0
    low = 5.75 * eps + 6.5
    high = 0.4 * eps + 60.0
    if out_of_range == "clamp":
        high = np.where(eps > _MAX, 0.4 * _MAX + 60.0, high)
    values = np.where(eps <= _BREAK, low, high)
    values = np.where(eps < 0.0, 6.5, values)
    values = np.where(np.isnan(eps), np.nan, values)
    extrap = eps > _MAX
    below = eps < 0.0
    if scalar:
        return PoreDensity(float(values), bool(extrap), bool(below))
    return PoreDensity(values, extrap, below)


@dataclass
class WindowPoreDensity:
    """Pore densities per strain window (§6.3).

    ``paper`` (W,): ρ_p(ε̄₊ in %) — the paper-reproduction metric (Fig. 13);
    ``paper_extrapolated`` (W,); ``bond`` (W, Nc): bond-resolved ρ_p(ε_k);
    ``bond_mean`` (W,): the extension (1/Nc) Σ_k ρ_p(ε_k); ``bond_extrapolated`` (W, Nc);
    ``bond_below_range`` (W, Nc).  Units :data:`UNITS`.
    """

    centres: np.ndarray
    avg_positive: np.ndarray
    paper: np.ndarray
    paper_extrapolated: np.ndarray
    bond: np.ndarray
    bond_mean: np.ndarray
    bond_extrapolated: np.ndarray
    bond_below_range: np.ndarray
    units: str = UNITS

    def to_frame(self) -> pd.DataFrame:
        return pd.DataFrame(
            {
                "centre": self.centres,
                "avg_positive_pct": 100.0 * self.avg_positive,
                "rho_paper": self.paper,
                "rho_paper_extrapolated": self.paper_extrapolated,
                "rho_bond_mean": self.bond_mean,
                "n_bonds_extrapolated": self.bond_extrapolated.sum(axis=1),
                "n_bonds_below_range": self.bond_below_range.sum(axis=1),
            }
        )


def pore_density_of_windows(result, *, out_of_range: str = "clamp") -> WindowPoreDensity:
    """Pore densities for a :class:`~mechanopore.analysis.strain.WindowedStrain` (or any object
    with ``centres`` (W,), ``avg_positive`` (W,) and ``strain`` (W, Nc), strains as fractions)."""
    eps = np.asarray(result.strain, dtype=np.float64)
    avg = np.asarray(result.avg_positive, dtype=np.float64)
    paper = pore_density(avg, out_of_range=out_of_range)
    bond = pore_density(eps, out_of_range=out_of_range)
    return WindowPoreDensity(
        centres=np.asarray(result.centres, dtype=np.float64),
        avg_positive=avg,
        paper=paper.values,
        paper_extrapolated=paper.extrapolated,
        bond=bond.values,
        bond_mean=bond.values.mean(axis=1) if eps.size else np.full(eps.shape[0], np.nan),
        bond_extrapolated=bond.extrapolated,
        bond_below_range=bond.below_range,
    )
