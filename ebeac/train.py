"""The training loop: collection with vector envs, gradient steps, evaluation, logging, exact resume.

Choice (exact resume): training runs in *segments* that end at every multiple of ``eval_every`` env steps (and at
``total_steps``). At the start of segment k all training envs are reset with a seed derived from (seed, k); an
episode still running at a segment's end is cut there, its last transition stored with ``terminated = 0`` (a
truncation, so the critic bootstraps through it, like a time limit). The checkpoint is written at the segment
boundary, after evaluation, with every other piece of state: networks, optimizers, log-temperatures, counters,
torch RNG, the trainer's numpy generator (ε-draws of m, skills, warm-up actions), the replay buffer and its
generator. Simulator state never needs saving, so ``--resume`` reproduces an uninterrupted run exactly on CPU
(a seeded reset also clears the heuristics' IK warm-start cache, so z never depends on a previous segment).

Crash safety: checkpoints are written to a temporary file, fsynced and renamed; ``agent.pt`` before ``state.pt``,
so the resumable state is never ahead of the agent file. The checkpoint records the metrics rows written so far,
and a resume rewrites ``metrics.csv`` (atomically) to exactly those. A run directory is locked (``.lock``, an
advisory ``flock``) while a trainer uses it: a second run or resume into it stops with a one-line error.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import errno
import logging
import math
import os
import time
from collections.abc import Callable
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ebeac import runio
from ebeac.agent import Agent
from ebeac.buffer import ReplayBuffer
from ebeac.collect import FIELDS, CollectorPool, actor_weights
from ebeac.config import (
    HEADLINE_POLICY,
    TrainConfig,
    config_differences,
    describe_differences,
    uses_heuristics,
    uses_skills,
)
from ebeac.envs import (
    EnvSpecError,
    check_env_pair,
    episode_success,
    final_next_obs,
    make_env,
    make_vector_env,
    obs_dims,
    parse_heuristics,
    split_obs,
)
from ebeac.evaluate import evaluate_policy, summarise
from ebeac.interrupt import Interrupted, StopRequest
from ebeac.policy import Policy

log = logging.getLogger(__name__)

UpdateHook = Callable[[int, dict[str, torch.Tensor]], None]


class NonFiniteLossError(RuntimeError):
    """A loss became NaN/inf; training stopped before writing any checkpoint after it."""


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


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        device = torch.device(name)
    except RuntimeError as exc:
        raise runio.UserInputError(f"bad --device {name!r}: {exc}") from None
    if device.type == "cuda" and not torch.cuda.is_available():
        raise runio.UserInputError(f"--device {name!r} requested but CUDA is not available")
    return device


def default_run_dir(config: TrainConfig) -> Path:
    env = config.env_id.replace("/", "_").replace(":", "_")
    return Path("runs") / f"{config.algo}-{env}-s{config.seed}-{datetime.now():%Y%m%d-%H%M%S}"


def _claim_new_dir(base: Path) -> Path:
    """Create ``base`` (or ``base-2``, ``base-3``, ... if taken): two runs started in one second get two folders."""
    base.parent.mkdir(parents=True, exist_ok=True)
    for k in range(1, 1000):
        path = base if k == 1 else base.with_name(f"{base.name}-{k}")
        try:
            path.mkdir()
            return path
        except FileExistsError:
            continue
    raise runio.UserInputError(f"{base}: 999 run directories of that name already exist; give --run-dir")


class RunDirInUse(runio.UserInputError):
    """Another process (or another trainer in this one) holds the run directory's lock."""


_HELD_LOCK_FDS: set[int] = set()


def _close_held_locks_in_child() -> None:
    # A forked child (collector, env worker) inherits the lock's descriptor, and flock is shared by inherited
    # descriptors: an orphaned child would hold the lock after the trainer died. Children never need it.
    for fd in list(_HELD_LOCK_FDS):
        with contextlib.suppress(OSError):
            os.close(fd)
    _HELD_LOCK_FDS.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_close_held_locks_in_child)


