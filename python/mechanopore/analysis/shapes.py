"""Capsule shape metrics and automatic shape classification (physics.md §6.4; check T-20).

Input: one closed contour (Nc, 2) — normally the window-averaged, front-anchored contour of
:func:`mechanopore.analysis.strain.windowed_strain` (instantaneous contours carry thermal
roughness, radial std ≈ 0.18, that spoils curvature and solidity).  x is the flow direction.
A clockwise contour is reversed first, so all signs below refer to a CCW contour.

Metrics (§6.4, numbered as there)
---------------------------------
1. Area A, perimeter P, area centroid c (shoelace formulas, see ``strain``), convex-hull area A_h
   (``scipy.spatial.ConvexHull``), solidity S = A / A_h.
2. Centroidal second-moment tensor J = ∫ (r − c)(r − c)ᵀ dA, polygon formulas with
   cross_k = x_k y_{k+1} − x_{k+1} y_k (coordinates relative to c)::

       J_xx = 1/12 Σ cross_k (x_k² + x_k x_{k+1} + x_{k+1}²)
       J_yy = 1/12 Σ cross_k (y_k² + y_k y_{k+1} + y_{k+1}²)
       J_xy = 1/24 Σ cross_k (x_k y_{k+1} + 2 x_k y_k + 2 x_{k+1} y_{k+1} + x_{k+1} y_k)

   Equivalent ellipse a = 2 √(λ_max / A), b = 2 √(λ_min / A) (exact for an ellipse), Taylor
   D = (a − b)/(a + b), inclination θ = ½ atan2(2 J_xy, J_xx − J_yy) ∈ (−π/2, π/2].
3. L_x, L_y (extents), D_xy = (L_x − L_y)/(L_x + L_y).
4. a_f = max x − c_x, a_r = c_x − min x, AI = (a_f − a_r)/(a_f + a_r).
5. Signed Menger curvature of beads (k − s, k, k + s), s = 3::

       u = r_k − r_{k−s},  v = r_{k+s} − r_k,  κ_k = 2 (u × v) / (|u| |v| |u + v|)

   (> 0 convex for CCW; a circle of radius R gives exactly 1/R).  The axial points are the points
   where the contour crosses y = c_y with the largest (front) and smallest (rear) x; κ̂_f, κ̂_r are
   κ R0 at the bead nearest to each crossing.  Rear dimple depth δ_r = x(rear crossing) − min x.
   Also ``kappa_rear_max`` = max κ̂ over beads with x < c_x (the triangular "two rear corners").
6. W_ratio = (y-extent of the contour part with x ≥ c_x) / (y-extent of the part with x ≤ c_x);
   each part includes the points where edges cross x = c_x.
7. r(φ) about c, linearly interpolated (periodic in φ) on a uniform grid of ``n_fourier`` angles;
   ``c2``, ``c3`` are |c_n| / c_0 with |c_n| the *cosine amplitude*:
   r(φ) = c_0 + Σ_n |c_n| cos(nφ − ψ_n), so r = R0 (1 + ε cos nφ) gives |c_n|/c_0 = ε.

Classifier (§6.4 table, first match wins; thresholds in :class:`ShapeThresholds`)
---------------------------------------------------------------------------------
parachute  (S < 0.98 or κ̂_r < −0.1 or δ_r > 0.05 R0) and 0.8 ≤ W_ratio ≤ 1.25
mushroom   (S < 0.99 or κ̂_r < 0.2) and W_ratio > 1.25
arrowhead  κ̂_r < 0.2 and κ̂_f > 2
circular   D < 0.03 and |AI| < 0.02 and 0.8 < κ̂_f < 1.25 and 0.8 < κ̂_r < 1.25
bullet     −0.1 ≤ κ̂_r < 0.3 and κ̂_f ≥ 0.8 and D_xy > 0.05
triangular κ̂_r < 0.5 and kappa_rear_max > 2.5 and D_xy ≤ 0.05 and c3 > 0.03
egg        S ≥ 0.99 and (|AI| ≥ 0.02 or κ̂_f/κ̂_r ∉ [0.8, 1.25])   (κ̂_r ≤ 0 counts as ∉)
ellipse    otherwise

The table is implemented as written.  Consequences worth knowing (found while building the T-20
synthetic shapes; the synthetic shapes were adapted, not the rules):

- The limaçon r = R0 (1 + 0.1 cos φ) is, to first order, a circle shifted by 0.1 R0: its
  AI = 2.5e-4 and κ̂_f ≈ κ̂_r ≈ 0.99, so the table calls it *circular*, not egg.  A fore–aft
  asymmetric egg (e.g. an ellipse whose half-width grows linearly along x) is needed.
- A rounded triangle with equally sharp corners (pointed front, flat rear) satisfies the
  *arrowhead* rule first; the table's *triangular* needs a blunter front (κ̂_f ≤ 2) or a slightly
  convex rear (0.2 ≤ κ̂_r < 0.5) together with the sharp rear corners.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial import ConvexHull

__all__ = [
    "SHAPE_CLASSES",
    "ShapeMetrics",
    "ShapeThresholds",
    "classify",
    "classify_contour",
    "ensure_ccw",
    "menger_curvature",
    "resample_closed",
    "shape_metrics",
]

SHAPE_CLASSES = (
    "parachute",
    "mushroom",
    "arrowhead",
    "circular",
    "bullet",
    "triangular",
    "egg",
    "ellipse",
)


def _contour(contour: np.ndarray) -> np.ndarray:
    c = np.asarray(contour, dtype=np.float64)
    if c.ndim != 2 or c.shape[1] != 2 or c.shape[0] < 7:
        raise ValueError(f"contour must have shape (Nc >= 7, 2), got {c.shape}")
    return c


def _signed_area(c: np.ndarray) -> float:
    r = c - c.mean(axis=0)
    n = np.roll(r, -1, axis=0)
    return 0.5 * float(np.sum(r[:, 0] * n[:, 1] - n[:, 0] * r[:, 1]))


def ensure_ccw(contour: np.ndarray) -> np.ndarray:
    """The contour, reversed if its signed area is negative (keeps point 0 first)."""
    c = _contour(contour)
    if _signed_area(c) < 0.0:
        c = np.concatenate([c[:1], c[:0:-1]], axis=0)
    return c


def resample_closed(curve: np.ndarray, n: int) -> np.ndarray:
    """``n`` points equally spaced in arc length along the closed polyline ``curve`` (M, 2),
    starting at ``curve[0]``, same orientation (the closing segment M−1 → 0 is included)."""
    c = np.asarray(curve, dtype=np.float64)
    closed = np.vstack([c, c[:1]])
    seg = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    keep = np.concatenate([[True], seg > 0])
    s, closed = s[keep], closed[keep]
    t = np.arange(n) * (s[-1] / n)
    return np.column_stack([np.interp(t, s, closed[:, 0]), np.interp(t, s, closed[:, 1])])


def menger_curvature(contour: np.ndarray, stencil: int = 3) -> np.ndarray:
    """Signed Menger curvature κ_k of points (k − s, k, k + s), (Nc,); > 0 convex for CCW."""
    c = _contour(contour)
    p1 = np.roll(c, stencil, axis=0)  # index k - s
    p3 = np.roll(c, -stencil, axis=0)  # index k + s
    u = c - p1
    v = p3 - c
    cross = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    den = np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1) * np.linalg.norm(p3 - p1, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return 2.0 * cross / den


@dataclass(frozen=True)
class ShapeMetrics:
    """All §6.4 metrics of one contour (see the module docstring for the formulas).

    Curvatures ``kappa_f``, ``kappa_r``, ``kappa_rear_max`` are already scaled by ``R0`` (κ̂).
    """

    area: float
    perimeter: float
    cx: float
    cy: float
    hull_area: float
    solidity: float
    a: float
    b: float
    taylor_D: float
    theta: float
    Lx: float
    Ly: float
    D_xy: float
    a_f: float
    a_r: float
    AI: float
    kappa_f: float
    kappa_r: float
    kappa_rear_max: float
    delta_r: float
    W_ratio: float
    c2: float
    c3: float
    front_index: int
    rear_index: int
    R0: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def _axis_crossings(c: np.ndarray, cy: float) -> tuple[np.ndarray, np.ndarray]:
    """x of the crossings of y = cy and, for each, the index of the nearest bead."""
    nxt = np.roll(c, -1, axis=0)
    d0 = c[:, 1] - cy
    d1 = nxt[:, 1] - cy
    edges = np.flatnonzero((d0 < 0.0) != (d1 < 0.0))
    k = edges
    t = d0[k] / (d0[k] - d1[k])
    pts = c[k] + t[:, None] * (nxt[k] - c[k])
    near = np.where(t <= 0.5, k, (k + 1) % c.shape[0])
    return pts[:, 0], near


def _half_widths(c: np.ndarray, cx: float) -> tuple[float, float]:
    nxt = np.roll(c, -1, axis=0)
    d0 = c[:, 0] - cx
    d1 = nxt[:, 0] - cx
    k = np.flatnonzero((d0 < 0.0) != (d1 < 0.0))
    t = d0[k] / (d0[k] - d1[k])
    ycut = c[k, 1] + t * (nxt[k, 1] - c[k, 1])
    yf = np.concatenate([c[d0 >= 0.0, 1], ycut])
    yr = np.concatenate([c[d0 <= 0.0, 1], ycut])
    wf = float(yf.max() - yf.min()) if yf.size else 0.0
    wr = float(yr.max() - yr.min()) if yr.size else 0.0
    return wf, wr


def _fourier(c: np.ndarray, centre: np.ndarray, n_grid: int) -> tuple[float, float, float]:
    d = c - centre
    phi = np.mod(np.arctan2(d[:, 1], d[:, 0]), 2.0 * np.pi)
    r = np.hypot(d[:, 0], d[:, 1])
    order = np.argsort(phi, kind="stable")
    grid = np.arange(n_grid) * (2.0 * np.pi / n_grid)
    rg = np.interp(grid, phi[order], r[order], period=2.0 * np.pi)
    coef = np.fft.rfft(rg) / n_grid
    c0 = float(coef[0].real)
    return c0, 2.0 * abs(coef[2]) / c0, 2.0 * abs(coef[3]) / c0


def shape_metrics(
    contour: np.ndarray, R0: float = 12.0, stencil: int = 3, n_fourier: int = 256
) -> ShapeMetrics:
    """Computes :class:`ShapeMetrics` of one closed contour (Nc, 2) (§6.4)."""
    c = ensure_ccw(contour)
    ref = c.mean(axis=0)
    r = c - ref
    nxt = np.roll(r, -1, axis=0)
    cross = r[:, 0] * nxt[:, 1] - nxt[:, 0] * r[:, 1]
    area = 0.5 * float(cross.sum())
    cen_rel = ((r + nxt) * cross[:, None]).sum(axis=0) / (6.0 * area)
    centre = ref + cen_rel
    cx, cy = float(centre[0]), float(centre[1])
    perimeter = float(np.linalg.norm(np.roll(c, -1, axis=0) - c, axis=1).sum())
    hull_area = float(ConvexHull(c).volume)
    solidity = area / hull_area

    # 2. second-moment tensor about the centroid
    q = c - centre
    qn = np.roll(q, -1, axis=0)
    x0, y0, x1, y1 = q[:, 0], q[:, 1], qn[:, 0], qn[:, 1]
    cr = x0 * y1 - x1 * y0
    jxx = float(np.sum(cr * (x0 * x0 + x0 * x1 + x1 * x1)) / 12.0)
    jyy = float(np.sum(cr * (y0 * y0 + y0 * y1 + y1 * y1)) / 12.0)
    jxy = float(np.sum(cr * (x0 * y1 + 2 * x0 * y0 + 2 * x1 * y1 + x1 * y0)) / 24.0)
    lam_min, lam_max = np.linalg.eigvalsh(np.array([[jxx, jxy], [jxy, jyy]]))
    a = 2.0 * math.sqrt(max(lam_max, 0.0) / area)
    b = 2.0 * math.sqrt(max(lam_min, 0.0) / area)
    taylor = (a - b) / (a + b)
    theta = 0.5 * math.atan2(2.0 * jxy, jxx - jyy)
    if theta <= -math.pi / 2:
        theta += math.pi

    # 3. extents
    xmin, xmax = float(c[:, 0].min()), float(c[:, 0].max())
    ymin, ymax = float(c[:, 1].min()), float(c[:, 1].max())
    lx, ly = xmax - xmin, ymax - ymin
    dxy = (lx - ly) / (lx + ly)

    # 4. fore-aft asymmetry
    a_f, a_r = xmax - cx, cx - xmin
    ai = (a_f - a_r) / (a_f + a_r)

    # 5. axial curvatures and dimple
    kap = menger_curvature(c, stencil) * R0
    xc, near = _axis_crossings(c, cy)
    if xc.size:
        i_f, i_r = int(np.argmax(xc)), int(np.argmin(xc))
        front_index, rear_index = int(near[i_f]), int(near[i_r])
        kappa_f, kappa_r = float(kap[front_index]), float(kap[rear_index])
        delta_r = float(xc[i_r]) - xmin
    else:  # pragma: no cover - a closed contour always crosses its centroid line
        front_index = rear_index = -1
        kappa_f = kappa_r = delta_r = math.nan
    rear = c[:, 0] < cx
    kappa_rear_max = float(kap[rear].max()) if rear.any() else math.nan

    # 6. width ratio
    wf, wr = _half_widths(c, cx)
    w_ratio = wf / wr if wr > 0 else math.inf

    # 7. Fourier amplitudes
    _, c2, c3 = _fourier(c, centre, n_fourier)

    return ShapeMetrics(
        area=area,
        perimeter=perimeter,
        cx=cx,
        cy=cy,
        hull_area=hull_area,
        solidity=solidity,
        a=a,
        b=b,
        taylor_D=taylor,
        theta=theta,
        Lx=lx,
        Ly=ly,
        D_xy=dxy,
        a_f=a_f,
        a_r=a_r,
        AI=ai,
        kappa_f=kappa_f,
        kappa_r=kappa_r,
        kappa_rear_max=kappa_rear_max,
        delta_r=delta_r,
        W_ratio=w_ratio,
        c2=float(c2),
        c3=float(c3),
        front_index=front_index,
        rear_index=rear_index,
        R0=float(R0),
    )


@dataclass(frozen=True)
class ShapeThresholds:
    """Classifier thresholds, defaults = the §6.4 table (curvatures in units of 1/R0,
    ``parachute_dimple`` in units of R0)."""

    parachute_solidity: float = 0.98
    parachute_kappa_r: float = -0.1
    parachute_dimple: float = 0.05
    parachute_wratio_min: float = 0.8
    parachute_wratio_max: float = 1.25
    mushroom_solidity: float = 0.99
    mushroom_kappa_r: float = 0.2
    mushroom_wratio: float = 1.25
    arrowhead_kappa_r: float = 0.2
    arrowhead_kappa_f: float = 2.0
    circular_D: float = 0.03
    circular_AI: float = 0.02
    circular_kappa_min: float = 0.8
    circular_kappa_max: float = 1.25
    bullet_kappa_r_min: float = -0.1
    bullet_kappa_r_max: float = 0.3
    bullet_kappa_f: float = 0.8
    bullet_Dxy: float = 0.05
    triangular_kappa_r: float = 0.5
    triangular_corner: float = 2.5
    triangular_Dxy: float = 0.05
    triangular_c3: float = 0.03
    egg_solidity: float = 0.99
    egg_AI: float = 0.02
    egg_ratio_min: float = 0.8
    egg_ratio_max: float = 1.25


def classify(
    metrics: ShapeMetrics, R0: float = 12.0, thresholds: ShapeThresholds | None = None
) -> str:
    """Shape class from the §6.4 table (first match wins); one of :data:`SHAPE_CLASSES`.

    ``R0`` scales the dimple threshold δ_r > 0.05 R0 (curvatures in ``metrics`` are already κ̂).
    NaN metrics make their comparisons false.
    """
    t = ShapeThresholds() if thresholds is None else thresholds
    m = metrics
    kf, kr = m.kappa_f, m.kappa_r
    if (
        m.solidity < t.parachute_solidity
        or kr < t.parachute_kappa_r
        or m.delta_r > t.parachute_dimple * R0
    ) and t.parachute_wratio_min <= m.W_ratio <= t.parachute_wratio_max:
        return "parachute"
    if (m.solidity < t.mushroom_solidity or kr < t.mushroom_kappa_r) and (
        m.W_ratio > t.mushroom_wratio
    ):
        return "mushroom"
    if kr < t.arrowhead_kappa_r and kf > t.arrowhead_kappa_f:
        return "arrowhead"
    if (
        m.taylor_D < t.circular_D
        and abs(m.AI) < t.circular_AI
        and t.circular_kappa_min < kf < t.circular_kappa_max
        and t.circular_kappa_min < kr < t.circular_kappa_max
    ):
        return "circular"
    if (
        t.bullet_kappa_r_min <= kr < t.bullet_kappa_r_max
        and kf >= t.bullet_kappa_f
        and (m.D_xy > t.bullet_Dxy)
    ):
        return "bullet"
    if (
        kr < t.triangular_kappa_r
        and m.kappa_rear_max > t.triangular_corner
        and m.D_xy <= t.triangular_Dxy
        and m.c3 > t.triangular_c3
    ):
        return "triangular"
    ratio_ok = kr > 0.0 and t.egg_ratio_min <= kf / kr <= t.egg_ratio_max
    if m.solidity >= t.egg_solidity and (abs(m.AI) >= t.egg_AI or not ratio_ok):
        return "egg"
    return "ellipse"


def classify_contour(
    contour: np.ndarray, R0: float = 12.0, thresholds: ShapeThresholds | None = None
) -> tuple[str, ShapeMetrics]:
    """``(label, metrics)`` of one contour: :func:`shape_metrics` then :func:`classify`."""
    m = shape_metrics(contour, R0=R0)
    return classify(m, R0=R0, thresholds=thresholds), m
