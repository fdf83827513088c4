"""What this CPU can do, for tests whose expectation depends on the hardware.

The project's machines are either an Intel Xeon with AVX-512-BF16/AMX (``matmul_precision="medium"`` makes oneDNN
multiply float32 matrices with bfloat16 inputs) or an AMD EPYC with AVX2 only (no bfloat16 hardware: ``medium``
computes exactly what ``highest`` does). A test asserts what holds on the CPU at hand, never silently passes.
"""

from __future__ import annotations

from ebeac.machine import bf16_matmul_hardware, cpu_model

__all__ = ["bf16_matmul_hardware", "cpu_name"]


def cpu_name() -> str:
    """The CPU's model name (``/proc/cpuinfo``), for messages."""
    return cpu_model()
