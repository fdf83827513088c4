"""Maths cross-checks of the statistics used by ebeac-report: IQM and bootstrap confidence intervals."""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose

from ebeac.analysis.stats import bootstrap_ci, iqm


def test_iqm_is_the_mean_of_the_middle_half():
    x = np.array([100.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, -50.0])  # n = 8: drop 2 at each end
    assert_allclose(iqm(x), np.mean([2.0, 3.0, 4.0, 5.0]))
    assert_allclose(iqm(np.array([1.0, 2.0, 9.0])), 4.0)  # n = 3: nothing trimmed (floor(3/4) = 0)


def test_iqm_along_an_axis_matches_per_column():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(9, 5))
    assert_allclose(iqm(x, axis=0), [iqm(x[:, j]) for j in range(5)])


def test_iqm_is_scipys_quarter_trimmed_mean_and_propagates_nan():
    from scipy.stats import trim_mean

    rng = np.random.default_rng(1)
    for n in range(1, 14):
        x = rng.normal(size=(n, 3))
        assert_allclose(iqm(x, axis=0), trim_mean(x, 0.25, axis=0), rtol=1e-12)
    x = np.array([[1.0, 1.0], [2.0, np.nan], [3.0, 3.0], [4.0, 4.0]])
    assert_allclose(iqm(x, axis=0), [2.5, np.nan])  # a NaN is not trimmed away as if it were the largest value
    assert np.isnan(iqm([1.0, 2.0, 3.0, np.nan])) and np.isnan(trim_mean([1.0, 2.0, 3.0, np.nan], 0.25))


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


def test_probability_of_improvement_is_the_normalised_mann_whitney_u():
    from scipy.stats import mannwhitneyu

    from ebeac.analysis.stats import probability_of_improvement

    rng = np.random.default_rng(3)
    x, y = rng.normal(0.5, 1.0, 7), np.round(rng.normal(0.0, 1.0, 5), 1)
    y[0] = x[0]  # a tie counts one half
    u = mannwhitneyu(x, y, alternative="greater").statistic
    assert_allclose(probability_of_improvement(x, y), u / (x.size * y.size))
    assert probability_of_improvement([np.inf, 3.0], [np.inf, 1.0]) == 2.5 / 4  # "never" (inf) ties with itself


def test_permutation_p_value_matches_scipys_exact_mann_whitney_test():
    from scipy.stats import mannwhitneyu

    from ebeac.analysis.stats import permutation_p_value

    rng = np.random.default_rng(4)
    for nx, ny, shift in ((3, 3, 5.0), (4, 5, 0.7), (6, 6, 0.0)):
        x, y = rng.normal(shift, 1.0, nx), rng.normal(0.0, 1.0, ny)
        exact = mannwhitneyu(x, y, alternative="greater", method="exact").pvalue
        assert_allclose(permutation_p_value(x, y), exact, rtol=1e-9)
    assert_allclose(permutation_p_value([5, 6, 7], [1, 2, 3]), 1 / 20)  # the floor with 3 seeds against 3
    # Monte-Carlo relabellings approach the exact value when the exact count is over n_max.
    x, y = rng.normal(0.8, 1.0, 10), rng.normal(0.0, 1.0, 10)
    exact = mannwhitneyu(x, y, alternative="greater", method="exact").pvalue
    assert abs(permutation_p_value(x, y, n_max=20_000) - exact) < 0.01


def test_permutation_p_value_with_ties_matches_the_direct_enumeration_of_u():
    """Success rates tie often (tenths). Against the definition itself: every relabelling's U summed pair by pair
    (wins[i, j] over labelled-X i and labelled-Y j, ties ½), exactly and with the same Monte-Carlo draws."""
    import itertools
    import math

    from ebeac.analysis.stats import permutation_p_value

    def direct(x, y, n_max=200_000, seed=0):
        pooled, n = np.concatenate([x, y]), len(x)
        wins = (pooled[:, None] > pooled[None, :]) + 0.5 * (pooled[:, None] == pooled[None, :])

        def u(idx):
            mask = np.zeros(pooled.size, bool)
            mask[list(idx)] = True
            return wins[np.ix_(mask, ~mask)].sum()

        observed = u(range(n))
        if math.comb(pooled.size, n) <= n_max:
            values = [u(c) for c in itertools.combinations(range(pooled.size), n)]
            return np.mean(np.asarray(values) >= observed - 1e-9)
        rng = np.random.default_rng(seed)
        values = [u(rng.permutation(pooled.size)[:n]) for _ in range(n_max)]
        return (1 + np.sum(np.asarray(values) >= observed - 1e-9)) / (1 + n_max)

    rng = np.random.default_rng(7)
    for nx, ny in ((3, 3), (5, 10), (10, 10), (7, 4)):
        x, y = rng.choice([0.0, 0.1, 0.5, 1.0], nx), rng.choice([0.0, 0.1, 0.2, 1.0], ny)
        assert_allclose(permutation_p_value(x, y), direct(x, y), rtol=0, atol=1e-12, err_msg=f"{x} {y}")
    x, y = rng.choice([0.0, 0.3, 0.6], 9), rng.choice([0.0, 0.3, 1.0], 9)  # 48620 splits: Monte Carlo below that
    assert_allclose(permutation_p_value(x, y, n_max=3000, seed=5), direct(x, y, 3000, 5), rtol=0, atol=1e-12)
    assert permutation_p_value([0.5] * 4, [0.5] * 4) == 1.0  # all tied: every relabelling's U equals the observed
    # a NaN (a run with no finite outcome) beats, ties and loses to nothing: as the pair-by-pair sum has it
    for x, y in (([0.9, np.nan, 0.8], [0.1, 0.2, 0.3]), ([np.nan, 0.5, 0.5, 1.0], [np.nan, np.nan, 0.5, 0.0, 0.2])):
        x, y = np.array(x), np.array(y)
        assert_allclose(permutation_p_value(x, y), direct(x, y), rtol=0, atol=1e-12, err_msg=f"{x} {y}")
        assert_allclose(permutation_p_value(x, y, n_max=5, seed=2), direct(x, y, 5, 2), rtol=0, atol=1e-12)


def test_two_sample_bootstrap_ci_of_a_mean_difference_matches_the_normal_interval():
    from ebeac.analysis.stats import two_sample_bootstrap_ci

    rng = np.random.default_rng(5)
    x, y = rng.normal(2.0, 1.0, 300), rng.normal(0.0, 2.0, 200)
    lo, hi = two_sample_bootstrap_ci(x, y, lambda a, b: a.mean() - b.mean(), n_boot=3000)
    half = 1.96 * np.sqrt(x.var(ddof=1) / x.size + y.var(ddof=1) / y.size)
    diff = x.mean() - y.mean()
    assert_allclose([lo, hi], [diff - half, diff + half], atol=0.1 * half)
