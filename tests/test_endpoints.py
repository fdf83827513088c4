"""The pre-registered analyses: ``ebeac.analysis.endpoints`` and ``ebeac.analysis.learnability`` on made-up runs."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ebeac.analysis import endpoints, learnability
from ebeac.analysis.compare import PValue, p_text
from tests.fake_runs import write_run


def _run(root, name, algo, seed, successes, heuristics="distance", env="drake_env/PickAndLift-v1", every=1000):
    return write_run(root, name, algo, successes, heuristics, env, seed, every,
                     epsilon=0.1 if algo == "ebeac" else 0.0, return_per_success=100.0)  # fmt: skip


def test_endpoint_is_the_exact_permutation_test_of_the_mean_success(tmp_path, capsys):
    for seed in range(3):  # every EBE-AC run better than every SAC run: p = 1 / C(6, 3) = 0.05 exactly
        _run(tmp_path, f"e{seed}", "ebeac", seed, [0.5, 0.6 + 0.1 * seed, 0.0])
        _run(tmp_path, f"s{seed}", "sac", seed, [0.1 * seed, 0.0, 0.0])
    out = tmp_path / "end.md"
    argv = [str(tmp_path), "--compare", "EBE-AC(0.1) with distance", "SAC", "mean_success", "--out", str(out)]
    assert endpoints.main(argv) == 0
    row = [ln for ln in out.read_text().splitlines() if ln.startswith("| EBE-AC")][0].split(" | ")
    assert row[3] == "3 / 3"
    assert row[4] == f"{(1.1 + 1.2 + 1.3) / 9:.2f}"  # IQM of 3 = their mean; each run's mean over 3 evaluations
    assert row[6].startswith("1.00") and float(row[7]) == pytest.approx(0.05)
    assert float(row[8].rstrip(" |")) == pytest.approx(1.0)
    assert "seeds [0, 1, 2]" in out.read_text()


def test_endpoint_budget_keeps_only_the_evaluations_up_to_it(tmp_path, capsys):
    for seed in range(3):  # A better in the first evaluation only, worse after
        _run(tmp_path, f"e{seed}", "ebeac", seed, [1.0, 0.0, 0.0])
        _run(tmp_path, f"s{seed}", "sac", seed, [0.0, 1.0, 1.0])
    argv = [str(tmp_path), "--compare", "EBE-AC(0.1) with distance", "SAC", "mean_success"]
    assert endpoints.main([*argv, "--budget", "1000"]) == 0
    assert "| 1.00 | 0.00 |" in capsys.readouterr().out
    assert endpoints.main(argv) == 0
    assert "| 0.33 | 0.67 |" in capsys.readouterr().out
    # a run short of its total_steps counts for an analysis cut where it has evaluations, not for the whole run
    _run(tmp_path, "e3", "ebeac", 3, [1.0, 0.0, 0.0]).joinpath("config.json").write_text(json.dumps(
        {"algo": "ebeac", "epsilon": 0.1, "heuristics": "distance", "seed": 3, "env_id": "drake_env/PickAndLift-v1",
         "total_steps": 9000}))  # fmt: skip
    assert endpoints.main([*argv, "--budget", "3000"]) == 0
    assert "| 4 / 3 |" in capsys.readouterr().out
    assert endpoints.main(argv) == 0  # without --budget it is unfinished, and left out
    out = capsys.readouterr().out
    assert "| 3 / 3 |" in out and "1 runs unfinished left out" in out
    # a budget beyond every run's last evaluation leaves no run to compare (none would be compared over less)
    assert endpoints.main([*argv, "--budget", "4000"]) == 2
    assert "no runs of arm" in capsys.readouterr().err


def test_endpoint_budget_cuts_the_training_episodes_too(tmp_path, capsys):
    # episodes.csv: (env_steps, return) per training episode. Range 2 (20-episode mean > 0): EBE-AC at episode 20;
    # SAC at episode 51 (its returns turn positive after step 2000, episode 40); cut at 2000, SAC never reaches it
    for seed in range(3):
        for name, algo, late in ((f"e{seed}", "ebeac", False), (f"s{seed}", "sac", True)):
            d = _run(tmp_path, name, algo, seed, [0.0, 0.0, 0.0, 0.0])
            steps = np.arange(1, 81) * 50
            returns = np.where(steps > 2000, 1.0, -1.0) if late else np.ones(80)
            rows = "\n".join(f"{int(a)},{b}" for a, b in zip(steps, returns, strict=True))
            (d / "episodes.csv").write_text("env_steps,return\n" + rows + "\n")
    argv = [str(tmp_path), "--compare", "EBE-AC(0.1) with distance", "SAC", "range2_train"]
    assert endpoints.main(argv) == 0
    assert "| 20 (3/3 reached) | 51 (3/3 reached) |" in capsys.readouterr().out
    assert endpoints.main([*argv, "--budget", "2000"]) == 0
    out = capsys.readouterr().out
    assert "| 20 (3/3 reached) | never (0/3 reached) |" in out


def test_endpoint_names_the_arms_present_when_one_is_missing(tmp_path, capsys):
    _run(tmp_path, "s0", "sac", 0, [0.0])
    assert endpoints.main([str(tmp_path), "--compare", "CrossQ", "SAC", "mean_success"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "error: no runs of arm 'CrossQ'; arms present: SAC"


def test_endpoint_refuses_a_run_without_the_success_column(tmp_path, capsys):
    for seed in range(2):
        _run(tmp_path, f"e{seed}", "ebeac", seed, [1.0])
        _run(tmp_path, f"s{seed}", "sac", seed, [0.0])
    metrics = tmp_path / "s1" / "metrics.csv"
    header, *rows = metrics.read_text().splitlines()
    keep = [i for i, c in enumerate(header.split(",")) if c != "eval_headline_success"]
    metrics.write_text("\n".join(",".join(line.split(",")[i] for i in keep) for line in [header, *rows]) + "\n")
    argv = [str(tmp_path), "--compare", "EBE-AC(0.1) with distance", "SAC"]
    assert endpoints.main([*argv, "mean_success"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and err.endswith("s1: its metrics.csv has no eval_headline_success column, "
                                                      "which mean_success reads")  # fmt: skip
    assert endpoints.main([*argv, "range2"]) == 0  # a metric that does not read it


def test_learnability_reads_the_first_evaluation_at_the_threshold_within_the_budget(tmp_path, capsys):
    _run(tmp_path, "pnp", "ebeac", 0, [0.0, 0.3, 0.6, 0.9], env="drake_env/PickAndPlace-v1", every=50_000)
    _run(tmp_path, "off", "ebeac", 0, [0.0, 0.1, 0.2, 0.4, 0.9], env="drake_env/OffCentreLift-v1", every=50_000)
    assert learnability.main([str(tmp_path), "--budget", "200000"]) == 0
    out = capsys.readouterr().out
    assert "| drake_env/PickAndPlace-v1 | ebeac | 0 | 200000 | 0.90 | 150000 |" in out
    assert "| drake_env/OffCentreLift-v1 | ebeac | 0 | 200000 | 0.40 | not reached |" in out  # 0.9 at 250k: late
    assert "drake_env/OffCentreLift-v1: NOT reached: 0/1 runs" in out
    assert "drake_env/PickAndPlace-v1: learnable: 1/1 runs" in out


def test_learnability_of_an_unfinished_run_says_so(tmp_path, capsys):
    _run(tmp_path, "pnp", "ebeac", 0, [0.0, 0.3], env="drake_env/PickAndPlace-v1", every=50_000)
    assert learnability.main([str(tmp_path)]) == 0
    assert "not reached yet (runs incomplete)" in capsys.readouterr().out
    check = learnability.check_run({"env_steps": [1.0], "eval_pi_s_success": [math.nan]},
                                   {"env_id": "x", "algo": "sac", "seed": 0}, 0.5, 10)  # fmt: skip
    assert math.isnan(check.best_success) and not check.reached()


def test_holm_against_its_definition_and_arms_named_by_task_when_pooled(tmp_path, capsys):
    # Holm by hand: p = (0.01, 0.04, 0.03) -> sorted 0.01*3, 0.03*2, 0.04*1 -> 0.03, 0.06, max(0.06, 0.04) = 0.06
    assert endpoints.holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert endpoints.holm([0.5, 0.9]) == pytest.approx([1.0, 1.0])
    for task in ("PickAndPlace-v1", "OffCentreLift-v1"):
        for seed in range(3):
            _run(tmp_path / task, f"e{seed}", "ebeac", seed, [1.0], env=f"drake_env/{task}")
            _run(tmp_path / task, f"s{seed}", "sac", seed, [0.0], env=f"drake_env/{task}")
    argv = [str(tmp_path), "--holm"]
    for task in ("PickAndPlace-v1", "OffCentreLift-v1"):
        argv += ["--compare", f"EBE-AC(0.1) with distance on {task}", f"SAC on {task}", "mean_success"]
    assert endpoints.main(argv) == 0
    rows = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("| EBE-AC")]
    assert len(rows) == 2 and all(r.endswith("| 0.100000 |") for r in rows)  # 2 x 0.05, the same for both


def _row(p_a: float, p_b: float) -> dict:
    return {"p_value_a_better": PValue(p_a), "p_value_b_better": PValue(p_b)}


def test_verdict_rule_on_the_unrounded_p_values():
    """Supported: every "A better" p <= 0.05; contradicted: not that, and some "B better" p <= 0.05; else not
    established. 9238/184756 = 0.0500011 (10 runs against 10) rounds to 0.05 but does not count."""
    just_above, just_below = 9238 / 184756, 9237 / 184756
    assert round(just_above, 4) == round(just_below, 4) == 0.05  # what the tables printed before
    assert endpoints.verdict([_row(just_below, 0.96)]) == "supported"
    assert endpoints.verdict([_row(just_above, 0.96)]) == "not established"
    assert endpoints.verdict([_row(0.97, 0.04)]) == "contradicted"
    assert endpoints.verdict([_row(0.01, 0.99), _row(0.02, 0.99), _row(0.3, 0.8)]) == "not established"
    assert endpoints.verdict([_row(0.01, 0.99), _row(0.02, 0.99), _row(0.04, 0.97)]) == "supported"
    assert endpoints.verdict([_row(0.01, 0.99), _row(0.99, 0.01)]) == "contradicted"
    assert endpoints.verdict([]) == "not established"
    assert p_text(PValue(just_above)) == "0.050001" and p_text(PValue(just_below)) == "0.049996"


def test_verdict_line_under_the_table(tmp_path, capsys):
    for seed in range(3):  # every EBE-AC run better: p = 1/20 = 0.05, supported; then SAC better: contradicted
        _run(tmp_path / "a", f"e{seed}", "ebeac", seed, [1.0])
        _run(tmp_path / "a", f"s{seed}", "sac", seed, [0.0])
        _run(tmp_path / "b", f"e{seed}", "ebeac", seed, [0.0])
        _run(tmp_path / "b", f"s{seed}", "sac", seed, [1.0])
    for folder, expected in (("a", "supported"), ("b", "contradicted")):
        argv = [str(tmp_path / folder), "--compare", "EBE-AC(0.1) with distance", "SAC", "mean_success"]
        assert endpoints.main([*argv, "--verdict", "claim X"]) == 0
        out = capsys.readouterr().out
        a, b = (1, 0) if expected == "supported" else (0, 1)
        assert f"Verdict on claim X: **{expected}** ({a} of 1 comparisons have p (A better) <= 0.05, {b} have" in out
        assert "| 0.050000 | 1.000000 |" in out or "| 1.000000 | 0.050000 |" in out
        assert endpoints.main(argv) == 0
        assert "Verdict" not in capsys.readouterr().out
