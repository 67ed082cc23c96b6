"""Unit tests for mechanopore.geometry (physics.md §1.2, §4.2; T-10, T-22)."""

from __future__ import annotations

import numpy as np
import pytest

from mechanopore.config import ChannelConfig
from mechanopore.geometry import (
    FILL_MARGIN,
    Channel,
    Polyline,
    check_fits,
    constriction_channel,
    fill_fluid,
    fluid_area,
    in_fluid,
    nearest_point_on_polyline,
    nearest_point_on_segment,
    paper_eq13_foot,
    paper_eq14_foot,
    straight_channel,
    validate_polylines,
)


def constriction(width: float = 12.0) -> ChannelConfig:
    return ChannelConfig(kind="constriction", constriction_width=width)


# --------------------------------------------------------------------------------------------
# T-10: nearest point on a segment
# --------------------------------------------------------------------------------------------


def test_segment_foot_is_the_true_minimum():
    """Random segments and points: the foot is on the segment, satisfies the optimality
    conditions (orthogonal in the interior, clamped at the ends) and is no farther than the best
    of a dense sampling of the segment."""
    rng = np.random.default_rng(20210101)
    n_samples = 4001
    samples = np.linspace(0.0, 1.0, n_samples)
    for _ in range(25):
        a, b = rng.uniform(-10, 10, size=(2, 2))
        p = rng.uniform(-20, 20, size=(100, 2))
        w = nearest_point_on_segment(p, a, b)
        d = b - a
        t = ((w - a) @ d) / (d @ d)
        assert np.all((t >= -1e-12) & (t <= 1 + 1e-12))
        # w lies on the line through a, b
        cross = (w - a)[:, 0] * d[1] - (w - a)[:, 1] * d[0]
        assert np.all(np.abs(cross) <= 1e-12 * (d @ d) * 10)
        scale = np.linalg.norm(p - a, axis=1) * np.linalg.norm(d) + 1e-300
        proj = np.einsum("ij,j->i", p - a, d)
        interior = (proj > 0) & (proj < d @ d)
        ortho = np.einsum("ij,j->i", p - w, d)
        assert np.all(np.abs(ortho[interior]) <= 1e-12 * scale[interior])
        assert np.array_equal(w[proj <= 0], np.broadcast_to(a, w[proj <= 0].shape))
        assert np.array_equal(w[proj >= d @ d], np.broadcast_to(b, w[proj >= d @ d].shape))
        # brute force over a dense sampling of the segment
        pts = a + samples[:, None] * d
        brute = np.min(np.linalg.norm(p[:, None, :] - pts[None, :, :], axis=2), axis=1)
        best = np.linalg.norm(p - w, axis=1)
        assert np.all(best <= brute * (1 + 1e-12) + 1e-12)
        # and the sampling comes within its resolution of the foot
        assert np.all(brute - best <= 0.5 * np.linalg.norm(d) / (n_samples - 1) + 1e-12)


def test_segment_single_point_vertical_and_degenerate():
    assert np.allclose(nearest_point_on_segment([3.0, 1.0], [0.0, 0.0], [2.0, 0.0]), [2.0, 0.0])
    assert np.allclose(nearest_point_on_segment([1.0, 5.0], [0.0, 0.0], [0.0, 4.0]), [0.0, 4.0])
    assert np.allclose(nearest_point_on_segment([1.0, 2.5], [0.0, 0.0], [0.0, 4.0]), [0.0, 2.5])
    out = nearest_point_on_segment(np.ones((3, 2)), [2.0, 2.0], [2.0, 2.0])
    assert out.shape == (3, 2) and np.all(out == 2.0)


def test_paper_eq14_and_corrected_eq13_agree_with_vector_foot():
    rng = np.random.default_rng(13)
    for _ in range(200):
        m = rng.uniform(-5.0, 5.0)
        xb, yb = rng.uniform(-10.0, 10.0, size=2)
        p = rng.uniform(-10.0, 10.0, size=(50, 2))
        direction = np.array([1.0, m]) / np.hypot(1.0, m)
        a = np.array([xb, yb]) - 100.0 * direction
        b = np.array([xb, yb]) + 100.0 * direction
        w = nearest_point_on_segment(p, a, b)  # the feet are interior (|p - base| < 30)
        np.testing.assert_allclose(
            paper_eq13_foot(p, xb, yb, m, corrected=True), w[:, 0], rtol=1e-12, atol=1e-12
        )
        np.testing.assert_allclose(paper_eq14_foot(p, xb, yb, m), w[:, 1], rtol=1e-12, atol=1e-12)


