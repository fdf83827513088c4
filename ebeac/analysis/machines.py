"""``machines.md``: which CPU trained which steps of each run (from each run's ``machines.csv``).

A run resumed in another session may have trained on another CPU type; speed depends on it everywhere, and the
numerics do where ``matmul_precision="medium"`` meets bf16 hardware. Runs from before ``machines.csv`` existed are
listed as unknown. Nothing here imports torch.
"""

from __future__ import annotations

import re
from collections import Counter
from pathlib import Path

from ebeac.analysis.output import remove_stale, write_text_atomically
from ebeac.machine import read_machines

BF16_MEASURED_SINCE = "2026-12-21T18:33:07Z"
"""Rows of ``machines.csv`` from before this time (commit 647400e) took ``bf16_matmul`` from the CPU's flags, which
said True on an AMD EPYC whose ``medium`` precision takes no bf16 inputs (family 25, model 17); later rows measure
it (:func:`ebeac.machine.bf16_matmul_hardware`)."""
_FAMILY = re.compile(r"\((family \d+|implementer )")  # x86: family and model; Arm: implementer and part


def _machine(row: dict[str, str]) -> str:
    """A ``machines.csv`` row's CPU, as the report names it. Rows without the CPU's family and model (or an Arm CPU's
    implementer and part; written before
    2026-12-21 19:51 UTC, or on a CPU whose ``/proc/cpuinfo`` has none) say so. bf16 matmul hardware is marked, as
    read off the flags in rows from before :data:`BF16_MEASURED_SINCE`."""
    cpu = row["cpu"] if _FAMILY.search(row["cpu"]) or row["cpu"] == "unknown" else f"{row['cpu']} (family not recorded)"
    if row.get("bf16_matmul") != "True":
        return cpu
    measured = row.get("utc", "") >= BF16_MEASURED_SINCE
    return cpu + (" (bf16 matmul hardware)" if measured else " (bf16 by the CPU flags, not measured)")


def run_machines(rows: list[dict[str, str]], last_step: int) -> list[str]:
    """``"CPU [bf16], N cores: steps A–B"`` for each start of training in a run's ``machines.csv`` ``rows``."""
    out = []
    for i, row in enumerate(rows):
        start = int(row["env_steps"])
        end = int(rows[i + 1]["env_steps"]) if i + 1 < len(rows) else last_step
        out.append(f"{_machine(row)}, {row['cores']} cores: steps {start}–{end}")
    return out


def write_machines(groups, out: Path) -> str:
    """Write ``machines.md`` (one line per run) when any run has a ``machines.csv``; returns a one-line summary."""
    lines, cpus = [], Counter()
    for (label, hset), runs in groups.items():
        for run in runs:
            steps = run.metrics.get("env_steps")
            last = int(steps.max()) if steps is not None and steps.size else 0
            rows = read_machines(run.dir)
            starts = run_machines(rows, last)
            cpus.update({_machine(row) for row in rows} or {"unknown"})
            arm = label if hset == "-" else f"{label} with {hset}"
            lines.append(f"| {Path(run.dir).name} | {arm} | {'; '.join(starts) or 'unknown (no machines.csv)'} |")
    if not cpus or set(cpus) == {"unknown"}:
        remove_stale(out, ("machines.md",))
        return ""
    md = ["# Machines", "", "Which CPU trained which env steps of each run (`machines.csv`: one row per start and "
          "resume).", "", "| run | arm | machine: steps |", "|---|---|---|", *sorted(lines), ""]  # fmt: skip
    write_text_atomically(out / "machines.md", "\n".join(md))
    return "machines: " + ", ".join(f"{cpu} ({n} runs)" for cpu, n in sorted(cpus.items())) + "\n"
