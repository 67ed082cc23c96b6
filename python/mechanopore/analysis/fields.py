"""Binned fields: density, mean velocity, temperature and spin per bin, from the engine's sums.

Per bin and kind the engine accumulates, every ``fields_every`` steps, the count and the sums of
v_x, v_y, v_x², v_y², ω, ω². Means: density = ⟨count⟩ / bin area; u = Σv / Σcount;
kBT_x = m (Σv_x²/Σcount − u_x²) (the peculiar, profile-unbiased temperature within the bin —
physics.md §8.5: the x component carries a (du/dy·Δy)²/12 artefact in sheared bins, so prefer
the y component or small bins); spin temperature I (Σω²/Σcount − ω̄²).
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

QUANTITIES = ("count", "vx", "vy", "vx2", "vy2", "spin", "spin2")


def field_means(
    sums: np.ndarray, samples: int, lx: float, ly: float, mass: float, inertia: float
) -> dict[str, np.ndarray]:
    """Derived fields from raw sums of shape (n_kinds, 7, nx, ny); each output is
    (n_kinds, nx, ny), plus the bin centres ``x`` (nx,) and ``y`` (ny,). Empty bins give NaN."""
    sums = np.asarray(sums, dtype=np.float64)
    nk, nq, nx, ny = sums.shape
    if nq != len(QUANTITIES):
        raise ValueError(f"expected {len(QUANTITIES)} quantities, got {nq}")
    bin_area = (lx / nx) * (ly / ny)
    count = sums[:, 0]
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = {q: sums[:, k] / count for k, q in enumerate(QUANTITIES) if k > 0}
        out = {
            "density": count / max(samples, 1) / bin_area,
            "vx": mean["vx"],
            "vy": mean["vy"],
            "temp_x": mass * (mean["vx2"] - mean["vx"] ** 2),
            "temp_y": mass * (mean["vy2"] - mean["vy"] ** 2),
            "spin": mean["spin"],
            "temp_spin": inertia * (mean["spin2"] - mean["spin"] ** 2),
        }
    out["x"] = (np.arange(nx) + 0.5) * lx / nx
    out["y"] = (np.arange(ny) + 0.5) * ly / ny
    return out


def load_fields(path: str | os.PathLike) -> dict[str, Any]:
    """Reads a run's ``fields.npz`` (raw sums and derived means)."""
    with np.load(path) as z:
        return {k: z[k] for k in z.files}