def test_printed_eq13_counter_example():
    """Line y = x + 1, point (1, 0): the true foot is (0, 1); the printed eq. 13 gives x_w = 1."""
    p = np.array([1.0, 0.0])
    xb, yb, m = 0.0, 1.0, 1.0
    true_foot = nearest_point_on_segment(p, [-5.0, -4.0], [5.0, 6.0])
    assert np.allclose(true_foot, [0.0, 1.0], atol=1e-15)
    assert paper_eq13_foot(p, xb, yb, m) == pytest.approx(1.0, abs=1e-15)
    assert paper_eq13_foot(p, xb, yb, m, corrected=True) == pytest.approx(0.0, abs=1e-15)
    assert paper_eq14_foot(p, xb, yb, m) == pytest.approx(1.0, abs=1e-15)


# --------------------------------------------------------------------------------------------
# T-10: nearest point on a polyline, signed distance
# --------------------------------------------------------------------------------------------


def test_polyline_nearest_matches_brute_force_over_segments():
    rng = np.random.default_rng(7)
    for closed in (False, True):
        for _ in range(20):
            pts = rng.uniform(0, 10, size=(int(rng.integers(3, 8)), 2))
            pl = Polyline(pts, "left", closed)
            p = rng.uniform(-2, 12, size=(300, 2))
            foot, dist, signed = nearest_point_on_polyline(p, pl)
            a, b = pl.segments
            candidates = np.stack([nearest_point_on_segment(p, a[k], b[k]) for k in range(len(a))])
            brute = np.min(np.linalg.norm(p[None] - candidates, axis=2), axis=0)
            np.testing.assert_allclose(dist, brute, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(np.linalg.norm(p - foot, axis=1), dist, rtol=1e-12)
            np.testing.assert_allclose(np.abs(signed), dist, rtol=1e-12)


def test_signed_distance_sign_flips_with_fluid_side():
    p = np.array([[1.0, 0.5], [1.0, -0.5], [3.0, 1.0], [-1.0, -1.0]])
    left = Polyline(np.array([[0.0, 0.0], [2.0, 0.0]]), "left")
    right = Polyline(np.array([[0.0, 0.0], [2.0, 0.0]]), "right")
    _, d, s_left = nearest_point_on_polyline(p, left)
    _, _, s_right = nearest_point_on_polyline(p, right)
    np.testing.assert_allclose(d, [0.5, 0.5, np.sqrt(2), np.sqrt(2)])
    np.testing.assert_array_equal(np.sign(s_left), [1, -1, 1, -1])
    np.testing.assert_array_equal(s_right, -s_left)


def test_straight_channel_signs_and_distances():
    bottom, top = straight_channel(300.0, 40.0)
    assert np.array_equal(bottom.points, [[0, 0], [300, 0]])
    assert np.array_equal(top.points, [[300, 40], [0, 40]])
    p = np.array([[10.0, 0.5], [10.0, -0.5], [150.0, 20.0], [290.0, 39.0], [290.0, 41.0]])
    _, _, s_b = nearest_point_on_polyline(p, bottom, period_x=300.0)
    _, _, s_t = nearest_point_on_polyline(p, top, period_x=300.0)
    np.testing.assert_allclose(s_b, [0.5, -0.5, 20.0, 39.0, 41.0], atol=1e-12)
    np.testing.assert_allclose(s_t, [39.5, 40.5, 20.0, 1.0, -1.0], atol=1e-12)
    np.testing.assert_array_equal(in_fluid(p, [bottom, top], 300.0), [1, 0, 1, 1, 0])


# (point, expected sign on the bottom wall, expected sign on the top wall, foot at a vertex?)
W12_CASES = [
    ((35.0, 0.5), 1, 1, None),
    ((35.0, -0.5), -1, 1, None),
    ((35.0, 39.5), 1, 1, None),
    ((35.0, 40.5), 1, -1, None),
    ((150.0, 14.5), 1, 1, None),  # constriction: bottom wall at y = 14, top at y = 26
    ((150.0, 13.5), -1, 1, None),
    ((150.0, 25.5), 1, 1, None),
    ((150.0, 26.5), 1, -1, None),
    # ridge kinks (salient solid corner): in the vertex sector above the corner
    ((139.9, 15.0), 1, 1, (140.0, 14.0)),
    ((160.1, 15.0), 1, 1, (160.0, 14.0)),
    ((139.9, 25.0), 1, 1, (140.0, 26.0)),
    ((160.1, 25.0), 1, 1, (160.0, 26.0)),
    # ... and just inside the solid below the ridge corners
    ((140.0, 13.9), -1, 1, None),
    ((160.0, 13.9), -1, 1, None),
    ((140.0, 26.1), 1, -1, None),
    # valley kinks (re-entrant solid corner) at x = 70 and 230
    ((70.0, 0.3), 1, 1, None),
    ((70.0, -0.3), -1, 1, (70.0, 0.0)),
    ((230.0, 0.3), 1, 1, None),
    ((230.0, -0.3), -1, 1, (230.0, 0.0)),
    ((70.1, -1.0), -1, 1, (70.0, 0.0)),  # solid-side vertex sector of the valley
    ((229.9, -1.0), -1, 1, (230.0, 0.0)),
    ((70.0, 39.7), 1, 1, None),
    ((70.0, 40.3), 1, -1, (70.0, 40.0)),
    ((230.0, 40.3), 1, -1, (230.0, 40.0)),
    # on the slopes, either side
    ((105.0, 7.5), 1, 1, None),
    ((105.0, 6.5), -1, 1, None),
    ((195.0, 33.5), 1, -1, None),
]


@pytest.mark.parametrize("point,sign_bottom,sign_top,vertex", W12_CASES)
def test_w12_channel_signed_distance(point, sign_bottom, sign_top, vertex):
    bottom, top = constriction(12.0).to_geometry().walls
    p = np.array([point])
    f_b, _, s_b = nearest_point_on_polyline(p, bottom, period_x=300.0)
    f_t, _, s_t = nearest_point_on_polyline(p, top, period_x=300.0)
    assert np.sign(s_b[0]) == sign_bottom
    assert np.sign(s_t[0]) == sign_top
    assert in_fluid(p, [bottom, top], 300.0)[0] == (sign_bottom > 0 and sign_top > 0)
    if vertex is not None:
        foot = f_b if sign_bottom < 0 or vertex[1] < 20 else f_t
        np.testing.assert_allclose(foot[0], vertex, atol=1e-12)


def test_w12_distances_at_a_few_points():
    bottom, _ = constriction(12.0).to_geometry().walls
    p = np.array([[150.0, 14.5], [35.0, 0.5], [139.9, 15.0], [105.0, 7.0]])
    _, _, s = nearest_point_on_polyline(p, bottom, period_x=300.0)
    slope_normal = np.array([-14.0, 70.0]) / np.hypot(14.0, 70.0)
    expected_slope = (np.array([105.0, 7.0]) - [70.0, 0.0]) @ slope_normal
    np.testing.assert_allclose(
        s, [0.5, 0.5, np.hypot(0.1, 1.0), expected_slope], rtol=1e-12, atol=1e-12
    )
    assert abs(expected_slope) < 1e-12  # (105, 7) lies on the converging slope


def test_on_the_wall_is_fluid_and_zero_distance():
    bottom, top = constriction(12.0).to_geometry().walls
    p = np.array([[140.0, 14.0], [70.0, 0.0], [105.0, 7.0], [150.0, 26.0]])
    _, d, _ = nearest_point_on_polyline(p, bottom, period_x=300.0)
    assert np.all(np.abs(d[:3]) < 1e-12)
    assert np.all(in_fluid(p, [bottom, top], 300.0))


def test_periodic_images_in_x():
    bottom, _ = straight_channel(300.0, 40.0)
    p = np.array([[-0.3, 0.5], [300.4, 0.5]])
    _, d_plain, _ = nearest_point_on_polyline(p, bottom)
    foot, d, s = nearest_point_on_polyline(p, bottom, period_x=300.0)
    np.testing.assert_allclose(d_plain, np.hypot([0.3, 0.4], 0.5))
    np.testing.assert_allclose(d, [0.5, 0.5])
    np.testing.assert_allclose(s, [0.5, 0.5])
    np.testing.assert_allclose(foot, [[-0.3, 0.0], [300.4, 0.0]], atol=1e-12)
    # the constriction walls join continuously across x = 0 = 300
    cb, _ = constriction(12.0).to_geometry().walls
    q = np.array([[0.0, 0.2], [300.0, 0.2], [-0.1, 39.9]])
    _, _, sq = nearest_point_on_polyline(q, cb, period_x=300.0)
    np.testing.assert_allclose(sq, [0.2, 0.2, 39.9], atol=1e-12)


def test_single_point_returns_scalars():
    bottom, _ = straight_channel(10.0, 4.0)
    foot, d, s = nearest_point_on_polyline(np.array([2.0, 1.0]), bottom)
    assert foot.shape == (2,) and np.ndim(d) == 0 and np.ndim(s) == 0
    assert (d, s) == (1.0, 1.0)


def test_closed_obstacle_inside_outside():
    square = Polyline(np.array([[5.0, 3.0], [7.0, 3.0], [7.0, 5.0], [5.0, 5.0]]), "right", True)
    p = np.array([[6.0, 4.0], [4.0, 4.0], [8.0, 6.0], [7.2, 5.2], [6.9, 4.9], [5.0, 2.0]])
    _, d, s = nearest_point_on_polyline(p, square)
    np.testing.assert_array_equal(np.sign(s), [-1, 1, 1, 1, -1, 1])
    np.testing.assert_allclose(d, [1.0, 1.0, np.sqrt(2), np.hypot(0.2, 0.2), 0.1, 1.0])


# --------------------------------------------------------------------------------------------
# Channel builders and areas
# --------------------------------------------------------------------------------------------


def test_constriction_channel_vertices():
    bottom, top = constriction_channel(300.0, 40.0, 70.0, 70.0, 20.0, 70.0, 70.0, 12.0)
    expected = [[0, 0], [70, 0], [140, 14], [160, 14], [230, 0], [300, 0]]
    np.testing.assert_array_equal(bottom.points, expected)
    np.testing.assert_array_equal(top.points, [[x, 40 - y] for x, y in expected[::-1]])
    assert bottom.fluid_side == top.fluid_side == "left"
    assert not bottom.closed and not top.closed
    # zero-length regions do not make repeated vertices
    b2, _ = constriction_channel(300.0, 40.0, 0.0, 150.0, 0.0, 150.0, 0.0, 12.0)
    np.testing.assert_array_equal(b2.points, [[0, 0], [150, 14], [300, 0]])


def test_polyline_is_read_only_and_serialises():
    pl = Polyline([[0, 0], [1, 2]], "right", False)
    assert pl.points.dtype == np.float64
    with pytest.raises(ValueError):
        pl.points[0, 0] = 5.0
    assert pl.to_dict() == {
        "points": [[0.0, 0.0], [1.0, 2.0]],
        "fluid_side": "right",
        "closed": False,
    }
    with pytest.raises(ValueError, match="fluid_side"):
        Polyline([[0, 0], [1, 0]], "up")


@pytest.mark.parametrize(
    "cfg,area",
    [
        (ChannelConfig(), 12000.0),
        (ChannelConfig(kind="constriction", constriction_width=12.0), 9480.0),
        (ChannelConfig(kind="constriction", constriction_width=8.0), 9120.0),
        (ChannelConfig(kind="constriction", constriction_width=16.0), 9840.0),
        (ChannelConfig(kind="periodic", length=20.0, height=20.0), 400.0),
    ],
)
def test_fluid_area_exact(cfg, area):
    assert fluid_area(cfg.to_geometry()) == pytest.approx(area, rel=1e-9)


def test_fluid_area_polylines_grid_estimate():
    walls = [
        {"points": [[0.0, 0.0], [20.0, 0.0]], "fluid_side": "left"},
        {"points": [[20.0, 10.0], [0.0, 10.0]], "fluid_side": "left"},
    ]
    plain = ChannelConfig(kind="polylines", length=20.0, height=10.0, walls=walls)
    assert fluid_area(plain.to_geometry()) == pytest.approx(200.0, rel=1e-9)
    post = {
        "points": [[5.0, 3.0], [7.0, 3.0], [7.0, 5.0], [5.0, 5.0]],
        "fluid_side": "right",
        "closed": True,
    }
    with_post = ChannelConfig(kind="polylines", length=20.0, height=10.0, walls=[*walls, post])
    # grid of spacing 0.05: the error is at most about spacing x perimeter = 0.4
    assert fluid_area(with_post.to_geometry()) == pytest.approx(196.0, abs=0.4)


# --------------------------------------------------------------------------------------------
# Filling (T-22)
# --------------------------------------------------------------------------------------------


def test_fill_fluid_w12_count_and_placement():
    cfg = constriction(12.0)
    pos = fill_fluid(cfg.to_geometry(), 3.0, np.random.default_rng(1))
    assert pos.shape == (28440, 2)
    walls = cfg.to_geometry().walls
    assert np.all(in_fluid(pos, walls, 300.0))
    for wall in walls:
        _, _, s = nearest_point_on_polyline(pos, wall, period_x=300.0)
        assert np.all(s >= FILL_MARGIN)
    assert np.all((pos[:, 0] >= 0) & (pos[:, 0] < 300) & (pos[:, 1] > 0) & (pos[:, 1] < 40))
    # uniform: the constriction throat (20 x 12 = 240 of 9480) gets its share within 5 sigma
    throat = np.count_nonzero((pos[:, 0] >= 140) & (pos[:, 0] < 160))
    expected = 28440 * 240 / 9480
    assert abs(throat - expected) < 5 * np.sqrt(expected)
    again = fill_fluid(cfg.to_geometry(), 3.0, np.random.default_rng(1))
    np.testing.assert_array_equal(pos, again)


@pytest.mark.parametrize(
    "cfg,n",
    [
        (ChannelConfig(), 36000),
        (ChannelConfig(kind="constriction", constriction_width=8.0), 27360),
        (ChannelConfig(kind="constriction", constriction_width=16.0), 29520),
        (ChannelConfig(kind="periodic", length=20.0, height=20.0), 1200),
    ],
)
def test_fill_fluid_counts(cfg, n):
    pos = fill_fluid(cfg.to_geometry(), 3.0, np.random.default_rng(0))
    assert pos.shape == (n, 2)
    assert np.all(in_fluid(pos, cfg.to_geometry().walls, cfg.length))


# --------------------------------------------------------------------------------------------
# Validation and fit checks
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("closed", [False, True])
def test_validate_polylines_catches_figure_eight(closed):
    eight = Polyline(np.array([[5.0, 3.0], [9.0, 7.0], [9.0, 3.0], [5.0, 7.0]]), "right", closed)
    floor = Polyline(np.array([[0.0, 0.0], [20.0, 0.0]]), "left")
    with pytest.raises(ValueError) as info:
        validate_polylines([floor, eight], 20.0, 10.0)
    msg = str(info.value)
    assert "polyline 1 intersects itself" in msg
    assert "segment 0 (points 0-1) and segment 2 (points 2-3)" in msg


def test_validate_polylines_accepts_the_channels():
    for cfg in (ChannelConfig(), constriction(8.0), constriction(12.0), constriction(16.0)):
        validate_polylines(cfg.to_geometry().walls, cfg.length, cfg.height)
    square = Polyline(np.array([[5.0, 3.0], [7.0, 3.0], [7.0, 5.0], [5.0, 5.0]]), "right", True)
    validate_polylines([*straight_channel(20.0, 10.0), square], 20.0, 10.0)


def test_validate_polylines_other_problems():
    def problem(polylines):
        with pytest.raises(ValueError) as info:
            validate_polylines(polylines, 20.0, 10.0)
        return str(info.value)

    a = Polyline(np.array([[0.0, 1.0], [20.0, 6.0]]), "left")
    b = Polyline(np.array([[20.0, 2.0], [0.0, 8.0]]), "left")
    assert "polylines 0 and 1 cross" in problem([a, b])
    out = Polyline(np.array([[0.0, 0.0], [21.0, 0.0]]), "left")
    assert "polyline 0: point 1 (21, 0) is outside the box [0, 20] x [0, 10]" in problem([out])
    dup = Polyline(np.array([[0.0, 0.0], [5.0, 0.0], [5.0, 0.0], [20.0, 0.0]]), "left")
    assert "segment 1 has zero length" in problem([dup])
    fold = Polyline(np.array([[0.0, 1.0], [10.0, 1.0], [5.0, 1.0]]), "left")
    assert "polyline 0 intersects itself" in problem([fold])
    touch = Polyline(np.array([[1.0, 1.0], [4.0, 1.0], [4.0, 4.0], [2.0, 1.0]]), "left")
    assert "segment 0 (points 0-1) and segment 2 (points 2-3)" in problem([touch])
    short = Polyline(np.array([[1.0, 1.0]]), "left")
    assert "needs at least 2 points" in problem([short])
    tri = Polyline(np.array([[1.0, 1.0], [2.0, 1.0]]), "left", True)
    assert "closed polyline needs at least 3 points" in problem([tri])
    both = problem([out, dup])  # every problem is reported
    assert "polyline 0" in both and "polyline 1" in both


def test_check_fits():
    assert check_fits(ChannelConfig().to_geometry(), 24.0) is None
    assert check_fits(constriction(12.0).to_geometry(), 24.0) is None
    msg = check_fits(ChannelConfig(height=30.0).to_geometry(), 32.0)
    assert msg is not None and "32" in msg and "30" in msg
    narrow_inlet = ChannelConfig(
        kind="constriction",
        inlet_length=0.0,
        converging_length=140.0,
        constriction_length=20.0,
        diverging_length=70.0,
        outlet_length=70.0,
        constriction_width=12.0,
    )
    assert check_fits(narrow_inlet.to_geometry(), 24.0) is None  # the gap at x = 0 is still 40
    assert check_fits(constriction(12.0).to_geometry(), 40.0) is not None
    assert (
        check_fits(ChannelConfig(kind="periodic", length=20.0, height=20.0).to_geometry(), 24.0)
        is not None
    )
    assert (
        check_fits(ChannelConfig(kind="periodic", length=40.0, height=40.0).to_geometry(), 24.0)
        is None
    )
    polys = ChannelConfig(
        kind="polylines",
        length=40.0,
        height=30.0,
        walls=[
            {"points": [[0.0, 0.0], [40.0, 0.0]], "fluid_side": "left"},
            {"points": [[40.0, 30.0], [0.0, 30.0]], "fluid_side": "left"},
        ],
    )
    assert check_fits(polys.to_geometry(), 24.0) is None
    assert check_fits(polys.to_geometry(), 32.0) is not None
    assert check_fits(ChannelConfig().to_geometry(), -1.0) is not None


def test_geometry_takes_plain_polylines():
    """The geometry functions take a Channel of plain numbers and polylines (issue 9:
    "geometry.py taking plain polylines"); a configuration only builds one."""
    bottom = Polyline([[0.0, 0.0], [4.0, 0.0], [6.0, 1.0], [10.0, 1.0]])
    top = Polyline([[10.0, 5.0], [0.0, 5.0]])
    ch = Channel(10.0, 5.0, (bottom, top), inlet_end=4.0)
    assert ch.bottom_and_top() == (bottom, top)
    # exact: the trapezoid's 10 x 5 minus the ramp (1) and the raised floor (4 x 1)
    assert fluid_area(ch) == pytest.approx(50.0 - 1.0 - 4.0, rel=1e-12)
    # the narrowest gap over the inlet x in [0, 4] is 5; over the whole channel it is 4
    assert check_fits(ch, 4.5) is None
    assert "is 4" in check_fits(Channel(10.0, 5.0, (bottom, top), inlet_end=10.0), 4.5)
    pos = fill_fluid(ch, 2.0, np.random.default_rng(3))
    assert len(pos) == 90 and np.all(in_fluid(pos, ch.walls, 10.0))
    # walls that are not the two bounding walls fall back on the quadrature
    post = Polyline([[2.0, 2.0], [3.0, 2.0], [3.0, 3.0], [2.0, 3.0]], "right", closed=True)
    with_post = Channel(10.0, 5.0, (bottom, top, post))
    assert with_post.bottom_and_top() is None
    assert fluid_area(with_post) == pytest.approx(44.0, abs=0.05)
    # a channel with no walls is the periodic box
    assert fluid_area(Channel(3.0, 2.0)) == 6.0


def test_the_configured_channels_build_the_same_walls_as_the_builders():
    """ChannelConfig.to_geometry() is the builders' channel of its kind."""
    cfg = ChannelConfig(kind="constriction", constriction_width=8.0)
    g = cfg.to_geometry()
    made = constriction_channel(300.0, 40.0, 70.0, 70.0, 20.0, 70.0, 70.0, 8.0)
    for a, b in zip(g.walls, made, strict=True):
        np.testing.assert_array_equal(a.points, b.points)
    assert g.inlet_end == 70.0 and ChannelConfig().to_geometry().inlet_end == 300.0
    assert ChannelConfig(kind="periodic").to_geometry().walls == ()


def test_a_configuration_section_is_refused_with_the_fix():
    """A ChannelConfig has a length, a height and walls too (only the polylines kind's): taken
    as a Channel it would be a periodic box, so the geometry functions refuse it."""
    for call in (
        lambda c: fluid_area(c),
        lambda c: fill_fluid(c, 3.0, np.random.default_rng(0)),
        lambda c: check_fits(c, 10.0),
    ):
        with pytest.raises(TypeError, match=r"ChannelConfig.to_geometry\(\)"):
            call(constriction(12.0))
