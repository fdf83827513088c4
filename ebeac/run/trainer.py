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
import logging
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ebeac import checkpoint as checkpoint_module
from ebeac import files, machine
from ebeac.algos.learner import make_learner
from ebeac.config import TrainConfig
from ebeac.errors import CheckpointError, UserInputError
from ebeac.eval.policy import Policy
from ebeac.interrupt import STOP_FILE, Interrupted, StopRequest, stop_file_asks
from ebeac.rollout.behaviour import Behaviour
from ebeac.rollout.buffer import ReplayBuffer
from ebeac.rollout.collectors import CollectorPool
from ebeac.rollout.envs import (
    EnvSpecError,
    check_env_pair,
    episode_success,
    final_next_obs,
    make_vector_env,
    obs_dims,
    parse_heuristics,
    split_obs,
)
from ebeac.run.evaluation import SegmentEvaluation, segment_row
from ebeac.run.logs import RunLog, parse_row
from ebeac.run.numerics import Heartbeat, NonFiniteLossError, check_finite
from ebeac.run.resume import resume_config
from ebeac.run.rundir import RunDirLock, check_new_run_dir, claim_new_dir, default_run_dir
from ebeac.run.tally import SegmentTally
from ebeac.torch_setup import resolve_device, set_training_numerics
from ebeac.transitions import FIELDS

log = logging.getLogger("ebeac.train")  # the name its log lines have always had

UpdateHook = Callable[[int, dict[str, torch.Tensor]], None]

__all__ = ["NonFiniteLossError", "Trainer", "UpdateHook"]


