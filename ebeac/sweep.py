"""``ebeac-sweep``: run the grid algo × ε × heuristic set × seed on Ray, resumably.

Each trial is an ordinary run directory ``<sweep_dir>/<trial>``, trained by :class:`ebeac.train.Trainer`
inside a Ray task (``num_cpus = cpus_per_trial``). A local Ray instance is started by default;
``--address`` connects to an existing cluster (the sweep directory must then be on storage every node
sees, and the package installed on every node).

Resume: a finished trial has ``trial.json`` with ``"status": "finished"`` and is skipped when the same
sweep runs again; an unfinished trial with a checkpoint resumes from it (``Trainer.resume``, exact on
CPU), one without a checkpoint starts again. A trial that fails is recorded (``"status": "failed"`` and
the error) and reported; the others go on, and the next run of the sweep retries it, from its last checkpoint
if it has one (a readable one; else from the start: a trial whose checkpoint is corrupt is moved to
``<sweep_dir>/.discarded/`` first, never deleted). An existing trial must have the grid's configuration: rerunning
a sweep with other settings for the same trial directories stops with an error naming the keys, except
``total_steps``, which may grow (finished trials then continue from their last checkpoint to the new total).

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
from ebeac.config import ALGOS, DEFAULT_EPSILON, TrainConfig, config_differences, describe_differences, uses_heuristics
from ebeac.envs import check_env_pair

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
            spec = heuristics.HeuristicSet.parse(item).spec  # validates; ValueError names the valid ones
            out.append("all" if item.strip() == "all" else spec)  # canonical: "distance, grasp" is "distance,grasp"
    return list(dict.fromkeys(out))


def _parse_algo(token: str) -> tuple[str, float | None]:
    name, _, eps = token.partition(":")
    name = name.strip()
    if name not in ALGOS:
        raise ValueError(f"unknown algo {name!r}; valid: {', '.join(ALGOS)}")
    if eps and not uses_heuristics(name):
        raise ValueError(f"{token.strip()!r}: an ε (algo:eps) applies to ebeac and ebeac-diayn only; write {name!r}")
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
                if name in trials and trials[name].to_dict() != cfg.to_dict():
                    raise ValueError(f"two grid points share the trial name {name!r}; make the ε values differ more")
                trials[name] = cfg
    return list(trials.items())


_MAY_DIFFER = ("run_dir", "progress", "device", "tensorboard", "total_steps")
"""Config keys a trial's ``config.json`` may differ in from the grid (``total_steps`` only upwards)."""


def check_existing(name: str, cfg: TrainConfig) -> str:
    """Compare trial ``name``'s ``config.json`` (if any) with the grid's config: ``"same"``, ``"longer"`` (the grid
    asks for more ``total_steps``: the trial must run on) or ``"none"``; ``ValueError`` if they differ otherwise."""
    path = Path(cfg.run_dir) / "config.json"
    try:
        old = TrainConfig.from_dict(json.loads(path.read_text()))
        diffs = config_differences(old.to_dict(), cfg.to_dict(), _MAY_DIFFER)
    except (OSError, ValueError, TypeError):
        return "none"  # no usable config.json: the trial starts again or resumes from its checkpoint's copy
    if diffs:
        raise ValueError(
            f"trial {name} was run with other settings: {describe_differences(diffs, 'sweep')}; give the trial's "
            f"settings or another --sweep-dir"
        )
    done, before, asked = _progress(Path(cfg.run_dir)), old.total_steps, cfg.total_steps
    if asked < before and (trial_status(Path(cfg.run_dir)) == "finished" or done > asked):
        raise ValueError(
            f"trial {name} has total_steps={before} (run to {done}), the sweep asks {asked}; "
            f"give total_steps={before} or another --sweep-dir"
        )
    return "longer" if asked > before else "same"


