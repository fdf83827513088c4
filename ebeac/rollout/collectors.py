"""Collector processes: each runs its own env and a copy of the policies, and collects chunks of transitions.

This is how collection scales over cores (``TrainConfig.collectors``): instead of a round trip to an env worker
at every step (``AsyncVectorEnv``, about 1 ms per step on the reference VM), the learner sends each collector the
current actor weights once per chunk of ``collect_chunk`` steps and gets the chunk's transitions back in one
message, and it does the gradient steps owed for the previous chunk while the collectors step.

Everything random in a collector (ε-draws of m, DIAYN skills, warm-up actions, policy noise, env resets) comes
from its own generators, seeded by the trainer at the start of each training segment, so a run with collectors
is deterministic and exactly resumable like one without.
"""

from __future__ import annotations

import multiprocessing as mp
import traceback
from multiprocessing.connection import Connection
from typing import Any

import numpy as np
import torch

from ebeac.algos.learner import make_learner
from ebeac.config import TrainConfig
from ebeac.interrupt import ignore_stop_signals
from ebeac.rollout.behaviour import Behaviour
from ebeac.rollout.envs import episode_success, make_env, obs_dims, split_obs
from ebeac.transitions import FIELDS


class CollectorError(RuntimeError):
    """A collector process failed; the message carries its traceback."""


class _Collector:
    """The state of one collector process (its env, its copy of the learner, its generators, the open episode)."""

    def __init__(self, config: TrainConfig) -> None:
        self.config = config
        self.env = make_env(config.env_id, config.effective_heuristics)
        state_dim, heuristic_dim = obs_dims(self.env.observation_space)
        space = self.env.action_space
        self.low, self.high = space.low.astype(np.float32), space.high.astype(np.float32)
        self.learner = make_learner(config, state_dim, heuristic_dim, self.low, self.high)
        self.learner.requires_grad_(False)
        self.behaviour: Behaviour | None = None

    def reset(self, seed: int) -> None:
        torch.manual_seed(seed)  # this process's own generator: the policy noise of Learner.act
        self.behaviour = Behaviour(self.config, 1, self.low, self.high, np.random.default_rng(seed), "cpu")
        obs, _ = self.env.reset(seed=int(seed) % 2**31)
        self.behaviour.start(*split_obs(obs, batched=False))

    def collect(self, n: int, n_random: int, weights: dict[str, np.ndarray]) -> dict[str, Any]:
        """``n`` steps (the first ``n_random`` of the warm-up) acting with ``weights``; the transitions (one row per
        step, :data:`ebeac.transitions.FIELDS`) and ``episodes``: ``[(step index in chunk, return, success)]``."""
        self.learner.load_acting_state(weights)
        behaviour = self.behaviour
        assert behaviour is not None, "reset before collect"
        chunks: list[dict[str, np.ndarray]] = []
        episodes: list[tuple[int, float, float]] = []
        for j in range(n):
            action, m = behaviour.choose(self.learner, warmup=j < n_random)
            obs, reward, terminated, truncated, info = self.env.step(action[0])
            next_s, next_z = split_obs(obs, batched=False)
            s, z = next_s, next_z
            done = terminated or truncated
            if done:
                s, z = split_obs(self.env.reset()[0], batched=False)
            reward_1 = np.array([reward], dtype=np.float64)
            rows, ended = behaviour.record(action, m, reward_1, next_s, next_z, [terminated], [done], s, z)
            chunks.append(rows)
            episodes += [(j, ret, episode_success(info)) for _, ret in ended]
        data: dict[str, Any] = {k: np.concatenate([c[k] for c in chunks]) for k in FIELDS}
        data["episodes"] = episodes
        return data

    def close(self) -> None:
        self.env.close()


def _serve(conn: Connection, config_dict: dict[str, Any], trainer_end: Connection | None = None) -> None:
    collector = None
    ignore_stop_signals()  # the trainer decides when to stop (ebeac.interrupt); it closes the pipe
    if trainer_end is not None:
        # The fork copied the trainer's end of this pipe: close it here, so that the pipe reaches EOF (and this
        # process exits) when the trainer dies without closing it (kill -9, a forced Ray cancel).
        trainer_end.close()
    try:
        torch.set_num_threads(1)
        config = TrainConfig.from_dict(config_dict)
        torch.set_float32_matmul_precision(config.matmul_precision)
        collector = _Collector(config)
        conn.send(("ok", None))
        while True:
            command, args = conn.recv()
            if command == "reset":
                collector.reset(*args)
                conn.send(("ok", None))
            elif command == "collect":
                conn.send(("ok", collector.collect(*args)))
            else:
                break
    except (KeyboardInterrupt, EOFError, BrokenPipeError):
        pass
    except BaseException:  # report anything else to the trainer, which raises it
        try:
            conn.send(("error", traceback.format_exc()))
        except (BrokenPipeError, OSError):
            pass
    finally:
        if collector is not None:
            collector.close()
        conn.close()


class CollectorPool:
    """``n`` collector processes for one run. ``reset(seeds)``, then ``send(...)`` / ``receive()`` per chunk.

    Args:
        config: the run's configuration (env, heuristics, algorithm, network sizes, ε, skills, precision).
        n: number of processes (one env each).
    """

    def __init__(self, config: TrainConfig, n: int) -> None:
        ctx = mp.get_context("fork")  # like gymnasium's AsyncVectorEnv: test-registered envs stay visible
        self.conns: list[Connection] = []
        self.procs = []
        try:
            for _ in range(n):
                parent, child = ctx.Pipe()
                proc = ctx.Process(target=_serve, args=(child, config.to_dict(), parent), daemon=True)
                proc.start()
                child.close()
                self.conns.append(parent)
                self.procs.append(proc)
            self._gather()
        except BaseException:
            self.close()
            raise

    @property
    def size(self) -> int:
        return len(self.conns)

    def _gather(self) -> list[Any]:
        out = []
        for i, conn in enumerate(self.conns):
            try:
                status, value = conn.recv()
            except EOFError:
                code = self.procs[i].exitcode
                raise CollectorError(f"collector {i} exited unexpectedly (exit code {code})") from None
            if status == "error":
                raise CollectorError(f"collector {i} failed:\n{value}")
            out.append(value)
        return out

    def reset(self, seeds: list[int]) -> None:
        """Start new episodes; collector i draws everything from ``seeds[i]`` until the next reset."""
        for conn, seed in zip(self.conns, seeds, strict=True):
            conn.send(("reset", (int(seed),)))
        self._gather()

    def send(self, n: int, n_random: int, weights: dict[str, np.ndarray]) -> None:
        """Ask every collector for ``n`` steps (the first ``n_random`` with uniform random actions) acting with
        ``weights`` (the learner's ``acting_state()``); returns at once."""
        for conn in self.conns:
            conn.send(("collect", (n, n_random, weights)))

    def receive(self) -> list[dict[str, Any]]:
        """The chunks asked for by the last :meth:`send`, in collector order (blocks until all have arrived)."""
        return self._gather()

    def close(self) -> None:
        for conn in self.conns:
            try:
                conn.send(("close", None))
            except (BrokenPipeError, OSError):
                pass
        for proc in self.procs:
            proc.join(timeout=5)
            if proc.is_alive():
                proc.kill()
                proc.join()
        for conn in self.conns:
            conn.close()
        self.conns, self.procs = [], []
