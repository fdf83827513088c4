"""ebeac-report / ebeac-plot as commands: what they say on stdout, and no matplotlib warnings for a single run."""

from __future__ import annotations

import json
import warnings

from ebeac.analysis.cli import plot_main, report_main


def _run(root, name, algo="sac", total_steps=3000):
    d = root / "runs" / name
    d.mkdir(parents=True)
    (d / "config.json").write_text(json.dumps({"algo": algo, "seed": 0, "epsilon": 0.1, "total_steps": total_steps}))
    (d / "metrics.csv").write_text(
        "env_steps,episodes,eval_headline_return,eval_headline_success,w_s,w_z\n"
        "1000,10,-5.0,0.0,0.5,0.4\n2000,20,10.0,0.5,0.4,0.3\n3000,30,150.0,1.0,0.3,0.2\n"
    )
    return d


def _wrote(stdout: str) -> list[str]:
    return [line.removeprefix("wrote ") for line in stdout.splitlines() if line.startswith("wrote ")]


def test_report_and_plot_print_each_file_they_write(tmp_path, capsys):
    _run(tmp_path, "sac-s0")
    out = tmp_path / "out"
    assert report_main([str(tmp_path / "runs"), "--out", str(out), "--save-trials"]) == 0
    stdout = capsys.readouterr().out
    assert "| algorithm |" in stdout.splitlines()[0]  # the table still comes first
    trials = out / "trials" / "sac-s0"
    assert sorted(_wrote(stdout)) == sorted(
        str(p)
        for p in (out / "table.csv", out / "table.md", out / "profiles.csv", out / "profiles.md")
        + (trials / "config.json", trials / "metrics.csv")
    )  # one arm: no pair for improvement.*
    assert sorted(p for p in out.rglob("*") if p.is_file()) == sorted(map(type(out), _wrote(stdout)))

    assert plot_main([str(tmp_path / "runs"), "--out", str(out)]) == 0
    stdout = capsys.readouterr().out
    names = ("fig2.png", "fig3.png", "profiles.png", "curves.csv")
    assert stdout.splitlines() == [f"wrote {out / name}" for name in names]


def test_plotting_one_run_draws_no_empty_legend(tmp_path, capsys):
    """fig3 has curves only for EBE-AC runs: with one SAC run it has none and must not ask for a legend."""
    _run(tmp_path, "sac-s0")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert plot_main([str(tmp_path / "runs"), "--out", str(tmp_path / "out")]) == 0
    assert not [w for w in caught if "No artists" in str(w.message)], [str(w.message) for w in caught]
    assert (tmp_path / "out" / "fig3.png").stat().st_size > 0
