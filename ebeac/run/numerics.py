"""The numerics check of a run: a NaN or inf in any loss stops training before a checkpoint is written after it.

Learners set a flag tensor (``Learner.nonfinite``) without a host synchronisation; :class:`NumericsCheck` reads it
every ``every_s`` seconds during a segment and at each segment's end, before the checkpoint.
"""

from __future__ import annotations

import time
from pathlib import Path


class NonFiniteLossError(RuntimeError):
    """A loss became NaN/inf; training stopped before writing any checkpoint after it."""


def check_finite(nonfinite, env_steps: int, updates: int, checkpoint: Path) -> None:
    """Raise :class:`NonFiniteLossError` if the flag ``nonfinite`` (a bool tensor) is set, saying where training
    stopped and whether the last checkpoint ``checkpoint`` is there to go back to."""
    if bool(nonfinite):
        where = (
            f"the last good checkpoint {checkpoint} is intact"
            if checkpoint.is_file()
            else "no checkpoint was written (it happens before the first evaluation)"
        )
        raise NonFiniteLossError(
            f"non-finite loss by env step {env_steps} (update {updates}); training stopped; {where}"
        )


class Heartbeat:
    """True from :meth:`due` once every ``every_s`` seconds (the check costs a host synchronisation)."""

    def __init__(self, every_s: float = 2.0) -> None:
        self.every_s = every_s
        self.last = time.perf_counter()

    def due(self) -> bool:
        now = time.perf_counter()
        if now - self.last <= self.every_s:
            return False
        self.last = now
        return True