def _progress(run_dir: Path) -> int:
    """The env step of a trial's last metrics row (0 without one)."""
    try:
        return max(
            (int(float(r["env_steps"])) for r in runio.recover_metrics(run_dir / "metrics.csv", 2**62)), default=0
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
            if short and _progress(run_dir) < total:  # continued to a larger total and not there (yet)
                state = None
        if state is not None:
            return state
    return "partial" if (run_dir / "checkpoints" / runio.STATE_FILE).is_file() else "new"


def run_trial(config_dict: dict[str, Any], cpus: float) -> dict[str, Any]:
    """Train (or resume) one trial; returns its status record. Runs inside a Ray task."""
    import torch

    from ebeac.interrupt import Interrupted
    from ebeac.train import RunDirInUse, RunDirLock, Trainer

    torch.set_num_threads(max(1, int(cpus)))
    run_dir = Path(config_dict["run_dir"])
    t0 = time.time()
    try:
        lock = RunDirLock(run_dir)  # held from the first look at the trial's files to the end of its training
    except RunDirInUse as exc:  # another sweep or run is training it: leave its files alone
        return {"status": "failed", "error": f"{type(exc).__name__}: {exc}", "wall_s": 0.0}
    try:
        try:
            runio.write_json(run_dir / STATUS_FILE, {"status": "running"})  # killed on the way: not "finished"
            trainer = None
            if (run_dir / "checkpoints" / runio.STATE_FILE).is_file():
                # An interrupted trial, or one that failed (often the machine's fault: a dead worker or raylet): go
                # on from its last checkpoint, which gives exactly the uninterrupted run's result. A machine error
                # (OSError, MemoryError) propagates: the trial fails, its checkpoint is kept.
                overrides = {k: config_dict[k] for k in ("total_steps", "device", "tensorboard")}
                try:
                    trainer = Trainer.resume(run_dir, overrides={**overrides, "progress": False}, _lock=lock)
                except runio.CheckpointError as exc:
                    log.warning("trial %s: cannot resume (%s); starting it again", run_dir.name, exc)
            if trainer is None:
                if any(p.name not in (".lock", STATUS_FILE) for p in run_dir.iterdir()):
                    _discard(run_dir)  # no usable checkpoint: start it again (the old files are kept aside)
                    fresh = RunDirLock(run_dir)  # the new folder's lock, taken before the moved one is let go
                    lock.release()
                    lock = fresh
                trainer = Trainer(TrainConfig.from_dict(config_dict), _lock=lock)
            row = trainer.train()
            record = {"status": "finished", "final": {k: v for k, v in row.items() if isinstance(v, int | float)}}
        except Interrupted as exc:  # the sweep was stopped (ray.cancel): a checkpoint at this step was written
            record = {"status": "interrupted", "env_steps": exc.env_steps}
        except Exception as exc:  # a failed trial is reported; the sweep goes on
            record = {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
        record["wall_s"] = time.time() - t0
        run_dir.mkdir(parents=True, exist_ok=True)
        runio.write_json(run_dir / STATUS_FILE, record)
    finally:
        lock.release()
    return record


def _discard(run_dir: Path) -> Path:
    """Move a trial directory to ``<sweep_dir>/.discarded/<name>-<time>`` (reports skip dot folders)."""
    target = run_dir.parent / ".discarded" / f"{run_dir.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    target.parent.mkdir(parents=True, exist_ok=True)
    k = 1
    while target.exists():
        k += 1
        target = target.with_name(f"{run_dir.name}-{time.strftime('%Y%m%d-%H%M%S')}-{k}")
    shutil.move(str(run_dir), str(target))
    log.warning("trial %s: old files moved to %s", run_dir.name, target)
    return target


def _init_ray(address: str | None) -> None:
    """``ray.init`` for a sweep: connect to the cluster at ``address`` (or ``RAY_ADDRESS``), else start a local
    Ray instance that listens on 127.0.0.1 only. Ray has no authentication, and a local sweep needs no network.

    Ray binds every server (GCS, raylet: node and object manager, workers, runtime-env and dashboard agents,
    metrics) to loopback only when the node's IP is loopback. ``ray.init`` turns ``_node_ip_address="127.0.0.1"``
    back into the machine's address unless ``ray._private.ray_constants.ENABLE_RAY_CLUSTER`` is false (Ray's
    setting on macOS and Windows; ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``, read when ray is first imported), so it
    is made false for this call only. tests/test_sweep_network.py checks every listening socket.
    """
    import ray
    from ray._private import ray_constants

    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    options = dict(include_dashboard=False, ignore_reinit_error=True, log_to_driver=False)
    if address is None:
        address = os.environ.get("RAY_ADDRESS") or None  # as ray.init itself reads it
    if address not in (None, "local"):
        ray.init(address=address, **options)
        return
    cluster = ray_constants.ENABLE_RAY_CLUSTER
    ray_constants.ENABLE_RAY_CLUSTER = False
    try:
        ray.init(address="local", _node_ip_address="127.0.0.1", **options)
    finally:
        ray_constants.ENABLE_RAY_CLUSTER = cluster


def run_sweep(
    spec: SweepSpec, address: str | None = None, dry_run: bool = False, results: dict[str, dict] | None = None
) -> dict[str, dict]:
    """Run every unfinished trial of ``spec`` on Ray; returns ``{trial: status record}`` (also filled into
    ``results`` as trials end, so a caller still has them when an interrupt propagates)."""
    trials = grid(spec)
    existing = {name: check_existing(name, cfg) for name, cfg in trials}  # ValueError before anything runs
    sweep_dir = Path(spec.sweep_dir)
    todo = [(n, c) for n, c in trials if trial_status(Path(c.run_dir)) != "finished" or existing[n] == "longer"]
    todo_names = {n for n, _ in todo}
    results = {} if results is None else results
    results.update({n: {"status": "finished", "skipped": True} for n, _ in trials if n not in todo_names})
    log.info("sweep %s: %d trials, %d finished, %d to run", sweep_dir, len(trials), len(results), len(todo))
    for name, cfg in todo:
        results[name] = {"status": trial_status(Path(cfg.run_dir))}
        if existing[name] == "longer":
            results[name]["note"] = f"(runs on to total_steps={cfg.total_steps})"
    if dry_run or not todo:
        return results
    sweep_dir.mkdir(parents=True, exist_ok=True)
    runio.write_json(sweep_dir / "sweep.json", dataclasses.asdict(spec))
    import ray

    handlers = _signal_handlers()
    _init_ray(address)
    _restore_signal_handlers(handlers)  # ray.init sets its own SIGTERM handler (sys.exit), over main()'s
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
                if trial_status(sweep_dir / name) == "finished":  # it died after recording its result
                    record = json.loads((sweep_dir / name / STATUS_FILE).read_text())
                else:
                    runio.write_json(sweep_dir / name / STATUS_FILE, record)
            results[name] = record
            log.info("trial %s: %s %s", name, record["status"], record.get("error", ""))
    except KeyboardInterrupt:
        # Ask the running trials to stop: ray.cancel raises the interrupt in each task's worker, where the trainer
        # (ebeac.interrupt) writes a checkpoint at its current step and the trial records "interrupted". Trials not
        # started yet are dropped. One still running after STOP_GRACE_S is killed (it loses the segment since its
        # last checkpoint, as a dead worker would).
        for future in pending:
            ray.cancel(future, force=False)
        _, late = ray.wait(pending, num_returns=len(pending), timeout=STOP_GRACE_S)
        for future in late:
            ray.cancel(future, force=True)
        for future in pending:
            name = futures[future]
            results[name] = _read_record(sweep_dir / name) or {"status": "interrupted"}
        raise
    finally:
        ray.shutdown()
    return results


def _signal_handlers() -> dict[int, Any]:
    return {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}


def _restore_signal_handlers(handlers: dict[int, Any]) -> None:
    """Put back the Python handlers of SIGINT/SIGTERM (main thread only; Python-level and C-level alike)."""
    if threading.current_thread() is not threading.main_thread():
        return
    for sig, handler in handlers.items():
        if handler is not None:
            signal.signal(sig, handler)


STOP_GRACE_S = 120.0
"""Seconds an interrupted sweep waits for its running trials to write their checkpoints before killing them."""


def _read_record(run_dir: Path) -> dict[str, Any] | None:
    try:
        record = json.loads((run_dir / STATUS_FILE).read_text())
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) else None


def load_spec_file(path: str) -> dict[str, Any]:
    """A YAML or TOML sweep file as a mapping (``ValueError`` naming the file on a syntax error)."""
    text = Path(path).read_text()
    try:
        if path.endswith(".toml"):
            data = tomllib.loads(text)
        else:
            import yaml

            try:
                data = yaml.safe_load(text) or {}
            except yaml.YAMLError as exc:
                raise ValueError(str(exc).replace("\n", " ")) from None
    except (ValueError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"{path}: not valid {'TOML' if path.endswith('.toml') else 'YAML'}: {exc}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: a sweep file is a mapping of SweepSpec fields, got {type(data).__name__}")
    return data


GRID_KEYS = {"algo": "--algos", "epsilon": "--epsilons", "seed": "--seeds", "heuristics": "--heuristics",
             "run_dir": "--sweep-dir"}  # fmt: skip
"""TrainConfig fields the grid sets for every trial (and the options that set them)."""


def _as_list(data: dict[str, Any], key: str, kind: type, example: str) -> None:
    """Normalise ``data[key]`` to a list of ``kind`` (a scalar becomes a one-element list; a comma string of algos
    is split); ``ValueError`` saying what is valid otherwise."""
    value = data.get(key)
    if value is None:
        return
    if isinstance(value, str) and key == "algos":
        value = value.split(",")
    if isinstance(value, kind | int | float | str) and not isinstance(value, list):
        value = [value]
    if kind is float and isinstance(value, list):
        value = [float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in value]
    if not isinstance(value, list) or not all(isinstance(v, kind) and not isinstance(v, bool) for v in value):
        raise ValueError(f"{key} must be a list of {kind.__name__}s, e.g. {example}; got {data[key]!r}")
    data[key] = value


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
    if isinstance(data.get("seeds"), int) and not isinstance(data["seeds"], bool):
        data["seeds"] = list(range(data["seeds"]))
    _as_list(data, "algos", str, "[sac, ebeac:0.1]")
    _as_list(data, "heuristics", str, '["distance,alignment,grasp", all]')
    _as_list(data, "seeds", int, "[0, 1, 2]")
    _as_list(data, "epsilons", float, "[0.1, 0.2]")
    if any(s < 0 for s in data.get("seeds") or []):
        raise ValueError(f"seeds must be >= 0, got {data['seeds']}")
    if not isinstance(data.get("config") or {}, dict):
        raise ValueError(f"config must be a mapping of TrainConfig fields, got {data['config']!r}")
    config = dict(data.get("config") or {})
    for item in args.set or []:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--set expects KEY=VALUE, got {item!r}")
        config[key.replace("-", "_")] = _parse_value(value)
    grid_keys = sorted(set(config) & set(GRID_KEYS))
    if grid_keys:
        options = ", ".join(f"{k} by {GRID_KEYS[k]}" for k in grid_keys)
        raise ValueError(f"the grid sets {', '.join(grid_keys)} for every trial: give {options}, not --set/config")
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


class _Stopped(KeyboardInterrupt):
    """SIGINT or SIGTERM in the sweep's driver."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"signal {signum}")
        self.signum = signum


_RECEIVED: list[int] = []
"""Signals the driver received (Ray's blocking calls may re-raise a plain ``KeyboardInterrupt`` in their place)."""


def _interrupt(signum, frame):
    _RECEIVED.append(signum)
    raise _Stopped(signum)


def build_parser() -> argparse.ArgumentParser:
    """The ``ebeac-sweep`` command line (:func:`build_spec` reads its result)."""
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
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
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
        trials = grid(spec)
        for name, cfg in trials:
            check_existing(name, cfg)
        # Every env/algorithm pair that cannot work stops the sweep here, before Ray starts or a trial runs.
        pairs = {(c.env_id, c.effective_heuristics, c.algo) for _, c in trials}
        for env_id, hset, algo in sorted(pairs):
            check_env_pair(env_id, hset, algo, uses_heuristics(algo))
    except (ValueError, OSError) as exc:
        print(f"ebeac-sweep: error: {exc}", file=sys.stderr)
        return 2
    results: dict[str, dict] = {}
    try:
        results = run_sweep(spec, address=args.address, dry_run=args.dry_run, results=results)
    except KeyboardInterrupt as exc:
        for name in sorted(results):
            record = results[name]
            if record.get("status") == "interrupted" and "env_steps" in record:
                print(f"ebeac-sweep: trial {name} interrupted at env_steps={record['env_steps']}", file=sys.stderr)
        print("ebeac-sweep: interrupted; run the same command again to resume", file=sys.stderr)
        return 128 + int(getattr(exc, "signum", _RECEIVED[-1] if _RECEIVED else signal.SIGINT))
    failed = sorted(n for n, r in results.items() if r["status"] == "failed")
    for name in sorted(results):
        r = results[name]
        extra = " (skipped: already finished)" if r.get("skipped") else (" " + r["note"] if r.get("note") else "")
        print(f"{name:60s} {r['status']}{extra} {r.get('error', '')}")
    finished = sum(r["status"] == "finished" for r in results.values())
    tail = f": {', '.join(failed)}" if failed else ""
    print(f"{finished} of {len(results)} trials finished; {len(failed)} failed{tail}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
