"""Channel geometry: wall polylines, nearest points, signed distances, fluid filling.

Pure numpy functions; nothing here knows about forces (physics.md §4, design.md §4 "a wall
geometry"). Lengths are in DPD units (rc = 1).

Conventions
-----------
* The simulation box is ``[0, length] x [0, height]``, periodic in x with period ``length``
  (physics.md §1.2). The channel kinds ``"straight"`` and ``"constriction"`` are bounded in y by
  two walls; ``"periodic"`` has no walls and is periodic in y as well.
* A wall is a :class:`Polyline`: vertices ``P_0 .. P_{n-1}``; segment ``k`` runs from ``P_k`` to
  ``P_{k+1}`` (a closed polyline adds segment ``n-1`` from ``P_{n-1}`` back to ``P_0``).
* The fluid lies on the polyline's ``fluid_side`` relative to the direction of travel. For a
  segment with direction ``d = B - A`` the *left* unit normal is ``n = (-d_y, d_x) / |d|``; for
  ``fluid_side = "right"`` the fluid normal is ``-n``. Signed distances are positive on the
  fluid side.
* The channel builders return the bottom wall running +x (fluid on its left, i.e. above) and the
  top wall running -x (fluid on its left, i.e. below), both with ``fluid_side = "left"``.

Nearest point (physics.md §4.2)
-------------------------------
For segment A→B, ``t = clamp(((P - A)·(B - A)) / |B - A|², 0, 1)`` and ``W = A + t (B - A)``. On a
polyline the nearest point is the global minimum over its segments (one imaginary wall particle
per polyline, ambiguity register #9). The sign of the distance uses the segment's fluid normal when
the foot is inside a segment and, when the foot is a vertex ``v``, the pseudo-normal
``n_in + n_out`` (sum of the unit fluid normals of the two segments meeting at ``v``; an open
polyline's end vertex uses its one segment's normal): ``sign((P - v)·(n_in + n_out))``. This gives
the correct side at both ridge (salient) and valley (re-entrant) kinks.

The paper's slope-intercept formulas (eqs. 13 and 14) are kept in :func:`paper_eq13_foot` and
:func:`paper_eq14_foot` only so the tests can document the sign error in the printed eq. 13.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "Channel",
    "Polyline",
    "check_fits",
    "constriction_channel",
    "fill_fluid",
    "fluid_area",
    "gap_between_walls",
    "in_fluid",
    "nearest_point_on_polyline",
    "nearest_point_on_segment",
    "paper_eq13_foot",
    "paper_eq14_foot",
    "straight_channel",
    "validate_polylines",
]

#: Grid spacing (rc) of the quadrature used by :func:`fluid_area` for ``kind = "polylines"``.
POLYLINE_AREA_SPACING = 0.05
#: Minimum signed distance (rc) from every wall of the points made by :func:`fill_fluid`.
FILL_MARGIN = 1e-9
#: Number of (point, segment) pairs evaluated at once; bounds the temporary memory.
_CHUNK_ELEMENTS = 1 << 21


@dataclass(frozen=True, eq=False)
class Polyline:
    """One wall: an ordered chain of vertices with the fluid on one side.

    Attributes:
        points: vertices, shape ``(n, 2)``, float64, read-only. A closed polyline does not repeat
            its first vertex at the end.
        fluid_side: ``"left"`` or ``"right"`` of the direction of travel.
        closed: whether a last segment joins the last vertex back to the first.
    """

    points: np.ndarray
    fluid_side: str = "left"
    closed: bool = False

    def __post_init__(self) -> None:
        pts = np.array(self.points, dtype=np.float64, copy=True)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ValueError(f"polyline points must have shape (n, 2), got {pts.shape}")
        pts.setflags(write=False)
        object.__setattr__(self, "points", pts)
        if self.fluid_side not in ("left", "right"):
            raise ValueError(f"fluid_side must be 'left' or 'right', got {self.fluid_side!r}")
        object.__setattr__(self, "closed", bool(self.closed))

    @property
    def segments(self) -> tuple[np.ndarray, np.ndarray]:
        """Segment start and end points ``(A, B)``, each of shape ``(m, 2)``."""
        pts = self.points
        if self.closed:
            return pts, np.roll(pts, -1, axis=0)
        return pts[:-1], pts[1:]

    def fluid_normals(self) -> np.ndarray:
        """Unit normals of the segments pointing into the fluid, shape ``(m, 2)``.

        Zero-length segments get a zero normal (:func:`validate_polylines` rejects them).
        """
        a, b = self.segments
        d = b - a
        length = np.hypot(d[:, 0], d[:, 1])
        safe = np.where(length > 0.0, length, 1.0)
        n = np.stack([-d[:, 1], d[:, 0]], axis=1) / safe[:, None]
        n[length == 0.0] = 0.0
        return n if self.fluid_side == "left" else -n

    def vertex_pseudo_normals(self) -> np.ndarray:
        """Pseudo-normal ``n_in + n_out`` of every vertex, shape ``(n, 2)`` (not normalised)."""
        n_seg = self.fluid_normals()
        n_pts = self.points.shape[0]
        pn = np.zeros((n_pts, 2))
        if self.closed:
            pn += n_seg  # segment k starts at vertex k
            pn += np.roll(n_seg, 1, axis=0)  # segment k-1 ends at vertex k
        else:
            pn[:-1] += n_seg
            pn[1:] += n_seg
        return pn

    def to_dict(self) -> dict[str, Any]:
        """The engine's form: ``{"points": [[x, y], ...], "fluid_side": ..., "closed": ...}``."""
        return {
            "points": [[float(x), float(y)] for x, y in self.points],
            "fluid_side": str(self.fluid_side),
            "closed": bool(self.closed),
        }

    def __repr__(self) -> str:
        return (
            f"Polyline(points={self.points.tolist()!r}, fluid_side={self.fluid_side!r}, "
            f"closed={self.closed!r})"
        )


