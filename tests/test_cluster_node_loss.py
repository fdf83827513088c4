"""A sweep on a two-node Ray cluster that loses the node running its trial (issue 20, part 6).

The cluster runs on this machine, every node with IP 127.0.0.1 (``ray.cluster_utils.Cluster``, Ray's own test
cluster: a head with no CPUs, so trials run only on worker nodes, and one worker node with one CPU). ``ebeac-sweep
<spec.yaml> --address 127.0.0.1:PORT`` runs one EBE-AC trial on it. Once the trial has written its first checkpoint,
the worker node is killed (SIGKILL to its raylet and every process under it: the trial's worker, the idle workers,
the agents), and a new worker node is added. Ray reruns the task (``TRIAL_MAX_RETRIES`` in :mod:`ebeac.run.sweep`)
on the new node, where :func:`ebeac.run.sweep.run_trial` resumes it from its checkpoint.

The test fails if the trial is recorded ``failed`` or never finishes (Ray did not retry it, or the retry could not
take the run directory's lock), if it was started over instead of resumed (the rows written before the kill, their
wall-clock times included, would not survive), if the resumed run's metrics differ in any column but the timing
ones from an uninterrupted run of the same configuration (resume not exact), if the kill did not land mid-trial, or
if any process of the cluster or the sweep listens on an address other than loopback. (With ``TRIAL_MAX_RETRIES = 0``
it fails at once: the driver records the trial ``failed`` when its node dies; results/cluster_node_loss.txt.)

Run it alone with ``pytest -m slow tests/test_cluster_node_loss.py -s`` (about two minutes on a shared 2-core
machine); ``-s`` prints the timings.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import psutil
import pytest
import torch

from tests.test_sweep_network import _is_loopback

pytestmark = pytest.mark.slow

TOTAL_STEPS, EVAL_EVERY = 400, 100
SPEC = """\
algos: ["ebeac:0.1"]
heuristics: ["distance,alignment,grasp"]
seeds: [0]
sweep_dir: {sweep_dir}
cpus_per_trial: 1
config:
  env_id: drake_env/Reach-v0
  total_steps: {total}
  eval_every: {every}
  learning_starts: 50
  eval_episodes: 1
  hidden: 16
  batch_size: 16
  tensorboard: false
  replays: false
