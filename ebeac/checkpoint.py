"""The checkpoint files of a run: ``checkpoints/state.pt`` (everything to resume) and ``checkpoints/agent.pt``
(the learner's networks and metadata), each written whole (:func:`ebeac.files.replace_atomically`).

A payload is a dict with ``format`` (:data:`CHECKPOINT_FORMAT`), ``meta`` (algo, env, heuristics, dims, action
bounds, env step), ``config`` (``TrainConfig`` as a dict) and ``agent`` (``{"modules": ..., "optimizers": ...}``);
``state.pt`` adds ``buffer``, ``trainer`` and ``rng`` (:func:`ebeac.run.trainer.Trainer`).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from ebeac.errors import CheckpointError
from ebeac.files import replace_atomically

if TYPE_CHECKING:
    from ebeac.config import TrainConfig

CHECKPOINT_FORMAT = 2
STATE_FILE = "state.pt"
AGENT_FILE = "agent.pt"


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


def write_run_checkpoint(
    folder: Path, meta: dict[str, Any], config: dict[str, Any], learner: dict, extra: dict
) -> None:
    """``agent.pt`` (``format``, ``meta``, ``config``, the learner's modules) and ``state.pt`` (the same with its
    optimizers and ``extra``: ``buffer``, ``trainer``, ``rng``), in that order: a kill between the two leaves
    ``state.pt`` behind (that segment is redone), never ahead of the agent file."""
    head = {"format": CHECKPOINT_FORMAT, "meta": meta, "config": config}
    save_checkpoint(folder / AGENT_FILE, {**head, "agent": {"modules": learner["modules"]}})
    save_checkpoint(folder / STATE_FILE, {**head, "agent": learner, **extra})


def run_meta(config: TrainConfig, state_dim: int, heuristic_dim: int, action_low, action_high, env_steps: int) -> dict:
    """A checkpoint's ``meta``: what a learner is rebuilt from (:func:`ebeac.eval.policy.agent_from_payload`) and what a
    resume must match (:func:`check_compatible`)."""
    return {
        "algo": config.algo,
        "env_id": config.env_id,
        "heuristics": config.effective_heuristics,
        "state_dim": state_dim,
        "heuristic_dim": heuristic_dim,
        "action_low": np.asarray(action_low).tolist(),
        "action_high": np.asarray(action_high).tolist(),
        "env_steps": env_steps,
        "torch": str(torch.__version__),
    }


def rng_state(rng: np.random.Generator, device: torch.device) -> dict[str, Any]:
    """The trainer's numpy generator and torch's generators (CPU, and CUDA when training there)."""
    cuda = torch.cuda.get_rng_state_all() if device.type == "cuda" else []
    return {"numpy": rng.bit_generator.state, "torch": torch.get_rng_state(), "cuda": cuda}


def restore_rng(state: dict[str, Any], rng: np.random.Generator, device: torch.device) -> None:
    """Inverse of :func:`rng_state`."""
    rng.bit_generator.state = state["numpy"]
    torch.set_rng_state(state["torch"])
    if device.type == "cuda" and state["cuda"]:
        torch.cuda.set_rng_state_all(state["cuda"])
