"""What a run writes as it trains: ``metrics.csv`` (one row per evaluation), TensorBoard events and the progress bar.

On resume, ``metrics.csv`` is rewritten to the rows the checkpoint records (:class:`ebeac.files.MetricsCSV`), and the
TensorBoard events written after the checkpoint (steps > its env step) are dropped; the episode that ended exactly at
the checkpoint's step was logged before it and stays.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ebeac.files import MetricsCSV, recover_metrics


def tb_tag(key: str) -> str:
    """The TensorBoard tag of a metrics column: ``eval/...``, ``losses/...`` or ``charts/...``."""
    if key.startswith("eval_"):
        return "eval/" + key[5:]
    if "loss" in key:
        return "losses/" + key
    return "charts/" + key


def nanmean(values) -> float:
    """Mean ignoring nan (envs without ``is_success``); nan for no finite value, without numpy's warning."""
    arr = np.asarray(values, dtype=float)
    arr = arr[~np.isnan(arr)]
    return float(arr.mean()) if arr.size else math.nan


def parse_row(row: dict[str, str]) -> dict[str, float]:
    """A metrics row read back as numbers (as ``Trainer.train`` returns it); unparsable fields are left out."""
    out: dict[str, float] = {}
    for key, text in row.items():
        try:
            value = float(text)
        except (TypeError, ValueError):
            continue
        out[key] = int(value) if key in ("env_steps", "episodes", "updates") and value.is_integer() else value
    return out


class RunLog:
    """The run's records while it trains; :meth:`close` closes the event file and the bar.

    Args:
        run_dir: the run directory.
        total_steps, env_steps: the run's budget and where it starts (a resume starts at its checkpoint).
        resumed: whether the run continues from a checkpoint.
        rows: the metrics rows the checkpoint records (None: recovered from ``metrics.csv``, for older checkpoints).
        tensorboard, progress: write TensorBoard events; show a tqdm bar.
    """

    def __init__(self, run_dir: Path, total_steps: int, env_steps: int, resumed: bool,
                 rows: list[dict[str, str]] | None, tensorboard: bool, progress: bool) -> None:  # fmt: skip
        from torch.utils.tensorboard import SummaryWriter
        from tqdm.auto import tqdm

        self.writer = self.bar = None
        if tensorboard:
            self.writer = SummaryWriter(str(run_dir), purge_step=env_steps + 1 if resumed else None)
        path = run_dir / "metrics.csv"
        if resumed and rows is None:
            rows = recover_metrics(path, env_steps)
        self.metrics = MetricsCSV(path, rows=rows if resumed else None)
        self.bar = tqdm(total=total_steps, initial=env_steps, unit="step", disable=not progress, dynamic_ncols=True)

    @property
    def rows(self) -> list[dict[str, str]]:
        """Every metrics row so far (strings, as written)."""
        return self.metrics.rows

    def episode(self, ep_return: float, env_steps: int) -> None:
        """A training episode's return, at the env step it ended."""
        if self.writer is not None:
            self.writer.add_scalar("charts/episodic_return", ep_return, env_steps)

    def advance(self, steps: int) -> None:
        self.bar.update(steps)

    def show_recent(self, recent) -> None:
        """The mean return and success of the recent ``(return, success)`` episodes on the bar."""
        if recent:
            rets, succ = zip(*recent, strict=True)
            self.bar.set_postfix(ret=f"{np.mean(rets):.1f}", succ=f"{nanmean(succ):.2f}", refresh=False)

    def write_row(self, row: dict[str, Any]) -> None:
        """One evaluation's row: into ``metrics.csv`` and, each finite number, into TensorBoard."""
        self.metrics.write(row)
        if self.writer is not None:
            for key, value in row.items():
                if key not in ("env_steps",) and isinstance(value, float | int) and math.isfinite(value):
                    self.writer.add_scalar(tb_tag(key), value, row["env_steps"])
            self.writer.flush()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        if self.writer is not None:
            self.writer.close()
