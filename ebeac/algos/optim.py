"""Adam with the fused kernel, and its fast steady-state step (the learners' optimizer)."""

from __future__ import annotations

import torch


class FusedAdam(torch.optim.Adam):
    """``torch.optim.Adam(fused=True)`` whose steady-state :meth:`step` is two kernel calls.

    Same maths, state and ``state_dict`` as the stock optimizer (it *is* one): once every parameter has state and a
    gradient, ``step`` skips the per-call Python bookkeeping (grouping tensors by device and dtype, building state
    lists) and calls ``torch._foreach_add_`` on the step counters and ``torch._fused_adam_``, as the stock fused path
    does. Anything else (first step, a missing gradient, a closure, amsgrad, several devices) takes the stock path.
    """

    def __init__(self, params, lr: float) -> None:
        super().__init__(params, lr=lr, fused=True)
        self._cache: list | None = None

    def load_state_dict(self, state_dict: dict) -> None:
        super().load_state_dict(state_dict)
        self._cache = None

    def _build_cache(self) -> list | None:
        cache = []
        for group in self.param_groups:
            params = group["params"]
            if group["amsgrad"] or group["maximize"] or group["differentiable"] or group["decoupled_weight_decay"]:
                return None
            if len({(p.device, p.dtype) for p in params}) > 1 or any(p not in self.state for p in params):
                return None
            states = [self.state[p] for p in params]
            cache.append(
                (group, params, [st["exp_avg"] for st in states], [st["exp_avg_sq"] for st in states],
                 [st["step"] for st in states])
            )  # fmt: skip
        return cache

    @torch.no_grad()
    def step(self, closure=None):
        if closure is None and self._cache is None:
            self._cache = self._build_cache()
        if closure is not None or self._cache is None:
            return super().step(closure)
        grads_per_group = [[p.grad for p in params] for _, params, *_ in self._cache]
        if any(g is None for grads in grads_per_group for g in grads):
            return super().step(closure)
        for (group, params, exp_avgs, exp_avg_sqs, steps), grads in zip(self._cache, grads_per_group):
            beta1, beta2 = group["betas"]
            torch._foreach_add_(steps, 1)
            torch._fused_adam_(
                params, grads, exp_avgs, exp_avg_sqs, [], steps, amsgrad=False, lr=group["lr"], beta1=beta1,
                beta2=beta2, weight_decay=group["weight_decay"], eps=group["eps"], maximize=False, grad_scale=None,
                found_inf=None,
            )  # fmt: skip
        return None


def make_adam(params, lr: float) -> torch.optim.Adam:
    """Adam with the fused kernel (:class:`FusedAdam`) where the build supports it, else the foreach implementation."""
    params = list(params)
    try:
        return FusedAdam(params, lr=lr)
    except (RuntimeError, TypeError):
        return torch.optim.Adam(params, lr=lr, foreach=True)
