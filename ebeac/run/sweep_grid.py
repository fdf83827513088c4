"""A sweep's grid: algo × ε × heuristic set × seed as trial configurations, and the status of each trial's folder.

Grid choice: ε and the heuristic set only matter to the algorithms with π_z (``AlgoSpec.needs_z``: ``ebeac``,
``ebeac-diayn``); the others get one trial per seed. An algo written ``name:eps`` (``ebeac-diayn:0.2``) fixes its
ε; otherwise it is crossed with ``epsilons`` (default: the algo's own default ε). See :mod:`ebeac.run.sweep`.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

from ebeac import checkpoint, files
from ebeac.algos import registry
from ebeac.config import TrainConfig, config_differences, describe_differences

STATUS_FILE = "trial.json"


@dataclasses.dataclass
class SweepSpec:
    """A sweep: the grid and the settings shared by every trial."""

    algos: list[str]
    """Algorithms, optionally with a fixed ε: ``sac``, ``ebeac:0.1``, ``ebeac-diayn:0.2``."""
    heuristics: list[str]
    """Heuristic sets (each a comma form); ``ablation`` expands to every single family, leave-one-out, and all."""
    seeds: list[int]
    """Seeds of every grid point."""
    epsilons: list[float] | None = None
    """ε values crossed with the heuristic algos given without ``:eps``; None: each algo's default."""
    config: dict[str, Any] = dataclasses.field(default_factory=dict)
    """TrainConfig fields shared by every trial (``total_steps``, ``env_id``, ...)."""
    sweep_dir: str = "runs/sweep"
    """Where the trial run directories go."""
    cpus_per_trial: float = 1.0
    """Ray CPUs reserved by one trial (also its torch thread count, rounded down, at least 1)."""
    committed: str | None = None
    """A folder of trials' metrics kept in git (``ebeac-report --trials-only``): a trial found there finished, with
    the grid's settings, is skipped, so a sweep run again on a fresh clone (``sweep_dir`` gone) runs only what is left.
    """


def expand_heuristics(sets: list[str]) -> list[str]:
    import heuristics

    out: list[str] = []
    for item in sets:
        if item.strip() == "ablation":
            names = list(heuristics.available())
            out += names
            out += [",".join(n for n in names if n != left) for left in names]
            out.append("all")
        else:
            spec = heuristics.HeuristicSet.parse(item).spec  # validates; ValueError names the valid ones
            out.append("all" if item.strip() == "all" else spec)  # canonical: "distance, grasp" is "distance,grasp"
    return list(dict.fromkeys(out))


def _parse_algo(token: str) -> tuple[str, float | None]:
    name, _, eps = token.partition(":")
    name = name.strip()
    spec = registry.get(name)  # ValueError naming the valid ones
    if eps and not spec.needs_z:
        raise ValueError(f"{token.strip()!r}: an ε (algo:eps) applies to ebeac and ebeac-diayn only; write {name!r}")
    return name, (float(eps) if eps else None)


def trial_name(algo: str, epsilon: float, heuristic_set: str, seed: int) -> str:
    if not registry.get(algo).needs_z:
        return f"{algo}-s{seed}"
    tag = heuristic_set.replace(",", "+")
    return f"{algo}-eps{epsilon:g}-{tag}-s{seed}"


def grid(spec: SweepSpec) -> list[tuple[str, TrainConfig]]:
    """All trials as ``(name, config)``, validated (``ValueError`` with one line on bad input), seed-major: every
    grid point's seed 0, then every point's seed 1, ... The sweep submits them in this order (Ray dispatches them
    roughly in that order; arms run at different speeds), so a sweep stopped part-way (a session's end) has run
    about as many seeds of every arm, not all of one arm before any of the next."""
    hsets = expand_heuristics(spec.heuristics) if spec.heuristics else []
    trials: dict[str, TrainConfig] = {}
    for token in spec.algos:
        algo, fixed = _parse_algo(token)
        algo_spec = registry.get(algo)
        if algo_spec.needs_z:
            if not hsets:
                raise ValueError(f"algo {algo!r} needs at least one heuristic set")
            epsilons = [fixed] if fixed is not None else (spec.epsilons or [algo_spec.default_epsilon])
            points = [(e, h) for e in epsilons for h in hsets]
        else:
            points = [(0.0, "")]
        for eps, hset in points:
            for seed in spec.seeds:
                name = trial_name(algo, eps, hset, seed)
                values = dict(spec.config)
                values.update(algo=algo, epsilon=eps, seed=seed, run_dir=str(Path(spec.sweep_dir) / name))
                if hset:
                    values["heuristics"] = hset
                values.setdefault("progress", False)
                values["extra"] = {"sweep_trial": name}
                try:
                    cfg = TrainConfig.from_dict(values)
                    cfg.validate()
                except (TypeError, ValueError) as exc:
                    raise ValueError(f"trial {name}: {exc}") from None
                if name in trials and trials[name].to_dict() != cfg.to_dict():
                    raise ValueError(f"two grid points share the trial name {name!r}; make the ε values differ more")
                trials[name] = cfg
    return sorted(trials.items(), key=lambda item: item[1].seed)  # stable: grid order within a seed