"""
TRIAL = "ebeac-eps0.1-distance+alignment+grasp-s0"
WALL_CLOCK = ("wall_s", "env_steps_per_s", "updates_per_s")
"""metrics.csv's timing columns: seconds since the run began, and env steps and updates per second of the segment.
They measure the machine, not the learning, and differ between any two runs; every other column must be equal."""


def _rows(path: Path) -> list[dict[str, str]]:
    if not path.is_file():
        return []
    with open(path) as f:
        return list(csv.DictReader(f))


def _status(run_dir: Path) -> str | None:
    try:
        return json.loads((run_dir / "trial.json").read_text())["status"]
    except (OSError, ValueError, KeyError):
        return None


def _trial_workers(raylet: psutil.Process) -> list[psutil.Process]:
    """The worker processes under ``raylet`` running ``run_trial`` (Ray titles a busy worker ``ray::<task>``)."""
    found = []
    for proc in raylet.children(recursive=True):
        try:
            if proc.name().startswith("ray::run_trial") or "ray::run_trial" in " ".join(proc.cmdline()):
                found.append(proc)
        except psutil.Error:
            continue
    return found


def _kill(procs: list[psutil.Process]) -> None:
    for proc in procs:
        try:
            proc.kill()  # SIGKILL
        except psutil.NoSuchProcess:
            pass
    psutil.wait_procs(procs, timeout=30)


def _alive(proc: psutil.Process) -> bool:
    try:
        return proc.is_running() and proc.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def _sample(root: psutil.Process, seen: set, stop: threading.Event) -> None:
    while not stop.wait(0.5):
        seen.update(_listening([root]))


def _listening(roots: list[psutil.Process]) -> set[tuple[str, str, int]]:
    """(process name, ip, port) of every listening TCP and bound, unconnected UDP socket under ``roots``."""
    found = set()
    for root in roots:
        try:
            procs = [root, *root.children(recursive=True)]
        except psutil.Error:
            continue
        for proc in procs:
            try:
                name, conns = proc.name(), proc.net_connections(kind="inet")
            except psutil.Error:
                continue
            for c in conns:
                if c.laddr and (c.status == psutil.CONN_LISTEN or (c.status == psutil.CONN_NONE and not c.raddr)):
                    found.add((name, c.laddr.ip, c.laddr.port))
    return found


def test_a_trial_on_a_lost_node_is_rerun_elsewhere_from_its_checkpoint_exactly(tmp_path, monkeypatch):
    from ray.cluster_utils import Cluster

    from ebeac.run.sweep import run_trial
    from ebeac.run.sweep_grid import grid

    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    monkeypatch.setenv("RAY_USAGE_STATS_ENABLED", "0")
    # Ray raises its workers' niceness by 15 (RayConfig worker_niceness): on a machine busy with other work the trial
    # would barely run. The nodes' workers keep this process's priority instead.
    monkeypatch.setenv("RAY_worker_niceness", "0")
    sweep_dir = tmp_path / "sweep"
    spec_file = tmp_path / "node-loss.yaml"
    spec_file.write_text(SPEC.format(sweep_dir=sweep_dir, total=TOTAL_STEPS, every=EVAL_EVERY))
    run_dir = sweep_dir / TRIAL
    temp_dir = tempfile.mkdtemp(prefix="rnl", dir="/tmp")  # short: Ray's unix sockets live under it
    times: dict[str, float] = {"start": time.time()}
    seen: set[tuple[str, str, int]] = set()
    stop = threading.Event()
    me = psutil.Process()
    ours_before = {p.pid for p in me.children(recursive=True)}
    sweep = None
    cluster = None
    try:
        # Token auth off (RAY_AUTH_MODE=disabled, set in this process and inherited by the sweep): no token file
        # is written to ~/.ray; the cluster is reachable from this machine only.
        cluster = Cluster(
            initialize_head=True,
            enable_token_auth=False,
            head_node_args=dict(node_ip_address="127.0.0.1", num_cpus=0, include_dashboard=False, temp_dir=temp_dir),
        )
        first = cluster.add_node(node_ip_address="127.0.0.1", num_cpus=1)
        cluster.wait_for_nodes()
        address = cluster.address
        assert address.startswith("127.0.0.1:"), address
        threading.Thread(target=_sample, args=(me, seen, stop), daemon=True).start()
        ebeac_sweep = Path(sys.executable).with_name("ebeac-sweep")
        log = open(tmp_path / "sweep.log", "w")
        sweep = subprocess.Popen(
            [str(ebeac_sweep), str(spec_file), "--address", address],
            stdout=log, stderr=subprocess.STDOUT, start_new_session=True, env=dict(os.environ),
        )  # fmt: skip
        log.close()  # the sweep has its own copy
        times["sweep_started"] = time.time()

        # Wait for the first checkpoint, then kill the worker node (its raylet and everything under it).
        raylet = psutil.Process(first.all_processes["raylet"][0].process.pid)
        deadline = time.time() + 180
        while time.time() < deadline and sweep.poll() is None:
            if (run_dir / "checkpoints" / "state.pt").is_file() and _rows(run_dir / "metrics.csv"):
                break
            time.sleep(0.1)
        else:
            pytest.fail(
                f"no checkpoint within 180 s; sweep exit {sweep.poll()}: {(tmp_path / 'sweep.log').read_text()}"
            )
        workers = _trial_workers(raylet)
        assert len(workers) == 1, [p.name() for p in raylet.children(recursive=True)]
        killed_pid = workers[0].pid
        node_procs = [raylet, *raylet.children(recursive=True)]
        _kill(node_procs)
        times["killed"] = time.time()
        assert not any(_alive(p) for p in node_procs)
        rows_at_kill = _rows(run_dir / "metrics.csv")
        at_kill = torch.load(run_dir / "checkpoints" / "state.pt", weights_only=False)["meta"]["env_steps"]
        # mid-trial: a checkpoint and the rows up to it, not all of them; the trial still recorded as running
        kept = [r for r in rows_at_kill if int(float(r["env_steps"])) <= at_kill]  # (a row after it is redone)
        assert EVAL_EVERY <= at_kill < TOTAL_STEPS and len(kept) == at_kill // EVAL_EVERY, (at_kill, rows_at_kill)
        assert _status(run_dir) == "running"
        cluster.remove_node(first, allow_graceful=False)  # already dead: this only drops it from the cluster's list

        second = cluster.add_node(node_ip_address="127.0.0.1", num_cpus=1)
        times["replacement_up"] = time.time()
        raylet2 = psutil.Process(second.all_processes["raylet"][0].process.pid)
        rerun_pids = set()
        while sweep.poll() is None and time.time() < deadline + 120:
            rerun_pids.update(p.pid for p in _trial_workers(raylet2))
            time.sleep(0.1)
        times["sweep_done"] = time.time()
        output = (tmp_path / "sweep.log").read_text()
        assert sweep.wait(timeout=5) == 0, output[-3000:]
        assert "1 of 1 trials finished; 0 failed" in output, output[-3000:]
        assert rerun_pids and killed_pid not in rerun_pids, (killed_pid, rerun_pids)  # rerun on the new node
    finally:
        stop.set()
        if sweep is not None and sweep.poll() is None:
            sweep.kill()
            sweep.wait(timeout=30)
        started = [p for p in me.children(recursive=True) if p.pid not in ours_before]  # the cluster's processes
        try:
            if cluster is not None:
                cluster.shutdown()
        finally:
            _kill([p for p in started if _alive(p)])
            shutil.rmtree(temp_dir, ignore_errors=True)

    assert _status(run_dir) == "finished"
    assert not (sweep_dir / ".discarded").exists()  # resumed in place, not started again
    rows = _rows(run_dir / "metrics.csv")
    assert [int(float(r["env_steps"])) for r in rows] == list(range(EVAL_EVERY, TOTAL_STEPS + 1, EVAL_EVERY))
    # The rows from before the kill are those of the first attempt, wall-clock times and all: the rerun went on from
    # the checkpoint. (A run started over would have written them again, with other times.)
    assert rows[: len(kept)] == kept

    # The same trial, uninterrupted, in this process (run_trial, as the Ray task runs it: one torch thread).
    ((_, reference),) = grid(_spec_with(spec_file, tmp_path / "reference"))
    t0 = time.time()
    assert run_trial(reference.to_dict(), 1)["status"] == "finished"
    times["reference_s"] = time.time() - t0
    whole = _rows(Path(reference.run_dir) / "metrics.csv")
    assert list(rows[0]) == list(whole[0])  # the same columns, in the same order
    columns = [c for c in whole[0] if c not in WALL_CLOCK]
    assert len(columns) > 15, columns
    for column in columns:
        assert [r[column] for r in rows] == [r[column] for r in whole], column

    seen_names = {name for name, *_ in seen}
    assert {"gcs_server", "raylet"} <= seen_names, seen
    exposed = sorted(s for s in seen if not _is_loopback(s[1]))
    assert not exposed, f"sockets on non-loopback addresses: {exposed}"
    print(
        f"\nnode-loss: killed the node (trial worker pid {killed_pid}) at env step {at_kill} of {TOTAL_STEPS} "
        f"({len(kept)} rows kept), {times['killed'] - times['sweep_started']:.1f} s after the sweep started; "
        f"rerun on the new node (pid {sorted(rerun_pids)}), sweep done {times['sweep_done'] - times['killed']:.1f} s "
        f"after the kill; {len(columns)} columns equal to the uninterrupted run's (reference "
        f"{times['reference_s']:.1f} s); excluded {', '.join(WALL_CLOCK)}; {len(seen)} listening sockets, all "
        f"loopback; total {time.time() - times['start']:.1f} s"
    )


def _spec_with(spec_file: Path, sweep_dir: Path):
    """The sweep file's SweepSpec with another ``sweep_dir`` (the grid gives the same trial configuration)."""
    import argparse

    from ebeac.run.sweep_cli import build_parser, build_spec

    args: argparse.Namespace = build_parser().parse_args([str(spec_file), "--sweep-dir", str(sweep_dir)])
    return build_spec(args)
