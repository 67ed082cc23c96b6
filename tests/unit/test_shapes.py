"""Unit tests for mechanopore.analysis.shapes (physics.md §6.4; T-20)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from mechanopore.analysis.shapes import (
    SHAPE_CLASSES,
    ShapeThresholds,
    classify,
    classify_contour,
    ensure_ccw,
    menger_curvature,
    resample_closed,
    shape_metrics,
)

R0 = 12.0
NC = 80
OFFSET = np.array([150.0, 20.0])  # place the shapes in the channel, away from the origin


# ---------------------------------------------------------------------------------------------
# Synthetic contours (dense closed curves, CCW, resampled to NC beads equally spaced in arc)
# ---------------------------------------------------------------------------------------------


def _arc(cx, cy, r, a0, a1, n=400):
    t = np.linspace(a0, a1, n, endpoint=False)
    return np.column_stack([cx + r * np.cos(t), cy + r * np.sin(t)])


def _seg(p, q, n=400):
    t = np.linspace(0.0, 1.0, n, endpoint=False)[:, None]
    return np.asarray(p, float) + t * (np.asarray(q, float) - np.asarray(p, float))


def _beads(dense: np.ndarray) -> np.ndarray:
    return resample_closed(dense, NC) + OFFSET


def circle() -> np.ndarray:
    t = 2 * np.pi * np.arange(NC) / NC
    return R0 * np.column_stack([np.cos(t), np.sin(t)]) + OFFSET


def ellipse(ratio=1.3, angle=0.0) -> np.ndarray:
    a, b = R0 * math.sqrt(ratio), R0 / math.sqrt(ratio)
    t = np.linspace(0, 2 * np.pi, 4000, endpoint=False)
    xy = np.column_stack([a * np.cos(t), b * np.sin(t)])
    c, s = math.cos(angle), math.sin(angle)
    return _beads(xy @ np.array([[c, s], [-s, c]]))


def limacon(e=0.1) -> np.ndarray:
    """The literal §6.4 test shape r = R0 (1 + e cos φ) (shifted)."""
    t = np.linspace(0, 2 * np.pi, 4000, endpoint=False)
    r = R0 * (1 + e * np.cos(t))
    return _beads(np.column_stack([r * np.cos(t), r * np.sin(t)]) + [3.0, -2.0])


def egg(k=0.2) -> np.ndarray:
    """Fore–aft asymmetric egg: a circle whose half-width grows linearly along x (blunt front)."""
    t = np.linspace(0, 2 * np.pi, 4000, endpoint=False)
    return _beads(np.column_stack([R0 * np.cos(t), R0 * np.sin(t) * (1 + k * np.cos(t))]))


def rounded_triangle(r_front=7.0, r_rear=3.0, x_front=8.0, x_rear=-6.0, y_rear=9.0):
    """Convex hull of three discs: front vertex (+x), two rear corners, flat rear side."""
    discs = [(x_front, 0.0, r_front), (x_rear, y_rear, r_rear), (x_rear, -y_rear, r_rear)]
    pts = np.vstack([_arc(x, y, r, 0, 2 * np.pi, 2000) for x, y, r in discs])
    v = pts[ConvexHull(pts).vertices]  # CCW in 2D
    return _beads(np.roll(v, -int(np.argmax(v[:, 0])), axis=0))


def bullet(r=10.0, length=14.0) -> np.ndarray:
    """Semicircular front (radius r) + rectangular rear of the given length."""
    c = np.vstack(
        [
            _arc(0, 0, r, -np.pi / 2, np.pi / 2),
            _seg((0, r), (-length, r)),
            _seg((-length, r), (-length, -r)),
            _seg((-length, -r), (0, -r)),
        ]
    )
    return _beads(np.roll(c, -200, axis=0))


def parachute(r=10.0, length=14.0, r_dimple=6.0, depth=3.0) -> np.ndarray:
    """The bullet with a circular dimple of the given depth cut into its flat rear."""
    h = math.sqrt(r_dimple**2 - (r_dimple - depth) ** 2)
    x0 = -length - (r_dimple - depth)
    th = math.atan2(h, -length - x0)
    c = np.vstack(
        [
            _arc(0, 0, r, -np.pi / 2, np.pi / 2),
            _seg((0, r), (-length, r)),
            _seg((-length, r), (-length, h)),
            _arc(x0, 0, r_dimple, th, -th),  # clockwise on the dimple circle: concave
            _seg((-length, -h), (-length, -r)),
            _seg((-length, -r), (0, -r)),
        ]
    )
    return _beads(np.roll(c, -200, axis=0))


def mushroom(cap_len=10.0, cap_half=13.0, stem_half=5.0, stem_len=14.0) -> np.ndarray:
    """Wide half-elliptic downstream cap on a narrow trailing stem with a rounded end."""
    t = np.linspace(-np.pi / 2, np.pi / 2, 800, endpoint=False)
    c = np.vstack(
        [
            np.column_stack([cap_len * np.cos(t), cap_half * np.sin(t)]),
            _seg((0, cap_half), (0, stem_half)),
            _seg((0, stem_half), (-stem_len, stem_half)),
            _arc(-stem_len, 0, stem_half, np.pi / 2, 3 * np.pi / 2),
            _seg((-stem_len, -stem_half), (0, -stem_half)),
            _seg((0, -stem_half), (0, -cap_half)),
        ]
    )
    return _beads(np.roll(c, -400, axis=0))


# ---------------------------------------------------------------------------------------------
# T-20
# ---------------------------------------------------------------------------------------------

T20 = {
    "circular": circle,
    "ellipse": ellipse,
    "egg": egg,
    "triangular": rounded_triangle,
    "bullet": bullet,
    "parachute": parachute,
    "mushroom": mushroom,
}


@pytest.mark.parametrize("label", sorted(T20))
def test_t20_synthetic_shapes_classified(label):
    contour = T20[label]()
    assert contour.shape == (NC, 2)
    got, m = classify_contour(contour, R0=R0)
    assert got == label, m
    assert got in SHAPE_CLASSES


def test_t20_extra_shapes():
    # equally sharp corners: pointed front + flat rear -> arrowhead (rule 3 precedes triangular)
    assert classify_contour(rounded_triangle(r_front=3.0, x_front=10.0, y_rear=8.0))[0] == (
        "arrowhead"
    )
    # the literal limaçon r = R0(1 + 0.1 cos φ) is a shifted circle to first order: AI ≈ 2.5e-4
    label, m = classify_contour(limacon(0.1))
    assert label == "circular"
    assert abs(m.AI) < 1e-3
    # a strongly asymmetric limaçon is an egg
    assert classify_contour(limacon(0.5))[0] == "egg"


def test_classification_invariant_under_translation_and_orientation():
    for label, make in T20.items():
        c = make()
        assert classify_contour(c + [-140.0, 7.5])[0] == label
        assert classify_contour(c[::-1])[0] == label  # CW input is reversed first


def test_thresholds_are_tunable():
    m = shape_metrics(circle())
    assert classify(m) == "circular"
    assert classify(m, thresholds=ShapeThresholds(circular_D=0.0)) == "ellipse"
    # dimple threshold scales with R0
    mp = shape_metrics(parachute(depth=1.0, r_dimple=40.0))  # shallow, nearly flat dimple
    assert mp.delta_r == pytest.approx(1.0, abs=0.05)
    strict = ShapeThresholds(parachute_solidity=0.0, parachute_kappa_r=-100.0)
    assert classify(mp, R0=12.0, thresholds=strict) == "parachute"  # 1.0 > 0.6
    assert classify(mp, R0=40.0, thresholds=strict) != "parachute"  # 1.0 < 2.0


# ---------------------------------------------------------------------------------------------
# Metrics
# ---------------------------------------------------------------------------------------------


def test_circle_metrics_exact():
    m = shape_metrics(circle())
    poly_area = 0.5 * NC * R0**2 * math.sin(2 * math.pi / NC)
    assert m.area == pytest.approx(poly_area, rel=1e-12)
    assert m.perimeter == pytest.approx(2 * NC * R0 * math.sin(math.pi / NC), rel=1e-12)
    assert (m.cx, m.cy) == pytest.approx(tuple(OFFSET), abs=1e-12)
    assert m.solidity == pytest.approx(1.0, abs=1e-12)
    assert m.kappa_f == pytest.approx(1.0, abs=1e-12)  # Menger curvature is exact on a circle
    assert m.kappa_r == pytest.approx(1.0, abs=1e-12)
    assert m.taylor_D == pytest.approx(0.0, abs=1e-12)
    assert m.AI == pytest.approx(0.0, abs=1e-12)
    assert m.W_ratio == pytest.approx(1.0, abs=1e-12)
    assert m.delta_r == pytest.approx(0.0, abs=1e-12)
    assert m.c2 < 1e-12 and m.c3 < 1e-12
    assert m.front_index == 0 and m.rear_index == NC // 2


def test_ellipse_metrics():
    m = shape_metrics(ellipse(1.3))
    # inscribed 80-gon of the ellipse: second moments within ~0.1 %
    assert m.a / m.b == pytest.approx(1.3, rel=2e-3)
    assert m.taylor_D == pytest.approx(0.3 / 2.3, abs=1e-3)
    assert m.D_xy == pytest.approx(0.3 / 2.3, abs=1e-3)
    assert m.theta == pytest.approx(0.0, abs=1e-9)
    assert m.a == pytest.approx(R0 * math.sqrt(1.3), rel=2e-3)
    # curvature at the end of the major axis a / b² (Menger over ±3 beads is 1.2 % lower)
    a, b = R0 * math.sqrt(1.3), R0 / math.sqrt(1.3)
    assert m.kappa_f == pytest.approx(a / b**2 * R0, rel=2e-2)
    assert m.c2 == pytest.approx(0.13, abs=0.01)
    mr = shape_metrics(ellipse(1.3, angle=math.pi / 6))
    assert mr.theta == pytest.approx(math.pi / 6, abs=1e-6)
    assert mr.taylor_D == pytest.approx(m.taylor_D, abs=1e-6)


def test_fourier_amplitude_convention():
    t = np.linspace(0, 2 * np.pi, 6000, endpoint=False)
    r = R0 * (1 + 0.05 * np.cos(3 * t) + 0.02 * np.cos(2 * t))
    c = resample_closed(np.column_stack([r * np.cos(t), r * np.sin(t)]), NC)
    m = shape_metrics(c)
    assert m.c3 == pytest.approx(0.05, abs=2e-3)
    assert m.c2 == pytest.approx(0.02, abs=2e-3)


def test_parachute_and_mushroom_metrics():
    m = shape_metrics(parachute(depth=3.0, r_dimple=6.0))
    assert m.delta_r == pytest.approx(3.0, abs=1e-9)
    # beads on the dimple arc / front semicircle (dense-polyline resampling: within 1e-3)
    assert m.kappa_r == pytest.approx(-R0 / 6.0, rel=1e-3)
    assert m.kappa_f == pytest.approx(R0 / 10.0, rel=1e-3)
    assert m.solidity < 0.98
    mm = shape_metrics(mushroom())
    assert mm.W_ratio == pytest.approx(26.0 / 10.0, rel=1e-3)
    assert mm.solidity < 0.99


def test_egg_and_bullet_metrics():
    me = shape_metrics(egg(0.2))
    assert me.AI == pytest.approx(-0.05, abs=2e-3)  # centroid shifted by k R0 / 4 toward the front
    mb = shape_metrics(bullet(10.0, 14.0))
    assert mb.kappa_r == pytest.approx(0.0, abs=1e-9)  # flat rear
    assert mb.D_xy == pytest.approx(4.0 / 44.0, rel=1e-9)
    assert mb.AI > 0


def test_menger_sign_and_helpers():
    c = circle()
    assert np.allclose(menger_curvature(c), 1.0 / R0, atol=1e-12)
    assert np.allclose(menger_curvature(c[::-1]), -1.0 / R0, atol=1e-12)
    cw = c[::-1]
    ccw = ensure_ccw(cw)
    assert np.array_equal(ccw[0], cw[0])
    assert shape_metrics(cw).area > 0
    sq = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]])
    rs = resample_closed(sq, 8)
    assert np.allclose(rs[1], [2.0, 0.0]) and np.allclose(rs[3], [4.0, 2.0])
    with pytest.raises(ValueError):
        shape_metrics(np.zeros((3, 2)))