class RunDirLock:
    """An exclusive advisory lock (``flock``) on ``run_dir/.lock``, held while a trainer writes the run.

    Released by :meth:`release`, when the object is collected, or when the process dies (a killed run leaves no
    stale lock; forked children close their inherited copy at once). Raises :class:`RunDirInUse` if the folder is
    locked. Where ``flock`` is unavailable (not POSIX) or unsupported by the file system, it locks nothing.
    """

    def __init__(self, run_dir: Path) -> None:
        self.fd: int | None = None
        self._pid = os.getpid()
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX
            return
        path = run_dir / ".lock"
        for _ in range(5):
            run_dir.mkdir(parents=True, exist_ok=True)
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                os.close(fd)
                if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise RunDirInUse(
                        f"{run_dir} is in use by another training process (or resume); wait for it or use a new "
                        "--run-dir"
                    ) from None
                log.warning("%s: cannot lock the run directory (%s); going on unlocked", run_dir, exc)
                return
            try:
                same = os.fstat(fd).st_ino == os.stat(path).st_ino
            except FileNotFoundError:
                same = False
            if same:  # not a lock file that was moved away (a discarded trial) or replaced meanwhile
                self.fd = fd
                _HELD_LOCK_FDS.add(fd)
                return
            os.close(fd)
        raise RunDirInUse(f"{run_dir}: its lock file keeps being replaced; is another process moving it?")

    def release(self) -> None:
        fd, self.fd = self.fd, None
        if fd is not None and self._pid == os.getpid():  # a forked child's inherited copy was closed at the fork
            _HELD_LOCK_FDS.discard(fd)
            os.close(fd)  # closing the descriptor releases the flock

    def __del__(self) -> None:
        self.release()


