"""families.md / families.csv: the OLS and Shapley estimators cross-checked against independent computations
(numpy's lstsq, a closed form, hand-computed games, a permutation enumeration), the stratified bootstrap, and the
report's split by env id."""

from __future__ import annotations

import csv
import itertools
import math

import numpy as np
import pytest

from ebeac.analysis.cli import report_main
from ebeac.analysis.families import FamilyModel, design_matrix, observed_weight, shapley_matrix
from tests.fake_runs import write_run


def _game(values: dict[frozenset, float], n: int) -> np.ndarray:
    v = np.zeros(1 << n)
    for s, value in values.items():
        v[sum(1 << i for i in s)] = value
    return v


def test_shapley_matches_hand_computed_games():
    # two players: v(1) = 1, v(2) = 2, v(12) = 6: φ1 = (1 + (6 − 2)) / 2, φ2 = (2 + (6 − 1)) / 2
    v = _game({frozenset({0}): 1.0, frozenset({1}): 2.0, frozenset({0, 1}): 6.0}, 2)
    assert shapley_matrix(2) @ v == pytest.approx([2.5, 3.5])
    # the glove game: player 0 holds a left glove, 1 and 2 a right one; a pair is worth 1: φ = (2/3, 1/6, 1/6)
    pairs = {frozenset(s): 1.0 for s in ({0, 1}, {0, 2}, {0, 1, 2})}
    assert shapley_matrix(3) @ _game(pairs, 3) == pytest.approx([2 / 3, 1 / 6, 1 / 6])


def test_shapley_is_efficient_and_equals_the_mean_marginal_over_orders():
    rng = np.random.default_rng(1)
    for n in (4, 6):
        v = rng.normal(size=1 << n)
        phi = shapley_matrix(n) @ v
        assert phi.sum() == pytest.approx(v[-1] - v[0])  # efficiency: Σφ = v(N) − v(∅)
        if n == 4:  # every order of the players, marginal contribution of each as it joins
            by_order = np.zeros(n)
            for order in itertools.permutations(range(n)):
                s = 0
                for i in order:
                    by_order[i] += v[s | 1 << i] - v[s]
                    s |= 1 << i
            assert phi == pytest.approx(by_order / math.factorial(n))


def test_ols_matches_lstsq_and_a_closed_form():
    rng = np.random.default_rng(2)
    masks = rng.integers(1, 1 << 4, size=40)
    y = rng.uniform(size=40)
    model = FamilyModel(masks, y, 4)
    expected = np.linalg.lstsq(design_matrix(masks, 4), y, rcond=None)[0]
    assert model.estimate(y[None])["ols"][0] == pytest.approx(expected)
    assert design_matrix(np.array([0b101]), 3).tolist() == [[1.0, 1.0, 0.0, 1.0]]
    # sets {a}, {b}, {a, b} (3 parameters, 3 distinct rows: an exact fit of the set means, whatever the run counts):
    # b_a = v(ab) − v(b), b_b = v(ab) − v(a), b_0 = v(a) + v(b) − v(ab)
    masks = np.array([1, 1, 2, 2, 2, 3])
    y = np.array([0.2, 0.4, 0.1, 0.2, 0.6, 0.9])
    va, vb, vab = 0.3, 0.3, 0.9
    out = FamilyModel(masks, y, 2).estimate(y[None])
    assert out["ols"][0] == pytest.approx([va + vb - vab, vab - vb, vab - va])
    # every coalition but ∅ observed: the Shapley values use them, v(∅) is the intercept
    assert out["shapley"][0] == pytest.approx(shapley_matrix(2) @ np.array([va + vb - vab, va, vb, vab]))


def test_on_an_additive_game_shapley_equals_the_coefficients():
    beta = np.array([0.1, 0.3, -0.2, 0.05])
    masks = np.array([1, 2, 4, 7, 6, 5, 3])
    y = design_matrix(masks, 3) @ beta
    out = FamilyModel(masks, y, 3).estimate(y[None])
    assert out["ols"][0] == pytest.approx(beta)
    assert out["shapley"][0] == pytest.approx(beta[1:])


