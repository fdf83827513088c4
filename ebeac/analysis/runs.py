"""Runs as typed records: finding run directories, reading their metrics, labelling and pooling them as seeds.

A run directory holds ``config.json`` and ``metrics.csv`` (:mod:`ebeac.files`), and the returns of its training
episodes in ``episodes.csv`` (``--save-trials``) or its TensorBoard events. Labels come from the algorithm registry
(``AlgoSpec.label``). Nothing here imports torch.
"""

from __future__ import annotations

import csv
import json
import logging
import math
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ebeac.algos import registry
from ebeac.config import TrainConfig

log = logging.getLogger("ebeac.report")

RANGE2_RETURN = 0.0
"""Range 2 of the task's rewards (the paper's reward ranges): an evaluation return above it holds a grasp."""
RANGE3_RETURN = 100.0
"""Range 3: a return above it brought the cube to the target."""
HEADLINE_RETURN = "eval_headline_return"
HEADLINE_SUCCESS = "eval_headline_success"
PI_Z_RETURN = "eval_pi_z_return"
EPISODES_FILE = "episodes.csv"


@dataclass
class Run:
    """One run directory as read by a report."""

    dir: Path
    """The run directory."""
    config: dict[str, Any]
    """Its ``config.json`` (a dict: older runs may lack fields)."""
    metrics: dict[str, np.ndarray]
    """``metrics.csv`` by column, one float per evaluation (nan where a cell is empty or not a number)."""
    train: tuple[np.ndarray, np.ndarray] | None
    """``(env_steps, return)`` of every training episode (:func:`training_returns`), or None."""

    @property
    def spec(self) -> registry.AlgoSpec:
        return registry.get(self.config["algo"])


def find_runs(paths) -> list[Path]:
    """Run directories (``metrics.csv`` + ``config.json``) given or found below ``paths``; folders whose name starts
    with a dot below a given path (a sweep's ``.discarded/``) are skipped."""
    found: set[Path] = set()
    for p in map(Path, paths):
        if not p.exists():
            raise FileNotFoundError(f"{p}: no such file or directory")
        if (p / "metrics.csv").is_file():
            candidates = [p]
        else:
            candidates = [
                m.parent for m in p.rglob("metrics.csv") if not any(s.startswith(".") for s in m.relative_to(p).parts)
            ]
        found.update(c for c in candidates if (c / "config.json").is_file())
    return sorted(found)


def load_run(run_dir: Path) -> Run:
    """The run in ``run_dir``; ``ValueError`` naming the file when one of its files cannot be read as a run's."""
    path = run_dir / "config.json"
    try:
        config = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: corrupt JSON ({exc})") from None
    if not isinstance(config, dict) or not isinstance(config.get("algo"), str):
        raise ValueError(f"{path}: not a run's config (a JSON object with its 'algo', 'env_id', 'seed', ...)")
    try:
        with open(run_dir / "metrics.csv", newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
    except (UnicodeDecodeError, csv.Error) as exc:
        raise ValueError(f"{run_dir / 'metrics.csv'}: not a metrics file ({exc})") from None
    columns: dict[str, np.ndarray] = {}
    for key in rows[0] if rows else []:
        values = []
        for r in rows:
            try:
                values.append(float(r[key]))
            except (TypeError, ValueError):
                values.append(math.nan)
        columns[key] = np.asarray(values)
    return Run(run_dir, config, columns, training_returns(run_dir))


def training_returns(run_dir: Path) -> tuple[np.ndarray, np.ndarray] | None:
    """``(env_steps, return)`` of every training episode in order: from ``episodes.csv`` (written by
    ``--save-trials``) or else the run's TensorBoard events (``charts/episodic_return``); None if neither."""
    path = run_dir / EPISODES_FILE
    if path.is_file():
        try:
            data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        except ValueError as exc:
            raise ValueError(f"{path}: not an episodes file (rows of env_steps,return numbers): {exc}") from None
        if data.size and data.shape[1] != 2:
            raise ValueError(f"{path}: not an episodes file (rows of env_steps,return numbers)")
        return (data[:, 0], data[:, 1]) if data.size else (np.zeros(0), np.zeros(0))
    if not any(run_dir.glob("events.out.tfevents*")):
        return None
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(run_dir), size_guidance={"scalars": 0})
    events.Reload()
    if "charts/episodic_return" not in events.Tags().get("scalars", []):
        return None
    scalars = sorted(events.Scalars("charts/episodic_return"), key=lambda e: e.step)
    return np.array([e.step for e in scalars], float), np.array([e.value for e in scalars], float)


def algo_label(config: dict) -> str:
    """The registry's label (``AlgoSpec.label``): ``SAC``, ``DIAYN``, ``EBE-AC(ε)``, ``EBE-AC(ε)+DIAYN``, ...; DIAYN
    labels carry λ when it is not the default (``DIAYN[λ=0.1]``), so that runs with different skill-bonus weights
    are never pooled."""
    spec = registry.get(config["algo"])
    lam = config.get("diayn_lambda", TrainConfig.diayn_lambda)
    return spec.label(
        config.get("epsilon") or 0.0, lam if spec.needs_skills and lam != TrainConfig.diayn_lambda else None
    )


def has_pi_z(runs: list[Run]) -> bool:
    """Whether a group's algorithm has π_z (and so a heuristic set that matters)."""
    return bool(runs) and runs[0].spec.needs_z


def group_runs(runs: list[Run]) -> dict[tuple[str, str], list[Run]]:
    """Runs pooled as seeds of one (algorithm label, heuristic set).

    ``ValueError`` when a group holds the same seed twice (one run given twice, e.g. a sweep and its ``--save-trials``
    copy, would count as two seeds) or runs of different environments; a warning when its runs have different
    budgets (``total_steps``)."""
    groups: dict[tuple[str, str], list[Run]] = defaultdict(list)
    for run in runs:
        cfg = run.config
        hset = cfg.get("heuristics", "") if run.spec.needs_z else "-"
        if run.metrics.get("episodes") is not None and len(run.metrics["episodes"]):
            groups[(algo_label(cfg), hset)].append(run)
    for (label, hset), members in groups.items():
        name = label if hset == "-" else f"{label} with {hset}"
        seeds = [r.config.get("seed") for r in members]
        twice = sorted({s for s in seeds if s is not None and seeds.count(s) > 1})
        if twice:
            dirs = [str(r.dir) for r in members if r.config.get("seed") == twice[0]]
            raise ValueError(f"{name}: seed {twice[0]} given twice ({', '.join(dirs)}); give each run once")
        envs = sorted({str(r.config.get("env_id")) for r in members})
        if len(envs) > 1:
            raise ValueError(f"{name}: runs of different environments ({', '.join(envs)}) cannot be pooled")
        budgets = sorted({int(r.config.get("total_steps", 0)) for r in members})
        if len(budgets) > 1:
            log.warning("%s: pooling runs with different total_steps %s", name, budgets)
    return dict(sorted(groups.items()))


def finished(run: Run) -> bool:
    """Whether a run's metrics reach its configured ``total_steps`` (a run whose config does not say counts)."""
    total = run.config.get("total_steps")
    steps = run.metrics.get("env_steps")
    return total is None or (steps is not None and steps.size > 0 and float(np.nanmax(steps)) >= float(total))
