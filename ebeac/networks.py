"""Actor, fused twin critic and DIAYN discriminator.

Shapes: ``B`` batch, ``A`` action dim, ``D`` input dim.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn

LOG_STD_MIN: float = -5.0
"""Lower bound of the actor's log standard deviation (CleanRL / SpinningUp use -5 and -20)."""
LOG_STD_MAX: float = 2.0
"""Upper bound of the actor's log standard deviation."""
_LOG2 = math.log(2.0)


def mlp(in_dim: int, out_dim: int, hidden: int, depth: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    d = in_dim
    for _ in range(depth):
        layers += [nn.Linear(d, hidden), nn.ReLU()]
        d = hidden
    layers.append(nn.Linear(d, out_dim))
    return nn.Sequential(*layers)


def squashed_gaussian_log_prob(mean: Tensor, log_std: Tensor, u: Tensor, log_scale: Tensor) -> Tensor:
    """log π(a) of a = bias + scale·tanh(u), u ~ N(mean, exp(log_std)²), summed over action dims.

    Change of variables (Haarnoja et al. 2018b, App. C): log π(a) = log N(u) − Σ log(scale·(1 − tanh(u)²)),
    with the stable form log(1 − tanh(u)²) = 2(log 2 − u − softplus(−2u)). This is the project's ONLY
    log-prob implementation. Shapes: all ``(..., A)`` except ``log_scale: (A,)``; returns ``(...)``.
    """
    normal_log_prob = -0.5 * ((u - mean) / log_std.exp()) ** 2 - log_std - 0.5 * math.log(2 * math.pi)
    log_det = 2.0 * (_LOG2 - u - nn.functional.softplus(-2.0 * u)) + log_scale
    return (normal_log_prob - log_det).sum(-1)


class Actor(nn.Module):
    """Tanh-squashed Gaussian policy π(a|x) over a Box action space [low, high]."""

    def __init__(self, in_dim: int, action_low, action_high, hidden: int, depth: int) -> None:
        super().__init__()
        low = torch.as_tensor(action_low, dtype=torch.float32)
        high = torch.as_tensor(action_high, dtype=torch.float32)
        self.action_dim = int(low.numel())
        self.trunk = mlp(in_dim, 2 * self.action_dim, hidden, depth)
        self.register_buffer("action_scale", (high - low) / 2.0)
        self.register_buffer("action_bias", (high + low) / 2.0)

    def dist_params(self, x: Tensor) -> tuple[Tensor, Tensor]:
        """Mean and log std of the pre-squash Gaussian, ``(B, A)`` each (log std smoothly in [MIN, MAX])."""
        mean, log_std = self.trunk(x).chunk(2, dim=-1)
        log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (torch.tanh(log_std) + 1.0)
        return mean, log_std

    def sample(self, x: Tensor) -> tuple[Tensor, Tensor]:
        """Reparameterised sample: action ``(B, A)`` in [low, high] and its log π(a|x) ``(B,)``."""
        mean, log_std = self.dist_params(x)
        u = mean + log_std.exp() * torch.randn_like(mean)
        action = self.action_bias + self.action_scale * torch.tanh(u)
        return action, squashed_gaussian_log_prob(mean, log_std, u, self.action_scale.log())

    def deterministic(self, x: Tensor) -> Tensor:
        """Evaluation action bias + scale·tanh(mean), ``(B, A)``."""
        mean, _ = self.dist_params(x)
        return self.action_bias + self.action_scale * torch.tanh(mean)

    def log_prob(self, x: Tensor, action: Tensor) -> Tensor:
        """log π(action|x) ``(B,)`` of a given in-bounds action (inverts the squash; used in tests)."""
        mean, log_std = self.dist_params(x)
        y = ((action - self.action_bias) / self.action_scale).clamp(-1 + 1e-6, 1 - 1e-6)
        return squashed_gaussian_log_prob(mean, log_std, torch.atanh(y), self.action_scale.log())


class TwinQ(nn.Module):
    """Two Q-functions in ONE module: weights stacked over a leading dim of 2, evaluated with ``torch.baddbmm``.

    ``forward(x, a) -> (2, B)``: row 0 is Q1, row 1 is Q2. Each member is initialised like ``nn.Linear``.
    """

    def __init__(self, in_dim: int, action_dim: int, hidden: int, depth: int, n: int = 2) -> None:
        super().__init__()
        dims = [in_dim + action_dim] + [hidden] * depth + [1]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for d_in, d_out in zip(dims[:-1], dims[1:], strict=True):
            bound = 1.0 / math.sqrt(d_in)
            # nn.Linear's default init (kaiming_uniform with a=sqrt(5)) is U(-1/sqrt(fan_in), 1/sqrt(fan_in)).
            self.weights.append(nn.Parameter(torch.empty(n, d_in, d_out).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(torch.empty(n, 1, d_out).uniform_(-bound, bound)))
        self.n = n

    def forward(self, x: Tensor, action: Tensor) -> Tensor:
        h = torch.cat([x, action], dim=-1).unsqueeze(0).expand(self.n, -1, -1)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = torch.baddbmm(b, h, w)
            if i < last:
                h = torch.relu(h)
        return h.squeeze(-1)


class Discriminator(nn.Module):
    """DIAYN skill discriminator q(c|s): logits ``(B, K)``."""

    def __init__(self, in_dim: int, skills: int, hidden: int, depth: int) -> None:
        super().__init__()
        self.net = mlp(in_dim, skills, hidden, depth)

    def forward(self, s: Tensor) -> Tensor:
        return self.net(s)


@torch.no_grad()
def polyak_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """θ̄ ← τ θ + (1 − τ) θ̄ for every parameter (Alg. 1 l.19), as one foreach kernel."""
    t_params = list(target.parameters())
    s_params = list(source.parameters())
    torch._foreach_lerp_(t_params, s_params, tau)
