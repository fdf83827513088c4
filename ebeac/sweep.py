"""``ebeac-sweep``: run the grid algo × ε × heuristic set × seed on Ray, resumably.

Each trial is an ordinary run directory ``<sweep_dir>/<trial>``, trained by :class:`ebeac.train.Trainer`
inside a Ray task (``num_cpus = cpus_per_trial``). A local Ray instance is started by default;
``--address`` connects to an existing cluster (the sweep directory must then be on storage every node
sees, and the package installed on every node).

Resume: a finished trial has ``trial.json`` with ``"status": "finished"`` and is skipped when the same
sweep runs again; an unfinished trial with a checkpoint resumes from it (``Trainer.resume``, exact on
CPU), one without a checkpoint starts again. A trial that fails is recorded (``"status": "failed"`` and
the error) and reported; the others go on, and the next run of the sweep retries it, from its last checkpoint
if it has one (a readable one; else from the start).

Grid choice: ε and the heuristic set only matter to the heuristic learners (``ebeac``, ``ebeac-diayn``);
``sac`` and ``diayn`` get one trial per seed. An algo written ``name:eps`` (``ebeac-diayn:0.2``) fixes its
ε; otherwise it is crossed with ``epsilons`` (default: the algo's own default ε).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import os
import shutil
import signal
import sys
import threading
import time
import tomllib
from pathlib import Path
from typing import Any

from ebeac import runio
from ebeac.config import ALGOS, DEFAULT_EPSILON, TrainConfig, uses_heuristics

log = logging.getLogger(__name__)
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
            heuristics.HeuristicSet.parse(item)  # validates; ValueError names the valid ones
            out.append(item.strip())
    return list(dict.fromkeys(out))


def _parse_algo(token: str) -> tuple[str, float | None]:
    name, _, eps = token.partition(":")
    name = name.strip()
    if name not in ALGOS:
        raise ValueError(f"unknown algo {name!r}; valid: {', '.join(ALGOS)}")
    return name, (float(eps) if eps else None)


def trial_name(algo: str, epsilon: float, heuristic_set: str, seed: int) -> str:
    if not uses_heuristics(algo):
        return f"{algo}-s{seed}"
    tag = heuristic_set.replace(",", "+")
    return f"{algo}-eps{epsilon:g}-{tag}-s{seed}"


def grid(spec: SweepSpec) -> list[tuple[str, TrainConfig]]:
    """All trials as ``(name, config)``, validated (``ValueError`` with one line on bad input)."""
    hsets = expand_heuristics(spec.heuristics) if spec.heuristics else []
    trials: dict[str, TrainConfig] = {}
    for token in spec.algos:
        algo, fixed = _parse_algo(token)
        if uses_heuristics(algo):
            if not hsets:
                raise ValueError(f"algo {algo!r} needs at least one heuristic set")
            epsilons = [fixed] if fixed is not None else (spec.epsilons or [DEFAULT_EPSILON[algo]])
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
                trials[name] = cfg
    return list(trials.items())


def trial_status(run_dir: Path) -> str:
    """``finished`` | ``failed`` | ``partial`` (has a checkpoint) | ``new``."""
    status = run_dir / STATUS_FILE
    if status.is_file():
        try:
            return json.loads(status.read_text())["status"]
        except (ValueError, KeyError):
            pass
    return "partial" if (run_dir / "checkpoints" / runio.STATE_FILE).is_file() else "new"


def run_trial(config_dict: dict[str, Any], cpus: float) -> dict[str, Any]:
    """Train (or resume) one trial; returns its status record. Runs inside a Ray task."""
    import torch

    from ebeac.train import Trainer

    torch.set_num_threads(max(1, int(cpus)))
    run_dir = Path(config_dict["run_dir"])
    t0 = time.time()
    try:
        trainer = None
        if (run_dir / "checkpoints" / runio.STATE_FILE).is_file():
            # An interrupted trial, or one that failed (often the machine's fault: a dead worker or raylet): go on
            # from its last checkpoint, which gives exactly the uninterrupted run's result.
            try:
                trainer = Trainer.resume(run_dir, overrides={"progress": False})
            except runio.CheckpointError as exc:
                log.warning("trial %s: cannot resume (%s); starting it again", run_dir.name, exc)
        if trainer is None:
            if run_dir.exists():
                shutil.rmtree(run_dir)  # no usable checkpoint: start it again
            trainer = Trainer(TrainConfig.from_dict(config_dict))
        row = trainer.train()
        record = {"status": "finished", "final": {k: v for k, v in row.items() if isinstance(v, int | float)}}
    except Exception as exc:  # a failed trial is reported; the sweep goes on
        record = {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
    record["wall_s"] = time.time() - t0
    run_dir.mkdir(parents=True, exist_ok=True)
    runio.write_json(run_dir / STATUS_FILE, record)
    return record


def run_sweep(spec: SweepSpec, address: str | None = None, dry_run: bool = False) -> dict[str, dict]:
    """Run every unfinished trial of ``spec`` on Ray; returns ``{trial: status record}``."""
    trials = grid(spec)
    sweep_dir = Path(spec.sweep_dir)
    sweep_dir.mkdir(parents=True, exist_ok=True)
    runio.write_json(sweep_dir / "sweep.json", dataclasses.asdict(spec))
    todo = [(n, c) for n, c in trials if trial_status(Path(c.run_dir)) != "finished"]
    todo_names = {n for n, _ in todo}
    results: dict[str, dict] = {n: {"status": "finished", "skipped": True} for n, _ in trials if n not in todo_names}
    log.info("sweep %s: %d trials, %d finished, %d to run", sweep_dir, len(trials), len(results), len(todo))
    if dry_run or not todo:
        for name, cfg in todo:
            results[name] = {"status": trial_status(Path(cfg.run_dir))}
        return results
    import ray

    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    ray.init(address=address, include_dashboard=False, ignore_reinit_error=True, log_to_driver=False)
    remote = ray.remote(num_cpus=spec.cpus_per_trial)(run_trial)
    futures = {remote.remote(cfg.to_dict(), spec.cpus_per_trial): name for name, cfg in todo}
    pending = list(futures)
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            name = futures[done[0]]
            try:
                record = ray.get(done[0])
            except Exception as exc:  # the task itself died (worker crash)
                record = {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
                runio.write_json(sweep_dir / name / STATUS_FILE, record)
            results[name] = record
            log.info("trial %s: %s %s", name, record["status"], record.get("error", ""))
    except KeyboardInterrupt:
        # Stop the running trials now (their last checkpoints stay; the next run of the sweep resumes them).
        for future in pending:
            ray.cancel(future, force=True)
        raise
    finally:
        ray.shutdown()
    return results


def load_spec_file(path: str) -> dict[str, Any]:
    text = Path(path).read_text()
    if path.endswith(".toml"):
        return tomllib.loads(text)
    import yaml

    return yaml.safe_load(text) or {}


def _parse_value(text: str) -> Any:
    try:
        return json.loads(text)
    except ValueError:
        return text


def build_spec(args: argparse.Namespace) -> SweepSpec:
    data: dict[str, Any] = load_spec_file(args.sweep_file) if args.sweep_file else {}
    unknown = sorted(set(data) - {f.name for f in dataclasses.fields(SweepSpec)})
    if unknown:
        valid = [f.name for f in dataclasses.fields(SweepSpec)]
        raise ValueError(f"{args.sweep_file}: unknown keys {unknown}; valid: {valid}")
    if args.algos:
        data["algos"] = args.algos.split(",")
    if args.heuristics:
        data["heuristics"] = args.heuristics
    if args.epsilons:
        data["epsilons"] = [float(x) for x in args.epsilons.split(",")]
    if args.seeds:
        data["seeds"] = [int(x) for x in args.seeds.split(",")]
    if isinstance(data.get("seeds"), int):
        data["seeds"] = list(range(data["seeds"]))
    config = dict(data.get("config") or {})
    for item in args.set or []:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--set expects KEY=VALUE, got {item!r}")
        config[key.replace("-", "_")] = _parse_value(value)
    data["config"] = config
    if args.sweep_dir:
        data["sweep_dir"] = args.sweep_dir
    if args.cpus_per_trial is not None:
        data["cpus_per_trial"] = args.cpus_per_trial
    data.setdefault("algos", ["sac", "ebeac"])
    data.setdefault("heuristics", ["distance,alignment,grasp"])
    data.setdefault("seeds", [0, 1, 2])
    if float(data.get("cpus_per_trial", 1.0)) <= 0:
        raise ValueError(f"cpus_per_trial must be > 0, got {data['cpus_per_trial']}")
    return SweepSpec(**data)


def _interrupt(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="ebeac-sweep", description="Run a grid of training runs on Ray.")
    parser.add_argument("sweep_file", nargs="?", help="YAML or TOML sweep file (keys: SweepSpec fields)")
    parser.add_argument("--algos", help="comma list, e.g. sac,diayn,ebeac:0.1,ebeac-diayn:0.2")
    parser.add_argument("--heuristics", nargs="+", metavar="SET", help="heuristic sets: distance,grasp all ablation")
    parser.add_argument("--epsilons", help="comma list of ε for heuristic algos given without :eps")
    parser.add_argument("--seeds", help="comma list of seeds (default 0,1,2)")
    parser.add_argument("--set", action="append", metavar="KEY=VALUE", help="TrainConfig field for every trial")
    parser.add_argument("--sweep-dir", help="output folder (default runs/sweep)")
    parser.add_argument("--cpus-per-trial", type=float, help="Ray CPUs per trial (default 1)")
    parser.add_argument("--address", help="Ray cluster address (default: start a local Ray instance)")
    parser.add_argument("--dry-run", action="store_true", help="list the trials and their status, run nothing")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    previous = {}
    if threading.current_thread() is threading.main_thread():
        # SIGTERM (a scheduler, `kill`) stops a sweep as Ctrl-C does: trials cancelled, resumable. SIGINT is
        # set explicitly too: a shell starts background jobs with SIGINT ignored, and Python keeps that.
        previous = {sig: signal.signal(sig, _interrupt) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        return _run(args)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _run(args: argparse.Namespace) -> int:
    try:
        spec = build_spec(args)
        grid(spec)
    except (ValueError, OSError) as exc:
        print(f"ebeac-sweep: error: {exc}", file=sys.stderr)
        return 2
    try:
        results = run_sweep(spec, address=args.address, dry_run=args.dry_run)
    except KeyboardInterrupt:
        print("ebeac-sweep: interrupted; run the same command again to resume", file=sys.stderr)
        return 130
    failed = sorted(n for n, r in results.items() if r["status"] == "failed")
    for name in sorted(results):
        r = results[name]
        extra = " (skipped: already finished)" if r.get("skipped") else ""
        print(f"{name:60s} {r['status']}{extra} {r.get('error', '')}")
    finished = sum(r["status"] == "finished" for r in results.values())
    tail = f": {', '.join(failed)}" if failed else ""
    print(f"{finished} of {len(results)} trials finished; {len(failed)} failed{tail}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