_MAY_DIFFER = ("run_dir", "progress", "device", "tensorboard", "total_steps")
"""Config keys a trial's ``config.json`` may differ in from the grid (``total_steps`` only upwards)."""


def _differences(recorded: TrainConfig, grid_cfg: TrainConfig) -> list:
    """Where a trial's recorded settings differ from the grid's, outside :data:`_MAY_DIFFER`."""
    return config_differences(recorded.to_dict(), grid_cfg.to_dict(), _MAY_DIFFER)


def _refuse(diffs: list, what: str, remedy: str) -> None:
    """``ValueError`` ``"{what} with other settings: ...; {remedy}"`` if there are ``diffs``."""
    if diffs:
        raise ValueError(f"{what} with other settings: {describe_differences(diffs, 'sweep')}; {remedy}")


def same_settings(name: str, resumed: TrainConfig, grid_config: dict[str, Any]) -> None:
    """``ValueError`` if trial ``name``, resumed from its checkpoint, would go on with other settings than the
    grid's. :func:`check_existing` compares the trial's ``config.json`` before the sweep starts; this is the worker's
    check, for a ``config.json`` that was lost or unreadable (the resume then takes the checkpoint's copy of the
    settings). The trial fails and its checkpoint is kept."""
    diffs = _differences(resumed, TrainConfig.from_dict(grid_config))
    _refuse(diffs, f"trial {name}'s checkpoint was run", "give the trial's settings or another --sweep-dir")


def check_existing(name: str, cfg: TrainConfig) -> str:
    """Compare trial ``name``'s ``config.json`` (if any) with the grid's config: ``"same"``, ``"longer"`` (the grid
    asks for more ``total_steps``: the trial must run on) or ``"none"``; ``ValueError`` if they differ otherwise."""
    path = Path(cfg.run_dir) / "config.json"
    try:
        old = TrainConfig.from_dict(json.loads(path.read_text()))
        diffs = _differences(old, cfg)
    except (OSError, ValueError, TypeError):
        return "none"  # no usable config.json: the trial starts again or resumes from its checkpoint's copy
    _refuse(diffs, f"trial {name} was run", "give the trial's settings or another --sweep-dir")
    done, before, asked = progress(Path(cfg.run_dir)), old.total_steps, cfg.total_steps
    if asked < before and (trial_status(Path(cfg.run_dir)) == "finished" or done > asked):
        raise ValueError(
            f"trial {name} has total_steps={before} (run to {done}), the sweep asks {asked}; "
            f"give total_steps={before} or another --sweep-dir"
        )
    return "longer" if asked > before else "same"


def committed_finished(name: str, cfg: TrainConfig, folder: str | Path | None) -> bool:
    """Whether ``folder/name`` holds trial ``name`` finished with the grid's settings (``cfg``). ``ValueError`` if it
    was run with other settings, or to more steps than the grid asks: a committed trial is never silently replaced.
    A copy that is unfinished (saved at a session's end), or finished at fewer steps, is not done: the trial runs."""
    if folder is None:
        return False
    saved = Path(folder) / name
    if trial_status(saved) != "finished":
        return False
    try:
        old = TrainConfig.from_dict(json.loads((saved / "config.json").read_text()))
        diffs = _differences(old, cfg)
    except (OSError, ValueError, TypeError) as exc:
        raise ValueError(f"committed trial {saved}: unreadable config.json ({exc}); restore it from git") from None
    _refuse(diffs, f"committed trial {saved} was run", "give the trial's settings, or another committed folder")
    if old.total_steps > cfg.total_steps:
        raise ValueError(
            f"committed trial {saved} has total_steps={old.total_steps}, the sweep asks {cfg.total_steps}; "
            f"give total_steps={old.total_steps}"
        )
    return old.total_steps == cfg.total_steps


def progress(run_dir: Path) -> int:
    """The env step of a trial's last metrics row (0 without one)."""
    try:
        return max(
            (int(float(r["env_steps"])) for r in files.recover_metrics(run_dir / "metrics.csv", 2**62)), default=0
        )
    except (OSError, ValueError):
        return 0


def trial_status(run_dir: Path) -> str:
    """``finished`` | ``failed`` | ``running`` (or killed while running) | ``partial`` (has a checkpoint) | ``new``.

    ``finished`` only if the recorded result, or else the last metrics row, reached the trial's ``total_steps``
    (``config.json``): a run continued to a larger total (``ebeac-train --resume --total-steps``) and killed on the
    way is ``partial``; continued to its end, ``finished``.
    """
    status = run_dir / STATUS_FILE
    if status.is_file():
        try:
            record = json.loads(status.read_text())
            state = record["status"]
        except (ValueError, KeyError, TypeError):
            state = None
        if state == "finished":
            final = record.get("final")
            done = final.get("env_steps") if isinstance(final, dict) else None
            try:
                total = json.loads((run_dir / "config.json").read_text())["total_steps"]
            except (OSError, ValueError, KeyError, TypeError):
                total = None
            short = isinstance(done, int | float) and isinstance(total, int) and done < total
            if short and progress(run_dir) < total:  # continued to a larger total and not there (yet)
                state = None
        if state is not None:
            return state
    return "partial" if (run_dir / "checkpoints" / checkpoint.STATE_FILE).is_file() else "new"