@dataclass(frozen=True, eq=False)
class Channel:
    """The box ``[0, length] x [0, height]`` and its walls, in plain numbers: everything the
    functions of this module need (a configuration's ``ChannelConfig.to_geometry()`` makes one;
    nothing here reads a configuration).

    Attributes:
        length, height: the box; periodic in x, and in y too when there are no walls.
        walls: the wall polylines (the engine's order).
        inlet_end: where the inlet ends in x, for :func:`check_fits` (None: the fit is judged on
            the line x = 0 alone).
    """

    length: float
    height: float
    walls: tuple[Polyline, ...] = ()
    inlet_end: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "length", float(self.length))
        object.__setattr__(self, "height", float(self.height))
        object.__setattr__(self, "walls", tuple(self.walls))

    def bottom_and_top(self) -> tuple[Polyline, Polyline] | None:
        """The bottom and top walls when exactly two open walls bound the channel as the
        builders make them (the bottom from x = 0 to x = length with the fluid above, the top
        back from x = length to x = 0 with the fluid below), else None."""
        if len(self.walls) != 2:
            return None
        bottom, top = self.walls
        ends_ok = (
            bottom.points[0, 0] == 0.0
            and bottom.points[-1, 0] == self.length
            and top.points[0, 0] == self.length
            and top.points[-1, 0] == 0.0
        )
        open_left = all(not w.closed and w.fluid_side == "left" for w in self.walls)
        return (bottom, top) if ends_ok and open_left else None


def _channel(channel: Any) -> Channel:
    """``channel`` itself, refused with a clear message when it is not a :class:`Channel` (a
    configuration's ``[channel]`` section has a length, a height and walls too, but its walls
    are only the ``kind = "polylines"`` ones: build it with ``ChannelConfig.to_geometry()``)."""
    if not isinstance(channel, Channel):
        raise TypeError(
            f"expected a geometry.Channel, got {type(channel).__name__} (for a configuration's "
            "channel, pass ChannelConfig.to_geometry())"
        )
    return channel


