"""Torch's process-wide settings for a run: the device, thread count, float32 matmul precision, determinism."""

from __future__ import annotations

import contextlib
from typing import TYPE_CHECKING

import torch

from ebeac.errors import UserInputError

if TYPE_CHECKING:
    from ebeac.config import TrainConfig


def resolve_device(name: str) -> torch.device:
    """``auto`` (cuda when available), or a torch device name; a bad or unavailable one is a :class:`UserInputError`."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        device = torch.device(name)
    except RuntimeError as exc:
        raise UserInputError(f"bad --device {name!r}: {exc}") from None
    if device.type == "cuda" and not torch.cuda.is_available():
        raise UserInputError(f"--device {name!r} requested but CUDA is not available")
    return device


def set_training_numerics(config: TrainConfig) -> None:
    """cudnn determinism, the torch thread count and the float32 matmul precision of ``config``, for this process."""
    torch.backends.cudnn.deterministic = config.torch_deterministic
    torch.backends.cudnn.benchmark = not config.torch_deterministic
    if config.torch_threads:
        torch.set_num_threads(config.torch_threads)
    torch.set_float32_matmul_precision(config.matmul_precision)


@contextlib.contextmanager
def run_numerics(config: TrainConfig):
    """Within: the run's torch thread count and float32 matmul precision, as in training; restored on exit.

    Evaluations in a contact-rich simulation can turn on rounding: the final checkpoint of the 100k-step
    comparison's SAC seed 0 succeeds in 7 of its 10 evaluation episodes with the run's 1 thread and bf16 matmul
    inputs (its training log's figure, to every digit) but in 5 with 2 threads or float32. ``ebeac-eval``
    evaluates under this, so that it reproduces a run's own evaluations.
    """
    threads, precision = torch.get_num_threads(), torch.get_float32_matmul_precision()
    try:
        if config.torch_threads:
            torch.set_num_threads(config.torch_threads)
        torch.set_float32_matmul_precision(config.matmul_precision)
        yield
    finally:
        torch.set_num_threads(threads)
        torch.set_float32_matmul_precision(precision)
