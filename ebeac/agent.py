"""The learners: one :class:`Agent` class covers SAC, EBE-AC and their DIAYN add-on (DESIGN.md, Alg. 1).

* SAC: one policy ``pi_s`` (π(a|s)), twin critic, temperature α (stored as ``w_s``), target entropy −dim(A).
* EBE-AC: ``pi_s`` = π_s(a|s) with Q_s(s, a) and ``pi_z`` = π_z(a|s, z) with Q_z((s, z), a); temperatures
  (w_s, w_z) as ``log_w``; entropy weights w_s (Eq. 10, 20) and (w_z − w_s) (Eq. 12, 20).
* DIAYN add-on: one-hot skill c appended to every actor and critic input, a discriminator q(c|s) and the reward
  r + λ (log q(c|s') − log p(c)) computed at sample time.

:meth:`Agent.update` is one gradient step of Alg. 1 l.11–19: both critics, both actors, temperatures, (the
discriminator), both Polyak targets. It performs no host synchronisation: diagnostics come back as tensors.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import torch
from torch import Tensor, nn
from torch.nn import functional as F

from ebeac import losses
from ebeac.buffer import Batch
from ebeac.config import TrainConfig, uses_heuristics, uses_skills
from ebeac.networks import Actor, Discriminator, TwinQ, polyak_update


def make_adam(params, lr: float) -> torch.optim.Adam:
    """Adam with the fused kernel where the build supports it, else the foreach implementation."""
    params = list(params)
    try:
        return torch.optim.Adam(params, lr=lr, fused=True)
    except (RuntimeError, TypeError):
        return torch.optim.Adam(params, lr=lr, foreach=True)


class Agent(nn.Module):
    """All networks, temperatures and optimizers of one learner.

    Args:
        config: the run configuration (``algo``, widths, learning rates, γ, τ, δ, H_z, K, λ).
        state_dim, heuristic_dim: sizes of s and z (``heuristic_dim`` is 0 for SAC/DIAYN).
        action_low, action_high: Box bounds of the action space.
    """

    def __init__(self, config: TrainConfig, state_dim: int, heuristic_dim: int, action_low, action_high) -> None:
        super().__init__()
        self.config = config
        self.algo = config.algo
        self.state_dim, self.heuristic_dim = state_dim, heuristic_dim
        self.action_dim = int(np.asarray(action_low).size)
        self.n_skills = config.skills if uses_skills(self.algo) else 0
        self.policies: tuple[str, ...] = ("pi_s", "pi_z") if uses_heuristics(self.algo) else ("pi_s",)
        in_dims = {"pi_s": state_dim + self.n_skills, "pi_z": state_dim + heuristic_dim + self.n_skills}
        h, d = config.hidden, config.depth
        self.actors = nn.ModuleDict({p: Actor(in_dims[p], action_low, action_high, h, d) for p in self.policies})
        self.critics = nn.ModuleDict({p: TwinQ(in_dims[p], self.action_dim, h, d) for p in self.policies})
        self.targets = copy.deepcopy(self.critics).requires_grad_(False)
        n_temps = len(self.policies)
        self.log_w = nn.Parameter(torch.full((n_temps,), math.log(config.init_temperature)))
        self.target_entropy = float(-self.action_dim if config.target_entropy is None else config.target_entropy)
        self.discriminator = Discriminator(state_dim, self.n_skills, h, d) if self.n_skills else None
        self.actor_opt = make_adam(self.actors.parameters(), config.actor_lr)
        self.critic_opt = make_adam(self.critics.parameters(), config.critic_lr)
        self.temp_opt = make_adam([self.log_w], config.temperature_lr)
        self.disc_opt = make_adam(self.discriminator.parameters(), config.discriminator_lr) if self.n_skills else None
        self.register_buffer("nonfinite", torch.zeros((), dtype=torch.bool))

    # ----------------------------------------------------------------------------------------------- inputs
    def policy_input(self, policy: str, s: Tensor, z: Tensor, skill: Tensor | None) -> Tensor:
        """Network input of ``policy``: s (π_s) or (s, z) (π_z), with one-hot(skill) appended under DIAYN."""
        parts = [s] if policy == "pi_s" else [s, z]
        if self.n_skills:
            assert skill is not None, "DIAYN agents need a skill index"
            parts.append(F.one_hot(skill.long(), self.n_skills).to(s.dtype))
        return torch.cat(parts, dim=-1) if len(parts) > 1 else s

    def entropy_weights(self) -> dict[str, Tensor]:
        """Detached weight of log π in each policy's objective: α or w_s (Eq. 10), w_z − w_s (Eq. 12)."""
        w = self.log_w.detach().exp()
        if len(self.policies) == 1:
            return {"pi_s": w[0]}
        return {"pi_s": w[0], "pi_z": w[1] - w[0]}

    # ----------------------------------------------------------------------------------------------- acting
    @torch.no_grad()
    def act(self, s: Tensor, z: Tensor, skill: Tensor | None, m: Tensor, deterministic: bool = False) -> Tensor:
        """Actions ``(N, A)`` for a batch of observations; row i uses π_z when ``m[i] == 1`` else π_s (Eq. 5)."""
        if len(self.policies) == 1:
            return self._act_one("pi_s", s, z, skill, deterministic)
        actions = torch.empty(s.shape[0], self.action_dim, device=s.device)
        for index, policy in enumerate(self.policies):
            rows = (m == index).nonzero().squeeze(-1)
            if rows.numel():
                sub_skill = None if skill is None else skill[rows]
                actions[rows] = self._act_one(policy, s[rows], z[rows], sub_skill, deterministic)
        return actions

    def _act_one(self, policy: str, s: Tensor, z: Tensor, skill: Tensor | None, deterministic: bool) -> Tensor:
        x = self.policy_input(policy, s, z, skill)
        actor = self.actors[policy]
        return actor.deterministic(x) if deterministic else actor.sample(x)[0]

    # ----------------------------------------------------------------------------------------------- update
    def update(self, batch: Batch) -> dict[str, Tensor]:
        """One gradient step (Alg. 1 l.11–19). Returns detached diagnostics; never calls ``.item()``.

        Order: critics (with the current temperatures), actors (critics frozen), temperatures, discriminator,
        Polyak targets. Both learners use the whole minibatch, whoever collected each row (off-policy).
        Choice: the entropies h_s, h_z in J_w are those of the actor step's samples (pre-update policies, as SB3).
        Choice: the DIAYN bonus uses the discriminator before this step's discriminator update; q(c|s) sees the
        state s only (not z), so skills are told apart by what happens in the world.
        """
        info: dict[str, Tensor] = {}
        reward = batch.r
        skill = batch.skill if self.n_skills else None
        if self.discriminator is not None:
            with torch.no_grad():
                logits_next = self.discriminator(batch.next_s)
            reward = losses.diayn_reward(reward, logits_next, batch.skill, self.n_skills, self.config.diayn_lambda)
            info["diayn_reward"] = reward.mean() - batch.r.mean()
        weights = self.entropy_weights()
        x = {p: self.policy_input(p, batch.s, batch.z, skill) for p in self.policies}
        next_x = {p: self.policy_input(p, batch.next_s, batch.next_z, skill) for p in self.policies}

        # Critics, Eq. 20 (Alg. 1 l.12-13).
        total_q_loss = torch.zeros((), device=reward.device)
        for p in self.policies:
            with torch.no_grad():
                next_a, next_log_pi = self.actors[p].sample(next_x[p])
                min_q_next_target = self.targets[p](next_x[p], next_a).min(dim=0).values
                next_q_value = losses.soft_q_target(
                    reward, batch.terminated, self.config.gamma, min_q_next_target, next_log_pi, weights[p]
                )
            q_loss, q_info = losses.critic_loss(self.critics[p](x[p], batch.a), next_q_value)
            total_q_loss = total_q_loss + q_loss
            info.update({f"{k}_{p}": v for k, v in q_info.items()})
        self.critic_opt.zero_grad(set_to_none=True)
        total_q_loss.backward()
        self.critic_opt.step()

        # Actors, Eq. 10 and 12 (l.14-15); critics frozen so the actor loss leaves no critic gradients.
        self.critics.requires_grad_(False)
        total_pi_loss = torch.zeros((), device=reward.device)
        log_pis: dict[str, Tensor] = {}
        for p in self.policies:
            a, log_pi = self.actors[p].sample(x[p])
            min_q = self.critics[p](x[p], a).min(dim=0).values
            pi_loss, pi_info = losses.actor_loss(log_pi, min_q, weights[p])
            total_pi_loss = total_pi_loss + pi_loss
            log_pis[p] = log_pi.detach()
            info.update({f"{k}_{p}": v for k, v in pi_info.items()})
        self.actor_opt.zero_grad(set_to_none=True)
        total_pi_loss.backward()
        self.actor_opt.step()
        self.critics.requires_grad_(True)

        # Temperatures, Eq. 15-19 (l.16-17) or SAC's J(α). Choice: h from the actor step's (pre-update) samples.
        if len(self.policies) == 1:
            w_loss, w_info = losses.sac_temperature_loss(self.log_w, log_pis["pi_s"], self.target_entropy)
            w_info = {"w_loss": w_info["alpha_loss"], "w_s": w_info["alpha"]}
        else:
            w_loss, w_info = losses.ebeac_temperature_loss(
                self.log_w, -log_pis["pi_s"], -log_pis["pi_z"], self.config.delta, self.config.h_z_min
            )
        self.temp_opt.zero_grad(set_to_none=True)
        w_loss.backward()
        self.temp_opt.step()
        info.update(w_info)
        total = total_q_loss.detach() + total_pi_loss.detach() + w_loss.detach()

        if self.discriminator is not None:
            d_loss, d_info = losses.discriminator_loss(self.discriminator(batch.next_s), batch.skill)
            self.disc_opt.zero_grad(set_to_none=True)
            d_loss.backward()
            self.disc_opt.step()
            info.update(d_info)
            total = total + d_loss.detach()

        # Targets (l.18-19).
        for p in self.policies:
            polyak_update(self.targets[p], self.critics[p], self.config.tau)
        self.nonfinite |= ~torch.isfinite(total)
        return info

    def info_keys(self) -> list[str]:
        """The keys :meth:`update` returns, in a fixed order (the metrics.csv loss/entropy columns)."""
        keys = [f"{k}_{p}" for p in self.policies for k in ("q_loss", "q_mean", "pi_loss", "entropy")]
        keys += ["w_loss", "w_s"] + (["w_z"] if len(self.policies) > 1 else [])
        if self.discriminator is not None:
            keys += ["diayn_reward", "disc_loss", "disc_accuracy"]
        return keys

    # ----------------------------------------------------------------------------------------------- state
    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        opts = {"actor": self.actor_opt, "critic": self.critic_opt, "temperature": self.temp_opt}
        if self.disc_opt is not None:
            opts["discriminator"] = self.disc_opt
        return opts

    def full_state_dict(self) -> dict:
        """Networks, log-temperatures and optimizer states."""
        return {"modules": self.state_dict(), "optimizers": {k: o.state_dict() for k, o in self.optimizers().items()}}

    def load_full_state_dict(self, state: dict, optimizers: bool = True) -> None:
        self.load_state_dict(state["modules"])
        if optimizers:
            for k, opt in self.optimizers().items():
                opt.load_state_dict(state["optimizers"][k])