def test_rank_deficient_design_estimates_nothing_and_observed_weight_counts_both_ends():
    # family 1 present in every run: its column equals the intercept
    assert FamilyModel(np.array([2, 3, 3]), np.array([0.1, 0.2, 0.3]), 2).estimate(np.zeros((1, 3))) == {}
    # observed {a}, {b}, {a,b}: a's marginals are v(a) − v(∅) (∅ missing) and v(ab) − v(b) (both observed, 1/2)
    assert observed_weight(2, {1, 2, 3}) == pytest.approx([0.5, 0.5])
    assert observed_weight(2, {0, 1, 2, 3}) == pytest.approx([1.0, 1.0])


def test_bootstrap_resamples_within_sets_and_is_reproducible():
    masks = np.array([1, 1, 1, 2, 2, 3, 3, 3])
    y = np.array([0.1, 0.2, 0.3, 0.5, 0.6, 0.7, 0.8, 0.9])
    model = FamilyModel(masks, y, 2)
    ys = model.resample(500, seed=3)
    for s in (1, 2, 3):
        assert set(np.unique(ys[:, masks == s])) <= set(y[masks == s])
    assert len(np.unique(ys[:, masks == 1])) == 3  # runs are drawn, not kept in place
    assert np.array_equal(ys, model.resample(500, seed=3)) and not np.array_equal(ys, model.resample(500, seed=4))


def test_report_writes_families_per_env_id_with_the_lstsq_coefficients(tmp_path, capsys):
    import heuristics

    fams = heuristics.available()
    rng = np.random.default_rng(0)
    without = [",".join(g for g in fams if g != f) for f in fams]
    outcome = {}
    # group_runs refuses one heuristics string under two env ids (it would be one group): v1's runs spell their sets
    # backwards, and v1 has no single-family sets (all and the six leave-one-out sets: 7 sets, 7 parameters)
    designs = {"drake_env/PickAndLift-v0": ["all", *without, *fams], "drake_env/PickAndLift-v1": ["all", *without]}
    for env, sets in designs.items():
        tag = env[-2:]
        for h in sets:
            names = fams if h == "all" else h.split(",")
            spelt = h if tag == "v0" else ",".join(reversed(names))
            for k in range(3):
                succ = rng.choice([0.0, 0.1, 0.5, 1.0], size=3)
                write_run(
                    tmp_path / "runs",
                    f"{tag}-{h.replace(',', '+')}-s{k}",
                    "ebeac",
                    succ,
                    spelt,
                    env,
                    k,
                    total_steps=3000,
                )
                outcome.setdefault(env, []).append((frozenset(names), succ.mean()))
    out = tmp_path / "out"
    assert report_main([str(tmp_path / "runs"), "--out", str(out)]) == 0
    with open(out / "families.csv") as f:
        rows = list(csv.DictReader(f))
    assert {r["env_id"] for r in rows} == set(outcome) and len(rows) == 2 * len(fams) * 2
    for env, pool in outcome.items():
        x = np.array([[1.0] + [float(f in s) for f in fams] for s, _ in pool])
        beta = np.linalg.lstsq(x, np.array([v for _, v in pool]), rcond=None)[0]
        got = {r["family"]: r for r in rows if r["env_id"] == env and r["estimator"] == "ols"}
        for k, f in enumerate(fams):
            assert float(got[f]["estimate"]) == pytest.approx(beta[k + 1], abs=1e-4)
            assert float(got[f]["ci95_low"]) <= float(got[f]["estimate"]) <= float(got[f]["ci95_high"])
            assert float(got[f]["bonferroni_low"]) <= float(got[f]["ci95_low"])
            with_f = sum(f in s for s, _ in pool)
            assert got[f]["runs_with"] == str(with_f) and got[f]["runs_without"] == str(len(pool) - with_f)
    md = (out / "families.md").read_text()
    assert md.count("## EBE-AC(0.1) on drake_env/PickAndLift-v") == 2
    assert "12 per (algorithm, env id)" in md and "not adjusted for multiplicity" in md
    assert "missing by size: 0: 1 of 1, 1: 0 of 6, 2: 15 of 15, 3: 20 of 20, 4: 15 of 15, 5: 0 of 6, 6: 0 of 1." in md
    assert "missing by size: 0: 1 of 1, 1: 6 of 6, 2: 15 of 15" in md  # v1
    # one heuristic set only: no ablation, no families files (and the stale ones go)
    single = tmp_path / "single"
    write_run(single, "one-s0", "ebeac", [0.0, 1.0, 1.0], "grasp", total_steps=3000)
    assert report_main([str(single), "--out", str(out)]) == 0
    assert not (out / "families.md").exists() and not (out / "families.csv").exists()


