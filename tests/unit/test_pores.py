"""Unit tests for mechanopore.analysis.pores (physics.md §6.3; T-19)."""

from __future__ import annotations

import pickle
from types import SimpleNamespace

import numpy as np
import pytest

from mechanopore.analysis.pores import (
    UNITS,
    PoreDensity,
    pore_density,
    pore_density_of_windows,
)
from mechanopore.analysis.strain import windowed_strain


def test_t19_anchor_values_exact():
    for eps, rho in [(0, 6.5), (5, 35.25), (10, 64.0), (15, 66.0), (20, 68.0)]:
        values, extrapolated = pore_density(eps, percent=True)
        assert values == rho  # exact
        assert extrapolated is False
    values, extrapolated = pore_density(np.array([0.0, 5.0, 10.0, 15.0, 20.0]), percent=True)
    assert np.array_equal(values, [6.5, 35.25, 64.0, 66.0, 68.0])
    assert not extrapolated.any()


def test_t19_fraction_input():
    values, extrapolated = pore_density(np.array([0.0, 0.05, 0.10, 0.15, 0.20]))
    np.testing.assert_allclose(values, [6.5, 35.25, 64.0, 66.0, 68.0], rtol=0, atol=1e-12)
    assert not extrapolated.any()


def test_t19_out_of_range():
    res = pore_density(-3.0, percent=True)
    assert res.values == 6.5 and res.extrapolated is False and res.below_range is True
    res = pore_density(25.0, percent=True)
    assert res.values == 68.0 and res.extrapolated is True and res.below_range is False
    res = pore_density(25.0, percent=True, out_of_range="linear")
    assert res.values == pytest.approx(70.0, abs=1e-12) and res.extrapolated is True
    assert pore_density(20.0, percent=True).extrapolated is False
    with pytest.raises(ValueError):
        pore_density(0.1, out_of_range="nope")


def test_t19_continuity_at_10_percent():
    lo = pore_density(10.0 - 1e-9, percent=True).values
    hi = pore_density(10.0 + 1e-9, percent=True).values
    assert lo == pytest.approx(64.0, abs=1e-7) and hi == pytest.approx(64.0, abs=1e-7)


def test_array_shapes_nan_and_container():
    eps = np.array([[-0.01, np.nan], [0.3, 0.02]])
    res = pore_density(eps)
    assert isinstance(res, PoreDensity) and len(res) == 2
    values, extrapolated = res
    assert values.shape == (2, 2)
    assert values[0, 0] == 6.5 and np.isnan(values[0, 1])
    assert values[1, 0] == 68.0 and values[1, 1] == pytest.approx(5.75 * 2 + 6.5, abs=1e-12)
    assert np.array_equal(extrapolated, [[False, False], [True, False]])
    assert np.array_equal(res.below_range, [[True, False], [False, False]])
    back = pickle.loads(pickle.dumps(res))
    assert np.array_equal(back.below_range, res.below_range)
    assert "I-pores" in UNITS and "mm²" in UNITS


def test_pore_density_of_windows_duck_typed():
    fake = SimpleNamespace(
        centres=np.array([1.0, 2.0]),
        avg_positive=np.array([0.05, 0.25]),
        strain=np.array([[0.0, 0.10, -0.02], [0.20, 0.30, 0.05]]),
    )
    r = pore_density_of_windows(fake)
    np.testing.assert_allclose(r.paper, [35.25, 68.0], atol=1e-12)
    assert np.array_equal(r.paper_extrapolated, [False, True])
    np.testing.assert_allclose(r.bond_mean, [(6.5 + 64 + 6.5) / 3, (68 + 68 + 35.25) / 3])
    assert r.bond_extrapolated.sum() == 1 and r.bond_below_range.sum() == 1
    df = r.to_frame()
    assert list(df["avg_positive_pct"]) == pytest.approx([5.0, 25.0])
    assert r.units == UNITS


def test_pore_density_of_real_windows():
    t = 2 * np.pi * np.arange(80) / 80
    ring = 12.0 * np.column_stack([np.cos(t), np.sin(t)])
    frames = np.stack([ring * 1.05 + [100.0 + 0.1 * i, 20.0] for i in range(20)])
    l0 = float(np.linalg.norm(ring[1] - ring[0]))
    w = windowed_strain(frames, l0)
    r = pore_density_of_windows(w)
    np.testing.assert_allclose(r.paper, 35.25, atol=1e-9)
    np.testing.assert_allclose(r.bond, 35.25, atol=1e-9)
