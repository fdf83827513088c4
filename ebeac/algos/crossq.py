"""CrossQ (Bhatt et al. 2024, ICLR): SAC without target networks, with batch-renormalised critics evaluated once on
the joint batch of (s, a) and (s', a').

* Critic: twin Q(s, a), each batch renormalisation (Ioffe 2017, :class:`BatchRenorm`) of its input and of every
  hidden layer's output; no target network (Sec. 3.1). Every update evaluates it once, in training mode, on
  [(s, a); (s', a')] (Sec. 3.2), and :func:`ebeac.algos.losses.crossq_critic_loss` bootstraps from the second half
  under a stop-gradient.
* Actor: SAC's tanh-squashed Gaussian (:class:`ebeac.algos.networks.Actor`) behind a batch renormalisation of s; its
  loss and the temperature's are SAC's (Haarnoja 2018b Eq. 7 and 18: :func:`~ebeac.algos.losses.actor_loss`,
  :func:`~ebeac.algos.losses.sac_temperature_loss`), updated every :data:`POLICY_DELAY` critic updates, with the
  critic reading its running statistics.
* Adam with β1 = :data:`ADAM_BETA1` for every parameter group, as the paper.

Choices (the paper's values where it gives them; ``TrainConfig`` fields otherwise, so no new config keys):
widths and depths of both networks are ``hidden``/``depth`` (the paper's critics are 2048 wide: pass
``--hidden 2048`` to follow it, at about 30x the CPU time per update); learning rates ``actor_lr``/``critic_lr``/
``temperature_lr``; α starts at ``init_temperature``. ``normalize_obs`` and ``tau`` are not used: the input
renormalisation replaces the running normaliser, and there are no targets. With ``--algo crossq`` the heuristic
features z and DIAYN skills are not read (the registry says ``needs_z = needs_skills = False``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import torch
from torch import Tensor, nn

from ebeac.algos import losses
from ebeac.algos.networks import Actor
from ebeac.transitions import Batch

if TYPE_CHECKING:
    from ebeac.config import TrainConfig

POLICY_DELAY = 3
"""Critic updates per actor (and temperature) update (the paper's policy delay)."""
ADAM_BETA1 = 0.5
"""Adam's β1 for all of CrossQ's optimizers (the paper: 0.5; Adam's default 0.9)."""
BRN_MOMENTUM = 0.01
"""Weight of a batch in the running statistics (the paper's 0.99 decay); PyTorch's convention."""
BRN_WARMUP_UPDATES = 100_000
"""Updates of plain batch normalisation (r = 1, d = 0) before renormalisation's corrections start."""
BRN_R_MAX, BRN_D_MAX = 3.0, 5.0
"""Ioffe's clipping of the correction factors r ∈ [1/r_max, r_max], d ∈ [−d_max, d_max] after the warm-up."""


_ACTOR_KEYS = ("pi_loss_pi_s", "entropy_pi_s", "w_loss", "w_s")


class BatchRenorm(nn.Module):
    """Batch renormalisation over the features of ``x`` (Ioffe 2017), with a learnt scale and shift.

    ``forward(x, train)``, ``x: (members, B, D)`` (or ``(B, D)`` for one member): with ``train``,
    x̂ = (x − μ_B)/σ_B · r + d with r = clip(σ_B/σ) and d = clip((μ_B − μ)/σ), both without gradient (plain batch
    normalisation, r = 1 and d = 0, during the first :data:`BRN_WARMUP_UPDATES` training calls), and the running μ, σ
    move towards the batch's; without, x̂ = (x − μ)/σ. The statistics are over the batch dim, separately for each
    member (each twin critic).
    """

    def __init__(self, dim: int, members: int = 1, eps: float = 1e-3) -> None:
        super().__init__()
        self.eps = eps
        self.weight = nn.Parameter(torch.ones(members, 1, dim))
        self.bias = nn.Parameter(torch.zeros(members, 1, dim))
        self.register_buffer("mean", torch.zeros(members, 1, dim))
        self.register_buffer("var", torch.ones(members, 1, dim))
        self.register_buffer("steps", torch.zeros((), dtype=torch.int64))

    def forward(self, x: Tensor, train: bool) -> Tensor:
        if x.dim() == 2:  # (B, D): one member
            return self.forward(x.unsqueeze(0), train)[0]
        if not train:
            x_hat = (x - self.mean) / torch.sqrt(self.var + self.eps)
        else:
            mean_b = x.mean(dim=-2, keepdim=True)
            var_b = x.var(dim=-2, keepdim=True, unbiased=False)
            std_b, std = torch.sqrt(var_b + self.eps), torch.sqrt(self.var + self.eps)
            x_hat = (x - mean_b) / std_b
            with torch.no_grad():
                warm = (self.steps >= BRN_WARMUP_UPDATES).to(x.dtype)
                r = (std_b / std).clamp(1.0 / BRN_R_MAX, BRN_R_MAX)
                d = ((mean_b - self.mean) / std).clamp(-BRN_D_MAX, BRN_D_MAX)
                r, d = warm * r + (1.0 - warm), warm * d
                self.mean.lerp_(mean_b, BRN_MOMENTUM)
                self.var.lerp_(x.var(dim=-2, keepdim=True, unbiased=True), BRN_MOMENTUM)
                self.steps += 1
            x_hat = x_hat * r + d
        return x_hat * self.weight + self.bias


class RenormCritic(nn.Module):
    """``members`` Q-networks (twin Q: 2) with batch renormalisation of the input and after every hidden ReLU;
    ``forward(x, a, train) -> (members, B)``."""

    def __init__(self, in_dim: int, action_dim: int, hidden: int, depth: int, members: int = 2) -> None:
        super().__init__()
        dims = [in_dim + action_dim] + [hidden] * depth
        self.norms = nn.ModuleList([BatchRenorm(d, members) for d in dims])
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for d_in, d_out in zip(dims, dims[1:] + [1], strict=True):
            bound = 1.0 / math.sqrt(d_in)  # nn.Linear's initialisation, per member
            self.weights.append(nn.Parameter(torch.empty(members, d_in, d_out).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(torch.empty(members, 1, d_out).uniform_(-bound, bound)))
        self.members = members

    def forward(self, x: Tensor, a: Tensor, train: bool) -> Tensor:
        h = torch.cat([x, a], dim=-1).unsqueeze(0).expand(self.members, -1, -1)
        last = len(self.weights) - 1
        for i, (norm, w, b) in enumerate(zip(self.norms, self.weights, self.biases, strict=True)):
            h = torch.baddbmm(b, norm(h, train), w)
            if i < last:
                h = torch.relu(h)
        return h.squeeze(-1)


class CrossQ(nn.Module):
    """The CrossQ learner (:class:`ebeac.algos.learner.Learner`); one policy, ``pi_s``, acting on s.

    Args:
        config: the run configuration (widths, learning rates, γ, initial temperature, target entropy).
        state_dim, heuristic_dim: sizes of s and z (z is not read).
        action_low, action_high: Box bounds of the action space.
    """

    policies: tuple[str, ...] = ("pi_s",)
    n_skills = 0

    def __init__(self, config: TrainConfig, state_dim: int, heuristic_dim: int, action_low, action_high) -> None:
        super().__init__()
        self.config = config
        self.state_dim, self.heuristic_dim = state_dim, heuristic_dim
        self.action_dim = int(np.asarray(action_low).size)
        h, d = config.hidden, config.depth
        self.actor_norm = BatchRenorm(state_dim)
        self.actor = Actor(state_dim, action_low, action_high, h, d)
        self.critic = RenormCritic(state_dim, self.action_dim, h, d)
        self.log_alpha = nn.Parameter(torch.full((1,), math.log(config.init_temperature)))
        self.target_entropy = float(-self.action_dim if config.target_entropy is None else config.target_entropy)
        betas = (ADAM_BETA1, 0.999)
        actor_params = [*self.actor_norm.parameters(), *self.actor.parameters()]
        self.actor_opt = torch.optim.Adam(actor_params, lr=config.actor_lr, betas=betas)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=config.critic_lr, betas=betas)
        self.temp_opt = torch.optim.Adam([self.log_alpha], lr=config.temperature_lr, betas=betas)
        self.register_buffer("nonfinite", torch.zeros((), dtype=torch.bool))
        self.register_buffer("updates", torch.zeros((), dtype=torch.int64))
        self._updates = 0  # the buffer's value, kept on the host (no synchronisation to read it)
        # The last actor step's diagnostics (pi_loss, entropy, w_loss, α), part of the state: a resume repeats them.
        self.register_buffer("actor_info", torch.full((len(_ACTOR_KEYS),), math.nan))

    def _policy_input(self, s: Tensor, train: bool) -> Tensor:
        return self.actor_norm(s, train)

    @torch.no_grad()
    def act(self, s: Tensor, z: Tensor, skill: Tensor | None, m: Tensor, deterministic: bool = False) -> Tensor:
        """Actions ``(N, A)`` from π(a|s) with the actor's running statistics (``z``, ``skill``, ``m`` unused)."""
        x = self._policy_input(s, train=False)
        return self.actor.deterministic(x) if deterministic else self.actor.sample(x)[0]

    @torch.no_grad()
    def q_value(self, s: Tensor, z: Tensor, skill: Tensor | None, a: Tensor, policy: str) -> Tensor:
        """min(Q1, Q2)(s, a) ``(N,)`` with the critic's running statistics."""
        return self.critic(s, a, train=False).min(dim=0).values

    def observe(self, s: np.ndarray, z: np.ndarray) -> None:
        """Nothing: the input renormalisation keeps its own statistics (of the replayed batches)."""

    def update(self, batch: Batch) -> dict[str, Tensor]:
        """One critic step on the joint batch; every :data:`POLICY_DELAY` steps an actor and temperature step too.

        Between actor steps the actor's last diagnostics are returned again (so that means over a segment count
        each actor step :data:`POLICY_DELAY` times); no host synchronisation.
        """
        alpha = self.log_alpha.detach().exp()
        with torch.no_grad():
            next_a, next_log_pi = self.actor.sample(self._policy_input(batch.next_s, train=True))
        joint_s = torch.cat([batch.s, batch.next_s], dim=0)
        joint_a = torch.cat([batch.a, next_a], dim=0)
        q_joint = self.critic(joint_s, joint_a, train=True)  # (2, 2B): one pass over (s, a) and (s', a')
        q_loss, q_info = losses.crossq_critic_loss(
            q_joint, batch.r, batch.terminated, self.config.gamma, next_log_pi, alpha
        )
        self.critic_opt.zero_grad(set_to_none=True)
        q_loss.backward()
        self.critic_opt.step()
        total = q_loss.detach()
        if self._updates % POLICY_DELAY == 0:
            self.critic.requires_grad_(False)
            a, log_pi = self.actor.sample(self._policy_input(batch.s, train=True))
            min_q = self.critic(batch.s, a, train=False).min(dim=0).values
            pi_loss, pi_info = losses.actor_loss(log_pi, min_q, alpha)
            w_loss, w_info = losses.sac_temperature_loss(self.log_alpha, log_pi.detach(), self.target_entropy)
            self.actor_opt.zero_grad(set_to_none=True)
            self.temp_opt.zero_grad(set_to_none=True)
            (pi_loss + w_loss).backward()
            self.actor_opt.step()
            self.temp_opt.step()
            self.critic.requires_grad_(True)
            values = (pi_info["pi_loss"], pi_info["entropy"], w_info["alpha_loss"], w_info["alpha"])
            self.actor_info.copy_(torch.stack(values))
            total = total + pi_loss.detach() + w_loss.detach()
        self.updates += 1
        self._updates += 1
        self.nonfinite |= ~torch.isfinite(total)
        actor_info = dict(zip(_ACTOR_KEYS, self.actor_info.clone().unbind(0), strict=True))
        return {"q_loss_pi_s": q_info["q_loss"], "q_mean_pi_s": q_info["q_mean"], **actor_info}

    def info_keys(self) -> list[str]:
        """As SAC's: the metrics.csv columns are the same."""
        return ["q_loss_pi_s", "q_mean_pi_s", "pi_loss_pi_s", "entropy_pi_s", "w_loss", "w_s"]

    def temperatures(self) -> dict[str, float]:
        return {"w_s": float(self.log_alpha.detach().exp()), "w_z": math.nan}

    def acting_state(self) -> dict[str, np.ndarray]:
        state = self.state_dict()
        return {k: v.detach().cpu().numpy().copy() for k, v in state.items() if k.startswith(("actor.", "actor_norm."))}

    def load_acting_state(self, state: dict[str, np.ndarray]) -> None:
        self.load_state_dict({k: torch.from_numpy(v) for k, v in state.items()}, strict=False)

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"actor": self.actor_opt, "critic": self.critic_opt, "temperature": self.temp_opt}

    def full_state_dict(self) -> dict:
        """Networks, log α, renormalisation statistics and optimizer states."""
        return {"modules": self.state_dict(), "optimizers": {k: o.state_dict() for k, o in self.optimizers().items()}}

    def load_full_state_dict(self, state: dict, optimizers: bool = True) -> None:
        self.load_state_dict(state["modules"])
        self._updates = int(self.updates)
        if optimizers:
            for k, opt in self.optimizers().items():
                opt.load_state_dict(state["optimizers"][k])
