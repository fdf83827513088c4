"""Maths cross-checks of the statistics used by ebeac-report: IQM and bootstrap confidence intervals."""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose

from ebeac.stats import bootstrap_ci, iqm


def test_iqm_is_the_mean_of_the_middle_half():
    x = np.array([100.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, -50.0])  # n = 8: drop 2 at each end
    assert_allclose(iqm(x), np.mean([2.0, 3.0, 4.0, 5.0]))
    assert_allclose(iqm(np.array([1.0, 2.0, 9.0])), 4.0)  # n = 3: nothing trimmed (floor(3/4) = 0)


def test_iqm_along_an_axis_matches_per_column():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(9, 5))
    assert_allclose(iqm(x, axis=0), [iqm(x[:, j]) for j in range(5)])


def test_bootstrap_ci_of_the_mean_matches_the_normal_interval():
    rng = np.random.default_rng(1)
    x = rng.normal(3.0, 2.0, size=400)
    lo, hi = bootstrap_ci(x, statistic=lambda v, axis=0: np.mean(v, axis=axis), n_boot=4000)
    half = 1.96 * x.std(ddof=1) / np.sqrt(x.size)
    assert_allclose([lo, hi], [x.mean() - half, x.mean() + half], rtol=0, atol=0.1 * half)


def test_bootstrap_ci_covers_the_true_mean_about_95_percent_of_the_time():
    rng = np.random.default_rng(2)
    mean = lambda v, axis=0: np.mean(v, axis=axis)  # noqa: E731
    hits = 0
    for k in range(200):
        x = rng.normal(0.0, 1.0, size=40)
        lo, hi = bootstrap_ci(x, statistic=mean, n_boot=500, seed=k)
        hits += lo <= 0.0 <= hi
    assert 0.88 <= hits / 200 <= 0.99
