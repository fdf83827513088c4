"""Continuing a run: the configuration it continues with and the checkpoint it continues from."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from ebeac.checkpoint import STATE_FILE, check_compatible, load_checkpoint
from ebeac.config import TrainConfig, config_differences, describe_differences
from ebeac.errors import CheckpointError, UserInputError
from ebeac.files import read_config

log = logging.getLogger("ebeac.train")

RESUME_OVERRIDES = frozenset({"total_steps", "device", "progress", "tensorboard", "algo", "env_id", "heuristics"})
"""Config keys a resume may be given (``algo``, ``env_id`` and ``heuristics`` only to the checkpoint's values)."""


def resume_config(run_dir: str | Path, overrides: dict[str, Any] | None = None) -> tuple[TrainConfig, dict]:
    """``(config, state)`` to continue the run in ``run_dir`` from ``checkpoints/state.pt``.

    ``overrides`` may change ``total_steps`` (not below the checkpoint's env step), ``device``, ``progress`` and
    ``tensorboard``; ``algo``/``env_id``/``heuristics`` must match the checkpoint. ``config.json`` must agree with
    the configuration the checkpoint records (else a :class:`~ebeac.errors.CheckpointError` names the keys); a
    missing or corrupt ``config.json`` is rebuilt from the checkpoint.
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise CheckpointError(f"{run_dir}: not a run directory (--resume takes the run's folder)")
    path = run_dir / "checkpoints" / STATE_FILE
    try:
        data = read_config(run_dir)
    except CheckpointError:
        data = None
    if not path.is_file():
        read_config(run_dir)  # says what is wrong with the folder, if anything
        raise CheckpointError(f"{run_dir}: no checkpoint {path} to resume from")
    state = load_checkpoint(path)
    saved = state.get("config")
    if data is None:
        if not isinstance(saved, dict):
            read_config(run_dir)  # raises: config.json unusable and the checkpoint has no copy
        log.warning("%s: config.json missing or corrupt; using the configuration recorded in the checkpoint", run_dir)
        data = dict(saved)
    overrides = dict(overrides or {})
    allowed = set(RESUME_OVERRIDES)
    bad = sorted(set(overrides) - allowed)
    if bad:
        raise UserInputError(f"cannot change {', '.join(bad)} when resuming; allowed: {', '.join(sorted(allowed))}")
    if isinstance(saved, dict):
        _check_same_config(data, saved, ignore=allowed | {"run_dir"}, where=run_dir)
    data.update(overrides)
    data["run_dir"] = str(run_dir)
    try:
        config = TrainConfig.from_dict(data)
    except (TypeError, ValueError) as exc:
        raise CheckpointError(f"{run_dir}/config.json: {exc}") from None
    check_compatible(state["meta"], str(config.algo), str(config.env_id), config.effective_heuristics, path)
    done = int(state["meta"].get("env_steps", 0))
    if isinstance(config.total_steps, int) and config.total_steps < done:
        raise UserInputError(
            f"{run_dir}: the checkpoint is at env step {done}; --total-steps must be >= {done}, got "
            f"{config.total_steps}"
        )
    return config, state


def _check_same_config(current: dict[str, Any], saved: dict[str, Any], ignore: set[str], where: Path) -> None:
    """Raise :class:`~ebeac.errors.CheckpointError` if ``config.json`` and the checkpoint's config differ outside
    ``ignore`` (:func:`ebeac.config.config_differences`)."""
    try:
        diffs = config_differences(current, saved, ignore)
    except (TypeError, ValueError) as exc:
        raise CheckpointError(f"{where}: unreadable configuration ({exc})") from None
    if diffs:
        raise CheckpointError(
            f"{where}/config.json differs from the configuration its checkpoint was trained with: "
            f"{describe_differences(diffs, 'checkpoint')}; restore it, or start a new run"
        )
