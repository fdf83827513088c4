"""Acting with a trained learner on raw Gymnasium observations: :class:`Policy` (``.act``) and :func:`load_agent`."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from ebeac.algos.learner import Learner, make_learner
from ebeac.checkpoint import checkpoint_path, load_checkpoint
from ebeac.config import TrainConfig
from ebeac.errors import CheckpointError
from ebeac.rollout.envs import split_obs


class Policy:
    """Wraps a :class:`~ebeac.algos.learner.Learner` for acting on raw Gymnasium observations.

    ``act(obs)`` accepts a single observation or a vectorised batch, Box (the state) or
    ``Dict(state=..., heuristic=...)``; SAC/DIAYN agents ignore ``heuristic``, EBE-AC's π_z needs it.
    """

    def __init__(self, agent: Learner, device: torch.device | str = "cpu") -> None:
        self.agent = agent
        self.device = torch.device(device)
        self.config: TrainConfig = agent.config

    @property
    def policies(self) -> tuple[str, ...]:
        """Policy names this agent has: ``("pi_s",)`` or ``("pi_s", "pi_z")``."""
        return self.agent.policies

    @property
    def skills(self) -> int:
        """Number of DIAYN skills (0 without the add-on)."""
        return self.agent.n_skills

    def _is_batched(self, obs: Any) -> bool:
        state = obs["state"] if isinstance(obs, dict) else obs
        return np.asarray(state).ndim > 1

    def _inputs(self, obs: Any, policy: str, skill: int | np.ndarray):
        """``(s, z, skill)`` tensors of an observation (single or batched) for ``policy``, and whether batched."""
        if policy not in self.policies:
            raise ValueError(f"unknown policy {policy!r}; this agent has {', '.join(self.policies)}")
        batched = self._is_batched(obs)
        s, z = split_obs(obs, batched=batched)
        if s.shape[1] != self.agent.state_dim:
            raise ValueError(f"state has {s.shape[1]} dims, agent expects {self.agent.state_dim}")
        if policy == "pi_z" and z.shape[1] != self.agent.heuristic_dim:
            raise ValueError(f"pi_z needs heuristic features of size {self.agent.heuristic_dim}, got {z.shape[1]}")
        n = s.shape[0]
        s_t = torch.from_numpy(s).to(self.device)
        z_t = torch.from_numpy(z).to(self.device)  # π_s ignores it; may have 0 columns for a Box observation
        skill_t = None
        if self.skills:
            skill_t = torch.as_tensor(
                np.broadcast_to(np.asarray(skill, dtype=np.int64), (n,)).copy(), device=self.device
            )
        return s_t, z_t, skill_t, batched

    def act(
        self, obs: Any, deterministic: bool = True, policy: str = "pi_s", skill: int | np.ndarray = 0
    ) -> np.ndarray:
        """Action(s) in env units: ``(A,)`` for a single observation, ``(N, A)`` for a batch.

        ``deterministic`` uses bias + scale·tanh(mean) (evaluation); ``skill`` is the DIAYN skill (ignored otherwise).
        """
        s_t, z_t, skill_t, batched = self._inputs(obs, policy, skill)
        m = torch.full((s_t.shape[0],), self.policies.index(policy), device=self.device)
        action = self.agent.act(s_t, z_t, skill_t, m, deterministic=deterministic).cpu().numpy()
        return action if batched else action[0]

    @torch.no_grad()
    def q_value(self, obs: Any, action: np.ndarray, policy: str = "pi_s", skill: int | np.ndarray = 0):
        """``policy``'s critic estimate min(Q1, Q2)(x, a) of action(s) in env units: a float for a single
        observation, ``(N,)`` for a batch (x: the critic's input, (s) for π_s, (s, z) for π_z, plus the skill)."""
        s_t, z_t, skill_t, batched = self._inputs(obs, policy, skill)
        a = torch.as_tensor(np.asarray(action, dtype=np.float32), device=self.device).reshape(s_t.shape[0], -1)
        q = self.agent.q_value(s_t, z_t, skill_t, a, policy).cpu().numpy()
        return q if batched else float(q[0])


def agent_from_payload(payload: dict[str, Any], device: torch.device | str = "cpu") -> Learner:
    """Build the learner of a checkpoint's config and metadata and load its networks."""
    meta = payload["meta"]
    config = TrainConfig.from_dict(payload["config"])
    agent = make_learner(config, meta["state_dim"], meta["heuristic_dim"], meta["action_low"], meta["action_high"])
    agent.load_full_state_dict(payload["agent"], optimizers="optimizers" in payload["agent"])
    return agent.to(device)


def load_agent(run_dir_or_checkpoint: str | Path, device: str = "cpu") -> Policy:
    """Load a trained agent from a run directory (``checkpoints/agent.pt``) or a checkpoint file."""
    path = checkpoint_path(run_dir_or_checkpoint)
    payload = load_checkpoint(path, map_location=device)
    try:
        agent = agent_from_payload(payload, device)
    except (KeyError, RuntimeError, ValueError, TypeError) as exc:
        raise CheckpointError(f"{path}: checkpoint does not match its config ({exc})") from None
    agent.eval()
    return Policy(agent, device)