def _dedupe(points: Sequence[Sequence[float]]) -> np.ndarray:
    """Drop consecutive duplicate vertices (zero-length regions collapse)."""
    pts = np.asarray(points, dtype=np.float64)
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.any(pts[1:] != pts[:-1], axis=1)
    return pts[keep]


# --------------------------------------------------------------------------------------------
# Channel builders
# --------------------------------------------------------------------------------------------


def straight_channel(length: float, height: float) -> list[Polyline]:
    """Flat walls at ``y = 0`` and ``y = height``.

    Returns ``[bottom, top]``: bottom ``(0, 0) → (L, 0)``, top ``(L, H) → (0, H)``, both with the
    fluid on the left (between them).
    """
    length, height = float(length), float(height)
    bottom = Polyline(np.array([[0.0, 0.0], [length, 0.0]]), "left", False)
    top = Polyline(np.array([[length, height], [0.0, height]]), "left", False)
    return [bottom, top]


def constriction_channel(
    length: float,
    height: float,
    inlet: float,
    converging: float,
    constriction: float,
    diverging: float,
    outlet: float,
    width: float,
) -> list[Polyline]:
    """The converging–diverging channel of physics.md §1.2.

    With wall indentation ``d = (H - W) / 2`` and ``x1 = inlet``, ``x2 = x1 + converging``,
    ``x3 = x2 + constriction``, ``x4 = x3 + diverging``:

    * bottom: ``(0, 0) → (x1, 0) → (x2, d) → (x3, d) → (x4, 0) → (L, 0)``
    * top: the bottom mirrored ``y → H - y``, in reverse order (runs -x).

    The five region lengths should sum to ``length`` (checked by the config); the last vertex is
    placed at ``x = length`` exactly. Zero-length regions are dropped (no repeated vertices).
    For the paper's W = 12: d = 14, slope 0.2, kink angle 11.3°.
    """
    length, height, width = float(length), float(height), float(width)
    d = 0.5 * (height - width)
    x1 = float(inlet)
    x2 = x1 + float(converging)
    x3 = x2 + float(constriction)
    x4 = x3 + float(diverging)
    bottom_pts = _dedupe([[0.0, 0.0], [x1, 0.0], [x2, d], [x3, d], [x4, 0.0], [length, 0.0]])
    top_pts = bottom_pts[::-1].copy()
    top_pts[:, 1] = height - top_pts[:, 1]
    return [Polyline(bottom_pts, "left", False), Polyline(top_pts, "left", False)]


# --------------------------------------------------------------------------------------------
# Nearest points
# --------------------------------------------------------------------------------------------


def nearest_point_on_segment(p: Any, a: Any, b: Any) -> np.ndarray:
    """Nearest point of segment ``a → b`` to ``p`` by vector projection (physics.md §4.2).

    ``t = clamp(((p - a)·(b - a)) / |b - a|², 0, 1)``, foot ``w = a + t (b - a)``. Handles any
    orientation (vertical segments included). A degenerate segment (``a == b``) returns ``a``.

    Args:
        p: one point ``(2,)`` or many points ``(n, 2)``.
        a, b: segment end points, ``(2,)`` each.

    Returns:
        The foot(s), same shape as ``p``.
    """
    p = np.asarray(p, dtype=np.float64)
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    d = b - a
    dd = float(d @ d)
    if dd == 0.0:
        return np.broadcast_to(a, p.shape).copy()
    t = np.clip(((p - a) @ d) / dd, 0.0, 1.0)[..., None]
    return np.where(t >= 1.0, b, a + t * d)  # exactly b when clamped at the end


