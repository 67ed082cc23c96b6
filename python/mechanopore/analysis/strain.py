"""Membrane strain bookkeeping for a bead-ring capsule (physics.md §5.1, §6.2, §6.5).

Conventions
-----------
``beads`` is an array ``(..., Nc, 2)`` of membrane bead positions in bead-identity order (bead k
at angle 2πk/Nc counter-clockwise at construction, §5.1), unwrapped so that no periodic jump
occurs inside one capsule.  Leading axes (usually frames ``F``) are broadcast by every function.
The contour is counter-clockwise (CCW).  Bond k joins bead k and bead k+1 (mod Nc).

Polygon formulas (shoelace; cross_k = x_k y_{k+1} − x_{k+1} y_k)::

    A   = ½ Σ_k cross_k
    P   = Σ_k |r_{k+1} − r_k|
    c   = 1/(6A) Σ_k (r_k + r_{k+1}) cross_k          (area centroid, §6.1: not the bead mean)

Strain (§6.2, physics.md eq. 15 of the paper)::

    ε_b = (l̄_b − l0_q) / l0_q

where l̄_b is the bond length averaged over a window in which the centroid moves Δx_c = 2 and
l0_q is the quiescent mean bond length (ambiguity register #16).  Lengths are averaged, not strains;
the positive-strain statistics (ε̄₊ = (1/Nc) Σ max(ε_k, 0), conditional mean, fraction) are taken of
the window-averaged strains, never of instantaneous ones (thermal bond noise ≈ 3.5 %, §5.3).

Front-anchored indexing (§6.2, ambiguity #17): at every frame index 0 is the bead with the largest
x − x_c (the downstream "front"), then increasing CCW; since x_c is one number per frame this is the
bead with the largest x.  The bead-identity version is kept alongside.  Extension (not in
physics.md): ``anchor="angle"`` picks the bead nearest the +x ray from the centroid instead, which
avoids the thermal selection bias of the max-x rule (see :func:`front_anchored_order`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

__all__ = [
    "PAPER_EVENTS",
    "Event",
    "WindowedStrain",
    "area_centroid",
    "area_drift",
    "bond_lengths",
    "capsule_centroid",
    "capsule_speed",
    "centre_offset",
    "dimensionless_groups",
    "event_frame",
    "event_windows",
    "exchange",
    "fluid_inside",
    "front_anchored_order",
    "identity_order",
    "inside_ids",
    "perimeter_drift",
    "points_in_polygon",
    "polygon_area",
    "polygon_perimeter",
    "quiescent_l0",
    "relabel",
    "strain",
    "transit_time",
    "windowed_strain",
]


# --------------------------------------------------------------------------------------------
# Polygon geometry
# --------------------------------------------------------------------------------------------


def _beads(beads: np.ndarray) -> np.ndarray:
    b = np.asarray(beads, dtype=np.float64)
    if b.ndim < 2 or b.shape[-1] != 2 or b.shape[-2] < 3:
        raise ValueError(f"beads must have shape (..., Nc >= 3, 2), got {b.shape}")
    return b


def _bead_mean(b: np.ndarray) -> np.ndarray:
    """The mean over the beads (axis −2), shape (..., 2): ``b.mean(axis=-2)``'s sums in the
    same order, by ``einsum``, which runs three to four times as fast over a last axis of two
    (numpy's reduction over the middle axis loops over that axis of two innermost)."""
    return np.einsum("...kd->...d", b) / b.shape[-2]


def _cross_terms(b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Coordinates relative to the bead mean (for round-off) and the shoelace terms cross_k."""
    r = b - _bead_mean(b)[..., None, :]
    nxt = np.roll(r, -1, axis=-2)
    cross = r[..., 0] * nxt[..., 1] - nxt[..., 0] * r[..., 1]
    return r, cross


def polygon_area(beads: np.ndarray) -> np.ndarray:
    """Signed shoelace area A = ½ Σ_k (x_k y_{k+1} − x_{k+1} y_k) (> 0 for CCW); shape (...)."""
    _, cross = _cross_terms(_beads(beads))
    return 0.5 * cross.sum(axis=-1)


def polygon_perimeter(beads: np.ndarray) -> np.ndarray:
    """Perimeter P = Σ_k |r_{k+1} − r_k| (sum of the Nc bond lengths); shape (...)."""
    return bond_lengths(beads).sum(axis=-1)


def area_centroid(beads: np.ndarray) -> np.ndarray:
    """Area centroid c = 1/(6A) Σ_k (r_k + r_{k+1}) cross_k of the polygon; shape (..., 2).

    This is the capsule centroid of §6.1 (not the bead mean, not the centre bead).  Evaluated
    relative to the bead mean, so it is exactly translation-covariant up to round-off.
    """
    b = _beads(beads)
    ref = _bead_mean(b)
    r, cross = _cross_terms(b)
    nxt = np.roll(r, -1, axis=-2)
    area = 0.5 * cross.sum(axis=-1)
    # Σ_k (r_k + r_{k+1}) cross_k, summed over k in order (as `.sum(axis=-2)` does)
    num = np.einsum("...kd,...k->...d", r + nxt, cross)
    return ref + num / (6.0 * area[..., None])


def capsule_centroid(beads: np.ndarray, period_x: float | None = None) -> np.ndarray:
    """Area centroid (..., 2) with x wrapped into [0, period_x) when a period is given."""
    c = area_centroid(beads)
    if period_x is not None:
        c = c.copy()
        c[..., 0] = np.mod(c[..., 0], period_x)
    return c


def centre_offset(beads: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Vector (..., 2) from the area centroid to the centre bead (the centre bead can lag, §6.1)."""
    return np.asarray(centre, dtype=np.float64) - area_centroid(beads)


def bond_lengths(beads: np.ndarray) -> np.ndarray:
    """Bond lengths l_k = |r_{k+1} − r_k| (mod Nc); shape (..., Nc)."""
    b = _beads(beads)
    return np.linalg.norm(np.roll(b, -1, axis=-2) - b, axis=-1)


# --------------------------------------------------------------------------------------------
# Labelling
# --------------------------------------------------------------------------------------------


def identity_order(beads: np.ndarray) -> np.ndarray:
    """Bead-identity labelling (..., Nc): order[..., k] = k."""
    b = _beads(beads)
    nc = b.shape[-2]
    return np.broadcast_to(np.arange(nc), b.shape[:-1]).copy()


def front_anchored_order(beads: np.ndarray, anchor: str = "max_x") -> np.ndarray:
    """Front-anchored labelling (..., Nc) of integer bead indices (§6.2).

    ``order[..., 0]`` is the front bead, followed by the beads in CCW order.  For a CW contour
    (negative signed area) CCW order is decreasing identity index, and that is what is returned.
    Ties are broken towards the lowest identity index.

    ``anchor="max_x"`` (physics.md §6.2): the front bead has the largest x − x_centroid
    (equivalently the largest x).  ``anchor="angle"`` (extension, not in physics.md): the bead
    whose polar angle about the area centroid is nearest 0, i.e. nearest the +x ray from c.
    Why the option: near a blunt front neighbouring beads differ in x by only
    R0 (1 − cos 2π/Nc) ≈ 0.04, far below the thermal bead noise (≈ 0.13 per coordinate), so the
    max-x choice selects the bead that happens to stick out most; averaged over frames this biases
    the front bead outward (a spurious front "tip", κ̂_f ≈ 1.4 on a noisy circle, and ≈ +1.5 %
    strain on the two front bonds).  The angle choice is insensitive to radial noise.
    """
    b = _beads(beads)
    nc = b.shape[-2]
    if anchor == "max_x":
        front = np.argmax(b[..., 0], axis=-1)
    elif anchor == "angle":
        d = b - area_centroid(b)[..., None, :]
        front = np.argmin(np.abs(np.arctan2(d[..., 1], d[..., 0])), axis=-1)
    else:
        raise ValueError(f"anchor must be 'max_x' or 'angle', got {anchor!r}")
    step = np.where(polygon_area(b) < 0.0, -1, 1)
    k = np.arange(nc)
    return np.mod(front[..., None] + step[..., None] * k, nc)


def relabel(beads: np.ndarray, order: np.ndarray) -> np.ndarray:
    """Beads re-indexed by ``order`` (..., Nc): out[..., k, :] = beads[..., order[..., k], :]."""
    b = _beads(beads)
    o = np.asarray(order)
    return np.take_along_axis(b, o[..., None], axis=-2)


# --------------------------------------------------------------------------------------------
# Strain
# --------------------------------------------------------------------------------------------


def strain(lengths: np.ndarray, l0: float) -> np.ndarray:
    """Engineering strain ε = (l − l0)/l0 (a fraction, not a percentage)."""
    return (np.asarray(lengths, dtype=np.float64) - l0) / l0


def quiescent_l0(beads: np.ndarray) -> float:
    """Quiescent reference l0_q: mean of all bond lengths over all frames (§6.1 step 2, §6.2)."""
    return float(bond_lengths(beads).mean())


@dataclass
class WindowedStrain:
    """Window-averaged strains (§6.2).  W windows survive (those containing frames).

    Attributes: ``centres`` (W,), ``n_frames`` (W,), ``mean_length`` l̄ (W, Nc), ``strain`` ε
    (W, Nc), ``avg_positive`` ε̄₊ = (1/Nc) Σ_k max(ε_k, 0) (paper metric, Fig. 11), ``mean_positive``
    (mean over bonds with ε_k > 0; NaN if none), ``frac_positive``, ``max_strain`` (Fig. 14),
    ``min_strain``, ``contour`` (W, Nc, 2): the window-averaged contour in the same labelling
    (positions relative to the per-frame centroid, averaged, plus the mean centroid; this is the
    contour §6.4 classifies), ``centroid`` (W, 2) mean centroid, and the settings.
    """

    centres: np.ndarray
    n_frames: np.ndarray
    mean_length: np.ndarray
    strain: np.ndarray
    avg_positive: np.ndarray
    mean_positive: np.ndarray
    frac_positive: np.ndarray
    max_strain: np.ndarray
    min_strain: np.ndarray
    contour: np.ndarray
    centroid: np.ndarray
    l0: float
    window: float
    front_anchored: bool
    anchor: str = "max_x"
    frames: list[np.ndarray] = field(default_factory=list, repr=False)

    def to_frame(self) -> pd.DataFrame:
        """One row per window with the scalar statistics (strains as fractions)."""
        return pd.DataFrame(
            {
                "centre": self.centres,
                "n_frames": self.n_frames,
                "avg_positive": self.avg_positive,
                "mean_positive": self.mean_positive,
                "frac_positive": self.frac_positive,
                "max_strain": self.max_strain,
                "min_strain": self.min_strain,
                "mean_strain": self.strain.mean(axis=1),
            }
        )

    def bond_frame(self) -> pd.DataFrame:
        """Long table (centre, bond, strain) of the bond-resolved window strains."""
        w, nc = self.strain.shape
        return pd.DataFrame(
            {
                "centre": np.repeat(self.centres, nc),
                "bond": np.tile(np.arange(nc), w),
                "strain": self.strain.ravel(),
            }
        )


def _default_centres(x: np.ndarray, window: float) -> np.ndarray:
    h = 0.5 * window
    finite = x[np.isfinite(x)]
    if finite.size == 0:
        return np.empty(0)
    start = h * math.floor(finite.min() / h)
    stop = h * math.ceil(finite.max() / h)
    n = int(round((stop - start) / h)) + 1
    return start + h * np.arange(n)


def windowed_strain(
    beads: np.ndarray,
    l0: float,
    centroid_x: np.ndarray | None = None,
    window: float = 2.0,
    centres: Sequence[float] | np.ndarray | None = None,
    front_anchored: bool = True,
    period_x: float | None = None,
    anchor: str = "max_x",
) -> WindowedStrain:
    """Bond strains averaged over centroid-position windows (§6.2).

    For each centre x_w, the frames f with x_w − window/2 ≤ x_c(f) < x_w + window/2 are selected,
    l̄_k = mean_f l_k(f) (front-anchored bonds if ``front_anchored``, else bead identity), and
    ε_k = (l̄_k − l0)/l0.  Default centres: multiples of window/2 covering the centroid range
    (so x_c = 140 is a centre for the default window 2).  Windows without frames are dropped.

    ``centroid_x`` (F,) defaults to the area centroid's x (wrapped into [0, period_x) when given).
    ``anchor`` selects the front bead, see :func:`front_anchored_order`.
    """
    b = _beads(beads)
    if b.ndim != 3:
        raise ValueError(f"beads must have shape (F, Nc, 2), got {b.shape}")
    if window <= 0:
        raise ValueError("window must be positive")
    cen = area_centroid(b)
    if centroid_x is None:
        cx = cen[:, 0] if period_x is None else np.mod(cen[:, 0], period_x)
    else:
        cx = np.asarray(centroid_x, dtype=np.float64)
        if cx.shape != (b.shape[0],):
            raise ValueError(f"centroid_x must have shape ({b.shape[0]},), got {cx.shape}")
    order = front_anchored_order(b, anchor) if front_anchored else identity_order(b)
    lab = relabel(b, order)
    lengths = bond_lengths(lab)
    rel = lab - cen[:, None, :]
    grid = _default_centres(cx, window) if centres is None else np.asarray(centres, float)
    grid = np.atleast_1d(grid)

    kept, nfr, lbar, cont, cmean, frames = [], [], [], [], [], []
    h = 0.5 * window
    for xw in grid:
        sel = np.flatnonzero((cx >= xw - h) & (cx < xw + h))
        if sel.size == 0:
            continue
        kept.append(xw)
        nfr.append(sel.size)
        lbar.append(lengths[sel].mean(axis=0))
        cm = cen[sel].mean(axis=0)
        cmean.append(cm)
        cont.append(rel[sel].mean(axis=0) + cm)
        frames.append(sel)
    nc = b.shape[1]
    lbar_a = np.array(lbar).reshape(-1, nc)
    eps = strain(lbar_a, l0)
    pos = eps > 0.0
    npos = pos.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cond = np.where(npos > 0, np.where(pos, eps, 0.0).sum(axis=1) / npos, np.nan)
    return WindowedStrain(
        centres=np.array(kept, dtype=np.float64),
        n_frames=np.array(nfr, dtype=np.int64),
        mean_length=lbar_a,
        strain=eps,
        avg_positive=np.maximum(eps, 0.0).mean(axis=1),
        mean_positive=cond,
        frac_positive=npos / nc,
        max_strain=eps.max(axis=1),
        min_strain=eps.min(axis=1),
        contour=np.array(cont).reshape(-1, nc, 2),
        centroid=np.array(cmean).reshape(-1, 2),
        l0=float(l0),
        window=float(window),
        front_anchored=bool(front_anchored),
        anchor=anchor if front_anchored else "identity",
        frames=frames,
    )


# --------------------------------------------------------------------------------------------
# Events (§6.2: snapshot windows)
# --------------------------------------------------------------------------------------------

#: The events of §6.2: name -> (threshold x, mode).
PAPER_EVENTS: dict[str, tuple[float, str]] = {
    "centroid_140": (140.0, "centroid"),
    "front_140": (140.0, "front"),
    "centroid_150": (150.0, "centroid"),
    "rear_160": (160.0, "rear"),
}


@dataclass(frozen=True)
class Event:
    """An event: first frame where the ``mode`` coordinate reaches ``threshold`` (None if never),
    and the centroid x at that frame (use it as the centre of a strain window)."""

    name: str
    threshold: float
    mode: str
    frame: int | None
    centroid_x: float | None


def _event_coordinate(
    beads: np.ndarray, mode: str, centroid_x: np.ndarray | None, period_x: float | None
) -> tuple[np.ndarray, np.ndarray]:
    b = _beads(beads)
    cx_raw = area_centroid(b)[..., 0]
    cx = cx_raw if period_x is None else np.mod(cx_raw, period_x)
    if centroid_x is not None:
        cx = np.asarray(centroid_x, dtype=np.float64)
    shift = cx - cx_raw
    if mode == "centroid":
        q = cx
    elif mode == "front":
        q = b[..., 0].max(axis=-1) + shift
    elif mode == "rear":
        q = b[..., 0].min(axis=-1) + shift
    else:
        raise ValueError(f"mode must be 'centroid', 'front' or 'rear', got {mode!r}")
    return q, cx


def event_frame(
    beads: np.ndarray,
    threshold: float,
    mode: str = "centroid",
    centroid_x: np.ndarray | None = None,
    period_x: float | None = None,
) -> int | None:
    """First frame index where the coordinate reaches ``threshold`` (≥), or None.

    Modes: "centroid" (area-centroid x), "front" (max bead x: the front reaches x),
    "rear" (min bead x: the rear has passed x).  With ``period_x`` the bead x are shifted by the
    same image as the wrapped centroid.
    """
    q, _ = _event_coordinate(beads, mode, centroid_x, period_x)
    hit = np.flatnonzero(q >= threshold)
    return int(hit[0]) if hit.size else None


def event_windows(
    beads: np.ndarray,
    centroid_x: np.ndarray | None = None,
    events: Mapping[str, tuple[float, str]] | None = None,
    period_x: float | None = None,
) -> dict[str, Event]:
    """Named events (default :data:`PAPER_EVENTS`) → :class:`Event` with frame and centroid x.

    Pass ``[e.centroid_x for e in result.values() if e.frame is not None]`` as ``centres`` to
    :func:`windowed_strain` to obtain the event snapshots of §6.2 (Figs. 8–9: x_c = 140).
    """
    events = PAPER_EVENTS if events is None else events
    out: dict[str, Event] = {}
    for name, (thr, mode) in events.items():
        q, cx = _event_coordinate(beads, mode, centroid_x, period_x)
        hit = np.flatnonzero(q >= thr)
        frame = int(hit[0]) if hit.size else None
        out[name] = Event(
            name, float(thr), mode, frame, None if frame is None else float(cx[frame])
        )
    return out


# --------------------------------------------------------------------------------------------
# Motion
# --------------------------------------------------------------------------------------------


def capsule_speed(
    times: np.ndarray,
    centroid_x: np.ndarray,
    window: float | None = None,
    period_x: float | None = None,
) -> np.ndarray:
    """Centroid speed u_c(t) (F,).

    Without ``window``: second-order finite differences (``np.gradient``).  With ``window`` (time
    units): u_i = (x_{j+} − x_{j−})/(t_{j+} − t_{j−}) with j± the outermost frames inside
    [t_i − window/2, t_i + window/2] (exact for uniform motion; shrinks at the ends).  With
    ``period_x`` the x series is unwrapped in time first.
    """
    t = np.asarray(times, dtype=np.float64)
    x = np.asarray(centroid_x, dtype=np.float64)
    if t.shape != x.shape or t.ndim != 1:
        raise ValueError("times and centroid_x must be 1-D arrays of equal length")
    if period_x is not None:
        x = np.unwrap(x, period=period_x)
    if t.size < 2:
        return np.full(t.shape, np.nan)
    if window is None:
        return np.gradient(x, t)
    lo = np.searchsorted(t, t - 0.5 * window, side="left")
    hi = np.searchsorted(t, t + 0.5 * window, side="right") - 1
    idx = np.arange(t.size)
    lo = np.minimum(lo, idx)
    hi = np.maximum(hi, idx)
    same = lo == hi
    lo = np.where(same, np.maximum(idx - 1, 0), lo)
    hi = np.where(same, np.minimum(idx + 1, t.size - 1), hi)
    return (x[hi] - x[lo]) / (t[hi] - t[lo])


def _crossing_time(t: np.ndarray, x: np.ndarray, thr: float, start: int) -> tuple[float, int]:
    hit = np.flatnonzero(x[start:] >= thr)
    if hit.size == 0:
        return math.nan, -1
    i = start + int(hit[0])
    if i == 0:
        return math.nan, 0
    x0, x1 = x[i - 1], x[i]
    frac = 0.0 if x1 == x0 else (thr - x0) / (x1 - x0)
    return float(t[i - 1] + frac * (t[i] - t[i - 1])), i


def transit_time(
    times: np.ndarray,
    centroid_x: np.ndarray,
    x_start: float,
    x_end: float,
    period_x: float | None = None,
) -> float:
    """Time between the first upward crossing of ``x_start`` and the next of ``x_end``.

    Crossing times are linearly interpolated between frames.  NaN if either crossing is not
    observed (including a series that already starts at or beyond ``x_start``).
    """
    t = np.asarray(times, dtype=np.float64)
    x = np.asarray(centroid_x, dtype=np.float64)
    if period_x is not None:
        x = np.unwrap(x, period=period_x)
    t0, i0 = _crossing_time(t, x, x_start, 0)
    if not math.isfinite(t0):
        return math.nan
    t1, _ = _crossing_time(t, x, x_end, i0)
    return t1 - t0 if math.isfinite(t1) else math.nan


# --------------------------------------------------------------------------------------------
# Conservation diagnostics
# --------------------------------------------------------------------------------------------


def area_drift(beads: np.ndarray, A0: float) -> np.ndarray:
    """Relative area change (A − A0)/A0 per frame."""
    return (polygon_area(beads) - A0) / A0


def perimeter_drift(beads: np.ndarray, P0: float) -> np.ndarray:
    """Relative perimeter change (P − P0)/P0 per frame."""
    return (polygon_perimeter(beads) - P0) / P0


# --------------------------------------------------------------------------------------------
# Fluid inside the membrane (§5.4, §10: exchange across the membrane)
# --------------------------------------------------------------------------------------------


def points_in_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Even–odd (ray-casting) test: boolean mask (M,) of points strictly inside ``polygon`` (N, 2).

    Points exactly on an edge may fall either way.  Pure numpy, vectorised over points.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    poly = _beads(polygon)
    if poly.ndim != 2:
        raise ValueError("polygon must have shape (N, 2)")
    inside = np.zeros(p.shape[0], dtype=bool)
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    cand = np.flatnonzero(np.all((p >= lo) & (p <= hi), axis=1))
    if cand.size == 0:
        return inside
    x, y = p[cand, 0], p[cand, 1]
    xi, yi = poly[:, 0], poly[:, 1]
    xj, yj = np.roll(xi, -1), np.roll(yi, -1)
    res = np.zeros(cand.size, dtype=bool)
    for k in range(poly.shape[0]):
        straddle = (yi[k] > y) != (yj[k] > y)
        if not straddle.any():
            continue
        xint = xi[k] + (y - yi[k]) * (xj[k] - xi[k]) / (yj[k] - yi[k] if yj[k] != yi[k] else 1.0)
        res ^= straddle & (x < xint)
    inside[cand] = res
    return inside


def _image_near(points: np.ndarray, beads_frame: np.ndarray, period_x: float | None) -> np.ndarray:
    p = np.array(points, dtype=np.float64).reshape(-1, 2)
    if period_x is not None:
        cx = area_centroid(beads_frame)[0]
        p[:, 0] -= period_x * np.round((p[:, 0] - cx) / period_x)
    return p


def inside_ids(
    fluid_xy: np.ndarray,
    beads_frame: np.ndarray,
    ids: np.ndarray | None = None,
    period_x: float | None = None,
) -> np.ndarray:
    """Ids (default: row indices) of the fluid points inside one frame's contour (Nc, 2).

    With ``period_x`` each fluid x is moved to the periodic image nearest the capsule centroid.
    """
    p = _image_near(fluid_xy, beads_frame, period_x)
    mask = points_in_polygon(p, beads_frame)
    ids_a = np.arange(p.shape[0]) if ids is None else np.asarray(ids)
    return ids_a[mask]


def fluid_inside(
    fluid_xy: np.ndarray, beads_frame: np.ndarray, period_x: float | None = None
) -> int:
    """Number of fluid points inside one frame's contour (Nc, 2)."""
    p = _image_near(fluid_xy, beads_frame, period_x)
    return int(points_in_polygon(p, beads_frame).sum())


def exchange(inside: Sequence[np.ndarray] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Membrane exchange between consecutive frames: (entered, left), each (F − 1,) ints.

    ``inside`` is either a sequence of id arrays (ids inside at each frame) or a boolean array
    (F, N_fluid) of inside flags.  entered_i = |S_{i+1} \\ S_i|, left_i = |S_i \\ S_{i+1}|.
    """
    if isinstance(inside, np.ndarray) and inside.dtype == bool and inside.ndim == 2:
        a, b = inside[:-1], inside[1:]
        return (b & ~a).sum(axis=1).astype(np.int64), (a & ~b).sum(axis=1).astype(np.int64)
    sets = [np.unique(np.asarray(s)) for s in inside]
    pairs = list(zip(sets[:-1], sets[1:], strict=True))
    entered = np.array([np.setdiff1d(n, o, assume_unique=True).size for o, n in pairs], np.int64)
    left = np.array([np.setdiff1d(o, n, assume_unique=True).size for o, n in pairs], np.int64)
    return entered, left


# --------------------------------------------------------------------------------------------
# Dimensionless groups (§6.5)
# --------------------------------------------------------------------------------------------


def dimensionless_groups(
    f_ext: float,
    *,
    rho: float = 3.0,
    height: float = 40.0,
    R0: float = 12.0,
    kBT: float = 0.1,
    ks: float = 800.0,
    l0: float | None = None,
    u_mean: float | None = None,
    eta_app: float | None = None,
    mass: float = 1.0,
    sound_speed: float = 6.5,
) -> dict[str, float]:
    """Dimensionless groups of §6.5 (DPD units; defaults = physics.md §1.1).

    - wall stress τ_w = ρ f H / 2;
    - K_s = kBT ks / l0 (l0 default: spring rest length 2 R0 sin(π/80), §5.3 → 84.9);
    - viscosity-free capillary number Ca_R = ρ f R0² / K_s (= 5.09 f);
    - with ``u_mean`` ū and ``eta_app``: Ca_η = η ū / K_s, Re = ρ m ū H / η;
    - with ``u_mean``: Ma = ū / c (c ≈ 6.5, §8.1).
    Missing inputs give NaN entries.
    """
    if l0 is None:
        l0 = 2.0 * R0 * math.sin(math.pi / 80.0)
    k_s = kBT * ks / l0
    nan = math.nan
    u = nan if u_mean is None else float(u_mean)
    eta = nan if eta_app is None else float(eta_app)
    return {
        "tau_w": rho * f_ext * height / 2.0,
        "K_s": k_s,
        "Ca_R": rho * f_ext * R0**2 / k_s,
        "Ca_eta": eta * u / k_s,
        "Re": rho * mass * u * height / eta,
        "Ma": u / sound_speed,
    }