def test_families_in_every_run_or_none_are_held_fixed_and_the_varying_one_is_the_mean_difference(tmp_path):
    """OffCentreLift-v1's part-3 design: the default set and default + com. Only com varies: its OLS and Shapley
    estimates are both the difference of the two sets' mean outcomes; the other families are reported not identified.
    """
    import heuristics

    fams = heuristics.available()
    rng = np.random.default_rng(1)
    means = {}
    for h in ("distance,alignment,grasp", "distance,alignment,grasp,com"):
        outcomes = []
        for k in range(4):
            succ = rng.choice([0.0, 0.2, 0.6, 1.0], size=4)
            write_run(tmp_path / "runs", f"{h.replace(',', '+')}-s{k}", "ebeac", succ, h, "drake_env/OffCentreLift-v1",
                      k, total_steps=4000)  # fmt: skip
            outcomes.append(succ.mean())
        means[h] = np.mean(outcomes)
    out = tmp_path / "out"
    assert report_main([str(tmp_path / "runs"), "--out", str(out)]) == 0
    with open(out / "families.csv") as f:
        rows = {(r["family"], r["estimator"]): r for r in csv.DictReader(f)}
    diff = means["distance,alignment,grasp,com"] - means["distance,alignment,grasp"]
    for est in ("ols", "shapley"):
        assert float(rows["com", est]["estimate"]) == pytest.approx(diff, abs=1e-4)
        assert rows["com", est]["held_fixed"] == ""
        for fam in fams:
            if fam == "com":
                continue
            where = "in every run" if fam in ("distance", "alignment", "grasp") else "in no run"
            assert rows[fam, est]["held_fixed"] == where and rows[fam, est]["estimate"] == "", (fam, est)
    assert rows["com", "shapley"]["shapley_weight_observed"] == "1.0000"  # both coalitions observed
    counts = {fam: (rows[fam, "ols"]["sets_with"], rows[fam, "ols"]["sets_without"]) for fam in fams}
    assert counts["com"] == ("1", "1") and counts["grasp"] == ("2", "0") and counts["plan"] == ("0", "2"), counts
    md = (out / "families.md").read_text()
    assert "2 per (algorithm, env id) = families that vary × 2 estimators" in md
    assert "**Held fixed**, their effects not identified: distance, alignment, grasp in every run; " in md
    assert "v(∅) is observed (the set distance,alignment,grasp)" in md
    assert "| alignment | not identified (in every run) |" in md
    # two families that always vary together stay unidentified: nothing is estimated
    for h in ("distance", "distance,plan,reachability"):
        write_run(tmp_path / "collinear", f"{h.replace(',', '+')}-s0", "ebeac", [0.0, 0.5], h, total_steps=2000)
    assert report_main([str(tmp_path / "collinear"), "--out", str(tmp_path / "out2")]) == 0
    md = (tmp_path / "out2" / "families.md").read_text()
    assert "**The design is rank-deficient**" in md
    assert "Held fixed**, their effects not identified: distance in every run; alignment, grasp, com in no run." in md
    with open(tmp_path / "out2" / "families.csv") as f:
        rows = {(r["family"], r["estimator"]): r for r in csv.DictReader(f)}
    assert all(rows[fam, est]["estimate"] == "" for fam in fams for est in ("ols", "shapley"))
    assert rows["plan", "ols"]["held_fixed"] == "" and rows["com", "ols"]["held_fixed"] == "in no run"
    # an env id whose runs all share one set (v1 here, beside v0's two sets): said so, nothing estimated
    solo = tmp_path / "solo"
    for h, env in (("distance", "v0"), ("distance,grasp", "v0"), ("grasp,distance", "v1")):
        write_run(solo, f"{env}-{h.replace(',', '+')}-s0", "ebeac", [0.0, 0.5], h, f"drake_env/PickAndLift-{env}",
                  total_steps=2000)  # fmt: skip
    assert report_main([str(solo), "--out", str(tmp_path / "out3")]) == 0
    md = (tmp_path / "out3" / "families.md").read_text()
    v1 = md[md.index("on drake_env/PickAndLift-v1") :]
    assert "No family varies in this pool" in v1 and "×0" not in md and "**Comparisons**: 2 per" in md
