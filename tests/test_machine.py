"""The machine record: the CPU named so that the two kinds of AMD EPYC here tell apart, and ``machines.md``."""

from __future__ import annotations

import csv
from types import SimpleNamespace

import numpy as np

from ebeac.analysis.machines import write_machines
from ebeac.machine import MACHINE_COLUMNS, cpu_model

EPYC_BLOCK = """processor\t: {i}
vendor_id\t: AuthenticAMD
cpu family\t: {family}
model\t\t: {model}
model name\t: AMD EPYC
flags\t\t: fpu avx2

"""


def test_cpu_model_names_family_and_model_of_the_first_processor(tmp_path):
    info = tmp_path / "cpuinfo"
    info.write_text(EPYC_BLOCK.format(i=0, family=25, model=17) + EPYC_BLOCK.format(i=1, family=23, model=49))
    assert cpu_model(str(info)) == "AMD EPYC (family 25, model 17)"
    intel = tmp_path / "intel"
    intel.write_text("processor\t: 0\ncpu family\t: 6\nmodel\t\t: 143\nmodel name\t: Intel(R) Xeon(R) Platinum 8481C\n")
    assert cpu_model(str(intel)) == "Intel(R) Xeon(R) Platinum 8481C (family 6, model 143)"
    bare = tmp_path / "bare"
    bare.write_text("model name\t: Some CPU\n")
    assert cpu_model(str(bare)) == "Some CPU"


def test_cpu_model_of_this_machine_is_named():
    name = cpu_model()
    assert name and name != "unknown"


def _run(tmp_path, name, cpus):
    run_dir = tmp_path / name
    run_dir.mkdir()
    with open(run_dir / "machines.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=MACHINE_COLUMNS)
        writer.writeheader()
        for step, cpu in cpus:
            writer.writerow({"env_steps": step, "utc": "2026-12-21T00:00:00Z", "cpu": cpu, "cores": 2,
                             "bf16_matmul": False, "torch": "2.13.0+cpu"})  # fmt: skip
    return SimpleNamespace(dir=run_dir, metrics={"env_steps": np.array([100, 200])})


def test_machines_report_counts_runs_per_cpu_with_commas_in_the_name(tmp_path):
    new, old = "AMD EPYC (family 25, model 17)", "AMD EPYC (family 23, model 49)"
    groups = {("SAC", "-"): [_run(tmp_path, "a", [(0, new)]), _run(tmp_path, "b", [(0, old), (100, new)])]}
    out = tmp_path / "report"
    out.mkdir()
    summary = write_machines(groups, out)
    assert summary == f"machines: {old} (1 runs), {new} (2 runs)\n"
    md = (out / "machines.md").read_text()
    assert f"| b | SAC | {old}, 2 cores: steps 0–100; {new}, 2 cores: steps 100–200 |" in md
