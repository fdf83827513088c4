"""Run directory I/O: ``config.json``, ``metrics.csv``, atomic checkpoints.

Layout of a run directory::

    config.json               TrainConfig as JSON (everything to rerun)
    metrics.csv               one row per evaluation
    events.out.tfevents.*     TensorBoard
    checkpoints/state.pt      full training state at the last evaluation boundary (networks, optimizers,
                              temperatures, counters, RNG states, replay buffer)
    checkpoints/agent.pt      networks + metadata only (small; what ``ebeac.load_agent`` reads)
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path
from typing import Any

import torch

CHECKPOINT_FORMAT = 2
STATE_FILE = "state.pt"
AGENT_FILE = "agent.pt"


class UserInputError(ValueError):
    """A user's mistake: the CLI prints the message on one line and exits with status 2."""


class CheckpointError(UserInputError):
    """A checkpoint that is missing, corrupt, or from another env / heuristic set / algorithm."""


def write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    os.replace(tmp, path)


def read_config(run_dir: Path) -> dict[str, Any]:
    path = Path(run_dir) / "config.json"
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise CheckpointError(f"{run_dir}: no config.json (is this a run directory?)") from None
    except json.JSONDecodeError as exc:
        raise CheckpointError(f"{path}: corrupt JSON ({exc})") from None


def save_checkpoint(path: Path, payload: dict[str, Any]) -> None:
    """``torch.save`` to a temporary file, fsync, then ``os.replace``: a crash never leaves a half-written file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        torch.save(payload, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def checkpoint_path(run_dir_or_checkpoint: str | Path, name: str = AGENT_FILE) -> Path:
    """Resolve a run directory (→ ``checkpoints/<name>``, falling back to ``state.pt``) or a checkpoint file."""
    p = Path(run_dir_or_checkpoint)
    if p.is_dir():
        for candidate in (p / "checkpoints" / name, p / "checkpoints" / STATE_FILE):
            if candidate.is_file():
                return candidate
        raise CheckpointError(f"{p}: no checkpoint in {p / 'checkpoints'}")
    if not p.is_file():
        raise CheckpointError(f"{p}: no such run directory or checkpoint file")
    return p


def load_checkpoint(path: Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Load with ``weights_only=True``; any failure to read or a wrong format becomes :class:`CheckpointError`."""
    try:
        payload = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # noqa: BLE001 - torch raises many types for a damaged file
        raise CheckpointError(f"{path}: corrupt or unreadable checkpoint ({type(exc).__name__})") from None
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT or "meta" not in payload:
        raise CheckpointError(f"{path}: not an ebeac checkpoint (format {CHECKPOINT_FORMAT})")
    return payload


def check_compatible(meta: dict[str, Any], algo: str, env_id: str, heuristics: str, where: Path) -> None:
    """Raise :class:`CheckpointError` if a checkpoint was trained with another algo, env or heuristic set."""
    for key, want in (("algo", algo), ("env_id", env_id), ("heuristics", heuristics)):
        if meta.get(key) != want:
            raise CheckpointError(f"{where}: checkpoint has {key}={meta.get(key)!r}, this run has {key}={want!r}")


class MetricsCSV:
    """``metrics.csv``: one row per evaluation, header fixed by the first row written.

    ``resume_at`` drops rows past the checkpoint's env step (written after it, before an interruption).
    """

    def __init__(self, path: Path, resume_at: int | None = None) -> None:
        self.path = path
        self.columns: list[str] | None = None
        if resume_at is not None and path.exists():
            with open(path, newline="") as f:
                reader = csv.DictReader(f)
                self.columns = list(reader.fieldnames or [])
                rows = [r for r in reader if int(r["env_steps"]) <= resume_at]
            with open(path, "w", newline="") as f:
                writer = csv.DictWriter(f, fieldnames=self.columns)
                writer.writeheader()
                writer.writerows(rows)
        elif path.exists():
            path.unlink()

    def write(self, row: dict[str, Any]) -> None:
        new = self.columns is None
        if new:
            self.columns = list(row)
        with open(self.path, "a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=self.columns, extrasaction="ignore")
            if new:
                writer.writeheader()
            writer.writerow({k: _fmt(row.get(k)) for k in self.columns})


def _fmt(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(value)
    return value


def read_metrics(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))
