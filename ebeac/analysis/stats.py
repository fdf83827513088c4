"""Statistics across seeds: interquartile mean (IQM) and percentile-bootstrap confidence intervals.

Following Agarwal et al. 2021 ("Deep RL at the edge of the statistical precipice"): aggregate runs by
the IQM, the mean of the middle 50% of values, and report 95% percentile-bootstrap confidence
intervals by resampling runs (seeds) with replacement.

Choice: for n values the IQM trims ``floor(n / 4)`` from each end (``scipy.stats.trim_mean(x, 0.25)``);
with 3 seeds nothing is trimmed and it equals the mean.
"""

from __future__ import annotations

import numpy as np


def iqm(values, axis: int = 0) -> np.ndarray:
    """Interquartile mean along ``axis``: sort, drop ``floor(n/4)`` values at each end, average the rest.

    A NaN among the values makes the result NaN (as ``scipy.stats.trim_mean``): sorted last, it would otherwise be
    trimmed as if it were the largest value. Callers drop missing values first where that is meant."""
    x = np.sort(np.asarray(values, dtype=float), axis=axis)
    n = x.shape[axis]
    if n == 0:
        raise ValueError("iqm of no values")
    k = n // 4
    out = np.take(x, np.arange(k, n - k), axis=axis).mean(axis=axis)
    return np.where(np.isnan(x).any(axis=axis), np.nan, out)[()]


def bootstrap_ci(values, statistic=iqm, confidence: float = 0.95, n_boot: int = 2000, seed: int = 0) -> tuple:
    """Percentile-bootstrap CI of ``statistic`` over the first axis (the runs).

    ``values``: ``(n_runs,)`` or ``(n_runs, n_points)`` (a curve per run: one CI per point).
    Returns ``(low, high)`` with the shape of ``statistic(values)``.
    """
    x = np.asarray(values, dtype=float)
    n = x.shape[0]
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, n, size=(n_boot, n))
    stats = np.stack([statistic(x[i], axis=0) for i in idx])
    alpha = (1.0 - confidence) / 2.0
    return np.quantile(stats, alpha, axis=0), np.quantile(stats, 1.0 - alpha, axis=0)


def probability_of_improvement(x, y) -> float:
    """P(X > Y) + ½ P(X = Y) for one run X of ``x`` and one run Y of ``y`` drawn at random (Agarwal et al. 2021):
    the Mann–Whitney U statistic over ``len(x) · len(y)``. ``±inf`` are allowed (a censored "never")."""
    x, y = np.asarray(x, dtype=float)[:, None], np.asarray(y, dtype=float)[None, :]
    if x.size == 0 or y.size == 0:
        raise ValueError("probability_of_improvement needs at least one value on each side")
    return float(((x > y) + 0.5 * (x == y)).mean())


def two_sample_bootstrap_ci(x, y, statistic, confidence: float = 0.95, n_boot: int = 2000, seed: int = 0) -> tuple:
    """Percentile-bootstrap CI of ``statistic(x, y)``, resampling the runs of ``x`` and of ``y`` independently."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    rng = np.random.default_rng(seed)
    stats = [statistic(x[rng.integers(0, x.size, x.size)], y[rng.integers(0, y.size, y.size)]) for _ in range(n_boot)]
    alpha = (1.0 - confidence) / 2.0
    return float(np.quantile(stats, alpha)), float(np.quantile(stats, 1.0 - alpha))


def permutation_p_value(x, y, n_max: int = 200_000, seed: int = 0) -> float:
    """One-sided p-value of "X tends to be larger than Y": the fraction of relabellings of the pooled runs whose
    Mann–Whitney U is at least the observed one (exact over all relabellings when there are at most ``n_max``,
    else ``n_max`` random ones). With 3 runs against 3 the smallest possible value is 1/20 = 0.05."""
    import itertools
    import math

    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    pooled, n = np.concatenate([x, y]), x.size
    wins = (pooled[:, None] > pooled[None, :]) + 0.5 * (pooled[:, None] == pooled[None, :])  # wins[i, j]: i beats j
    # U of the runs labelled X (a set M of n) = Σ_{i∈M, j∉M} wins[i, j] = Σ_{i∈M} r_i − Σ_{i,j∈M} wins[i, j], r being
    # wins' row sums. Without NaN, within M every pair's two wins add up to 1 and each run ties itself (½), so the last
    # sum is n²/2 for every M. A NaN beats nothing, ties nothing (itself neither) and so is beaten by nothing: then the
    # last sum is computed per relabelling. Every term is a multiple of ½, so the sums are exact (tests/test_stats.py
    # checks them against the pair-by-pair sum).
    r = wins.sum(axis=1)

    def u(idx: np.ndarray) -> np.ndarray:  # idx: (K, n) labellings -> their U
        if not np.isnan(pooled).any():
            return r[idx].sum(axis=1) - n * n / 2
        return np.concatenate([r[c].sum(axis=1) - wins[c[:, :, None], c[:, None, :]].sum(axis=(1, 2))
                               for c in np.array_split(idx, max(1, idx.shape[0] // 10_000))])  # fmt: skip

    observed = float(u(np.arange(n)[None, :])[0]) - 1e-9
    if math.comb(pooled.size, n) <= n_max:
        count = math.comb(pooled.size, n)
        splits = itertools.chain.from_iterable(itertools.combinations(range(pooled.size), n))
        values = u(np.fromiter(splits, dtype=np.int64, count=count * n).reshape(count, n))
    else:  # Monte Carlo: (1 + hits) / (1 + draws), never 0 (the observed labelling counts as one draw)
        rng = np.random.default_rng(seed)
        values = u(np.array([rng.permutation(pooled.size)[:n] for _ in range(n_max)]).reshape(n_max, n))
        return float((1 + np.sum(values >= observed)) / (1 + n_max))
    return float(np.mean(np.asarray(values) >= observed))
