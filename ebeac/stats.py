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
    """Interquartile mean along ``axis``: sort, drop ``floor(n/4)`` values at each end, average the rest."""
    x = np.sort(np.asarray(values, dtype=float), axis=axis)
    n = x.shape[axis]
    if n == 0:
        raise ValueError("iqm of no values")
    k = n // 4
    return np.take(x, np.arange(k, n - k), axis=axis).mean(axis=axis)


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
