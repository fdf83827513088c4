"""The seam between an algorithm and the rest of the package: the :class:`Learner` protocol and :func:`make_learner`.

The trainer, the collectors and evaluation touch a learner through these members only; which algorithm it is
(and everything that follows from that outside the learner) is read from its
:class:`~ebeac.algos.registry.AlgoSpec`.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np
from torch import Tensor

from ebeac.algos import registry
from ebeac.transitions import Batch

if TYPE_CHECKING:
    from ebeac.config import TrainConfig


@runtime_checkable
class Learner(Protocol):
    """What an algorithm provides. Tensors are on the learner's device; ``N`` rows, ``A`` action dims.

    A learner is a ``torch.nn.Module`` (``to``, ``train``/``eval``, ``state_dict``) and has the attributes ``config``
    (its run configuration), ``policies`` (names of its policies, ``("pi_s",)`` or ``("pi_s", "pi_z")``; each is
    evaluated on its own), ``n_skills`` (DIAYN skills, 0 without), ``state_dim``, ``heuristic_dim`` and ``nonfinite``
    (a bool tensor set, without a host synchronisation, once a loss was NaN or inf).
    """

    config: TrainConfig
    policies: tuple[str, ...]
    n_skills: int
    state_dim: int
    heuristic_dim: int
    nonfinite: Tensor

    def act(self, s: Tensor, z: Tensor, skill: Tensor | None, m: Tensor, deterministic: bool = False) -> Tensor:
        """Actions ``(N, A)`` in env units; row i acts with policy ``m[i]`` (Eq. 5)."""

    def update(self, batch: Batch) -> dict[str, Tensor]:
        """One gradient step on a minibatch; detached diagnostics (no host synchronisation)."""

    def info_keys(self) -> list[str]:
        """The keys :meth:`update` returns, in a fixed order (the metrics.csv loss columns)."""

    def q_value(self, s: Tensor, z: Tensor, skill: Tensor | None, a: Tensor, policy: str) -> Tensor:
        """``policy``'s critic estimate ``(N,)`` of actions ``a: (N, A)``."""

    def observe(self, s: np.ndarray, z: np.ndarray) -> None:
        """Collected observations ``(N, ds), (N, dz)``, before they are stored (running normalisation statistics)."""

    def temperatures(self) -> dict[str, float]:
        """The entropy weights logged at each evaluation (``w_s``, ``w_z``; nan where an algorithm has none)."""

    def acting_state(self) -> dict[str, np.ndarray]:
        """What a copy needs to act like this learner (numpy arrays: sent to collector processes)."""

    def load_acting_state(self, state: dict[str, np.ndarray]) -> None: ...

    def full_state_dict(self) -> dict:
        """Networks, temperatures and optimizer states: ``{"modules": ..., "optimizers": ...}``."""

    def load_full_state_dict(self, state: dict, optimizers: bool = True) -> None: ...


def make_learner(config: TrainConfig, state_dim: int, heuristic_dim: int, action_low, action_high) -> Learner:
    """The learner of ``config.algo``, built by its registry entry point."""
    spec = registry.get(config.algo)
    module, _, attr = spec.learner.partition(":")
    factory = getattr(importlib.import_module(module), attr)
    return factory(config, state_dim, heuristic_dim, action_low, action_high)
