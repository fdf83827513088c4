"""``ebeac-sweep``: run the grid algo × ε × heuristic set × seed on Ray, resumably.

Each trial is an ordinary run directory ``<sweep_dir>/<trial>``, trained by :class:`ebeac.run.trainer.Trainer`
inside a Ray task (``num_cpus = cpus_per_trial``). A local Ray instance is started by default;
``--address`` connects to an existing cluster (the sweep directory must then be on storage every node
sees, and the package installed on every node).

Resume: a finished trial has ``trial.json`` with ``"status": "finished"`` and is skipped when the same sweep runs
again; an unfinished trial with a checkpoint resumes from it (exact on CPU; if its settings are not the sweep's,
the trial fails instead, before anything is built or written but its ``trial.json``), one without a checkpoint
starts again. A trial whose worker or node dies is rerun by Ray (:data:`TRIAL_MAX_RETRIES`), on any node with a free
CPU, the same way: from its last checkpoint. A trial that fails is recorded (``"status": "failed"`` and
the error) and reported; the others go on, and the next run of the sweep retries it, from its last checkpoint if it
has one (a readable one; else from the start: a trial whose checkpoint is corrupt is moved to
``<sweep_dir>/.discarded/`` first, never deleted). An existing trial must have the grid's configuration: rerunning a
sweep with other settings for the same trial directories stops with an error naming the keys, except
``total_steps``, which may grow (finished trials then continue from their last checkpoint to the new total).
With ``committed`` (a folder of trials' metrics kept in git), a trial finished there is skipped, even where this
machine holds an older unfinished copy: a fresh clone resumes the sweep from what earlier sessions committed (their
unfinished trials start again).

The grid is :mod:`ebeac.run.sweep_grid`'s; the command line :mod:`ebeac.run.sweep_cli`'s.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import shutil
import signal
import threading
import time
from pathlib import Path
from typing import Any

from ebeac import checkpoint, files
from ebeac.config import TrainConfig
from ebeac.errors import CheckpointError
from ebeac.run.sweep_grid import (
    STATUS_FILE,
    SweepSpec,
    check_existing,
    committed_finished,
    grid,
    progress,
    same_settings,
    trial_status,
)

log = logging.getLogger("ebeac.sweep")


TRIAL_LOCK_WAIT_S = 180.0
"""Seconds a trial waits for its run folder's lock before it is recorded failed and left alone. A trial that Ray
runs again after a lost node can find the lock still held: by the lost node's worker, which may not have exited yet,
or, on shared storage, for as long as the file server keeps a dead client's locks (on NFSv4, up to a lease after the
client's last renewal: 90 s by default on Linux's server; NFSv3 keeps them until the client restarts, which no wait
covers). A trial that another live sweep or run trains is left alone after the wait, as before, and one that it
finished meanwhile is not run again."""


def run_trial(config_dict: dict[str, Any], cpus: float) -> dict[str, Any]:
    """Train (or resume) one trial; returns its status record. Runs inside a Ray task."""
    import torch

    from ebeac.interrupt import STOP_FILE, Interrupted, StopRequest
    from ebeac.run.resume import resume_config
    from ebeac.run.rundir import RunDirInUse, RunDirLock
    from ebeac.run.trainer import Trainer

    torch.set_num_threads(max(1, int(cpus)))
    run_dir = Path(config_dict["run_dir"])
    try:
        # held from the first look at the trial's files to the end of its training
        lock = RunDirLock(run_dir, wait_s=TRIAL_LOCK_WAIT_S)
    except RunDirInUse:  # another sweep or run is training it: leave its files alone
        error = (
            f"RunDirInUse: {run_dir} is in use by another training process (a sweep or ebeac-train), still after "
            f"waiting {TRIAL_LOCK_WAIT_S:g} s; left alone: rerun this sweep once that process has ended"
        )
        return {"status": "failed", "error": error, "wall_s": 0.0}
    t0 = time.time()
    trainer = None
    try:
        if lock.waited and trial_status(run_dir) == "finished" and progress(run_dir) >= config_dict["total_steps"]:
            return _read_record(run_dir)  # the process it waited for finished it: nothing to run again
        try:
            files.write_json(run_dir / STATUS_FILE, {"status": "running"})  # killed on the way: not "finished"
            if (run_dir / "checkpoints" / checkpoint.STATE_FILE).is_file():
                # An interrupted trial, or one that failed (often the machine's fault: a dead worker or raylet): go
                # on from its last checkpoint, which gives exactly the uninterrupted run's result. A machine error
                # (OSError, MemoryError) propagates: the trial fails, its checkpoint is kept.
                overrides = {k: config_dict[k] for k in ("total_steps", "device", "tensorboard")}
                try:
                    config, state = resume_config(run_dir, {**overrides, "progress": False})
                    # its settings come from config.json or, that lost, the checkpoint's copy: if they are not the
                    # sweep's, the trial fails here (ValueError), before anything is built or written
                    same_settings(run_dir.name, config, config_dict)
                    trainer = Trainer(config, lock=lock, checkpoint=state)
                except CheckpointError as exc:
                    log.warning("trial %s: cannot resume (%s); starting it again", run_dir.name, exc)
            if trainer is None:
                if any(p.name not in (".lock", STATUS_FILE, STOP_FILE) for p in run_dir.iterdir()):
                    _discard(run_dir)  # no usable checkpoint: start it again (the old files are kept aside)
                    fresh = RunDirLock(run_dir)  # the new folder's lock, taken before the moved one is let go
                    lock.release()
                    lock = fresh
                trainer = Trainer(TrainConfig.from_dict(config_dict), lock=lock)
            trainer.stop = StopRequest(escalate=False)  # stopped by the driver's cancel; the driver escalates
            row = trainer.train()
            record = {"status": "finished", "final": {k: v for k, v in row.items() if isinstance(v, int | float)}}
        except Interrupted as exc:  # the sweep was stopped (ray.cancel), or its stop file: a checkpoint was written
            record = {"status": "interrupted", "env_steps": exc.env_steps}
            if exc.at_checkpoint:
                record["note"] = f"(stopped at its checkpoint at env_steps={exc.env_steps}, as asked; rerun to go on)"
        except Exception as exc:  # a failed trial is reported; the sweep goes on
            record = {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
        record["wall_s"] = time.time() - t0  # this run's wall clock
        if trainer is not None:  # its training time summed over every run of the trial, to its last checkpoint
            record["train_wall_s"] = float(trainer.counters["wall_s"])
        run_dir.mkdir(parents=True, exist_ok=True)
        files.write_json(run_dir / STATUS_FILE, record)
    finally:
        lock.release()
    return record


def _discard(run_dir: Path) -> Path:
    """Move a trial directory to ``<sweep_dir>/.discarded/<name>-<time>`` (reports skip dot folders)."""
    target = run_dir.parent / ".discarded" / f"{run_dir.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    target.parent.mkdir(parents=True, exist_ok=True)
    k = 1
    while target.exists():
        k += 1
        target = target.with_name(f"{run_dir.name}-{time.strftime('%Y%m%d-%H%M%S')}-{k}")
    shutil.move(str(run_dir), str(target))
    log.warning("trial %s: old files moved to %s", run_dir.name, target)
    return target


def _init_ray(address: str | None) -> None:
    """``ray.init`` for a sweep: connect to the cluster at ``address`` (or ``RAY_ADDRESS``), else start a local
    Ray instance that listens on 127.0.0.1 only. Ray has no authentication, and a local sweep needs no network.

    Ray binds every server (GCS, raylet: node and object manager, workers, runtime-env and dashboard agents,
    metrics) to loopback only when the node's IP is loopback. ``ray.init`` turns ``_node_ip_address="127.0.0.1"``
    back into the machine's address unless ``ray._private.ray_constants.ENABLE_RAY_CLUSTER`` is false (Ray's
    setting on macOS and Windows; ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``, read when ray is first imported), so it
    is made false for this call only. tests/test_sweep_network.py checks every listening socket.

    It is made false also to join a cluster at a loopback ``address`` (``127.0.0.1:PORT``: nodes that all run on
    this machine with node IP 127.0.0.1, as in tests/test_cluster_node_loss.py): Ray would otherwise turn that
    address into the machine's own IP, where a loopback-only GCS does not listen, and the driver would wait forever.
    """
    import ray
    from ray._private import ray_constants

    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    options = dict(include_dashboard=False, ignore_reinit_error=True, log_to_driver=False)
    if address is None:
        address = os.environ.get("RAY_ADDRESS") or None  # as ray.init itself reads it
    if address not in (None, "local") and not _is_loopback_address(address):
        ray.init(address=address, **options)
        return
    local = address in (None, "local")
    cluster = ray_constants.ENABLE_RAY_CLUSTER
    ray_constants.ENABLE_RAY_CLUSTER = False
    try:
        if local:
            ray.init(address="local", _node_ip_address="127.0.0.1", **options)
        else:  # the driver takes the IP of the node it attaches to (the head): 127.0.0.1 for a loopback cluster
            ray.init(address=address, **options)
    finally:
        ray_constants.ENABLE_RAY_CLUSTER = cluster


def _is_loopback_address(address: str) -> bool:
    """``127.0.0.1:6379``, ``localhost:6379``, ``[::1]:6379``: a cluster on this machine's loopback interface."""
    import ipaddress

    for host in (address, address.rpartition(":")[0].strip("[]")):
        if host == "localhost":
            return True
        try:
            return ipaddress.ip_address(host).is_loopback
        except ValueError:
            continue
    return False


