"""Actor, fused twin critic, their stacked (fused-learner) forms, and the DIAYN discriminator.

Shapes: ``B`` batch, ``A`` action dim, ``D`` input dim, ``n`` stacked members.

The learner (:class:`ebeac.algos.agent.Agent`) evaluates all its actors as one :class:`StackedActor` and all its critics
(twin Q of every policy) as one :class:`StackedMLP`: one batched matmul per layer instead of one per network.
:class:`Actor` and :class:`TwinQ` are the one-network forms they are initialised from and tested against.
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


class StackedMLP(nn.Module):
    """``n`` independent MLPs with stacked weights ``(n, d_in, d_out)``: one ``baddbmm`` per layer for all members.

    Every member reads the same ``x: (B, D)`` (or its own ``x: (n, B, D)``); critics also get a per-member second
    input ``extra: (n, B, E)`` (the action), whose first-layer weights are kept apart so that x's part is shared.
    ``input_mask: (n, D)`` (0/1) marks the columns of x a member must ignore (π_s and Q_s ignore z): those
    first-layer weights are zero and :meth:`mask_grad` zeroes their gradients, so the member's output and every
    gradient it gets are exactly those of a network without these inputs. ``forward -> (n, B, out)``.
    """

    def __init__(
        self, n: int, in_dim: int, out_dim: int, hidden: int, depth: int, extra_dim: int = 0, input_mask=None
    ) -> None:
        super().__init__()
        self.n, self.in_dim, self.extra_dim = n, in_dim, extra_dim
        dims = [hidden] * depth + [out_dim]
        self.w_in = nn.Parameter(torch.zeros(n, in_dim, dims[0]))
        self.w_extra = nn.Parameter(torch.zeros(n, extra_dim, dims[0])) if extra_dim else None
        self.weights = nn.ParameterList([nn.Parameter(torch.zeros(n, a, b)) for a, b in zip(dims[:-1], dims[1:])])
        self.biases = nn.ParameterList([nn.Parameter(torch.zeros(n, 1, d)) for d in dims])
        mask = torch.ones(n, in_dim) if input_mask is None else torch.as_tensor(input_mask, dtype=torch.float32)
        self.register_buffer("input_mask", mask.reshape(n, in_dim, 1).clone(), persistent=False)
        self.masked = bool((mask == 0).any())

    @torch.no_grad()
    def set_member(self, k: int, weights: list[Tensor], biases: list[Tensor], rows: Tensor) -> None:
        """Load member ``k`` from one network's ``(d_in, d_out)`` weights: its first layer's input rows go to
        ``rows`` of x (then the ``extra_dim`` rows of ``extra``); the masked rows stay zero."""
        first = weights[0]
        self.w_in[k].zero_()
        self.w_in[k, rows] = first[: len(rows)]
        if self.w_extra is not None:
            self.w_extra[k] = first[len(rows) :]
        for w, src in zip(self.weights, weights[1:]):
            w[k] = src
        for b, src in zip(self.biases, biases):
            b[k, 0] = src

    def forward(self, x: Tensor, extra: Tensor | None = None) -> Tensor:
        if x.dim() == 2:
            x = x.expand(self.n, -1, -1)
        h = torch.baddbmm(self.biases[0], x, self.w_in)
        if extra is not None:
            h = h.baddbmm_(extra, self.w_extra)
        for w, b in zip(self.weights, self.biases[1:]):
            h = torch.baddbmm(b, torch.relu_(h), w)
        return h

    def mask_grad(self) -> None:
        """Zero the gradient of the masked first-layer weights (call after ``backward``; they stay zero)."""
        if self.masked and self.w_in.grad is not None:
            self.w_in.grad.mul_(self.input_mask)


class StackedActor(nn.Module):
    """``n`` tanh-squashed Gaussian policies over one Box action space as one :class:`StackedMLP` trunk.

    Same maths as :class:`Actor` member by member; every method takes ``x: (B, D)`` (shared) or ``(n, B, D)`` and
    returns a leading member dim: actions ``(n, B, A)``, log-probs ``(n, B)``.
    """

    def __init__(self, n: int, in_dim: int, action_low, action_high, hidden: int, depth: int, input_mask=None):
        super().__init__()
        low = torch.as_tensor(action_low, dtype=torch.float32)
        high = torch.as_tensor(action_high, dtype=torch.float32)
        self.action_dim = int(low.numel())
        self.trunk = StackedMLP(n, in_dim, 2 * self.action_dim, hidden, depth, input_mask=input_mask)
        self.register_buffer("action_scale", (high - low) / 2.0)
        self.register_buffer("action_bias", (high + low) / 2.0)

    @torch.no_grad()
    def set_member(self, k: int, actor: Actor, rows: Tensor) -> None:
        """Load member ``k`` from an :class:`Actor` whose input columns are ``rows`` of this trunk's input."""
        linears = [m for m in actor.trunk if isinstance(m, nn.Linear)]
        self.trunk.set_member(k, [m.weight.T for m in linears], [m.bias for m in linears], rows)

    def dist_params(self, x: Tensor) -> tuple[Tensor, Tensor]:
        """Mean and log std of the pre-squash Gaussians, ``(n, B, A)`` each (as :meth:`Actor.dist_params`)."""
        mean, log_std = self.trunk(x).chunk(2, dim=-1)
        log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (torch.tanh(log_std) + 1.0)
        return mean, log_std

    def sample(self, x: Tensor, noise: Tensor) -> tuple[Tensor, Tensor]:
        """Reparameterised samples from standard normal ``noise: (n, B, A)``: actions and log π, as
        :meth:`Actor.sample` (the caller draws the noise, so the order of random draws is its choice)."""
        mean, log_std = self.dist_params(x)
        u = mean + log_std.exp() * noise
        action = self.action_bias + self.action_scale * torch.tanh(u)
        return action, squashed_gaussian_log_prob(mean, log_std, u, self.action_scale.log())

    def deterministic(self, x: Tensor) -> Tensor:
        """Evaluation actions bias + scale·tanh(mean), ``(n, B, A)``."""
        mean, _ = self.dist_params(x)
        return self.action_bias + self.action_scale * torch.tanh(mean)

    def mask_grad(self) -> None:
        self.trunk.mask_grad()


class Discriminator(nn.Module):
    """DIAYN skill discriminator q(c|s): logits ``(B, K)``."""

    def __init__(self, in_dim: int, skills: int, hidden: int, depth: int) -> None:
        super().__init__()
        self.net = mlp(in_dim, skills, hidden, depth)

    def forward(self, s: Tensor) -> Tensor:
        return self.net(s)


@torch.no_grad()
def polyak_update(target: nn.Module | list[Tensor], source: nn.Module | list[Tensor], tau: float) -> None:
    """θ̄ ← τ θ + (1 − τ) θ̄ for every parameter (Alg. 1 l.19), as one foreach kernel (modules or parameter lists)."""
    t_params = list(target.parameters()) if isinstance(target, nn.Module) else target
    s_params = list(source.parameters()) if isinstance(source, nn.Module) else source
    torch._foreach_lerp_(t_params, s_params, tau)