class Trainer:
    """Trains one learner: collect → update → evaluate → log → save. ``Trainer(config).train()`` or
    ``Trainer.resume(run_dir).train()``.

    Args:
        config: the run configuration (validated here; ``run_dir`` None picks
            :func:`~ebeac.run.rundir.default_run_dir`).
        on_update: optional ``hook(update_index, info)`` after every gradient step (tests, custom logging).
        lock: a lock the caller already holds on ``run_dir`` (a sweep's trial); it stays the caller's to release.
        checkpoint: the ``state.pt`` payload to continue from (:meth:`resume` reads it).
    """

    def __init__(
        self,
        config: TrainConfig,
        on_update: UpdateHook | None = None,
        *,
        lock: RunDirLock | None = None,
        checkpoint: dict | None = None,
    ) -> None:
        try:
            config.validate()
        except ValueError as exc:
            raise UserInputError(str(exc)) from None
        self.config, self.on_update, self.spec = config, on_update, config.spec
        self.device = resolve_device(config.device)
        set_training_numerics(config)
        self.heuristic_names = parse_heuristics(config.effective_heuristics)
        # Before any run directory exists: an env/algorithm pair that cannot work is one line (exit status 2).
        check_env_pair(config.env_id, config.effective_heuristics, config.algo, self.spec.needs_z)
        if config.run_dir:
            self.run_dir = Path(config.run_dir)
            if self.run_dir.exists() and not self.run_dir.is_dir():
                raise UserInputError(f"--run-dir {self.run_dir} is a file; give a folder")
        else:
            self.run_dir = claim_new_dir(default_run_dir(config))
        config.run_dir = str(self.run_dir)
        if checkpoint is None and lock is None and self.run_dir.is_dir():
            check_new_run_dir(self.run_dir)  # before its lock: a refused folder gets no .lock file either
        self.lock, self._owns_lock = (lock, False) if lock is not None else (RunDirLock(self.run_dir), True)
        self.envs = None
        self.pool: CollectorPool | None = None
        self.evaluation = SegmentEvaluation(config, self.run_dir)
        try:
            if checkpoint is None:
                check_new_run_dir(self.run_dir)  # a run there (with or without its checkpoint) is not overwritten
            torch.manual_seed(config.seed)
            self.rng = np.random.default_rng(config.seed)
            asynchronous = (config.num_envs > 1 or config.overlap) and not config.collectors
            self.envs = make_vector_env(config.env_id, config.effective_heuristics, config.num_envs, asynchronous)
            if config.collectors:  # forked before the learner's networks exist
                self.pool = CollectorPool(config, config.collectors)
            self._build(checkpoint)
        except BaseException:
            self.close()
            raise

    def _build(self, state: dict | None) -> None:
        config = self.config
        self.state_dim, self.heuristic_dim = obs_dims(self.envs.single_observation_space)
        if self.spec.needs_z and self.heuristic_dim == 0:
            raise EnvSpecError(f"{config.env_id} with heuristics {config.heuristics!r} gives no heuristic features z")
        space = self.envs.single_action_space
        self.action_low, self.action_high = space.low.astype(np.float32), space.high.astype(np.float32)
        self.agent = make_learner(config, self.state_dim, self.heuristic_dim, self.action_low, self.action_high)
        self.agent.to(self.device)
        self.buffer = ReplayBuffer(config.buffer_size, self.state_dim, self.heuristic_dim, space.shape[0], config.seed)
        self.policy = Policy(self.agent, self.device)
        self.counters: dict[str, Any] = {"env_steps": 0, "episodes": 0, "updates": 0, "segment": 0, "wall_s": 0.0}
        self.owed_updates = 0.0
        self.recent: collections.deque[tuple[float, float]] = collections.deque(maxlen=20)
        self.tally = SegmentTally()  # the segment in progress (non-empty after a resume from an interrupt)
        self.stop = StopRequest()
        self.metric_rows: list[dict[str, str]] | None = None  # a resumed run's metrics rows (from its checkpoint)
        self.log: RunLog | None = None
        self.resumed = state is not None
        if state is not None:
            self._load_state(state)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        files.write_json(self.run_dir / "config.json", config.to_dict())

    @classmethod
    def resume(
        cls,
        run_dir: str | Path,
        overrides: dict[str, Any] | None = None,
        on_update: UpdateHook | None = None,
        lock: RunDirLock | None = None,
    ) -> Trainer:
        """Continue a run from ``checkpoints/state.pt`` (:func:`ebeac.run.resume.resume_config` says which
        ``overrides`` are allowed)."""
        config, state = resume_config(run_dir, overrides)
        return cls(config, on_update=on_update, lock=lock, checkpoint=state)

    # ------------------------------------------------------------------------------------------- checkpoint
    def _save(self) -> None:
        trainer = {
            "counters": dict(self.counters),
            "owed_updates": self.owed_updates,
            "recent": list(self.recent),
            "metrics": list(self.log.rows) if self.log is not None else [],
            "segment_tally": self.tally.state_dict() if self.tally.steps else None,
        }
        rng = checkpoint_module.rng_state(self.rng, self.device)
        extra = {"buffer": self.buffer.state_dict(), "trainer": trainer, "rng": rng}
        meta = checkpoint_module.run_meta(self.config, self.state_dim, self.heuristic_dim, self.action_low,
                                          self.action_high, self.counters["env_steps"])  # fmt: skip
        folder = self.run_dir / "checkpoints"
        checkpoint_module.write_run_checkpoint(folder, meta, self.config.to_dict(), self.agent.full_state_dict(), extra)

    def _load_state(self, state: dict) -> None:
        try:
            self.agent.load_full_state_dict(state["agent"])
            self.buffer.load_state_dict(state["buffer"])
            trainer = state["trainer"]
            self.counters.update(trainer["counters"])
            self.owed_updates = float(trainer["owed_updates"])
            self.recent.extend(tuple(x) for x in trainer["recent"])
            self.tally = SegmentTally.from_state(trainer.get("segment_tally"), self.device)
            rows = trainer.get("metrics")  # absent in checkpoints written before it was recorded
            self.metric_rows = [dict(r) for r in rows] if rows is not None else None
            checkpoint_module.restore_rng(state["rng"], self.rng, self.device)
        except (KeyError, RuntimeError, ValueError, TypeError) as exc:
            raise CheckpointError(f"{self.run_dir}: checkpoint does not match this run ({exc})") from None

    # ------------------------------------------------------------------------------------------- loop
    def train(self) -> dict[str, float]:
        """Run until ``total_steps``; returns the last metrics row. Closes the envs."""
        cfg, c = self.config, self.counters
        row: dict[str, float] = {}
        try:
            with self.stop:  # a signal from here on is a stop request (a no-op if the caller entered it already)
                self.log = RunLog(self.run_dir, cfg.total_steps, c["env_steps"], self.resumed, self.metric_rows,
                                  cfg.tensorboard, cfg.progress)  # fmt: skip
                machine.record_start(self.run_dir, c["env_steps"])  # which CPU trained which steps
                if self.resumed and c["env_steps"] >= cfg.total_steps:
                    # Nothing left to train: make agent.pt and the records match the checkpoint, report its last row.
                    self._save()
                    row = parse_row(self.log.rows[-1]) if self.log.rows else {}
                row = self._loop() or row
        finally:
            if self.log is not None:
                self.log.close()
            self.close()
            (self.run_dir / STOP_FILE).unlink(missing_ok=True)  # stopped or finished: a stop request is used up
        return row

    def _loop(self) -> dict[str, float]:
        """Segments until ``total_steps`` (or a stop request: :class:`~ebeac.interrupt.Interrupted` after a
        checkpoint at the step it stopped at); returns the last metrics row."""
        cfg, c = self.config, self.counters
        row: dict[str, float] = {}
        while c["env_steps"] < cfg.total_steps:
            boundary = min((c["env_steps"] // cfg.eval_every + 1) * cfg.eval_every, cfg.total_steps)
            t0 = time.perf_counter()
            if self.pool is not None:
                self._collect_with_pool(boundary)
            else:
                self._collect_in_process(boundary)
            self._check_finite()
            tally = self.tally
            if c["env_steps"] < boundary:  # a stop request: checkpoint here, mid-segment
                part = time.perf_counter() - t0
                tally.wall_s += part
                c["wall_s"] += part
                self._save()
                raise Interrupted(self.stop.signum or 2, c["env_steps"], self.run_dir)
            row = self._evaluate(tally, tally.wall_s + time.perf_counter() - t0)
            self.tally = SegmentTally()
            c["segment"] += 1
            c["wall_s"] += time.perf_counter() - t0
            row["wall_s"] = c["wall_s"]
            self.log.write_row(row)
            self._save()
            success, ret = row.get("eval_headline_success", np.nan), row.get("eval_headline_return", np.nan)
            log.info("env_steps=%d headline success=%.2f return=%.2f", c["env_steps"], success, ret)
            if self.stop.requested and c["env_steps"] < cfg.total_steps:  # it came during the evaluation
                raise Interrupted(self.stop.signum or 2, c["env_steps"], self.run_dir)
            if c["env_steps"] < cfg.total_steps and stop_file_asks(self.run_dir, c["env_steps"]):
                raise Interrupted(0, c["env_steps"], self.run_dir, at_checkpoint=True)
        return row

    def _segment_seed_words(self) -> list[int]:
        """(seed, segment), and the env step too where the segment resumes after an interrupt: its episodes start
        afresh there (the episode in progress at the interrupt was cut, as at a segment boundary)."""
        words = [self.config.seed, self.counters["segment"]]
        return words + [self.counters["env_steps"]] if self.tally.steps else words

    def _collect_in_process(self, boundary: int) -> None:
        """Collect (and learn) with the vector env until ``env_steps >= boundary`` or a stop request. With
        ``overlap``, the envs step (``step_async``) while the learner does the updates owed for the previous step."""
        cfg, c, n = self.config, self.counters, self.config.num_envs
        obs, _ = self.envs.reset(seed=int(np.random.SeedSequence(self._segment_seed_words()).generate_state(1)[0]))
        behaviour = Behaviour(cfg, n, self.action_low, self.action_high, self.rng, self.device)
        behaviour.start(*split_obs(obs, batched=True))
        pending, heartbeat = 0, Heartbeat()
        while c["env_steps"] < boundary and not self.stop.requested:
            action, m = behaviour.choose(self.agent, warmup=c["env_steps"] < cfg.learning_starts)
            if cfg.overlap:
                self.envs.step_async(action)
                self._updates(pending)
                pending = 0
                next_obs, reward, terminated, truncated, infos = self.envs.step_wait()
            else:
                next_obs, reward, terminated, truncated, infos = self.envs.step(action)
            done = np.logical_or(terminated, truncated)
            next_s, next_z = final_next_obs(next_obs, infos, done)
            s, z = split_obs(next_obs, batched=True)
            rows, ended = behaviour.record(action, m, reward, next_s, next_z, terminated, done, s, z)
            self._store(rows)
            for i, ep_return in ended:
                self._episode(ep_return, episode_success(infos.get("final_info", {}), i), c["env_steps"] + n)
            c["env_steps"] += n
            self.tally.steps += n
            if c["env_steps"] >= cfg.learning_starts:
                self.owed_updates += cfg.utd * n
                pending = int(self.owed_updates)
                self.owed_updates -= pending
                if not cfg.overlap:
                    self._updates(pending)
                    pending = 0
            self._progress(n, heartbeat)
        self._updates(pending)  # overlap: the last step's updates (no step left to hide them)

    def _collect_with_pool(self, boundary: int) -> None:
        """Collect with collector processes: round r's chunks are collected with the weights held before the
        updates owed for round r − 1, which the learner does while the collectors step. A stop request takes
        effect at the end of a round (the collectors finish the chunk they are collecting)."""
        cfg, c, pool = self.config, self.counters, self.pool
        assert pool is not None
        w = pool.size
        pool.reset([int(x) for x in np.random.SeedSequence([*self._segment_seed_words(), 1]).generate_state(w)])
        heartbeat = Heartbeat()

        def request() -> int:
            per = min(cfg.collect_chunk, -(-(boundary - c["env_steps"]) // w))
            n_random = int(np.clip(-(-(cfg.learning_starts - c["env_steps"]) // w), 0, per))
            pool.send(per, n_random, self.agent.acting_state())
            return per

        per = request()
        while True:
            chunks = pool.receive()
            before = c["env_steps"]
            for chunk in chunks:
                self._store({k: chunk[k] for k in FIELDS})
                for j, ep_return, success in chunk["episodes"]:
                    self._episode(ep_return, success, before + w * (j + 1))
            c["env_steps"] += w * per
            self.tally.steps += w * per
            self.log.advance(w * per)
            # As in sequential collection: utd updates owed per env step counted from env_steps = learning_starts.
            self.owed_updates += cfg.utd * max(0, c["env_steps"] - max(before, cfg.learning_starts - 1))
            pending = int(self.owed_updates)
            self.owed_updates -= pending
            done = c["env_steps"] >= boundary or self.stop.requested
            if not done:
                per = request()  # the collectors step while the learner does this round's updates
            self._updates(pending)
            self._progress(0, heartbeat)
            if done:
                break

    def _store(self, rows: dict[str, np.ndarray]) -> None:
        """Collected transitions into the learner's normaliser and the replay buffer."""
        self.agent.observe(rows["s"], rows["z"])
        self.buffer.add(**rows)
        self.tally.m_total += int(rows["m"].sum())

    def _episode(self, ep_return: float, success: float, env_steps: int) -> None:
        """A finished training episode, logged at the env step it ended."""
        self.tally.add_episode(ep_return, success)
        self.recent.append((float(ep_return), success))
        self.counters["episodes"] += 1
        self.log.episode(ep_return, env_steps)

    def _progress(self, steps: int, heartbeat: Heartbeat) -> None:
        """The progress bar; every 2 s, the numerics check and the recent episodes on the bar."""
        self.log.advance(steps)
        if heartbeat.due():
            self._check_finite()
            self.log.show_recent(self.recent)

    def _updates(self, k: int) -> None:
        """``k`` gradient steps; their diagnostics are added into :attr:`tally`."""
        c, cfg = self.counters, self.config
        for _ in range(k):
            info = self.agent.update(self.buffer.sample(cfg.batch_size, self.device))
            self.tally.add_update(info)
            if self.on_update is not None:
                self.on_update(c["updates"], info)
            c["updates"] += 1

    def _check_finite(self) -> None:
        c = self.counters
        state = self.run_dir / "checkpoints" / checkpoint_module.STATE_FILE
        check_finite(self.agent.nonfinite, c["env_steps"], c["updates"], state)

    def _evaluate(self, seg: SegmentTally, seg_wall: float) -> dict[str, float]:
        """The segment's metrics row: training columns, evaluation, temperatures, mean update diagnostics."""
        row = segment_row(self.counters, seg, seg_wall)
        row.update(self.evaluation.evaluate(self.policy, self.counters["env_steps"]))
        row.update(self.agent.temperatures())
        means = seg.means()
        for key in self.agent.info_keys():
            if key not in ("w_s", "w_z"):
                row[key] = means.get(key, np.nan)
        return row

    # ------------------------------------------------------------------------------------------- closing
    def __enter__(self) -> Trainer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the training envs, the collectors and the evaluation envs, each even if one before it fails (the
        first failure is raised after), then release the run directory's lock."""
        errors: list[BaseException] = []
        for name in ("envs", "pool", "evaluation"):
            part = getattr(self, name, None)
            try:
                if part is not None:
                    part.close()
            except BaseException as exc:  # noqa: BLE001 - re-raised below, after the others are closed
                errors.append(exc)
        self.pool = None
        lock = getattr(self, "lock", None)
        if lock is not None and getattr(self, "_owns_lock", True):
            lock.release()
        if errors:
            raise errors[0]
