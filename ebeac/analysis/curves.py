"""Curves across seeds: evaluation metrics and training returns against training episodes, and when a run first
reaches a return."""

from __future__ import annotations

import math

import numpy as np

from ebeac.analysis.runs import HEADLINE_RETURN, Run

TRAIN_WINDOW = 20
"""Episodes in the moving average of training returns that decides Range 2/3 on the training curve (Choice: the
paper plots smoothed training episode rewards without saying how; 20 episodes = 2,000 Pick-and-Lift steps)."""


def episodes_to_reach_training(returns: np.ndarray, threshold: float, window: int = TRAIN_WINDOW) -> float:
    """The first episode count k >= ``window`` at which the mean return of episodes k − window + 1 .. k exceeds
    ``threshold`` (nan: never)."""
    if returns.size < window:
        return math.nan
    means = np.convolve(returns, np.ones(window) / window, mode="valid")  # means[i]: episodes i+1 .. i+window
    hits = np.flatnonzero(means > threshold)
    return float(hits[0] + window) if hits.size else math.nan


def curves(runs: list[Run], key: str, n_points: int = 40) -> tuple[np.ndarray, np.ndarray]:
    """``(grid (P,), values (n_runs, P))``: ``key`` against episodes, on a grid every run covers."""
    usable = [r for r in runs if key in r.metrics and np.isfinite(r.metrics[key]).any()]
    if not usable:
        return np.zeros(0), np.zeros((0, 0))
    # Only where every run has evaluations: from the latest first evaluation to the earliest last one.
    low = max(float(np.nanmin(r.metrics["episodes"])) for r in usable)
    top = min(float(np.nanmax(r.metrics["episodes"])) for r in usable)
    grid = np.linspace(low, max(low, top), n_points)
    values = []
    for r in usable:
        x, y = r.metrics["episodes"], r.metrics[key]
        ok = np.isfinite(y)
        values.append(np.interp(grid, x[ok], y[ok]))
    return grid, np.stack(values)


def training_curves(runs: list[Run], n_points: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """``(grid, values (n_runs, P))``: the :data:`TRAIN_WINDOW`-episode mean training return against episodes,
    over the episodes every run with training returns covers."""
    series = [r.train[1] for r in runs if r.train is not None and r.train[1].size >= TRAIN_WINDOW]
    if not series:
        return np.zeros(0), np.zeros((0, 0))
    top = min(s.size for s in series)
    grid = np.unique(np.linspace(TRAIN_WINDOW, top, n_points).round().astype(int))
    kernel = np.ones(TRAIN_WINDOW) / TRAIN_WINDOW
    values = np.stack([np.convolve(s[:top], kernel, mode="valid")[grid - TRAIN_WINDOW] for s in series])
    return grid.astype(float), values


def episodes_to_reach(run: dict, threshold: float, key: str = HEADLINE_RETURN) -> float:
    """Training episodes at the first evaluation whose return ``key`` (default: the headline policy's) exceeds
    ``threshold`` (nan: never)."""
    m = run.metrics
    ret = m.get(key)
    if ret is None:
        return math.nan
    hits = np.flatnonzero(ret > threshold)
    return float(m["episodes"][hits[0]]) if hits.size else math.nan
