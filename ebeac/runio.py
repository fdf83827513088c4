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
import io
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


def replace_atomically(path: Path, write) -> None:
    """Make ``path`` by ``write(tmp)`` on a temporary file beside it, fsync it, then ``os.replace`` it into place: a
    crash, kill or error midway leaves the previous file whole (or none), never a half-written one, and no
    temporary file. Every file of a run, a sweep or a report is written through this."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        write(tmp)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_json(path: Path, data: dict[str, Any]) -> None:
    """``data`` as indented JSON, written whole (:func:`replace_atomically`)."""
    write_text_atomically(path, json.dumps(data, indent=2, sort_keys=True) + "\n")


def write_text_atomically(path: Path, text: str) -> None:
    """``text`` as UTF-8, newlines untranslated, written whole (:func:`replace_atomically`)."""
    replace_atomically(path, lambda tmp: tmp.write_text(text, encoding="utf-8", newline=""))


def read_config(run_dir: Path) -> dict[str, Any]:
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise CheckpointError(f"{run_dir}: not a run directory (give the run's folder, e.g. runs/NAME)")
    path = run_dir / "config.json"
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise CheckpointError(f"{run_dir}: no config.json (is this a run directory?)") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CheckpointError(f"{path}: corrupt JSON ({exc})") from None
    if not isinstance(data, dict):
        raise CheckpointError(f"{path}: corrupt config (not a JSON object)")
    return data


def save_checkpoint(path: Path, payload: dict[str, Any]) -> None:
    """``torch.save``, written whole (:func:`replace_atomically`): a crash never leaves a half-written file."""
    replace_atomically(path, lambda tmp: torch.save(payload, tmp))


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
    """Load with ``weights_only=True``; a damaged file or a wrong format becomes :class:`CheckpointError`.

    Errors of the machine rather than the file (``OSError`` such as EIO, ``MemoryError``) propagate as they are: the
    file may be fine, and callers that discard corrupt checkpoints must not discard it.
    """
    try:
        payload = torch.load(path, map_location=map_location, weights_only=True)
    except (OSError, MemoryError):
        raise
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

    ``rows`` (a resumed run) are the rows the run has so far, as the checkpoint records them (:attr:`rows`, saved
    with every checkpoint): the file is rewritten to hold exactly those (atomically), so rows written after the
    checkpoint, a torn last line, or a file lost or emptied by a kill are all put right. ``None``: a new run (an
    old file is removed). New rows are appended; :attr:`rows` holds every row as written (strings).
    """

    def __init__(self, path: Path, rows: list[dict[str, str]] | None = None) -> None:
        self.path = path
        self.rows: list[dict[str, str]] = [dict(r) for r in rows or []]
        self.columns: list[str] | None = list(self.rows[0]) if self.rows else None
        if rows is not None:
            write_text_atomically(path, _csv_text(self.columns, self.rows))
        elif path.exists():
            path.unlink()

    def write(self, row: dict[str, Any]) -> None:
        new = self.columns is None
        if new:
            self.columns = list(row)
        formatted = {k: _fmt(row.get(k)) for k in self.columns}
        with open(self.path, "a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=self.columns)
            if new:
                writer.writeheader()
            writer.writerow(formatted)
        self.rows.append(formatted)


def recover_metrics(path: Path, resume_at: int) -> list[dict[str, str]]:
    """The whole rows of an existing ``metrics.csv`` up to env step ``resume_at`` (for checkpoints that do not
    record their rows, written before they did): rows past the checkpoint, short or unparsable rows are dropped."""
    if not path.is_file():
        return []
    with open(path, newline="", errors="replace") as f:  # damaged bytes become U+FFFD; such rows are dropped
        reader = csv.DictReader(f)
        rows = []
        for r in reader:
            if None in r or any(v is None or "\ufffd" in v for v in r.values()):
                continue  # a torn line: fewer (or more) fields than the header, or damaged bytes
            try:
                if int(r["env_steps"]) <= resume_at:
                    rows.append(r)
            except (KeyError, ValueError):
                continue
    return rows


def _csv_text(columns: list[str] | None, rows: list[dict[str, str]]) -> str:
    if columns is None:
        return ""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns)
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def _fmt(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(value)
    return str(value)


def read_metrics(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))
