"""What this CPU can do, for tests whose expectation depends on the hardware.

The project's machines are either an Intel Xeon with AVX-512-BF16/AMX (``matmul_precision="medium"`` makes oneDNN
multiply float32 matrices with bfloat16 inputs) or an AMD EPYC with AVX2 only (no bfloat16 hardware: ``medium``
computes exactly what ``highest`` does). A test asserts what holds on the CPU at hand, never silently passes.
"""

from __future__ import annotations

import torch


def bf16_matmul_hardware() -> bool:
    """Whether ``torch.set_float32_matmul_precision("medium")`` changes CPU matmuls here (AVX512-BF16 or AMX)."""
    return bool(torch.cpu._is_avx512_bf16_supported() or torch.cpu._is_amx_tile_supported())


def cpu_name() -> str:
    """The CPU's model name (``/proc/cpuinfo``), for messages."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown CPU"
