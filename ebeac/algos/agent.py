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
from typing import TYPE_CHECKING

import numpy as np
import torch
from torch import Tensor, nn
from torch.nn import functional as F

from ebeac.algos import losses
from ebeac.algos.networks import Actor, Discriminator, StackedActor, StackedMLP, TwinQ, polyak_update
from ebeac.algos.optim import make_adam
from ebeac.transitions import Batch

if TYPE_CHECKING:
    from ebeac.config import TrainConfig


class Agent(nn.Module):
    """All networks, temperatures and optimizers of one learner.

    The P policies (π_s; π_s and π_z for EBE-AC) live in one :class:`~ebeac.algos.networks.StackedActor`
    (``actors``, member k = ``policies[k]``) and their 2P critics in one :class:`~ebeac.algos.networks.StackedMLP`
    (``critics``, members (2k, 2k+1) = twin Q of ``policies[k]``), with targets ``targets``. Every member reads the
    joint input x = (s, z, one-hot skill) (:meth:`joint_input`); π_s and Q_s have z masked out (zero weights and zero
    gradients), so each is exactly the network of DESIGN.md on its own input. Each member is initialised as the
    one-network :class:`~ebeac.algos.networks.Actor` / :class:`~ebeac.algos.networks.TwinQ` would be, in the same
    order of random draws.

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
        spec = config.spec
        self.n_skills = config.skills if spec.needs_skills else 0
        self.policies: tuple[str, ...] = ("pi_s", "pi_z") if spec.needs_z else ("pi_s",)
        n_pol, h, d = len(self.policies), config.hidden, config.depth
        ds, dz, k = state_dim, heuristic_dim, self.n_skills
        joint = ds + dz + k
        # Rows of the joint input each policy reads: π_s (s, skill), π_z (s, z, skill).
        rows = {"pi_s": torch.cat([torch.arange(ds), torch.arange(ds + dz, joint)]), "pi_z": torch.arange(joint)}
        mask = torch.zeros(n_pol, joint)
        for i, p in enumerate(self.policies):
            mask[i, rows[p]] = 1.0
        # One-network modules first, in the original order of random draws, then copied into the stacks.
        single_actors = [Actor(len(rows[p]), action_low, action_high, h, d) for p in self.policies]
        single_critics = [TwinQ(len(rows[p]), self.action_dim, h, d) for p in self.policies]
        self.actors = StackedActor(n_pol, joint, action_low, action_high, h, d, input_mask=mask)
        self.critics = StackedMLP(2 * n_pol, joint, 1, h, d, extra_dim=self.action_dim,
                                  input_mask=mask.repeat_interleave(2, dim=0))  # fmt: skip
        with torch.no_grad():
            for i, p in enumerate(self.policies):
                self.actors.set_member(i, single_actors[i], rows[p])
                q = single_critics[i]
                for twin in range(2):
                    self.critics.set_member(
                        2 * i + twin, [w[twin] for w in q.weights], [b[twin, 0] for b in q.biases], rows[p]
                    )
        self.targets = copy.deepcopy(self.critics).requires_grad_(False)
        self.log_w = nn.Parameter(torch.full((n_pol,), math.log(config.init_temperature)))
        # entropy weights (P,) = W @ exp(log w): α or w_s (Eq. 10); w_z − w_s (Eq. 12).
        self.register_buffer("weight_map", torch.tensor([[1.0, 0.0], [-1.0, 1.0]])[:n_pol, :n_pol], persistent=False)
        self.target_entropy = float(-self.action_dim if config.target_entropy is None else config.target_entropy)
        self.discriminator = Discriminator(state_dim, self.n_skills, h, d) if self.n_skills else None
        self.actor_opt = make_adam(self.actors.parameters(), config.actor_lr)
        self.critic_opt = make_adam(self.critics.parameters(), config.critic_lr)
        self.temp_opt = make_adam([self.log_w], config.temperature_lr)
        self.disc_opt = make_adam(self.discriminator.parameters(), config.discriminator_lr) if self.n_skills else None
        self.register_buffer("nonfinite", torch.zeros((), dtype=torch.bool))
        # Observation normalisation (config.normalize_obs): running mean / std of (s, z) over collected data.
        self.register_buffer("obs_count", torch.zeros((), dtype=torch.float64))
        self.register_buffer("obs_mean64", torch.zeros(ds + dz, dtype=torch.float64))
        self.register_buffer("obs_m2", torch.zeros(ds + dz, dtype=torch.float64))
        self.register_buffer("obs_mean", torch.zeros(ds + dz))
        self.register_buffer("obs_std", torch.ones(ds + dz))
        self._polyak_lists = (list(self.targets.parameters()), list(self.critics.parameters()))

    # ----------------------------------------------------------------------------------------------- inputs
    @torch.no_grad()
    def observe(self, s: np.ndarray, z: np.ndarray) -> None:
        """Merge a batch of collected observations ``s: (N, ds)``, ``z: (N, dz)`` into the running statistics
        (Chan et al.'s parallel variance update, in float64).

        Choice (``normalize_obs``, a standard in robot RL: HER's normaliser, SB3's VecNormalize): every network
        reads (x − mean) / std of (s, z), clipped to ±10, with the statistics of all data collected so far; they
        change between gradient steps, never inside one, and are part of the agent's state (checkpoints, resume).
        """
        if not self.config.normalize_obs:
            return
        x = np.concatenate([s, z], axis=1) if self.heuristic_dim and z.shape[-1] else s
        if x.shape[1] != self.obs_mean64.numel():
            return
        batch = torch.from_numpy(np.asarray(x, dtype=np.float64)).to(self.obs_mean64.device)
        n_b = float(batch.shape[0])
        mean_b = batch.mean(dim=0)
        m2_b = ((batch - mean_b) ** 2).sum(dim=0)
        n = float(self.obs_count)
        total = n + n_b
        delta = mean_b - self.obs_mean64
        self.obs_mean64 += delta * (n_b / total)
        self.obs_m2 += m2_b + delta**2 * (n * n_b / total)
        self.obs_count.fill_(total)
        self.obs_mean.copy_(self.obs_mean64)
        self.obs_std.copy_(torch.sqrt(self.obs_m2 / total + 1e-8) if total > 1 else torch.ones_like(self.obs_m2))

    def _normalise(self, x: Tensor, lo: int, hi: int) -> Tensor:
        if not self.config.normalize_obs:
            return x
        return ((x - self.obs_mean[lo:hi]) / self.obs_std[lo:hi]).clamp(-10.0, 10.0)

    def joint_input(self, s: Tensor, z: Tensor, skill: Tensor | None) -> Tensor:
        """Input x = (s, z, one-hot skill) ``(B, ds + dz + K)`` read by every member (π_s and Q_s ignore z).

        ``z`` may have 0 columns where only π_s is used (a Box observation): it is then zero-filled.
        """
        ds = self.state_dim
        s = self._normalise(s, 0, ds)
        if z.shape[-1] != self.heuristic_dim:
            z = s.new_zeros(s.shape[0], self.heuristic_dim)
        elif self.heuristic_dim:
            z = self._normalise(z, ds, ds + self.heuristic_dim)
        parts = [s, z] if self.heuristic_dim else [s]
        if self.n_skills:
            assert skill is not None, "DIAYN agents need a skill index"
            parts.append(F.one_hot(skill.long(), self.n_skills).to(s.dtype))
        return torch.cat(parts, dim=-1) if len(parts) > 1 else s

    def entropy_coefficients(self) -> Tensor:
        """Detached weight of log π in each policy's objective, ``(P,)``: α or w_s (Eq. 10), w_z − w_s (Eq. 12)."""
        return self.weight_map @ self.log_w.detach().exp()

    def entropy_weights(self) -> dict[str, Tensor]:
        """:meth:`entropy_coefficients` by policy name."""
        return dict(zip(self.policies, self.entropy_coefficients().unbind(0), strict=True))

    # ----------------------------------------------------------------------------------------------- acting
    @torch.no_grad()
    def act(self, s: Tensor, z: Tensor, skill: Tensor | None, m: Tensor, deterministic: bool = False) -> Tensor:
        """Actions ``(N, A)`` for a batch of observations; row i uses π_z when ``m[i] == 1`` else π_s (Eq. 5).

        Every policy acts on every row (one batched forward, no host synchronisation) and row i keeps policy m[i]'s
        action; the noise is drawn as ``(P, N, A)``.
        """
        x = self.joint_input(s, z, skill)
        if deterministic:
            actions = self.actors.deterministic(x)
        else:
            noise = torch.randn(len(self.policies), s.shape[0], self.action_dim, dtype=x.dtype, device=x.device)
            actions = self.actors.sample(x, noise)[0]
        if len(self.policies) == 1:
            return actions[0]
        return torch.where((m == 1).unsqueeze(-1), actions[1], actions[0])

    @torch.no_grad()
    def q_value(self, s: Tensor, z: Tensor, skill: Tensor | None, a: Tensor, policy: str) -> Tensor:
        """``policy``'s critic estimate min(Q1, Q2)(x, a), ``(N,)`` (x: (s) for π_s, (s, z) for π_z, plus the skill)."""
        n_pol, n = len(self.policies), s.shape[0]
        x = self.joint_input(s, z, skill)
        q = self.critics(x, a.expand(2 * n_pol, -1, -1)).view(n_pol, 2, n).min(dim=1).values
        return q[self.policies.index(policy)]

    # ----------------------------------------------------------------------------------------------- update
    def update(self, batch: Batch) -> dict[str, Tensor]:
        """One gradient step (Alg. 1 l.11–19). Returns detached diagnostics; never calls ``.item()``.

        Order: critics (with the current temperatures), actors (critics frozen), temperatures, discriminator,
        Polyak targets. Both learners use the whole minibatch, whoever collected each row (off-policy); their
        losses are computed together (stacked members) and summed: the learners share no parameter, so each gets
        exactly the gradient of its own loss, and one Adam step per group updates both.
        Choice: the entropies h_s, h_z in J_w are those of the actor step's samples (pre-update policies, as SB3).
        Choice: the DIAYN bonus uses the discriminator before this step's discriminator update; q(c|s) sees the
        state s only (not z), so skills are told apart by what happens in the world.
        """
        info: dict[str, Tensor] = {}
        n_pol, b = len(self.policies), batch.r.shape[0]
        reward = batch.r
        skill = batch.skill if self.n_skills else None
        if self.discriminator is not None:
            with torch.no_grad():
                logits_next = self.discriminator(batch.next_s)
            reward = losses.diayn_reward(reward, logits_next, batch.skill, self.n_skills, self.config.diayn_lambda)
            info["diayn_reward"] = reward.mean() - batch.r.mean()
        coef = self.entropy_coefficients().unsqueeze(-1)  # (P, 1)
        x = self.joint_input(batch.s, batch.z, skill)
        next_x = self.joint_input(batch.next_s, batch.next_z, skill)
        # (next, current) x policy noise, drawn in the order of the one-network learner.
        noise = torch.empty(2, n_pol, b, self.action_dim, dtype=x.dtype, device=x.device)
        for i in range(2):
            for k in range(n_pol):
                noise[i, k].normal_()

        # Critics, Eq. 20 (Alg. 1 l.12-13), all policies' twins at once: q (P, 2, B).
        with torch.no_grad():
            next_a, next_log_pi = self.actors.sample(next_x, noise[0])
            next_a2 = next_a.repeat_interleave(2, dim=0)  # each policy's a' for both its twins
            min_q_next_target = self.targets(next_x, next_a2).view(n_pol, 2, b).min(dim=1).values
            next_q_value = losses.soft_q_target(
                reward, batch.terminated, self.config.gamma, min_q_next_target, next_log_pi, coef
            )
        q = self.critics(x, batch.a.expand(2 * n_pol, -1, -1)).view(n_pol, 2, b)
        q_loss, q_info = losses.critic_loss(q, next_q_value)
        self.critic_opt.zero_grad(set_to_none=True)
        q_loss.sum().backward()
        self.critics.mask_grad()
        self.critic_opt.step()

        # Actors, Eq. 10 and 12 (l.14-15), critics frozen; temperatures, Eq. 15-19 (l.16-17) or SAC's J(α), in the
        # same backward (J_w only reaches log w, the actor losses use detached weights).
        self.critics.requires_grad_(False)
        a, log_pi = self.actors.sample(x, noise[1])
        min_q = self.critics(x, a.repeat_interleave(2, dim=0)).view(n_pol, 2, b).min(dim=1).values
        pi_loss, pi_info = losses.actor_loss(log_pi, min_q, coef)
        h = -log_pi.detach()
        if n_pol == 1:
            w_loss, w_info = losses.sac_temperature_loss(self.log_w, -h[0], self.target_entropy)
            w_info = {"w_loss": w_info["alpha_loss"], "w_s": w_info["alpha"]}
        else:
            w_loss, w_info = losses.ebeac_temperature_loss(
                self.log_w, h[0], h[1], self.config.delta, self.config.h_z_min
            )
        self.actor_opt.zero_grad(set_to_none=True)
        self.temp_opt.zero_grad(set_to_none=True)
        (pi_loss.sum() + w_loss).backward()
        self.actors.mask_grad()
        self.actor_opt.step()
        self.temp_opt.step()
        self.critics.requires_grad_(True)

        for name, value in (*q_info.items(), *pi_info.items()):
            info.update({f"{name}_{p}": v for p, v in zip(self.policies, value.unbind(0), strict=True)})
        info.update(w_info)
        total = q_loss.detach().sum() + pi_loss.detach().sum() + w_loss.detach()

        if self.discriminator is not None:
            d_loss, d_info = losses.discriminator_loss(self.discriminator(batch.next_s), batch.skill)
            self.disc_opt.zero_grad(set_to_none=True)
            d_loss.backward()
            self.disc_opt.step()
            info.update(d_info)
            total = total + d_loss.detach()

        # Targets (l.18-19).
        polyak_update(*self._polyak_lists, self.config.tau)
        self.nonfinite |= ~torch.isfinite(total)
        return info

    def info_keys(self) -> list[str]:
        """The keys :meth:`update` returns, in a fixed order (the metrics.csv loss/entropy columns)."""
        keys = [f"{k}_{p}" for p in self.policies for k in ("q_loss", "q_mean", "pi_loss", "entropy")]
        keys += ["w_loss", "w_s"] + (["w_z"] if len(self.policies) > 1 else [])
        if self.discriminator is not None:
            keys += ["diayn_reward", "disc_loss", "disc_accuracy"]
        return keys

    def temperatures(self) -> dict[str, float]:
        """w_s (α for SAC) and w_z (nan without π_z), as logged at each evaluation."""
        w = self.log_w.detach().exp().cpu().tolist()
        return {"w_s": w[0], "w_z": w[1] if len(w) > 1 else math.nan}

    # ----------------------------------------------------------------------------------------------- state
    def acting_state(self) -> dict[str, np.ndarray]:
        """The actors and the observation normaliser, as numpy copies (numpy, not tensors: torch's pickler would move
        the learner's parameters into shared memory)."""
        state = self.state_dict()
        keys = [k for k in state if k.startswith("actors.")] + ["obs_mean", "obs_std"]
        return {k: state[k].detach().cpu().numpy().copy() for k in keys}

    def load_acting_state(self, state: dict[str, np.ndarray]) -> None:
        self.load_state_dict({k: torch.from_numpy(v) for k, v in state.items()}, strict=False)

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
