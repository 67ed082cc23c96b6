"""The one statistics module (analysis/stats.py): block averages of a time series."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mechanopore.analysis.stats import block_mean_error, block_means


def test_block_means_and_their_error():
    series = np.repeat([1.0, 2.0, 3.0, 4.0], 5)  # four blocks of five equal samples
    means, n = block_means(series, 4)
    np.testing.assert_array_equal(means, [1.0, 2.0, 3.0, 4.0])
    assert n == 4
    mean, err = block_mean_error(series, 4)
    assert mean == 2.5
    assert err == pytest.approx(np.std([1, 2, 3, 4], ddof=1) / 2.0, rel=1e-15)


def test_white_noise_error_is_the_standard_error():
    """For uncorrelated samples the block estimate is sigma / sqrt(N) within its own scatter
    (10 blocks: about 24 % relative; 3 such tolerances here)."""
    x = np.random.default_rng(4).normal(0.0, 2.0, 100_000)
    _, err = block_mean_error(x, 10)
    assert err == pytest.approx(2.0 / math.sqrt(x.size), rel=0.7)
    assert math.isnan(block_mean_error([1.0, 2.0], 1)[1])