def _nearest_no_images(
    p: np.ndarray, polyline: Polyline
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest point on ``polyline`` for points ``p`` (n, 2), without periodic images."""
    a, b = polyline.segments
    d = b - a
    dd = np.einsum("ij,ij->i", d, d)
    safe_dd = np.where(dd > 0.0, dd, 1.0)
    n_seg = polyline.fluid_normals()
    pseudo = polyline.vertex_pseudo_normals()
    n_vertices = polyline.points.shape[0]
    m = a.shape[0]

    n = p.shape[0]
    foot = np.empty((n, 2))
    dist = np.empty(n)
    signed = np.empty(n)
    chunk = max(1, _CHUNK_ELEMENTS // max(m, 1))
    for start in range(0, n, chunk):
        q = p[start : start + chunk]
        rel = q[:, None, :] - a[None, :, :]  # (c, m, 2)
        t_raw = np.einsum("cmk,mk->cm", rel, d) / safe_dd
        t_raw = np.where(dd > 0.0, t_raw, 0.0)
        t = np.clip(t_raw, 0.0, 1.0)
        w = np.where(t[:, :, None] >= 1.0, b[None, :, :], a[None, :, :] + t[:, :, None] * d)
        diff = q[:, None, :] - w
        d2 = np.einsum("cmk,cmk->cm", diff, diff)
        k = np.argmin(d2, axis=1)
        rows = np.arange(q.shape[0])
        tk = t_raw[rows, k]
        wk = w[rows, k]
        vec = q - wk
        # Normal used for the sign: the segment's, or the vertex pseudo-normal when clamped.
        normal = n_seg[k].copy()
        at_start = tk <= 0.0
        at_end = tk >= 1.0
        normal[at_start] = pseudo[k[at_start]]
        normal[at_end] = pseudo[(k[at_end] + 1) % n_vertices]
        sgn = np.sign(np.einsum("ck,ck->c", vec, normal))
        dk = np.sqrt(d2[rows, k])
        foot[start : start + chunk] = wk
        dist[start : start + chunk] = dk
        signed[start : start + chunk] = sgn * dk
    return foot, dist, signed


def nearest_point_on_polyline(
    points_p: Any, polyline: Polyline, period_x: float | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Globally nearest point of a polyline to each of many points.

    The minimum over all segments of the clamped vector projection
    (:func:`nearest_point_on_segment`). The signed distance is positive on the fluid side; at a
    vertex the sign is that of ``(p - v)·(n_in + n_out)`` (see the module docstring).

    Args:
        points_p: points, shape ``(n, 2)`` (a single ``(2,)`` point is accepted).
        polyline: the wall.
        period_x: if given, x is periodic with this period and the nearest point over the images
            ``p``, ``p - period_x`` and ``p + period_x`` is taken.

    Returns:
        ``(foot, distance, signed_distance)`` of shapes ``(n, 2)``, ``(n,)``, ``(n,)``. With
        ``period_x`` the foot is expressed in the same periodic image as ``p`` (so
        ``|p - foot| == distance``); it may lie outside ``[0, period_x]``.
    """
    p = np.asarray(points_p, dtype=np.float64)
    single = p.ndim == 1
    p = np.atleast_2d(p)
    if p.shape[-1] != 2:
        raise ValueError(f"points must have shape (n, 2), got {p.shape}")
    foot, dist, signed = _nearest_no_images(p, polyline)
    if period_x is not None:
        for shift in (-float(period_x), float(period_x)):
            shifted = p + np.array([shift, 0.0])
            f_i, d_i, s_i = _nearest_no_images(shifted, polyline)
            better = d_i < dist
            foot[better] = f_i[better] - np.array([shift, 0.0])
            dist[better] = d_i[better]
            signed[better] = s_i[better]
    if single:
        return foot[0], dist[0], signed[0]
    return foot, dist, signed


def paper_eq13_foot(p: Any, xb: float, yb: float, m: float, *, corrected: bool = False) -> Any:
    """x coordinate of the foot of the perpendicular from ``p`` to the line through
    ``(xb, yb)`` with slope ``m``, by the paper's eq. 13.

    As printed (``corrected=False``, wrong sign, physics.md §4.2)::

        x_w = (x_p + m y_p + m y_b - m² x_b) / (1 + m²)

    corrected (``corrected=True``)::

        x_w = (x_p + m y_p - m y_b + m² x_b) / (1 + m²)

    Counter-example to the printed form: line ``y = x + 1`` (``xb=0, yb=1, m=1``), point
    ``(1, 0)``: the true foot is ``(0, 1)`` but the printed formula gives ``x_w = 1``. Kept only for
    the tests; the code uses :func:`nearest_point_on_segment`.
    """
    p = np.asarray(p, dtype=np.float64)
    xp, yp = p[..., 0], p[..., 1]
    if corrected:
        return (xp + m * yp - m * yb + m * m * xb) / (1.0 + m * m)
    return (xp + m * yp + m * yb - m * m * xb) / (1.0 + m * m)


def paper_eq14_foot(p: Any, xb: float, yb: float, m: float) -> Any:
    """y coordinate of the foot of the perpendicular (paper eq. 14, correct as printed)::

    y_w = (m x_p + y_b - m x_b + m² y_p) / (1 + m²)
    """
    p = np.asarray(p, dtype=np.float64)
    xp, yp = p[..., 0], p[..., 1]
    return (m * xp + yb - m * xb + m * m * yp) / (1.0 + m * m)


# --------------------------------------------------------------------------------------------
# Fluid region
# --------------------------------------------------------------------------------------------


def _min_signed_distance(
    points: np.ndarray, polylines: Iterable[Polyline], period_x: float | None
) -> np.ndarray:
    """Minimum over walls of the signed distance (+inf with no walls)."""
    out = np.full(points.shape[0], np.inf)
    for pl in polylines:
        _, _, s = nearest_point_on_polyline(points, pl, period_x)
        np.minimum(out, s, out=out)
    return out


def in_fluid(
    points: Any, polylines: Sequence[Polyline], period_x: float | None = None
) -> np.ndarray:
    """Whether each point lies on the fluid side of every wall (signed distance >= 0 to each).

    With no polylines (``kind = "periodic"``) every point is fluid. Points exactly on a wall count
    as fluid. Only the walls are tested, not the box bounds.

    Note: for an open polyline that does not span the box (a baffle), "the fluid side" extends
    behind it through the pseudo-normals at its ends; build obstacles as closed polylines.

    Returns:
        bool array of shape ``(n,)``.
    """
    p = np.atleast_2d(np.asarray(points, dtype=np.float64))
    return _min_signed_distance(p, polylines, period_x) >= 0.0


def _shoelace(points: np.ndarray) -> float:
    x, y = points[:, 0], points[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def fluid_area(channel: Channel) -> float:
    """Area of the fluid region (rc²).

    * no walls (a periodic box): ``length * height``;
    * two walls bounding the channel (:meth:`Channel.bottom_and_top`: the straight and
      constriction builders' channels): exact, shoelace formula of the polygon bounded by the
      bottom wall (running +x) followed by the top wall (running -x). Paper values: 300 × 40
      straight → 12000; constriction ``12000 - 90 (40 - W)`` → 9120, 9480, 9840 for W = 8, 12, 16;
    * any other walls: quadrature on a grid of bin centres with spacing
      :data:`POLYLINE_AREA_SPACING` (0.05) over the box, using :func:`in_fluid` with
      ``period_x = length`` (deterministic; error of order spacing × wall length).
    """
    length, height = _channel(channel).length, channel.height
    if not channel.walls:
        return length * height
    pair = channel.bottom_and_top()
    if pair is not None:
        bottom, top = pair
        return abs(_shoelace(np.concatenate([bottom.points, top.points])))
    h = POLYLINE_AREA_SPACING
    nx = max(1, round(length / h))
    ny = max(1, round(height / h))
    dx, dy = length / nx, height / ny
    xs = (np.arange(nx) + 0.5) * dx
    count = 0
    for y in (np.arange(ny) + 0.5) * dy:
        row = np.column_stack([xs, np.full(nx, y)])
        count += int(np.count_nonzero(in_fluid(row, channel.walls, period_x=length)))
    return count * dx * dy


def fill_fluid(channel: Channel, density: float, rng: np.random.Generator) -> np.ndarray:
    """Uniform random fluid positions in the channel.

    ``N = round(density * fluid_area(channel))`` (half rounds up) points, uniform in the fluid
    region by vectorised rejection sampling from the box ``[0, L) x [0, H)``; every kept point is at
    least :data:`FILL_MARGIN` (1e-9) on the fluid side of every wall. T-22: W = 12 → 28440.

    Returns:
        positions, shape ``(N, 2)``, float64.
    """
    length, height = _channel(channel).length, channel.height
    area = fluid_area(channel)
    n_target = math.floor(float(density) * area + 0.5)
    box = np.array([length, height])
    if not channel.walls:
        return rng.random((n_target, 2)) * box
    acceptance = max(area / (length * height), 1e-3)
    kept: list[np.ndarray] = []
    n_kept = 0
    while n_kept < n_target:
        need = n_target - n_kept
        batch = int(need / acceptance * 1.1) + 64
        cand = rng.random((batch, 2)) * box
        ok = _min_signed_distance(cand, channel.walls, length) >= FILL_MARGIN
        cand = cand[ok]
        kept.append(cand)
        n_kept += cand.shape[0]
    out = np.concatenate(kept) if kept else np.empty((0, 2))
    return out[:n_target]


# --------------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------------


def _orient(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Sign of the cross product (b - a) × (c - a), broadcasting."""
    ab = b - a
    ac = c - a
    return np.sign(ab[..., 0] * ac[..., 1] - ab[..., 1] * ac[..., 0])


def _on_box(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Whether c lies in the bounding box of a, b (used for collinear points)."""
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    return np.all((c >= lo) & (c <= hi), axis=-1)


def _segments_intersect(
    a1: np.ndarray, b1: np.ndarray, a2: np.ndarray, b2: np.ndarray
) -> np.ndarray:
    """Pairwise closed-segment intersection test: (m1, m2) bool array (touching counts)."""
    p, q = a1[:, None, :], b1[:, None, :]
    r, s = a2[None, :, :], b2[None, :, :]
    d1 = _orient(r, s, p)
    d2 = _orient(r, s, q)
    d3 = _orient(p, q, r)
    d4 = _orient(p, q, s)
    proper = (d1 * d2 < 0) & (d3 * d4 < 0)
    touch = (
        ((d1 == 0) & _on_box(r, s, p))
        | ((d2 == 0) & _on_box(r, s, q))
        | ((d3 == 0) & _on_box(p, q, r))
        | ((d4 == 0) & _on_box(p, q, s))
    )
    return proper | touch


def _seg_name(k: int, n_vertices: int) -> str:
    return f"{k} (points {k}-{(k + 1) % n_vertices})"


def _pairs_text(pairs: np.ndarray, n1: int, n2: int, limit: int = 4) -> str:
    parts = [
        f"segment {_seg_name(int(i), n1)} and segment {_seg_name(int(j), n2)}"
        for i, j in pairs[:limit]
    ]
    more = f" and {len(pairs) - limit} more" if len(pairs) > limit else ""
    return ", ".join(parts) + more


def validate_polylines(polylines: Sequence[Polyline], length: float, height: float) -> None:
    """Check wall polylines for a box ``[0, length] x [0, height]``.

    Problems reported (all at once, separated by ``"; "``), each naming the polyline index and the
    segments (segment ``k`` joins points ``k`` and ``k+1``):

    * fewer than 2 points (3 for a closed polyline), non-finite coordinates;
    * a point outside the closed box (x may be exactly 0 or ``length``, y 0 or ``height``);
    * a zero-length segment (repeated point; a closed polyline must not repeat its first point);
    * self-intersection: two non-adjacent segments that cross or touch, or two adjacent segments
      that fold back on each other;
    * two polylines that cross or touch.

    Periodic images across x = 0 ≡ length are not tested for crossings.

    Raises:
        ValueError: with the list of problems.
    """
    problems: list[str] = []
    usable: list[int] = []
    for i, pl in enumerate(polylines):
        pts = pl.points
        n = pts.shape[0]
        if n < 2:
            problems.append(f"polyline {i}: needs at least 2 points, got {n}")
            continue
        if pl.closed and n < 3:
            problems.append(f"polyline {i}: a closed polyline needs at least 3 points, got {n}")
            continue
        if not np.all(np.isfinite(pts)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(pts), axis=1))[0])
            problems.append(f"polyline {i}: point {bad} has a non-finite coordinate")
            continue
        ok = True
        outside = ~(
            (pts[:, 0] >= 0.0) & (pts[:, 0] <= length) & (pts[:, 1] >= 0.0) & (pts[:, 1] <= height)
        )
        for k in np.flatnonzero(outside)[:4]:
            x, y = pts[k]
            problems.append(
                f"polyline {i}: point {k} ({x:g}, {y:g}) is outside the box "
                f"[0, {length:g}] x [0, {height:g}]"
            )
            ok = False
        a, b = pl.segments
        zero = np.flatnonzero(np.all(a == b, axis=1))
        for k in zero[:4]:
            j = (k + 1) % n
            hint = " (a closed polyline must not repeat its first point)" if j == 0 else ""
            problems.append(
                f"polyline {i}: segment {k} has zero length: points {k} and {j} coincide{hint}"
            )
            ok = False
        if not ok:
            continue
        m = a.shape[0]
        hit = _segments_intersect(a, b, a, b)
        idx_i, idx_j = np.triu_indices(m, k=1)
        adjacent = idx_j == idx_i + 1
        if pl.closed and m >= 3:
            adjacent |= (idx_i == 0) & (idx_j == m - 1)
        # Adjacent segments always share a vertex; they overlap only if they fold back.
        d = b - a
        cross = d[idx_i, 0] * d[idx_j, 1] - d[idx_i, 1] * d[idx_j, 0]
        dot = np.einsum("ij,ij->i", d[idx_i], d[idx_j])
        fold = adjacent & (cross == 0.0) & (dot < 0.0)
        bad = (hit[idx_i, idx_j] & ~adjacent) | fold
        if np.any(bad):
            pairs = np.column_stack([idx_i[bad], idx_j[bad]])
            problems.append(
                f"polyline {i} intersects itself: {_pairs_text(pairs, n, n)} cross or touch"
            )
            continue
        usable.append(i)
    for u, i in enumerate(usable):
        a1, b1 = polylines[i].segments
        for j in usable[u + 1 :]:
            a2, b2 = polylines[j].segments
            hit = _segments_intersect(a1, b1, a2, b2)
            if np.any(hit):
                pairs = np.argwhere(hit)
                n1 = polylines[i].points.shape[0]
                n2 = polylines[j].points.shape[0]
                problems.append(
                    f"polylines {i} and {j} cross: {_pairs_text(pairs, n1, n2)} "
                    f"(first of polyline {i}, second of polyline {j}) cross or touch"
                )
    if problems:
        raise ValueError("; ".join(problems))


# --------------------------------------------------------------------------------------------
# Fit checks
# --------------------------------------------------------------------------------------------


def _wall_y_at(points: np.ndarray, xs: np.ndarray, lower: bool) -> np.ndarray:
    """Height of an x-monotone wall at each x.

    ``lower=True`` (a bottom wall) returns the highest wall point above each x, ``lower=False`` (a
    top wall) the lowest; vertical segments are handled by taking both end points.
    """
    a, b = points[:-1], points[1:]
    x0 = np.minimum(a[:, 0], b[:, 0])
    x1 = np.maximum(a[:, 0], b[:, 0])
    out = np.full(xs.shape, -np.inf if lower else np.inf)
    for k in range(a.shape[0]):
        inside = (xs >= x0[k]) & (xs <= x1[k])
        if not np.any(inside):
            continue
        dx = b[k, 0] - a[k, 0]
        if dx == 0.0:
            cand = max(a[k, 1], b[k, 1]) if lower else min(a[k, 1], b[k, 1])
            y = np.full(np.count_nonzero(inside), cand)
        else:
            y = a[k, 1] + (xs[inside] - a[k, 0]) / dx * (b[k, 1] - a[k, 1])
        out[inside] = np.maximum(out[inside], y) if lower else np.minimum(out[inside], y)
    return out


def gap_between_walls(channel: Channel, xs: np.ndarray) -> np.ndarray | None:
    """The height between the bottom and the top wall at each x of ``xs`` (None unless two
    walls bound the channel, :meth:`Channel.bottom_and_top`)."""
    pair = channel.bottom_and_top()
    if pair is None:
        return None
    bottom, top = pair
    return _wall_y_at(top.points, xs, lower=False) - _wall_y_at(bottom.points, xs, lower=True)


def check_fits(channel: Channel, diameter: float) -> str | None:
    """Whether a disc (a capsule) of ``diameter`` fits in the channel's inlet.

    * no walls (a periodic box): the disc must be smaller than both box edges (no overlap with
      its image);
    * two walls bounding the channel (:meth:`Channel.bottom_and_top`) and an ``inlet_end``: the
      narrowest gap between the walls over ``x in [0, inlet_end]`` (the straight channel's
      inlet is the whole channel);
    * otherwise: the largest clearance (distance to the nearest wall) of a point on the line
      ``x = 0``, sampled every 0.01, must be at least ``diameter / 2``.

    The test is geometric (strict: ``diameter < gap``); it ignores the walls' interaction range.

    Returns:
        ``None`` if it fits, otherwise a message saying why not.
    """
    diameter = float(diameter)
    if not (math.isfinite(diameter) and diameter > 0.0):
        return f"diameter must be a positive number, got {diameter!r}"
    length, height = _channel(channel).length, channel.height
    if not channel.walls:
        edge = min(length, height)
        if diameter >= edge:
            return (
                f"a disc of diameter {diameter:g} does not fit in the periodic box "
                f"{length:g} x {height:g} (it would overlap its periodic image)"
            )
        return None
    pair = channel.bottom_and_top()
    if pair is not None and channel.inlet_end is not None:
        x_end = float(channel.inlet_end)
        bottom, top = pair
        xs = np.concatenate([[0.0, x_end], bottom.points[:, 0], top.points[:, 0]])
        xs = np.unique(xs[(xs >= 0.0) & (xs <= x_end)])
        gap = float(np.min(gap_between_walls(channel, xs)))
        if diameter >= gap:
            region = "the channel" if x_end >= length else "the inlet"
            return (
                f"a disc of diameter {diameter:g} does not fit: the narrowest gap between the "
                f"walls over {region} (x in [0, {x_end:g}]) is {gap:g}"
            )
        return None
    ys = np.linspace(0.0, height, max(2, round(height / 0.01) + 1))
    line = np.column_stack([np.zeros_like(ys), ys])
    best = float(np.max(_min_signed_distance(line, channel.walls, length)))
    if diameter >= 2.0 * best:
        return (
            f"a disc of diameter {diameter:g} does not fit at the inlet: the largest clearance "
            f"from the walls on the line x = 0 is {best:g} (a gap of {2 * best:g})"
        )
    return None
