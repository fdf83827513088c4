"""``ebeac-sweep``: the command line of :mod:`ebeac.run.sweep` (a sweep file and flags into a :class:`SweepSpec`)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import math
import signal
import sys
import threading
import tomllib
from pathlib import Path
from typing import Any

from ebeac.algos import registry
from ebeac.errors import OneLineParser
from ebeac.rollout.envs import check_env_pair
from ebeac.run.sweep import KILLED_NOTE, run_sweep
from ebeac.run.sweep_grid import SweepSpec, check_existing, committed_finished, grid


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


def check_max_trials(max_trials: int | None) -> None:
    """``--max-trials``: none (every unfinished trial) or at least 1."""
    if max_trials is not None and max_trials < 1:
        raise ValueError(f"--max-trials must be >= 1, got {max_trials}")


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
        data["epsilons"] = _numbers(args.epsilons, float, "--epsilons", "0.1,0.2")
    if args.seeds:
        data["seeds"] = _numbers(args.seeds, int, "--seeds", "0,1,2")
    if isinstance(data.get("seeds"), int) and not isinstance(data["seeds"], bool):
        data["seeds"] = list(range(data["seeds"]))
    _as_list(data, "algos", str, "[sac, ebeac:0.1]")
    _as_list(data, "heuristics", str, '["distance,alignment,grasp", all]')
    _as_list(data, "seeds", int, "[0, 1, 2]")
    _as_list(data, "epsilons", float, "[0.1, 0.2]")
    if any(s < 0 for s in data.get("seeds") or []):
        raise ValueError(f"seeds must be >= 0, got {data['seeds']}")
    for key, example in (("algos", "[sac, ebeac:0.1]"), ("seeds", "3 or [0]")):  # (empty epsilons: the default ε)
        if key in data and not data[key]:
            raise ValueError(f"{key} is empty, so the sweep has no trials; give e.g. {key}: {example}")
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
    if data.get("committed") is not None and not isinstance(data["committed"], str):
        raise ValueError(
            f"committed must be a folder path (a string), e.g. results/v1-main/trials; got {data['committed']!r}"
        )
    cpus = data.get("cpus_per_trial", 1.0)
    if isinstance(cpus, str):
        try:
            cpus = data["cpus_per_trial"] = float(cpus)  # a quoted number in the sweep file
        except ValueError:
            pass
    if isinstance(cpus, bool) or not isinstance(cpus, int | float) or not math.isfinite(cpus) or cpus <= 0:
        raise ValueError(f"cpus_per_trial must be a number > 0, got {cpus!r}")
    if "sweep_dir" in data:
        if not isinstance(data["sweep_dir"], str) or not data["sweep_dir"]:
            raise ValueError(
                f"sweep_dir must be a folder path (a string), e.g. runs/sweeps/NAME; got {data['sweep_dir']!r}"
            )
        if Path(data["sweep_dir"]).exists() and not Path(data["sweep_dir"]).is_dir():
            raise ValueError(f"sweep_dir {data['sweep_dir']} is a file; give a folder")
    return SweepSpec(**data)


def _numbers(text: str, kind: type, flag: str, example: str) -> list:
    try:
        return [kind(x) for x in text.split(",")]
    except ValueError:
        raise ValueError(
            f"{flag} takes a comma-separated list of {kind.__name__}s, e.g. {example}; got {text!r}"
        ) from None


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
    parser = OneLineParser(prog="ebeac-sweep", description="Run a grid of training runs on Ray.")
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
    parser.add_argument(
        "--max-trials",
        type=int,
        metavar="N",
        help="run only the first N unfinished trials (seed-major order), e.g. as many as can finish before a deadline",
    )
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
    except KeyboardInterrupt as exc:  # outside run_sweep's handling: while the grid is checked, or a late signal
        print("ebeac-sweep: interrupted; run the same command again to resume", file=sys.stderr)
        return 128 + int(getattr(exc, "signum", _RECEIVED[-1] if _RECEIVED else signal.SIGINT))
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _run(args: argparse.Namespace) -> int:
    try:
        spec = build_spec(args)
        trials = grid(spec)
        for name, cfg in trials:
            check_existing(name, cfg)
            committed_finished(name, cfg, spec.committed)  # a committed copy with other settings stops it here
        # Every env/algorithm pair that cannot work stops the sweep here, before Ray starts or a trial runs.
        pairs = {(c.env_id, c.effective_heuristics, c.algo) for _, c in trials}
        for env_id, hset, algo in sorted(pairs):
            check_env_pair(env_id, hset, algo, registry.get(algo).needs_z)
        check_max_trials(args.max_trials)
    except (ValueError, OSError) as exc:
        print(f"ebeac-sweep: error: {exc}", file=sys.stderr)
        return 2
    results: dict[str, dict] = {}
    try:
        results = run_sweep(spec, args.address, args.dry_run, results, args.max_trials)
    except KeyboardInterrupt as exc:
        for name in sorted(results):
            record = results[name]
            if record.get("status") == "interrupted" and "env_steps" in record:
                print(f"ebeac-sweep: trial {name} interrupted at env_steps={record['env_steps']}", file=sys.stderr)
            elif record.get("status") == "interrupted" and record.get("note") == KILLED_NOTE:
                print(f"ebeac-sweep: trial {name} {KILLED_NOTE}", file=sys.stderr)
        print("ebeac-sweep: interrupted; run the same command again to resume", file=sys.stderr)
        return 128 + int(getattr(exc, "signum", _RECEIVED[-1] if _RECEIVED else signal.SIGINT))
    failed = sorted(n for n, r in results.items() if r["status"] == "failed" and not r.get("not_run"))
    for name in sorted(results):
        r = results[name]
        extra = " (skipped: already finished)" if r.get("skipped") else (" " + r["note"] if r.get("note") else "")
        if r.get("committed"):
            extra = f" (skipped: finished in {r['committed']})"
        print(f"{name:60s} {r['status']}{extra} {r.get('error', '')}")
    finished = sum(r["status"] == "finished" for r in results.values())
    tail = f": {', '.join(failed)}" if failed else ""
    print(f"{finished} of {len(results)} trials finished; {len(failed)} failed{tail}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
