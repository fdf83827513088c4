"""The machine record: the CPU named so that the two kinds of AMD EPYC here tell apart, and ``machines.md``."""

from __future__ import annotations

import csv
import platform
from types import SimpleNamespace

import numpy as np
import pytest

from ebeac.analysis.machines import write_machines
from ebeac.machine import MACHINE_COLUMNS, cpu_model

EPYC_BLOCK = """processor\t: {i}
vendor_id\t: AuthenticAMD
cpu family\t: {family}
model\t\t: {model}
model name\t: AMD EPYC
flags\t\t: {flags}

"""


def test_cpu_model_names_family_model_and_flags_of_the_first_processor(tmp_path):
    info = tmp_path / "cpuinfo"
    info.write_text(EPYC_BLOCK.format(i=0, family=25, model=17, flags="fpu avx2 avx512f avx512_bf16")
                    + EPYC_BLOCK.format(i=1, family=23, model=49, flags="fpu avx2"))  # fmt: skip
    assert cpu_model(str(info)) == "AMD EPYC (family 25, model 17, avx2 avx512f avx512_bf16)"
    # the first block only: a key it lacks is not taken from the next processor's block
    first_without_model = "processor\t: 0\nmodel name\t: AMD EPYC\n\n" + EPYC_BLOCK.format(i=1, family=23, model=49,
                                                                                          flags="avx2")  # fmt: skip
    info.write_text(first_without_model)
    assert cpu_model(str(info)) == "AMD EPYC"
    intel = tmp_path / "intel"
    intel.write_text("processor\t: 0\ncpu family\t: 6\nmodel\t\t: 143\nmodel name\t: Intel(R) Xeon(R) Platinum 8481C\n"
                     "flags\t\t: fpu avx2 avx512f avx512_bf16 amx_bf16 amx_tile\n")  # fmt: skip
    assert (
        cpu_model(str(intel))
        == "Intel(R) Xeon(R) Platinum 8481C (family 6, model 143, avx2 avx512f avx512_bf16 amx_bf16)"
    )
    old = tmp_path / "old"
    old.write_text("model name\t: Some CPU\nflags\t\t: fpu sse2\n")
    assert cpu_model(str(old)) == "Some CPU (no avx2)"
    bare = tmp_path / "bare"
    bare.write_text("model name\t: Some CPU\n")
    assert cpu_model(str(bare)) == "Some CPU"
    assert cpu_model(str(tmp_path / "missing")) == (platform.processor() or "unknown")
    # an Arm CPU (a Graviton3's first block): no model name, so its implementer and part numbers, and its units
    arm = tmp_path / "arm"
    arm.write_text(
        "processor\t: 0\nBogoMIPS\t: 2100.00\nFeatures\t: fp asimd evtstrm aes sve asimddp i8mm bf16 rng\n"
        "CPU implementer\t: 0x41\nCPU architecture: 8\nCPU variant\t: 0x1\nCPU part\t: 0xd40\n\nprocessor\t: 1\n"
    )
    assert cpu_model(str(arm)) == "Arm CPU (implementer 0x41, part 0xd40, asimd sve bf16 i8mm)"
    arm.write_text("processor\t: 0\nFeatures\t: fp\nCPU implementer\t: 0x41\nCPU part\t: 0xd03\n")
    assert cpu_model(str(arm)) == "Arm CPU (implementer 0x41, part 0xd03, no asimd)"


def test_cpu_model_of_this_machine_names_its_family():
    try:
        with open("/proc/cpuinfo") as f:
            info = f.read()
    except OSError:
        pytest.skip("no /proc/cpuinfo here")
    if "model name" not in info or "cpu family" not in info:
        pytest.skip("this CPU's /proc/cpuinfo names no model or family (not x86)")
    name = cpu_model()
    assert "(family " in name and ", model " in name, name


def _run(tmp_path, name, cpus, utc="2026-12-21T00:00:00Z"):
    run_dir = tmp_path / name
    run_dir.mkdir()
    with open(run_dir / "machines.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=MACHINE_COLUMNS)
        writer.writeheader()
        for step, cpu, bf16 in cpus:
            writer.writerow({"env_steps": step, "utc": utc, "cpu": cpu, "cores": 2,
                             "bf16_matmul": bf16, "torch": "2.13.0+cpu"})  # fmt: skip
    return SimpleNamespace(dir=run_dir, metrics={"env_steps": np.array([100, 200])})


def test_machines_report_counts_runs_per_cpu_with_commas_in_the_name(tmp_path):
    new, old = "AMD EPYC (family 25, model 17, avx2 avx512f avx512_bf16)", "AMD EPYC (family 23, model 49, avx2)"
    xeon = "Intel(R) Xeon(R) Platinum 8481C"  # a bare name with brackets: still "family not recorded"
    arm = "Arm CPU (implementer 0x41, part 0xd40, asimd sve bf16 i8mm)"  # recorded in full: no such note
    groups = {("SAC", "-"): [_run(tmp_path, "a", [(0, new, False)]),
                             _run(tmp_path, "b", [(0, old, False), (100, new, False)]),
                             _run(tmp_path, "c", [(0, "AMD EPYC", True)]),
                             _run(tmp_path, "d", [(0, xeon, True)], utc="2026-12-21T20:00:00Z"),
                             _run(tmp_path, "e", [(0, arm, False)])]}  # fmt: skip
    out = tmp_path / "report"
    out.mkdir()
    summary = write_machines(groups, out)
    bare = "AMD EPYC (family not recorded) (bf16 by the CPU flags, not measured)"
    intel = f"{xeon} (family not recorded) (bf16 matmul hardware)"
    assert summary == f"machines: {old} (1 runs), {new} (2 runs), {bare} (1 runs), {arm} (1 runs), {intel} (1 runs)\n"
    md = (out / "machines.md").read_text()
    assert f"| b | SAC | {old}, 2 cores: steps 0–100; {new}, 2 cores: steps 100–200 |" in md
    assert f"| c | SAC | {bare}, 2 cores: steps 0–200 |" in md
    assert f"| d | SAC | {intel}, 2 cores: steps 0–200 |" in md
