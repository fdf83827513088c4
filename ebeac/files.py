"""The plain files of a run directory: atomic writes, ``config.json`` and ``metrics.csv`` (no torch).

Layout of a run directory::

    config.json               TrainConfig as JSON (everything to rerun)
    metrics.csv               one row per evaluation
    events.out.tfevents.*     TensorBoard
    checkpoints/state.pt      full training state at the last evaluation boundary (:mod:`ebeac.checkpoint`)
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

from ebeac.errors import CheckpointError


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
