"""The v1 analysis scripts (``results/v1-*/make.sh``, issue 20) run end to end on made-up finished trials.

Their real trials take about 60 core-hours, and the scripts refuse to analyse before every planned trial has finished,
so without this test their analysis would first run after the last trial. Here every trial the five v1 sweep files
plan (names and configs from the sweep grid itself, so a name the scripts expect and the sweep does not make fails)
gets invented metrics in a scratch copy of the layout; the scripts then run there. No committed metrics are read.
"""

from __future__ import annotations

import csv
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ebeac.run.sweep_cli import build_parser, build_spec
from ebeac.run.sweep_grid import grid

ROOT = Path(__file__).resolve().parents[1]
SWEEPS = ["v1-main", "v1-main-crossq", "v1-diayn", "v1-reuse-pickandplace", "v1-reuse-offcentre"]
COLUMNS = [
    "env_steps", "episodes", "updates", "wall_s", "env_steps_per_s", "train_return", "train_success",
    "eval_pi_s_success", "eval_pi_s_return", "eval_headline_success", "eval_headline_return",
]  # fmt: skip


def _fake_trial(folder: Path, cfg: dict, rng: np.random.Generator, drop_last: bool = False) -> None:
    """A finished trial as ``ebeac-report --trials-only`` keeps it, with invented, noisy, rising success."""
    folder.mkdir(parents=True)
    (folder / "config.json").write_text(json.dumps(cfg, indent=2))
    every, total = cfg["eval_every"], cfg["total_steps"]
    steps = np.arange(every, total + 1, every)
    if drop_last:
        steps = steps[:-1]
    rise = rng.uniform(0.3, 1.5)
    with open(folder / "metrics.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for s in steps:
            p = float(np.clip(rise * s / total + rng.normal(0, 0.1), 0, 1))
            success = round(p * 10) / 10  # 10 evaluation episodes
            ret = -40 + 130 * success
            w.writerow([s, s // 26, s // 2, s / 70, 70.0, ret, success, success, ret, success, ret])
    ep_steps = np.arange(100, steps[-1] + 1, 100)
    returns = -40 + 130 * np.clip(rise * ep_steps / total + rng.normal(0, 0.2, ep_steps.size), 0, 1)
    np.savetxt(folder / "episodes.csv", np.c_[ep_steps, returns], delimiter=",", header="env_steps,return",
               comments="", fmt=["%d", "%.4f"])  # fmt: skip
    (folder / "machines.csv").write_text(
        "env_steps,utc,cpu,cores,bf16_matmul,torch\n0,2026-12-23T12:00:00Z,Made-up CPU (family 0, model 0),2,False,x\n"
    )
    (folder / "trial.json").write_text(json.dumps({"status": "finished", "wall_s": float(steps[-1] / 70)}))


@pytest.fixture(scope="module")
def layout(tmp_path_factory) -> Path:
    """A scratch checkout: the three v1 ``make.sh`` scripts, and every planned trial in its committed folder."""
    root = tmp_path_factory.mktemp("v1")
    for part in ("v1-main", "v1-diayn", "v1-reuse"):
        (root / "results" / part).mkdir(parents=True)
        shutil.copy(ROOT / "results" / part / "make.sh", root / "results" / part / "make.sh")
    rng = np.random.default_rng(20)
    for sweep in SWEEPS:
        spec = build_spec(build_parser().parse_args([str(ROOT / "sweeps" / f"{sweep}.yaml")]))
        assert spec.committed, f"{sweep}: its trials must have a committed folder"
        for name, cfg in grid(spec):
            _fake_trial(root / spec.committed / name, cfg.to_dict(), rng)
    return root


def _run(root: Path, script: str, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}", MPLBACKEND="Agg")
    return subprocess.run(["bash", script, *args], cwd=root, env=env, capture_output=True, text=True, timeout=600)


VERDICT = re.compile(r"^Verdict on (.+): \*\*(supported|contradicted|not established)\*\* \(", re.M)


def _verdicts(path: Path) -> list[tuple[str, str]]:
    """The ``--verdict`` lines of an endpoints table: (claim, verdict)."""
    return VERDICT.findall(path.read_text())


def _rows(path: Path) -> list[tuple[str, ...]]:
    """The comparison rows of an ``ebeac.analysis.endpoints`` table: (A, B, metric, runs A / B)."""
    lines = [line for line in path.read_text().splitlines() if line.startswith("| ")][1:]  # past the header
    return [tuple(c.strip() for c in line.strip("|").split("|"))[:4] for line in lines]


@pytest.mark.slow
def test_v1_scripts_analyse_the_planned_trials(layout):
    main = _run(layout, "results/v1-main/make.sh")
    assert main.returncode == 0, main.stderr[-3000:]
    out = layout / "results/v1-main"
    E = "EBE-AC(0.1) with distance,alignment,grasp"
    assert _rows(out / "primary.md") == [(E, "SAC", "mean success over all evaluations", "10 / 10")]
    secondary = _rows(out / "secondary.md")
    assert [r[1] for r in secondary] == ["SAC"] * 3 + ["CrossQ"] * 5, secondary  # CrossQ's, its trials being there
    metrics = [r[2].split(",")[0] for r in secondary[:3]]
    assert metrics == ["episodes to Range 2", "episodes to Range 3", "final success"], secondary
    assert {r[3] for r in secondary[3:]} == {"10 / 5"}, secondary
    assert [c for c, _ in _verdicts(out / "primary.md")] == [
        "the primary endpoint (EBE-AC(0.1) pi_s better than SAC in mean success)"
    ]
    assert _verdicts(out / "secondary.md") == []  # the plan reads the secondary tests by their p only
    with open(out / "claims.csv") as f:  # claims 1 and 2 by ebeac-report's rule, over the arms of this part
        assert [(r["claim"][:2], r["a"], r["b"]) for r in csv.DictReader(f)] == [
            ("1.", "EBE-AC(0.1)", "SAC"), ("2.", "EBE-AC(0.1)", "SAC"), ("2.", "EBE-AC(0.1)", "SAC")
        ]  # fmt: skip
    claims = (out / "claims.md").read_text()
    assert re.search(r"\| 1\. .* \| \*\*(supported|contradicted|not established)\*\* \| 1 \|", claims), claims
    assert re.search(r"\| 2\. .* \| \*\*(supported|contradicted|not established)\*\* \| 2 \|", claims), claims
    for f in ("profiles.csv", "improvement.csv"):
        assert (out / f).is_file(), sorted(p.name for p in out.iterdir())
    assert len(list((out / "trials").iterdir())) == 25  # 10 + 10 + 5 runs, as planned

    diayn = _run(layout, "results/v1-diayn/make.sh")
    assert diayn.returncode == 0, diayn.stderr[-3000:]
    C = "EBE-AC(0.2)+DIAYN[λ=0.1] with distance,alignment,grasp"
    assert [r[:2] + r[3:4] for r in _rows(layout / "results/v1-diayn/primary.md")] == [
        (C, "SAC", "5 / 10"), (C, "DIAYN[λ=0.1]", "5 / 5"), (C, E, "5 / 10")
    ]  # fmt: skip
    assert [c for c, _ in _verdicts(layout / "results/v1-diayn/primary.md")] == [
        "claim 3 (EBE-AC(0.2)+DIAYN does best), the primary endpoint"
    ]

    reuse = _run(layout, "results/v1-reuse/make.sh")
    assert reuse.returncode == 0, reuse.stderr[-3000:]
    holm = _rows(layout / "results/v1-reuse/primary-holm.md")
    assert [r[:2] for r in holm] == [
        (f"{E} on PickAndPlace-v4", "SAC on PickAndPlace-v4"), (f"{E} on OffCentreLift-v1", "SAC on OffCentreLift-v1")
    ], holm  # fmt: skip
    assert [c for c, _ in _verdicts(layout / "results/v1-reuse/primary-holm.md")] == [
        "the paper's reuse claim (supported: both tasks help, on the unadjusted p)"
    ]
    for task in ("pickandplace", "offcentre"):
        assert len(_verdicts(layout / f"results/v1-reuse/{task}/primary.md")) == 1
    for task, rows in (("pickandplace", 3), ("offcentre", 5)):
        secondary = _rows(layout / f"results/v1-reuse/{task}/secondary.md")
        assert len(secondary) == rows and all(r[3] == "5 / 5" for r in secondary), secondary
    # part 4's v1 pool (docs/plans/v1-families.md): OffCentreLift's two EBE-AC sets give com's effect, and only com's
    with open(layout / "results/v1-reuse/offcentre/families.csv") as f:
        estimated = {r["family"] for r in csv.DictReader(f) if r["estimate"]}
    assert estimated == {"com"}


def test_v1_scripts_wait_for_every_planned_trial(layout, tmp_path):
    """With one planned trial cut short each script exits 1 naming it, and writes no analysis. The cut trial's
    ``trial.json`` still says finished: the scripts go by the metrics reaching the budget (``ebeac.analysis.planned``),
    which is what a copied, unfinished trial shows."""
    root = tmp_path / "cut"
    for path in [*layout.glob("results/**/make.sh"), *layout.glob("results/**/trials")]:
        copy = shutil.copy if path.is_file() else shutil.copytree
        (root / path.relative_to(layout)).parent.mkdir(parents=True, exist_ok=True)
        copy(path, root / path.relative_to(layout))
    cases = [
        ("results/v1-main/make.sh", "results/v1-main/trials/crossq-s4"),
        ("results/v1-diayn/make.sh", "results/v1-main/trials/sac-s9"),
        ("results/v1-reuse/make.sh", "results/v1-reuse/pickandplace/trials/ebeac-eps0.1-distance+alignment+grasp-s0"),
    ]
    for script, trial in cases:
        folder = root / trial
        cfg = json.loads((folder / "config.json").read_text())
        saved = root / "saved"
        shutil.move(folder, saved)
        _fake_trial(folder, cfg, np.random.default_rng(0), drop_last=True)
        done = _run(root, script)
        assert done.returncode == 1, (script, done.stdout[-2000:], done.stderr[-2000:])
        assert folder.name in done.stderr and "not finished yet" in done.stderr, done.stderr
        assert not list(root.glob("results/**/primary*.md")), script
        shutil.rmtree(folder)
        shutil.move(saved, folder)
    # part 1 waits for CrossQ too: with none of its 5 trials saved yet (the sweeps run it last) nothing is analysed
    crossq = sorted((root / "results/v1-main/trials").glob("crossq-s*"))
    assert len(crossq) == 5
    (root / "gone").mkdir()
    for folder in crossq:
        shutil.move(folder, root / "gone" / folder.name)
    done = _run(root, "results/v1-main/make.sh")
    assert done.returncode == 1 and "not finished yet: crossq-s0, crossq-s1" in done.stderr, done.stderr[-2000:]
    assert not list(root.glob("results/**/primary*.md"))