class Trainer:
    """Trains one agent. ``Trainer(config).train()`` or ``Trainer.resume(run_dir).train()``.

    Args:
        config: the run configuration (validated here; ``run_dir`` None picks :func:`default_run_dir`).
        on_update: optional ``hook(update_index, info)`` after every gradient step (tests, custom logging).
    """

    def __init__(
        self,
        config: TrainConfig,
        on_update: UpdateHook | None = None,
        _state: dict | None = None,
        _lock: RunDirLock | None = None,
    ) -> None:
        try:
            config.validate()
        except ValueError as exc:
            raise runio.UserInputError(str(exc)) from None
        self.config = config
        self.on_update = on_update
        self.device = resolve_device(config.device)
        torch.backends.cudnn.deterministic = config.torch_deterministic
        torch.backends.cudnn.benchmark = not config.torch_deterministic
        if config.torch_threads:
            torch.set_num_threads(config.torch_threads)
        torch.set_float32_matmul_precision(config.matmul_precision)
        self.heuristic_names = parse_heuristics(config.effective_heuristics)
        # Before any run directory exists: an env/algorithm pair that cannot work is one line (exit status 2).
        check_env_pair(config.env_id, config.effective_heuristics, config.algo, uses_heuristics(config.algo))
        if config.run_dir:
            self.run_dir = Path(config.run_dir)
            if self.run_dir.exists() and not self.run_dir.is_dir():
                raise runio.UserInputError(f"--run-dir {self.run_dir} is a file; give a folder")
        else:
            self.run_dir = _claim_new_dir(default_run_dir(config))
        config.run_dir = str(self.run_dir)
        # A caller's lock on run_dir (a sweep's trial) stays the caller's to release.
        self.lock, self._owns_lock = (_lock, False) if _lock is not None else (RunDirLock(self.run_dir), True)
        self.envs = None
        self.eval_env = None
        self.record_env = None
        self.pool: CollectorPool | None = None
        try:
            if _state is None and (self.run_dir / "checkpoints" / runio.STATE_FILE).exists():
                raise runio.UserInputError(
                    f"{self.run_dir} already holds a run; use --resume {self.run_dir} or a new --run-dir"
                )
            torch.manual_seed(config.seed)
            self.rng = np.random.default_rng(config.seed)
            asynchronous = (config.num_envs > 1 or config.overlap) and not config.collectors
            self.envs = make_vector_env(config.env_id, config.effective_heuristics, config.num_envs, asynchronous)
            if config.collectors:  # forked before the learner's networks exist
                self.pool = CollectorPool(config, config.collectors)
            self._build(_state)
        except BaseException:
            self.close()
            raise

    def _build(self, _state: dict | None) -> None:
        config = self.config
        self.state_dim, self.heuristic_dim = obs_dims(self.envs.single_observation_space)
        if uses_heuristics(config.algo) and self.heuristic_dim == 0:
            raise EnvSpecError(f"{config.env_id} with heuristics {config.heuristics!r} gives no heuristic features z")
        space = self.envs.single_action_space
        self.action_low, self.action_high = space.low.astype(np.float32), space.high.astype(np.float32)
        self.agent = Agent(config, self.state_dim, self.heuristic_dim, self.action_low, self.action_high).to(
            self.device
        )
        self.buffer = ReplayBuffer(config.buffer_size, self.state_dim, self.heuristic_dim, space.shape[0], config.seed)
        self.policy = Policy(self.agent, self.device)
        self.counters: dict[str, Any] = {"env_steps": 0, "episodes": 0, "updates": 0, "segment": 0, "wall_s": 0.0}
        self.owed_updates = 0.0
        self.recent: collections.deque[tuple[float, float]] = collections.deque(maxlen=20)
        self.tally = SegmentTally()  # the segment in progress (non-empty after a resume from an interrupt)
        self.stop = StopRequest()
        self.metric_rows: list[dict[str, str]] | None = None  # a resumed run's metrics rows (from its checkpoint)
        self.metrics: runio.MetricsCSV | None = None
        self.resumed = _state is not None
        if _state is not None:
            self._load_state(_state)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        runio.write_json(self.run_dir / "config.json", config.to_dict())

    # ------------------------------------------------------------------------------------------- resume
    @classmethod
    def resume(
        cls,
        run_dir: str | Path,
        overrides: dict[str, Any] | None = None,
        on_update: UpdateHook | None = None,
        _lock: RunDirLock | None = None,
    ) -> Trainer:
        """Continue a run from ``checkpoints/state.pt``; ``overrides`` may change ``total_steps`` (not below the
        checkpoint's env step), ``device``, ``progress`` and ``tensorboard``; ``algo``/``env_id``/``heuristics`` must
        match the checkpoint. ``config.json`` must agree with the configuration the checkpoint records (else a
        :class:`~ebeac.runio.CheckpointError` names the keys); a missing or corrupt ``config.json`` is rebuilt
        from the checkpoint."""
        run_dir = Path(run_dir)
        if not run_dir.is_dir():
            raise runio.CheckpointError(f"{run_dir}: not a run directory (--resume takes the run's folder)")
        path = run_dir / "checkpoints" / runio.STATE_FILE
        try:
            data = runio.read_config(run_dir)
        except runio.CheckpointError:
            data = None
        if not path.is_file():
            runio.read_config(run_dir)  # says what is wrong with the folder, if anything
            raise runio.CheckpointError(f"{run_dir}: no checkpoint {path} to resume from")
        state = runio.load_checkpoint(path)
        saved = state.get("config")
        if data is None:
            if not isinstance(saved, dict):
                runio.read_config(run_dir)  # raises: config.json unusable and the checkpoint has no copy
            log.warning(
                "%s: config.json missing or corrupt; using the configuration recorded in the checkpoint", run_dir
            )
            data = dict(saved)
        overrides = dict(overrides or {})
        allowed = {"total_steps", "device", "progress", "tensorboard", "algo", "env_id", "heuristics"}
        bad = sorted(set(overrides) - allowed)
        if bad:
            raise runio.UserInputError(
                f"cannot change {', '.join(bad)} when resuming; allowed: {', '.join(sorted(allowed))}"
            )
        if isinstance(saved, dict):
            _check_same_config(data, saved, ignore=allowed | {"run_dir"}, where=run_dir)
        data.update(overrides)
        data["run_dir"] = str(run_dir)
        try:
            config = TrainConfig.from_dict(data)
        except (TypeError, ValueError) as exc:
            raise runio.CheckpointError(f"{run_dir}/config.json: {exc}") from None
        runio.check_compatible(state["meta"], str(config.algo), str(config.env_id), config.effective_heuristics, path)
        done = int(state["meta"].get("env_steps", 0))
        if isinstance(config.total_steps, int) and config.total_steps < done:
            raise runio.UserInputError(
                f"{run_dir}: the checkpoint is at env step {done}; --total-steps must be >= {done}, got "
                f"{config.total_steps}"
            )
        return cls(config, on_update=on_update, _state=state, _lock=_lock)

    def _meta(self) -> dict[str, Any]:
        return {
            "algo": self.config.algo,
            "env_id": self.config.env_id,
            "heuristics": self.config.effective_heuristics,
            "state_dim": self.state_dim,
            "heuristic_dim": self.heuristic_dim,
            "action_low": self.action_low.tolist(),
            "action_high": self.action_high.tolist(),
            "env_steps": self.counters["env_steps"],
            "torch": str(torch.__version__),
        }

    def _save(self) -> None:
        ckpt = self.run_dir / "checkpoints"
        meta, config = self._meta(), self.config.to_dict()
        full = self.agent.full_state_dict()
        state = {
            "format": runio.CHECKPOINT_FORMAT,
            "meta": meta,
            "config": config,
            "agent": full,
            "buffer": self.buffer.state_dict(),
            "trainer": {
                "counters": dict(self.counters),
                "owed_updates": self.owed_updates,
                "recent": list(self.recent),
                "metrics": list(self.metrics.rows) if self.metrics is not None else [],
                "segment_tally": self.tally.state_dict() if self.tally.steps else None,
            },
            "rng": {
                "numpy": self.rng.bit_generator.state,
                "torch": torch.get_rng_state(),
                "cuda": torch.cuda.get_rng_state_all() if self.device.type == "cuda" else [],
            },
        }
        agent_only = {
            "format": runio.CHECKPOINT_FORMAT,
            "meta": meta,
            "config": config,
            "agent": {"modules": full["modules"]},
        }
        # agent.pt first: a kill between the two leaves state.pt behind (that segment is redone), never ahead.
        runio.save_checkpoint(ckpt / runio.AGENT_FILE, agent_only)
        runio.save_checkpoint(ckpt / runio.STATE_FILE, state)

    def _load_state(self, state: dict) -> None:
        try:
            self.agent.load_full_state_dict(state["agent"])
            self.buffer.load_state_dict(state["buffer"])
            self.counters.update(state["trainer"]["counters"])
            self.owed_updates = float(state["trainer"]["owed_updates"])
            self.recent.extend(tuple(x) for x in state["trainer"]["recent"])
            self.tally = SegmentTally.from_state(state["trainer"].get("segment_tally"), self.device)
            rows = state["trainer"].get("metrics")  # absent in checkpoints written before it was recorded
            self.metric_rows = [dict(r) for r in rows] if rows is not None else None
            self.rng.bit_generator.state = state["rng"]["numpy"]
            torch.set_rng_state(state["rng"]["torch"])
            if self.device.type == "cuda" and state["rng"]["cuda"]:
                torch.cuda.set_rng_state_all(state["rng"]["cuda"])
        except (KeyError, RuntimeError, ValueError, TypeError) as exc:
            raise runio.CheckpointError(f"{self.run_dir}: checkpoint does not match this run ({exc})") from None

    # ------------------------------------------------------------------------------------------- loop
    def train(self) -> dict[str, float]:
        """Run until ``total_steps``; returns the last metrics row. Closes the envs."""
        from torch.utils.tensorboard import SummaryWriter
        from tqdm.auto import tqdm

        cfg, c = self.config, self.counters
        writer = bar = None
        row: dict[str, float] = {}
        try:
            # On resume, drop events written after the checkpoint (steps > its env step; the episode that ended
            # exactly at the checkpoint's step was logged before it and stays).
            if cfg.tensorboard:
                writer = SummaryWriter(str(self.run_dir), purge_step=c["env_steps"] + 1 if self.resumed else None)
            metrics_path = self.run_dir / "metrics.csv"
            rows = self.metric_rows
            if self.resumed and rows is None:
                rows = runio.recover_metrics(metrics_path, c["env_steps"])
            metrics = self.metrics = runio.MetricsCSV(metrics_path, rows=rows if self.resumed else None)
            bar = tqdm(
                total=cfg.total_steps, initial=c["env_steps"], unit="step", disable=not cfg.progress,
                dynamic_ncols=True,
            )  # fmt: skip
            if self.resumed and c["env_steps"] >= cfg.total_steps:
                # Nothing left to train: make agent.pt and the records match the checkpoint, report its last row.
                self._save()
                row = _parse_row(metrics.rows[-1]) if metrics.rows else {}
            with self.stop:
                row = self._loop(metrics, bar, writer) or row
        finally:
            if bar is not None:
                bar.close()
            if writer is not None:
                writer.close()
            self.close()
        return row

    def _loop(self, metrics: runio.MetricsCSV, bar, writer) -> dict[str, float]:
        """Segments until ``total_steps`` (or a stop request: :class:`~ebeac.interrupt.Interrupted` after a
        checkpoint at the step it stopped at); returns the last metrics row."""
        cfg, c = self.config, self.counters
        row: dict[str, float] = {}
        while c["env_steps"] < cfg.total_steps:
            boundary = min((c["env_steps"] // cfg.eval_every + 1) * cfg.eval_every, cfg.total_steps)
            t0 = time.perf_counter()
            self._run_segment(boundary, bar, writer)
            self._check_finite()
            tally = self.tally
            if c["env_steps"] < boundary:  # a stop request: checkpoint here, mid-segment
                part = time.perf_counter() - t0
                tally.wall_s += part
                c["wall_s"] += part
                self._save()
                raise Interrupted(self.stop.signum or 2, c["env_steps"], self.run_dir)
            seg_wall = tally.wall_s + time.perf_counter() - t0
            row = self._evaluate(tally, seg_wall)
            self.tally = SegmentTally()
            c["segment"] += 1
            c["wall_s"] += time.perf_counter() - t0
            row["wall_s"] = c["wall_s"]
            metrics.write(row)
            if writer is not None:
                for key, value in row.items():
                    if key not in ("env_steps",) and isinstance(value, float | int) and math.isfinite(value):
                        writer.add_scalar(_tb_tag(key), value, c["env_steps"])
                writer.flush()
            self._save()
            log.info(
                "env_steps=%d headline success=%.2f return=%.2f",
                c["env_steps"],
                row.get("eval_headline_success", math.nan),
                row.get("eval_headline_return", math.nan),
            )
            if self.stop.requested and c["env_steps"] < cfg.total_steps:  # it came during the evaluation
                raise Interrupted(self.stop.signum or 2, c["env_steps"], self.run_dir)
        return row

    def __enter__(self) -> Trainer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        try:
            self._close_envs()
        finally:
            lock = getattr(self, "lock", None)
            if lock is not None and getattr(self, "_owns_lock", True):
                lock.release()

    def _close_envs(self) -> None:
        if self.envs is not None:
            self.envs.close()
        if self.pool is not None:
            self.pool.close()
            self.pool = None
        if self.eval_env is not None:
            self.eval_env.close()
            self.eval_env = None
        if self.record_env is not None:
            self.record_env.close()
            self.record_env = None

    def _segment_seed(self) -> int:
        return int(np.random.SeedSequence(self._segment_seed_words()).generate_state(1)[0])

    def _segment_seed_words(self) -> list[int]:
        """(seed, segment), and the env step too where the segment resumes after an interrupt: its episodes start
        afresh there (the episode in progress at the interrupt was cut, as at a segment boundary)."""
        words = [self.config.seed, self.counters["segment"]]
        return words + [self.counters["env_steps"]] if self.tally.steps else words

    def _run_segment(self, boundary: int, bar, writer) -> None:
        """Collect (and learn) until ``env_steps >= boundary`` or a stop request, adding to :attr:`tally`."""
        if self.pool is not None:
            return self._run_segment_collectors(boundary, bar, writer)
        cfg, c, agent, n, tally = self.config, self.counters, self.agent, self.config.num_envs, self.tally
        use_m, skills = uses_heuristics(cfg.algo), (cfg.skills if uses_skills(cfg.algo) else 0)
        obs, _ = self.envs.reset(seed=self._segment_seed())
        s, z = split_obs(obs, batched=True)
        skill = self.rng.integers(0, skills, size=n) if skills else np.zeros(n, np.int64)
        ep_return, ep_len = np.zeros(n), np.zeros(n, np.int64)
        pending = 0
        last_check = time.perf_counter()
        while c["env_steps"] < boundary and not self.stop.requested:
            m = (self.rng.random(n) < cfg.epsilon).astype(np.int64) if use_m else np.zeros(n, np.int64)
            if c["env_steps"] < cfg.learning_starts:
                action = self.rng.uniform(self.action_low, self.action_high, size=(n, self.action_low.size))
            else:
                to = lambda x: torch.from_numpy(x).to(self.device)  # noqa: E731
                action = agent.act(to(s), to(z), to(skill) if skills else None, to(m)).cpu().numpy()
            action = action.astype(np.float32)
            if cfg.overlap:
                self.envs.step_async(action)
                self._updates(pending)
                pending = 0
                next_obs, reward, terminated, truncated, infos = self.envs.step_wait()
            else:
                next_obs, reward, terminated, truncated, infos = self.envs.step(action)
            done = np.logical_or(terminated, truncated)
            next_s, next_z = final_next_obs(next_obs, infos, done)
            agent.update_obs_stats(s, z)
            self.buffer.add(
                m=m, s=s, z=z, a=action, r=reward, next_s=next_s, next_z=next_z, terminated=terminated, skill=skill
            )
            ep_return += reward
            ep_len += 1
            for i in np.flatnonzero(done):
                success = episode_success(infos.get("final_info", {}), i)
                tally.add_episode(float(ep_return[i]), success)
                self.recent.append((float(ep_return[i]), success))
                c["episodes"] += 1
                if writer is not None:
                    writer.add_scalar("charts/episodic_return", ep_return[i], c["env_steps"] + n)
                ep_return[i], ep_len[i] = 0.0, 0
                if skills:
                    skill[i] = self.rng.integers(0, skills)
            s, z = split_obs(next_obs, batched=True)
            c["env_steps"] += n
            tally.steps += n
            tally.m_total += int(m.sum())
            if c["env_steps"] >= cfg.learning_starts:
                self.owed_updates += cfg.utd * n
                pending = int(self.owed_updates)
                self.owed_updates -= pending
                if not cfg.overlap:
                    self._updates(pending)
                    pending = 0
            bar.update(n)
            last_check = self._heartbeat(bar, last_check)
        self._updates(pending)  # overlap: the last step's updates (no step left to hide them)

    def _run_segment_collectors(self, boundary: int, bar, writer) -> None:
        """:meth:`_run_segment` with collector processes: round r's chunks are collected with the weights held
        before the updates owed for round r − 1, which the learner does while the collectors step. A stop request
        takes effect at the end of a round (the collectors finish the chunk they are collecting)."""
        cfg, c, pool, tally = self.config, self.counters, self.pool, self.tally
        assert pool is not None
        w = pool.size
        seeds = np.random.SeedSequence([*self._segment_seed_words(), 1]).generate_state(w)
        pool.reset([int(x) for x in seeds])
        last_check = time.perf_counter()

        def request() -> int:
            per = min(cfg.collect_chunk, -(-(boundary - c["env_steps"]) // w))
            n_random = int(np.clip(-(-(cfg.learning_starts - c["env_steps"]) // w), 0, per))
            pool.send(per, n_random, actor_weights(self.agent))
            return per

        per = request()
        while True:
            chunks = pool.receive()
            before = c["env_steps"]
            for chunk in chunks:
                self.agent.update_obs_stats(chunk["s"], chunk["z"])
                self.buffer.add(**{k: chunk[k] for k in FIELDS})
                tally.m_total += int(chunk["m"].sum())
                for j, ep_return, success in chunk["episodes"]:
                    tally.add_episode(ep_return, success)
                    self.recent.append((ep_return, success))
                    c["episodes"] += 1
                    if writer is not None:
                        writer.add_scalar("charts/episodic_return", ep_return, before + w * (j + 1))
            c["env_steps"] += w * per
            tally.steps += w * per
            bar.update(w * per)
            # As in sequential collection: utd updates owed per env step counted from env_steps = learning_starts.
            self.owed_updates += cfg.utd * max(0, c["env_steps"] - max(before, cfg.learning_starts - 1))
            pending = int(self.owed_updates)
            self.owed_updates -= pending
            done = c["env_steps"] >= boundary or self.stop.requested
            if not done:
                per = request()  # the collectors step while the learner does this round's updates
            self._updates(pending)
            last_check = self._heartbeat(bar, last_check)
            if done:
                break

    def _heartbeat(self, bar, last_check: float) -> float:
        """Every 2 s: stop on a non-finite loss and show the recent episodes on the progress bar."""
        now = time.perf_counter()
        if now - last_check <= 2.0:
            return last_check
        self._check_finite()
        if self.recent:
            rets, succ = zip(*self.recent, strict=True)
            bar.set_postfix(ret=f"{np.mean(rets):.1f}", succ=f"{_nanmean(succ):.2f}", refresh=False)
        return now

    def _updates(self, k: int) -> None:
        """``k`` gradient steps; their diagnostics are added into :attr:`tally`."""
        c, cfg = self.counters, self.config
        for _ in range(k):
            info = self.agent.update(self.buffer.sample(cfg.batch_size, self.device))
            self.tally.add_update(info)
            if self.on_update is not None:
                self.on_update(c["updates"], info)
            c["updates"] += 1

    def _record_first_episode(self) -> None:
        """Replay (and video) of the headline policy's first evaluation episode (same seed, so the same episode)."""
        cfg = self.config
        replay, video = cfg.replays, cfg.eval_video
        if not (replay or video) or not cfg.env_id.startswith("drake_env/"):
            return
        from ebeac.recording import VideoWriter, record_episode

        if self.record_env is None:
            render_mode = "rgb_array" if video else None
            self.record_env = make_env(cfg.env_id, cfg.effective_heuristics, render_mode=render_mode, record=replay)
        c, head = self.counters, HEADLINE_POLICY[cfg.algo]
        steps = c["env_steps"]
        replay_path = _record_path(self.run_dir / "replays", steps, ".html", cfg.replay_keep) if replay else None
        writer = VideoWriter() if video else None
        self.agent.eval()
        record_episode(
            self.record_env,
            lambda o: self.policy.act(o, True, head, 0),
            cfg.seed + cfg.eval_seed_offset,
            writer,
            replay_path,
        )
        self.agent.train()
        if writer is not None:
            writer.save(_record_path(self.run_dir / "videos", steps, ".mp4", 0))

    def _check_finite(self) -> None:
        if bool(self.agent.nonfinite):
            c = self.counters
            ckpt = self.run_dir / "checkpoints" / runio.STATE_FILE
            where = (
                f"the last good checkpoint {ckpt} is intact"
                if ckpt.is_file()
                else "no checkpoint was written (it happens before the first evaluation)"
            )
            raise NonFiniteLossError(
                f"non-finite loss by env step {c['env_steps']} (update {c['updates']}); training stopped; {where}"
            )

    def _evaluate(self, seg: SegmentTally, seg_wall: float) -> dict[str, float]:
        cfg, c = self.config, self.counters
        row: dict[str, float] = {
            "env_steps": c["env_steps"],
            "episodes": c["episodes"],
            "updates": c["updates"],
            "wall_s": 0.0,
        }
        row["env_steps_per_s"] = seg.steps / seg_wall if seg_wall > 0 else math.nan
        row["updates_per_s"] = seg.updates / seg_wall if seg_wall > 0 else math.nan
        row["train_return"] = float(np.mean(seg.returns)) if seg.returns else math.nan
        row["train_success"] = _nanmean(seg.successes)
        row["pi_z_fraction"] = seg.m_total / seg.steps if seg.steps else math.nan
        if cfg.eval_episodes > 0:
            if self.eval_env is None:
                self.eval_env = make_env(cfg.env_id, cfg.effective_heuristics)
            self.agent.eval()
            results = evaluate_policy(self.policy, self.eval_env, cfg.eval_episodes, cfg.seed + cfg.eval_seed_offset)
            self.agent.train()
            row.update(summarise(results, self.agent.policies, self.agent.n_skills, cfg.algo))
            self._record_first_episode()
        w = self.agent.log_w.detach().exp().cpu().tolist()
        row["w_s"], row["w_z"] = w[0], (w[1] if len(w) > 1 else math.nan)
        means = seg.means()
        for key in self.agent.info_keys():
            if key not in ("w_s", "w_z"):
                row[key] = means.get(key, math.nan)
        return row


def _record_path(folder: Path, env_steps: int, suffix: str, keep: int) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    if keep > 0:
        old = sorted(folder.glob(f"step_*{suffix}"))
        for stale in old[: max(0, len(old) - keep + 1)]:
            stale.unlink()
    return folder / f"step_{env_steps:09d}{suffix}"


def _nanmean(values) -> float:
    """Mean ignoring nan (envs without ``is_success``); nan for no finite value, without numpy's warning."""
    arr = np.asarray(values, dtype=float)
    arr = arr[~np.isnan(arr)]
    return float(arr.mean()) if arr.size else math.nan


def _tb_tag(key: str) -> str:
    if key.startswith("eval_"):
        return "eval/" + key[5:]
    if "loss" in key:
        return "losses/" + key
    return "charts/" + key


def _check_same_config(current: dict[str, Any], saved: dict[str, Any], ignore: set[str], where: Path) -> None:
    """Raise :class:`~ebeac.runio.CheckpointError` if ``config.json`` and the checkpoint's config differ outside
    ``ignore`` (:func:`ebeac.config.config_differences`)."""
    try:
        diffs = config_differences(current, saved, ignore)
    except (TypeError, ValueError) as exc:
        raise runio.CheckpointError(f"{where}: unreadable configuration ({exc})") from None
    if diffs:
        raise runio.CheckpointError(
            f"{where}/config.json differs from the configuration its checkpoint was trained with: "
            f"{describe_differences(diffs, 'checkpoint')}; restore it, or start a new run"
        )


def _parse_row(row: dict[str, str]) -> dict[str, float]:
    """A metrics row read back as numbers (as :meth:`Trainer.train` returns it); unparsable fields are left out."""
    out: dict[str, float] = {}
    for key, text in row.items():
        try:
            value = float(text)
        except (TypeError, ValueError):
            continue
        out[key] = int(value) if key in ("env_steps", "episodes", "updates") and value.is_integer() else value
    return out
