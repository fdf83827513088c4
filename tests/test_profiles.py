"""Performance profiles and the probability of improvement (profiles.*, improvement.*, profiles.png), checked against
independent computations: a brute-force count, scipy's Mann–Whitney U, and the rliable package itself (its point
estimates exactly, its bootstrap intervals within Monte Carlo error: rliable draws from numpy's global generator)."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from rliable import library as rly
from rliable import metrics as rly_metrics
from scipy.stats import mannwhitneyu

from ebeac.analysis.cli import plot_main, report_main
from ebeac.analysis.profiles import TAUS, profile, profile_ci
from ebeac.analysis.stats import probability_of_improvement, two_sample_bootstrap_ci
from tests.fake_runs import write_run


def test_profile_is_the_fraction_of_runs_above_each_threshold():
    scores = np.array([0.0, 0.3, 0.3, 0.65, 1.0])
    brute = [sum(1 for s in scores if s > t and not np.isclose(s, t)) / scores.size for t in TAUS]
    assert profile(scores) == pytest.approx(brute)
    # a score equal to τ up to float rounding does not exceed it
    assert profile(np.array([0.1 + 0.2]), np.array([0.3]))[0] == 0.0 and 0.1 + 0.2 > 0.3
    assert profile(np.array([0.2, 0.4]), np.array([0.0, 0.3, 1.0])).tolist() == [1.0, 0.5, 0.0]


def test_profile_matches_rliable():
    rng = np.random.default_rng(0)
    scores = rng.uniform(size=40)
    np.random.seed(0)  # rliable's bootstrap draws from the global generator
    taus = TAUS[::5]  # 0, 0.05, ..., 1 (rliable's loop over thresholds is slow)
    point, ci = rly.create_performance_profile({"a": scores[:, None]}, taus, reps=4000)
    assert profile(scores, taus) == pytest.approx(point["a"])
    lo, hi = profile_ci(scores, taus, n_boot=4000)
    # Monte Carlo error of a 2.5% quantile of a fraction of 40 runs: within two steps of 1/40
    assert np.abs(lo - ci["a"][0]).max() <= 2 / 40 + 1e-9 and np.abs(hi - ci["a"][1]).max() <= 2 / 40 + 1e-9
    assert np.mean(np.abs(lo - ci["a"][0])) < 0.01 and np.mean(np.abs(hi - ci["a"][1])) < 0.01


def test_probability_of_improvement_matches_mann_whitney_and_rliable():
    rng = np.random.default_rng(1)
    ties = (np.array([0.1, 0.5, 0.5, 1.0]), np.array([0.5, 0.5, 0.0]))
    for x, y in [(rng.uniform(size=7), rng.uniform(size=5)), ties]:
        u = mannwhitneyu(x, y, alternative="greater").statistic
        assert probability_of_improvement(x, y) == pytest.approx(u / (x.size * y.size))
        assert probability_of_improvement(x, y) == pytest.approx(
            rly_metrics.probability_of_improvement(x[:, None], y[:, None])
        )
    x, y = rng.uniform(size=25), rng.uniform(0.2, 1.2, size=20)
    np.random.seed(1)
    pair = [x[:, None], y[:, None]]

    def poi(a, b):
        return np.array([rly_metrics.probability_of_improvement(a, b)])

    _, ci = rly.get_interval_estimates({"x,y": pair}, poi, reps=2000)
    lo, hi = two_sample_bootstrap_ci(x, y, probability_of_improvement, n_boot=2000)
    assert lo == pytest.approx(ci["x,y"][0, 0], abs=0.02) and hi == pytest.approx(ci["x,y"][1, 0], abs=0.02)


def test_report_writes_profiles_and_improvement_and_plot_draws_them(tmp_path, capsys):
    rng = np.random.default_rng(2)
    runs = tmp_path / "runs"
    finals = {}
    for arm, algo, h, env, n in (("sac", "sac", "-", "drake_env/PickAndLift-v0", 4),
                                 ("ebeac", "ebeac", "grasp", "drake_env/PickAndLift-v0", 3),
                                 ("ebeac-v1", "ebeac", "com", "drake_env/PickAndLift-v1", 3)):  # fmt: skip
        for k in range(n):
            succ = rng.choice([0.0, 0.1, 0.3, 0.6, 1.0], size=3)
            write_run(runs, f"{arm}-s{k}", algo, succ, h, env, k, total_steps=3000)
            finals.setdefault(arm, []).append((succ[-1], succ.mean()))
    out = tmp_path / "out"
    assert report_main([str(runs), "--out", str(out)]) == 0
    with open(out / "profiles.csv") as f:
        prof = list(csv.DictReader(f))
    names = {"sac": "SAC", "ebeac": "EBE-AC(0.1) [grasp]", "ebeac-v1": "EBE-AC(0.1) [com]"}
    assert len(prof) == 3 * 2 * TAUS.size
    for arm, values in finals.items():
        for j, metric in enumerate(("final_success", "mean_success")):
            scores = [v[j] for v in values]
            rows = [r for r in prof if r["arm"] == names[arm] and r["metric"] == metric]
            brute = [sum(s > t + 1e-9 for s in scores) / len(scores) for t in TAUS]
            assert [float(r["fraction_above"]) for r in rows] == pytest.approx(brute, abs=1e-4)
            assert all(float(r["ci95_low"]) <= float(r["fraction_above"]) <= float(r["ci95_high"]) for r in rows)
    with open(out / "improvement.csv") as f:
        imp = list(csv.DictReader(f))
    assert len(imp) == 2  # one v0 pair per score: the v1 arm is compared with nothing
    for row, j in zip(imp, (0, 1), strict=True):
        assert {row["x"], row["y"]} == {"SAC", "EBE-AC(0.1) [grasp]"} and row["env_id"].endswith("v0")
        x = [v[j] for v in finals["ebeac" if row["x"] != "SAC" else "sac"]]
        y = [v[j] for v in finals["sac" if row["x"] != "SAC" else "ebeac"]]
        u = mannwhitneyu(x, y, alternative="greater").statistic
        assert float(row["p_x_better"]) == pytest.approx(u / (len(x) * len(y)), abs=1e-4)
    md = (out / "improvement.md").read_text()
    assert "2 comparisons (1 pair(s) × 2 scores)" in md and "not adjusted for multiplicity" in md
    assert "| EBE-AC(0.1) [com] | drake_env/PickAndLift-v1 | 3 |" in (out / "profiles.md").read_text()
    assert plot_main([str(runs), "--out", str(out)]) == 0
    assert f"wrote {out / 'profiles.png'}" in capsys.readouterr().out
    assert (out / "profiles.png").stat().st_size > 10_000
    # more arms than share one panel (a panel each), four of them of one run (no interval: the profile itself)
    for k, h in enumerate(("alignment", "plan", "reachability", "distance,grasp")):
        write_run(runs, f"one-{k}-s0", "ebeac", [0.0, 0.5, 0.2 * k], h, total_steps=3000)
    small = tmp_path / "small"
    assert report_main([str(runs), "--out", str(small)]) == 0 and plot_main([str(runs), "--out", str(small)]) == 0
    with open(small / "profiles.csv") as f:
        one = [r for r in csv.DictReader(f) if r["arm"] == "EBE-AC(0.1) [plan]"]
    assert one and all(r["runs"] == "1" and r["ci95_low"] == r["fraction_above"] == r["ci95_high"] for r in one)
    assert (small / "profiles.png").stat().st_size > 10_000
