"""PyTorch learners for EBE-AC (Kim et al.), SAC (Haarnoja et al. 2018b), the DIAYN add-on (Eysenbach 2019) and
CrossQ (Bhatt et al. 2024); training, evaluation, sweeps and reports.

Public API: :class:`TrainConfig`, :class:`Trainer`, :func:`load_agent`, :func:`make_env`.

Layers (each may import only from itself and the layers above it in this list; ``tests/test_import_graph.py``
checks it, with no import cycle, local imports included, and no module over 400 lines):

* base, the modules at the package root and ``algos/registry.py``: ``config`` (TrainConfig, PRESETS),
  ``errors``, ``files`` (the run directory's plain files), ``transitions`` (the one transition schema),
  ``checkpoint`` (the checkpoint files), ``interrupt`` (Ctrl-C/SIGTERM), ``torch_setup`` (device, threads,
  precision), and the algorithm registry (plain data: every ``--algo`` and what the rest of the package may know
  about it).
* ``algos/``: the learners (pure losses, networks, optimizer, the ``Learner`` protocol, SAC/EBE-AC/DIAYN, CrossQ).
* ``rollout/``: environments, the replay buffer, the behaviour of Eq. 5 (one collection path) and collector processes.
* ``eval/``: acting with a trained learner, evaluation episodes, the critic check, recordings, ``ebeac-eval``.
* ``run/``: the trainer and its parts (run directory and lock, logging, numerics check, resume), ``ebeac-train``,
  ``ebeac-sweep``.
* ``analysis/``: runs as typed records, curves, tables, the paper's claims, the ablation, figures,
  ``ebeac-report``/``ebeac-plot``. It imports only the base layer's torch-free modules and itself: no torch.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ebeac.config import ALGOS, PRESETS, TrainConfig

if TYPE_CHECKING:
    from ebeac.eval.policy import Policy, load_agent
    from ebeac.rollout.envs import make_env
    from ebeac.run.trainer import Trainer

__all__ = ["ALGOS", "PRESETS", "Policy", "TrainConfig", "Trainer", "load_agent", "make_env"]

_LAZY = {
    "Trainer": "ebeac.run.trainer",
    "load_agent": "ebeac.eval.policy",
    "Policy": "ebeac.eval.policy",
    "make_env": "ebeac.rollout.envs",
}


def __getattr__(name: str) -> Any:
    """Import heavy modules (torch, gymnasium) only when first used."""
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'ebeac' has no attribute {name!r}")
