"""The exact permutation test of the v1 endpoints (10 runs against 10: 184,756 relabellings), two ways, in turns.

    python benchmarks/permutation_test.py [--rounds 3] [--runs 10]

``direct``: every relabelling's Mann–Whitney U summed pair by pair (``wins[np.ix_(X, Y)].sum()``, one relabelling a
time), as ``ebeac.analysis.stats.permutation_p_value`` did up to 2026-12-23. ``ours``: that function now (U from the
pooled runs' row sums, every relabelling at once). Both give the same p-value (checked here and in
``tests/test_stats.py``). JSON on the last line: seconds per test (median of the rounds) and ``direct_over_ours``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import statistics
import time

import numpy as np

from ebeac.analysis.stats import permutation_p_value


def direct(x: np.ndarray, y: np.ndarray) -> float:
    pooled, n = np.concatenate([x, y]), x.size
    wins = (pooled[:, None] > pooled[None, :]) + 0.5 * (pooled[:, None] == pooled[None, :])

    def u(idx) -> float:
        mask = np.zeros(pooled.size, bool)
        mask[list(idx)] = True
        return float(wins[np.ix_(mask, ~mask)].sum())

    observed = u(range(n)) - 1e-9
    return float(np.mean([u(c) >= observed for c in itertools.combinations(range(pooled.size), n)]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--runs", type=int, default=10, help="runs per arm (10: the v1 main comparison's)")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    x = rng.choice(np.linspace(0, 1, 31), args.runs)  # mean success over 30 evaluations: ties happen
    y = rng.choice(np.linspace(0, 1, 31), args.runs)
    times: dict[str, list[float]] = {"direct": [], "ours": []}
    values = {}
    for _ in range(args.rounds):
        for name, fn in (("direct", direct), ("ours", permutation_p_value)):
            t0 = time.perf_counter()
            values[name] = fn(x, y)
            times[name].append(time.perf_counter() - t0)
            print(f"{name}: {times[name][-1]:.3f} s, p = {values[name]:.6f}", flush=True)
    assert values["direct"] == values["ours"], values
    med = {k: statistics.median(v) for k, v in times.items()}
    print(json.dumps({"runs_per_arm": args.runs, "seconds_per_test": med, "p_value": values["ours"],
                      "direct_over_ours": med["direct"] / med["ours"]}))  # fmt: skip


if __name__ == "__main__":
    main()
