"""What this CPU can do, for tests whose expectation depends on the hardware.

The project's machines are an Intel Xeon with AVX-512-BF16/AMX (``matmul_precision="medium"`` makes oneDNN
multiply float32 matrices with bfloat16 inputs), an AMD EPYC with AVX2 only (``medium`` computes exactly what
``highest`` does), or an AMD EPYC with AVX512-BF16 (``medium`` picks another float32 kernel: float32 rounding, no
bfloat16). :func:`ebeac.machine.medium_matmul_effect` measures which. A test asserts what holds on the CPU at hand,
never silently passes.
"""

from __future__ import annotations

from ebeac.machine import BF16_EFFECT, bf16_matmul_hardware, cpu_model, medium_matmul_effect

__all__ = ["BF16_EFFECT", "bf16_matmul_hardware", "cpu_name", "medium_matmul_effect"]


def cpu_name() -> str:
    """The CPU's model name with its family, model and matmul flags (``/proc/cpuinfo``), for messages."""
    return cpu_model()
