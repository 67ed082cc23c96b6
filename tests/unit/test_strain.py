"""Unit tests for mechanopore.analysis.strain (physics.md §5.1, §6.1, §6.2, §6.5; T-21)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mechanopore.analysis.strain import (
    PAPER_EVENTS,
    area_centroid,
    area_drift,
    bond_lengths,
    capsule_centroid,
    capsule_speed,
    centre_offset,
    dimensionless_groups,
    event_frame,
    event_windows,
    exchange,
    fluid_inside,
    front_anchored_order,
    identity_order,
    inside_ids,
    perimeter_drift,
    points_in_polygon,
    polygon_area,
    polygon_perimeter,
    quiescent_l0,
    relabel,
    strain,
    transit_time,
    windowed_strain,
)

NC = 80
R0 = 12.0


def ring(radius=R0, centre=(35.0, 20.0), nc=NC):
    t = 2 * np.pi * np.arange(nc) / nc
    return radius * np.column_stack([np.cos(t), np.sin(t)]) + np.asarray(centre)


def deformed(seed=0, centre=(150.0, 20.0)):
    """A bumpy, elongated ring with a unique front bead (bead 0) and random radial noise."""
    rng = np.random.default_rng(seed)
    t = 2 * np.pi * np.arange(NC) / NC
    r = R0 * (1 + 0.08 * np.cos(t) + 0.05 * np.cos(2 * t)) + rng.normal(0, 0.15, NC)
    r[0] += 1.0
    return np.column_stack([r * np.cos(t), r * np.sin(t)]) + np.asarray(centre)


def rotate(beads, angle, about):
    c, s = math.cos(angle), math.sin(angle)
    rot = np.array([[c, -s], [s, c]])
    return (beads - about) @ rot.T + about


# ---------------------------------------------------------------------------------------------
# Polygon geometry
# ---------------------------------------------------------------------------------------------


def test_polygon_formulas():
    sq = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    assert polygon_area(sq) == pytest.approx(4.0, abs=1e-14)
    assert polygon_area(sq[::-1]) == pytest.approx(-4.0, abs=1e-14)
    assert polygon_perimeter(sq) == pytest.approx(8.0, abs=1e-14)
    np.testing.assert_allclose(bond_lengths(sq), [2.0, 2.0, 2.0, 2.0], atol=1e-14)
    # extra beads on the bottom edge move the bead mean but not the area centroid
    sq2 = np.array([[0, 0], [0.5, 0], [1, 0], [1.5, 0], [2, 0], [2, 2], [0, 2]], float)
    np.testing.assert_allclose(area_centroid(sq2), [1.0, 1.0], atol=1e-14)
    assert sq2.mean(axis=0)[1] < 0.6
    # an 80-gon of radius 12: A = ½ N R² sin(2π/N)
    b = ring()
    assert polygon_area(b) == pytest.approx(0.5 * NC * R0**2 * math.sin(2 * math.pi / NC), 1e-12)
    np.testing.assert_allclose(area_centroid(b), [35.0, 20.0], atol=1e-12)


def test_vectorised_over_leading_axes():
    frames = np.stack([[ring(centre=(10.0 * i, 5.0 * j)) for i in range(3)] for j in range(2)])
    assert frames.shape == (2, 3, NC, 2)
    assert polygon_area(frames).shape == (2, 3)
    assert bond_lengths(frames).shape == (2, 3, NC)
    c = area_centroid(frames)
    np.testing.assert_allclose(c[1, 2], [20.0, 5.0], atol=1e-12)
    assert front_anchored_order(frames).shape == (2, 3, NC)
    assert identity_order(frames).shape == (2, 3, NC)
    cc = capsule_centroid(frames + [300.0, 0.0], period_x=300.0)
    np.testing.assert_allclose(cc[1, 2], [20.0, 5.0], atol=1e-9)
    np.testing.assert_allclose(centre_offset(frames, c + 0.5), 0.5, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# T-21: strain bookkeeping
# ---------------------------------------------------------------------------------------------


def test_t21_rigid_motion_leaves_identity_strains_unchanged():
    b = deformed()
    l0 = quiescent_l0(ring())
    eps = strain(bond_lengths(b), l0)
    for angle, shift in [(0.3, (10.0, -3.0)), (2.1, (-140.0, 5.0)), (-1.0, (0.0, 0.0))]:
        moved = rotate(b, angle, about=np.array([150.0, 20.0])) + shift
        np.testing.assert_allclose(strain(bond_lengths(moved), l0), eps, rtol=0, atol=1e-12)


def test_t21_front_anchored_strains_unchanged_by_translation_and_small_rotation():
    b = deformed()
    l0 = quiescent_l0(ring())
    ref = strain(bond_lengths(relabel(b, front_anchored_order(b))), l0)
    for angle, shift in [(0.0, (37.0, -4.0)), (0.01, (0.0, 0.0)), (-0.02, (-100.0, 1.0))]:
        moved = rotate(b, angle, about=area_centroid(b)) + shift
        order = front_anchored_order(moved)
        assert order[0] == 0  # same front bead
        got = strain(bond_lengths(relabel(moved, order)), l0)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)


def test_t21_front_anchored_labels_stable():
    # rotating the regular ring by m·2π/Nc about its centre maps it onto itself:
    # the front-anchored contour is unchanged although every bead identity moved
    b = ring(centre=(150.0, 20.0))
    ref = relabel(b, front_anchored_order(b))
    for m in (1, 7, 40, 79):
        rot = rotate(b, 2 * math.pi * m / NC, about=np.array([150.0, 20.0]))
        order = front_anchored_order(rot)
        assert order[0] == (NC - m) % NC
        np.testing.assert_allclose(relabel(rot, order), ref, rtol=0, atol=1e-12)
    # tank-treading of a deformed capsule: same geometry, identities shifted by m
    d = deformed()
    ref = relabel(d, front_anchored_order(d))
    for m in (1, 13, 55):
        shifted = np.roll(d, m, axis=0)
        assert np.array_equal(relabel(shifted, front_anchored_order(shifted)), ref)


def test_front_anchored_convention():
    d = deformed()
    d = np.roll(d, 17, axis=0)  # front bead now has identity 17
    order = front_anchored_order(d)
    assert order[0] == 17 and order[1] == 18 and order[-1] == 16
    lab = relabel(d, order)
    assert np.argmax(lab[:, 0]) == 0
    # bond k of the relabelled contour = identity bond (17 + k) mod Nc
    np.testing.assert_allclose(bond_lengths(lab), np.roll(bond_lengths(d), -17), atol=0)
    # bead 1 is CCW of bead 0: towards +y at the front
    assert lab[1, 1] > lab[0, 1]
    # a clockwise contour still runs CCW in the front-anchored labelling
    cw = d[::-1]
    np.testing.assert_allclose(relabel(cw, front_anchored_order(cw)), lab, atol=0)
    assert np.array_equal(identity_order(d), np.arange(NC))


def test_t21_uniform_scaling_gives_strain_s():
    rest = np.stack([ring(centre=(35.0 + 0.01 * i, 20.0)) for i in range(5)])
    l0 = quiescent_l0(rest)
    assert l0 == pytest.approx(2 * R0 * math.sin(math.pi / NC), rel=1e-13)
    for s in (0.05, -0.03, 0.2):
        c = np.array([140.0, 20.0])
        scaled = (ring(centre=(140.0, 20.0)) - c) * (1 + s) + c
        np.testing.assert_allclose(strain(bond_lengths(scaled), l0), s, rtol=0, atol=1e-12)
    # also for an irregular contour, bond by bond
    d = deformed()
    np.testing.assert_allclose(
        strain(bond_lengths(1.07 * d), bond_lengths(d)), 0.07, rtol=0, atol=1e-12
    )
    frames = np.stack([(ring(centre=(0, 0)) * 1.04) + [100 + 0.1 * i, 20] for i in range(30)])
    w = windowed_strain(frames, l0)
    np.testing.assert_allclose(w.strain, 0.04, rtol=0, atol=1e-12)
    np.testing.assert_allclose(w.avg_positive, 0.04, atol=1e-12)
    np.testing.assert_allclose(w.frac_positive, 1.0)


def test_t21_windowing_averages_lengths_and_drops_empty_windows():
    base = ring(centre=(0.0, 0.0))
    l0 = quiescent_l0(base)
    xs = np.array([10.2, 10.7, 13.3])
    scales = np.array([1.1, 0.9, 1.02])
    frames = np.stack([base * s + [x, 20.0] for s, x in zip(scales, xs, strict=True)])
    w = windowed_strain(frames, l0)  # window 2: centres multiples of 1
    np.testing.assert_allclose(w.centres, [10.0, 11.0, 13.0, 14.0])  # 12 has no frames
    assert list(w.n_frames) == [2, 2, 1, 1]
    # frames at +10 % and -10 %: lengths average to l0 → ε = 0 and ε̄₊ = 0
    # (averaging max(ε, 0) per frame would have given 0.05)
    np.testing.assert_allclose(w.strain[0], 0.0, atol=1e-12)
    assert w.avg_positive[0] == pytest.approx(0.0, abs=1e-12)
    assert np.isnan(w.mean_positive[0]) or w.mean_positive[0] < 1e-12
    np.testing.assert_allclose(w.strain[2], 0.02, atol=1e-12)
    np.testing.assert_allclose(w.mean_length[1], l0, rtol=1e-12)
    np.testing.assert_allclose(w.centroid[0], [10.45, 20.0], atol=1e-12)
    np.testing.assert_allclose(w.contour[2], frames[2], atol=1e-12)
    # explicit centres, half-open windows [c − 1, c + 1)
    w2 = windowed_strain(frames, l0, xs, centres=[11.7, 12.0, 50.0])
    np.testing.assert_allclose(w2.centres, [11.7])
    assert list(w2.n_frames) == [1]
    df = w.to_frame()
    assert list(df.columns[:3]) == ["centre", "n_frames", "avg_positive"]
    assert len(w.bond_frame()) == 4 * NC


def test_windowed_statistics():
    base = ring(centre=(0.0, 0.0))
    l0 = quiescent_l0(base)
    # stretch the top/bottom: move beads 20 and 60 outwards (bonds 19, 20, 59, 60 lengthen)
    b = base.copy()
    b[20, 1] += 0.3
    b[60, 1] -= 0.3
    b[0, 0] -= 0.1  # front bead pulled in: bonds 79 and 0 shorten
    frames = np.stack([b + [140.0 + 0.05 * i, 20.0] for i in range(10)])
    w = windowed_strain(frames, l0, centres=[140.0])
    eps = strain(bond_lengths(relabel(frames[0], front_anchored_order(frames[0]))), l0)
    np.testing.assert_allclose(w.strain[0], eps, atol=1e-12)
    pos = eps[eps > 0]
    assert w.avg_positive[0] == pytest.approx(pos.sum() / NC, abs=1e-12)
    assert w.mean_positive[0] == pytest.approx(pos.mean(), abs=1e-12)
    assert w.frac_positive[0] == pytest.approx(pos.size / NC)
    assert w.max_strain[0] == pytest.approx(eps.max()) and w.min_strain[0] == pytest.approx(
        eps.min()
    )
    assert w.min_strain[0] < 0 < w.max_strain[0]
    wi = windowed_strain(frames, l0, centres=[140.0], front_anchored=False)
    np.testing.assert_allclose(wi.strain[0], strain(bond_lengths(frames[0]), l0), atol=1e-12)


# ---------------------------------------------------------------------------------------------
# Events, motion, conservation, exchange
# ---------------------------------------------------------------------------------------------


def _translating(n=200, x0=100.0, dx=0.5):
    base = ring(centre=(0.0, 0.0))
    return np.stack([base + [x0 + dx * i, 20.0] for i in range(n)])


def test_events():
    frames = _translating()  # centroid x = 100 + 0.5 i, front = cx + 12, rear = cx − 12
    assert event_frame(frames, 140.0, "centroid") == 80
    assert event_frame(frames, 140.0, "front") == 56
    assert event_frame(frames, 160.0, "rear") == 144
    assert event_frame(frames, 1000.0) is None
    with pytest.raises(ValueError):
        event_frame(frames, 1.0, "middle")
    ev = event_windows(frames)
    assert set(ev) == set(PAPER_EVENTS)
    assert ev["centroid_150"].frame == 100
    assert ev["front_140"].centroid_x == pytest.approx(128.0, abs=1e-9)
    w = windowed_strain(frames, quiescent_l0(frames), centres=[ev["centroid_140"].centroid_x])
    assert list(w.n_frames) == [4]  # x_c in [139, 141)
    short = event_windows(frames[:10])
    assert short["rear_160"].frame is None and short["rear_160"].centroid_x is None
    # periodic image: the same run shifted by one period
    assert event_frame(frames + [300.0, 0.0], 140.0, "front", period_x=300.0) == 56


def test_speed_and_transit():
    t = 0.1 * np.arange(500)
    x = 35.0 + 0.3 * t
    np.testing.assert_allclose(capsule_speed(t, x), 0.3, atol=1e-12)
    np.testing.assert_allclose(capsule_speed(t, x, window=2.0), 0.3, atol=1e-12)
    xw = np.mod(280.0 + 0.3 * t, 300.0)
    np.testing.assert_allclose(capsule_speed(t, xw, period_x=300.0), 0.3, atol=1e-9)
    rng = np.random.default_rng(1)
    noisy = x + rng.normal(0, 0.05, x.size)
    raw = capsule_speed(t, noisy)
    smooth = capsule_speed(t, noisy, window=5.0)
    assert np.std(smooth - 0.3) < 0.2 * np.std(raw - 0.3)
    # x = 35 + 0.3 t over t < 50 (x < 50): crossings interpolated between frames
    assert transit_time(t, x, 40.05, 45.01) == pytest.approx(4.96 / 0.3, rel=1e-9)
    assert math.isnan(transit_time(t, x, 140.0, 160.0))
    assert math.isnan(transit_time(t, x, 30.0, 40.0))  # start not observed


def test_area_and_perimeter_drift():
    b = np.stack([ring() * s for s in (1.0, 1.01, 0.98)])
    A0 = polygon_area(ring())
    P0 = polygon_perimeter(ring())
    np.testing.assert_allclose(area_drift(b, A0), [0.0, 1.01**2 - 1, 0.98**2 - 1], atol=1e-12)
    np.testing.assert_allclose(perimeter_drift(b, P0), [0.0, 0.01, -0.02], atol=1e-12)


def test_fluid_inside_and_exchange():
    b = ring(centre=(298.0, 20.0))  # straddles the periodic boundary x = 300 ≡ 0
    rng = np.random.default_rng(2)
    pts = np.column_stack([rng.uniform(0, 300, 20000), rng.uniform(0, 40, 20000)])
    d = np.hypot((pts[:, 0] - 298.0 + 150.0) % 300.0 - 150.0, pts[:, 1] - 20.0)
    clear = np.abs(d - R0) > 0.2  # away from the polygon's chords
    expected = int(np.sum((d < R0) & clear))
    n = fluid_inside(pts[clear], b, period_x=300.0)
    assert n == expected
    assert fluid_inside(pts[clear], b) < expected  # without the period the wrapped half is lost
    ids = inside_ids(pts[clear], b, ids=np.flatnonzero(clear), period_x=300.0)
    assert ids.size == expected and np.all(d[ids] < R0)
    sq = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    assert list(points_in_polygon([[0.5, 0.5], [1.5, 0.5], [0.5, -0.1]], sq)) == [
        True,
        False,
        False,
    ]
    entered, left = exchange([np.array([1, 2, 3]), np.array([2, 3, 4, 5]), np.array([5])])
    assert list(entered) == [2, 0] and list(left) == [1, 3]
    mask = np.array([[1, 1, 0], [0, 1, 1], [0, 1, 1]], bool)
    entered, left = exchange(mask)
    assert list(entered) == [1, 0] and list(left) == [1, 0]


def test_dimensionless_groups():
    g = dimensionless_groups(0.06)
    assert g["tau_w"] == pytest.approx(3.6, rel=1e-12)
    assert g["K_s"] == pytest.approx(84.9, abs=0.05)
    assert g["Ca_R"] / 0.06 == pytest.approx(5.09, abs=0.005)
    assert math.isnan(g["Re"]) and math.isnan(g["Ma"])
    g = dimensionless_groups(0.06, u_mean=2.49, eta_app=9.0)
    assert g["Re"] == pytest.approx(3 * 2.49 * 40 / 9.0)
    assert g["Ma"] == pytest.approx(2.49 / 6.5)


def test_anchor_option_and_max_x_selection_bias():
    d = deformed()
    assert np.array_equal(front_anchored_order(d, "angle"), front_anchored_order(d))
    with pytest.raises(ValueError):
        front_anchored_order(d, "nope")
    # thermal noise on a circular ring: max-x anchoring picks the bead that sticks out most,
    # so the averaged front bonds look stretched; the angle anchor does not (documented bias)
    rng = np.random.default_rng(3)
    f = 8000
    noisy = ring(centre=(0.0, 0.0))[None] + rng.normal(0.0, 0.13, (f, NC, 2))
    noisy += np.column_stack([140.0 + 1e-4 * np.arange(f), np.full(f, 20.0)])[:, None, :]
    l0 = quiescent_l0(noisy)
    wx = windowed_strain(noisy, l0, centres=[140.0])
    wa = windowed_strain(noisy, l0, centres=[140.0], anchor="angle")
    assert wx.n_frames[0] == f and wa.anchor == "angle"
    front_bonds = [NC - 1, 0]
    assert wx.strain[0, front_bonds].mean() > 0.008  # ≈ +1.2 % bias at this noise level
    assert abs(wa.strain[0, front_bonds].mean()) < 0.002  # noise level of an 8000-frame mean


def test_the_bead_sums_by_einsum_are_numpys_reductions_bit_for_bit():
    """``area_centroid`` sums over the beads with ``einsum`` (three times as fast over the last
    axis of two): the same bits as ``mean(axis=-2)`` and ``sum(axis=-2)``, for one frame, many
    frames and a stack of frame sets, beads of very different magnitudes included."""
    from mechanopore.analysis.strain import _bead_mean, _cross_terms, area_centroid

    rng = np.random.default_rng(11)
    for shape in ((80, 2), (500, 80, 2), (3, 7, 33, 2)):
        b = rng.normal(0.0, 1.0, shape) * 10.0 ** rng.integers(-3, 4, shape) + 250.0
        np.testing.assert_array_equal(_bead_mean(b), b.mean(axis=-2))
        ref = b.mean(axis=-2)
        r, cross = _cross_terms(b)
        nxt = np.roll(r, -1, axis=-2)
        num = ((r + nxt) * cross[..., None]).sum(axis=-2)
        want = ref + num / (6.0 * (0.5 * cross.sum(axis=-1))[..., None])
        np.testing.assert_array_equal(area_centroid(b), want)