def run_sweep(
    spec: SweepSpec,
    address: str | None = None,
    dry_run: bool = False,
    results: dict[str, dict] | None = None,
    max_trials: int | None = None,
) -> dict[str, dict]:
    """Run every unfinished trial of ``spec`` on Ray (or the first ``max_trials`` of them, in the grid's seed-major
    order; the others are left as they are, noted "not run"); returns ``{trial: status record}`` (also filled into
    ``results`` as trials end, so a caller still has them when an interrupt propagates)."""
    trials = grid(spec)
    existing = {name: check_existing(name, cfg) for name, cfg in trials}  # ValueError before anything runs
    sweep_dir = Path(spec.sweep_dir)
    results = {} if results is None else results
    # Finished in the committed folder: skipped, even where this machine holds an older, unfinished copy.
    committed = {n for n, c in trials if committed_finished(n, c, spec.committed)}
    if spec.committed and not Path(spec.committed).is_dir():
        log.info("committed folder %s does not exist (yet): no trial is skipped for it", spec.committed)
    todo = [
        (n, c)
        for n, c in trials
        if n not in committed and (trial_status(Path(c.run_dir)) != "finished" or existing[n] == "longer")
    ]
    todo_names = {n for n, _ in todo}
    for name, _ in trials:
        if name in committed:
            results[name] = {"status": "finished", "skipped": True, "committed": str(Path(spec.committed) / name)}
        elif name not in todo_names:
            results[name] = {"status": "finished", "skipped": True}
    finished_count = len(results)
    for name, cfg in todo:
        results[name] = {"status": trial_status(Path(cfg.run_dir))}
        if existing[name] == "longer":
            results[name]["note"] = f"(runs on to total_steps={cfg.total_steps})"
        elif done := progress(Path(cfg.run_dir)):
            results[name]["note"] = f"(evaluated at {done} of {cfg.total_steps} env steps)"
    if max_trials is not None:
        for name, _ in todo[max_trials:]:
            results[name]["note"] = (results[name].get("note", "") + f" (not run: --max-trials {max_trials})").strip()
            results[name]["not_run"] = True
        todo = todo[:max_trials]
    log.info("sweep %s: %d trials, %d finished, %d to run", sweep_dir, len(trials), finished_count, len(todo))
    if dry_run or not todo:
        return results
    sweep_dir.mkdir(parents=True, exist_ok=True)
    files.write_json(sweep_dir / "sweep.json", dataclasses.asdict(spec))
    import ray

    handlers = _signal_handlers()
    started = time.time()  # a trial whose record is older than this did not run in this sweep
    _init_ray(address)
    _restore_signal_handlers(handlers)  # ray.init sets its own SIGTERM handler (sys.exit), over main()'s
    remote = ray.remote(num_cpus=spec.cpus_per_trial, max_retries=TRIAL_MAX_RETRIES, retry_exceptions=False)(run_trial)
    futures = {remote.remote(cfg.to_dict(), spec.cpus_per_trial): name for name, cfg in todo}
    pending = list(futures)
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            name = futures[done[0]]
            try:
                record = ray.get(done[0])
            except Exception as exc:  # the task itself died (worker crash)
                record = {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
                if trial_status(sweep_dir / name) == "finished":  # it died after recording its result
                    record = json.loads((sweep_dir / name / STATUS_FILE).read_text())
                else:
                    files.write_json(sweep_dir / name / STATUS_FILE, record)
            results[name] = record
            log.info("trial %s: %s %s", name, record["status"], record.get("error", ""))
    except KeyboardInterrupt:
        # Ask the running trials to stop: ray.cancel raises the interrupt in each task's worker, where the trainer
        # (ebeac.interrupt) writes a checkpoint at its current step and the trial records "interrupted". Trials not
        # started yet are dropped. One still running after STOP_GRACE_S is killed (it loses the segment since its
        # last checkpoint, as a dead worker would). A SIGTERM sent to the sweep's whole process group (`kill --
        # -PGID`) also reaches the local Ray instance's raylet, which may kill the workers (SIGKILL, at once) before
        # they write that checkpoint. A trial left marked "running" by this sweep is recorded here (_killed).
        for future in pending:
            ray.cancel(future, force=False)
        _, late = ray.wait(pending, num_returns=len(pending), timeout=STOP_GRACE_S)
        for future in late:
            ray.cancel(future, force=True)
        if late:  # a forced cancel returns before the worker has died: give it time to let go of its trial
            ray.wait(late, num_returns=len(late), timeout=KILL_WAIT_S)
        for future in pending:
            name = futures[future]
            record = _read_record(sweep_dir / name)
            if record is not None and record.get("status") == "running":
                record = _killed(sweep_dir / name, started)
            results[name] = record or {"status": "interrupted"}
        raise
    finally:
        ray.shutdown()
    return results


def _signal_handlers() -> dict[int, Any]:
    return {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}


def _restore_signal_handlers(handlers: dict[int, Any]) -> None:
    """Put back the Python handlers of SIGINT/SIGTERM (main thread only; Python-level and C-level alike)."""
    if threading.current_thread() is not threading.main_thread():
        return
    for sig, handler in handlers.items():
        if handler is not None:
            signal.signal(sig, handler)


TRIAL_MAX_RETRIES = 3
"""Times Ray reruns a trial whose worker process or node died (a system failure: the worker was killed, the node
lost; Ray's own default, made explicit so ``RAY_TASK_MAX_RETRIES`` does not change it). The rerun resumes from the
trial's last checkpoint, so its result is that of an uninterrupted run (tests/test_cluster_node_loss.py). An
exception in the trial is not retried (``retry_exceptions=False``): it is recorded as ``failed``; nor is a trial
cancelled by a stopped sweep (Ray never retries a cancelled task)."""

STOP_GRACE_S = 120.0
"""Seconds an interrupted sweep waits for its running trials to write their checkpoints before killing them."""


KILLED_NOTE = (
    "was stopped before it could write a checkpoint at its step (its worker killed); rerun to go on from its last "
    "checkpoint, or from the start if it had none"
)
"""The note of a trial that a stopped sweep finds still marked "running": its worker was killed, not stopped."""

KILL_WAIT_S = 30.0
"""Seconds a stopped sweep waits, after a forced cancel, for the killed workers to exit."""


def _killed(run_dir: Path, since: float) -> dict[str, Any] | None:
    """The record of a trial that a stopped sweep finds marked "running": if no process holds its lock, the record
    was written by this sweep (at or after ``since``) and still says "running" when read under the lock, the trial's
    worker was killed, so it is recorded "interrupted" with :data:`KILLED_NOTE` (its last checkpoint is intact, and a
    rerun goes on from there exactly). Otherwise the record as it is: a worker that still trains, or one that wrote
    its own record meanwhile, or a record left by an earlier sweep, is not touched."""
    from ebeac.run.rundir import RunDirInUse, RunDirLock

    path = run_dir / STATUS_FILE
    try:
        if path.stat().st_mtime < since:  # not run by this sweep
            return _read_record(run_dir)
        lock = RunDirLock(run_dir)
    except FileNotFoundError:  # moved away meanwhile (a trial started again): nothing to record
        return None
    except RunDirInUse:  # still training somewhere
        return _read_record(run_dir)
    try:
        record = _read_record(run_dir)
        if lock.fd is None or record is None or record.get("status") != "running":
            return record  # no lock to trust here, or the worker wrote its own record before it let go
        record = {"status": "interrupted", "note": KILLED_NOTE}
        files.write_json(path, record)
    finally:
        lock.release()
    return record


def _read_record(run_dir: Path) -> dict[str, Any] | None:
    try:
        record = json.loads((run_dir / STATUS_FILE).read_text())
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) else None
