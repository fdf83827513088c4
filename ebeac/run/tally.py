"""What a training segment has collected and learned so far (:class:`SegmentTally`)."""

from __future__ import annotations

import dataclasses
from typing import Any

import torch


@dataclasses.dataclass
class SegmentTally:
    """What a training segment has collected and learned so far; its metrics row is made from it at the segment's end.

    A checkpoint written on an interrupt (:class:`ebeac.interrupt.Interrupted`) records it, so that the row at the
    segment's end still covers the whole segment after a resume.
    """

    sums: dict[str, torch.Tensor] = dataclasses.field(default_factory=dict)
    """Sum of each update diagnostic (tensors: one host sync per segment)."""
    updates: int = 0
    steps: int = 0
    m_total: int = 0
    """Steps collected by π_z (m = 1)."""
    returns: list[float] = dataclasses.field(default_factory=list)
    successes: list[float] = dataclasses.field(default_factory=list)
    wall_s: float = 0.0
    """Wall seconds of the segment's collection and learning before an interrupt (for the rates of its row)."""

    def add_update(self, info: dict[str, torch.Tensor]) -> None:
        for key, value in info.items():
            self.sums[key] = self.sums[key] + value if key in self.sums else value
        self.updates += 1

    def add_episode(self, ep_return: float, success: float) -> None:
        self.returns.append(float(ep_return))
        self.successes.append(float(success))

    def means(self) -> dict[str, float]:
        """The mean of each update diagnostic."""
        if not self.sums:
            return {}
        keys = list(self.sums)
        values = (torch.stack([self.sums[k].float().cpu() for k in keys]) / self.updates).tolist()
        return dict(zip(keys, values, strict=True))

    def state_dict(self) -> dict[str, Any]:
        state = dataclasses.asdict(self)
        state["sums"] = {k: v.detach().cpu().clone() for k, v in self.sums.items()}
        return state

    @classmethod
    def from_state(cls, state: dict[str, Any] | None, device: torch.device) -> SegmentTally:
        if not state:
            return cls()
        data = dict(state)
        data["sums"] = {k: v.to(device) for k, v in data["sums"].items()}
        return cls(**data)
