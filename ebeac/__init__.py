"""PyTorch learners for EBE-AC (Kim et al.), SAC (Haarnoja et al. 2018b) and the DIAYN add-on (Eysenbach 2019).

Public API: :class:`TrainConfig`, :class:`Trainer`, :func:`load_agent`, :func:`make_env`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ebeac.config import ALGOS, PRESETS, TrainConfig

if TYPE_CHECKING:
    from ebeac.envs import make_env
    from ebeac.policy import Policy, load_agent
    from ebeac.train import Trainer

__all__ = ["ALGOS", "PRESETS", "Policy", "TrainConfig", "Trainer", "load_agent", "make_env"]

_LAZY = {"Trainer": "ebeac.train", "load_agent": "ebeac.policy", "Policy": "ebeac.policy", "make_env": "ebeac.envs"}


def __getattr__(name: str) -> Any:
    """Import heavy modules (torch, gymnasium) only when first used."""
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'ebeac' has no attribute {name!r}")
