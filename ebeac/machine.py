"""The machine a run or benchmark ran on: CPU model, cores, bf16 matmul hardware.

Results depend on it (speed everywhere; numerics where ``matmul_precision="medium"`` meets bf16 hardware), so
every benchmark's JSON and every run's ``machines.csv`` name it. Nothing here imports torch at module level.
"""

from __future__ import annotations

import csv
import functools
import io
import os
import platform
import time
from pathlib import Path

MACHINES_FILE = "machines.csv"
"""A run's record of the machine of each start and resume: one row per (re)start of training."""
MACHINE_COLUMNS = ("env_steps", "utc", "cpu", "cores", "bf16_matmul", "torch")


MATMUL_FLAGS = ("avx2", "avx512f", "avx512_bf16", "amx_bf16")
"""The CPU flags :func:`cpu_model` names: the vector and bf16 units that the matmul kernels and Drake's arithmetic
depend on."""

ARM_MATMUL_FEATURES = ("asimd", "sve", "bf16", "i8mm")
"""The same for an Arm CPU (``/proc/cpuinfo``'s ``Features``): NEON, SVE, and the bf16 and int8 matrix units."""


def cpu_model(cpuinfo: str = "/proc/cpuinfo") -> str:
    """The CPU's model name from ``/proc/cpuinfo`` with its family and model numbers and which of
    :data:`MATMUL_FLAGS` it has, as ``"AMD EPYC (family 25, model 17, avx2 avx512f avx512_bf16)"``
    (an Arm CPU, which has no model name, as ``"Arm CPU (implementer 0x41, part 0xd40, asimd sve bf16 i8mm)"``;
    else ``platform.processor()`` where there is no model name), or ``"unknown"``.

    The name alone does not tell the machines here apart: two kinds of CPU both call themselves "AMD EPYC", one
    with AVX2 only and one (family 25, model 17) with AVX-512 and AVX512-BF16, and their speeds and Drake's rounding
    differ. A virtual machine may show the same family and model with some units masked, so the flags are named
    too. Rows of ``machines.csv`` written before 2026-12-21 19:51 UTC carry the bare model name."""
    fields: dict[str, str] = {}
    try:
        with open(cpuinfo) as f:
            for line in f:
                if not line.strip():  # the first processor's block ends here
                    break
                key, _, value = line.partition(":")
                fields.setdefault(key.strip(), value.strip())
    except OSError:
        pass
    name = fields.get("model name")
    if not name and "CPU implementer" in fields:  # an Arm CPU: no model name, its maker's and part's numbers instead
        features = set(fields.get("Features", "").split())
        units = " ".join(u for u in ARM_MATMUL_FEATURES if u in features) or "no asimd"
        return f"Arm CPU (implementer {fields['CPU implementer']}, part {fields.get('CPU part', '?')}, {units})"
    if not name:
        return platform.processor() or "unknown"
    labels = (("cpu family", "family"), ("model", "model"))
    details = [f"{label} {fields[key]}" for key, label in labels if key in fields]
    if "flags" in fields:
        present = set(fields["flags"].split())
        details.append(" ".join(flag for flag in MATMUL_FLAGS if flag in present) or "no avx2")
    return f"{name} ({', '.join(details)})" if details else name


def usable_cores() -> int:
    """The cores this process may run on (its affinity mask), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


@functools.cache
def medium_matmul_effect() -> float:
    """How much ``torch.set_float32_matmul_precision("medium")`` changes a float32 linear layer here: the largest
    change of its outputs against ``"highest"``, relative to their scale, on fixed inputs (64 × 256 by 256 × 256).

    Measured, not read off the CPU flags, since the flags do not tell: an Intel Xeon with AMX gives about 1e-3 and more
    (bfloat16 inputs), an AMD EPYC with AVX2 only gives 0 (the same kernel), and an AMD EPYC with AVX512-BF16 (seen
    here: family 25, model 17) gives about 1e-6, a float32 kernel of another summation order, not bfloat16."""
    import torch

    g = torch.Generator().manual_seed(0)
    x, w = torch.randn(64, 256, generator=g), torch.randn(256, 256, generator=g)
    previous = torch.get_float32_matmul_precision()
    try:
        torch.set_float32_matmul_precision("highest")
        exact = torch.nn.functional.linear(x, w)
        torch.set_float32_matmul_precision("medium")
        medium = torch.nn.functional.linear(x, w)
    finally:
        torch.set_float32_matmul_precision(previous)
    return float((medium - exact).abs().max() / exact.abs().max())


BF16_EFFECT = 1e-4
"""A :func:`medium_matmul_effect` above this is bfloat16 rounding (2^-9 of the inputs); below it, float32's."""


def bf16_matmul_hardware() -> bool:
    """Whether ``torch.set_float32_matmul_precision("medium")`` makes CPU matmuls here use bfloat16 inputs (as AMX
    does): :func:`medium_matmul_effect` above :data:`BF16_EFFECT`."""
    return medium_matmul_effect() > BF16_EFFECT


def describe() -> dict[str, str | int | bool]:
    """This machine as one record (the columns of ``machines.csv`` but ``env_steps`` and ``utc``)."""
    import torch

    return {"cpu": cpu_model(), "cores": usable_cores(), "bf16_matmul": bf16_matmul_hardware(),
            "torch": torch.__version__}  # fmt: skip


def record_start(run_dir: Path, env_steps: int) -> None:
    """Append this machine to ``run_dir/machines.csv`` as the one training from ``env_steps`` on.

    One small append per start; a run killed while writing it loses at most that row (the file is a log, never
    read back by training)."""
    row = {"env_steps": env_steps, "utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), **describe()}
    path = Path(run_dir) / MACHINES_FILE
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=MACHINE_COLUMNS, lineterminator="\n")
    if not path.is_file() or path.stat().st_size == 0:
        writer.writeheader()
    writer.writerow(row)
    with open(path, "a", encoding="utf-8") as f:
        f.write(buf.getvalue())
        f.flush()
        os.fsync(f.fileno())


def read_machines(run_dir: Path) -> list[dict[str, str]]:
    """The rows of ``run_dir/machines.csv`` ([] if the run predates it)."""
    path = Path(run_dir) / MACHINES_FILE
    if not path.is_file():
        return []
    with open(path, encoding="utf-8", newline="") as f:
        return [row for row in csv.DictReader(f) if row.get("cpu")]
