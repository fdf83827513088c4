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

from ebeac.agent import Agent
from ebeac.config import TrainConfig, uses_heuristics, uses_skills
from ebeac.envs import episode_success, make_env, obs_dims, split_obs
from ebeac.interrupt import ignore_stop_signals

FIELDS = ("m", "s", "z", "a", "r", "next_s", "next_z", "terminated", "skill")
"""The replay fields of a chunk (``ebeac.buffer.Batch``), each an array with one row per step."""


class CollectorError(RuntimeError):
    """A collector process failed; the message carries its traceback."""


def actor_weights(agent: Agent) -> dict[str, np.ndarray]:
    """What a collector needs to act like ``agent``: the actors and the observation normaliser, as numpy copies
    (numpy, not tensors: torch's pickler would move the learner's parameters into shared memory)."""
    state = agent.state_dict()
    keys = [k for k in state if k.startswith("actors.")] + ["obs_mean", "obs_std"]
    return {k: state[k].detach().cpu().numpy().copy() for k in keys}


class _Collector:
    """The state of one collector process (its env, its copy of the agent, its generators, the open episode)."""

    def __init__(self, config: TrainConfig) -> None:
        self.config = config
        self.env = make_env(config.env_id, config.effective_heuristics)
        state_dim, heuristic_dim = obs_dims(self.env.observation_space)
        space = self.env.action_space
        self.low, self.high = space.low.astype(np.float32), space.high.astype(np.float32)
        self.agent = Agent(config, state_dim, heuristic_dim, self.low, self.high)
        self.agent.requires_grad_(False)
        self.skills = config.skills if uses_skills(config.algo) else 0
        self.use_m = uses_heuristics(config.algo)

    def reset(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)
        torch.manual_seed(seed)  # this process's own generator: the policy noise of Agent.act
        obs, _ = self.env.reset(seed=int(seed) % 2**31)
        self.s, self.z = split_obs(obs, batched=False)
        self.skill = int(self.rng.integers(0, self.skills)) if self.skills else 0
        self.ep_return = 0.0

    def collect(self, n: int, n_random: int, weights: dict[str, np.ndarray]) -> dict[str, Any]:
        self.agent.load_state_dict({k: torch.from_numpy(v) for k, v in weights.items()}, strict=False)
        eps = float(self.config.epsilon or 0.0)
        rows: dict[str, list] = {k: [] for k in FIELDS}
        episodes: list[tuple[int, float, float]] = []  # (step index in chunk, return, success)
        skill_t = torch.zeros(1, dtype=torch.int64)
        for j in range(n):
            m = int(self.rng.random() < eps) if self.use_m else 0
            if j < n_random:
                action = self.rng.uniform(self.low, self.high).astype(np.float32)
            else:
                s, z = torch.from_numpy(self.s), torch.from_numpy(self.z)
                skill_t[0] = self.skill
                with torch.no_grad():
                    a = self.agent.act(s, z, skill_t if self.skills else None, torch.tensor([m]))
                action = a[0].numpy().astype(np.float32)
            obs, reward, terminated, truncated, info = self.env.step(action)
            next_s, next_z = split_obs(obs, batched=False)
            for key, value in zip(FIELDS, (m, self.s[0], self.z[0], action, reward, next_s[0], next_z[0],
                                           float(terminated), self.skill), strict=True):  # fmt: skip
                rows[key].append(value)
            self.ep_return += float(reward)
            if terminated or truncated:
                episodes.append((j, self.ep_return, episode_success(info)))
                obs, _ = self.env.reset()
                next_s, next_z = split_obs(obs, batched=False)
                self.ep_return = 0.0
                if self.skills:
                    self.skill = int(self.rng.integers(0, self.skills))
            self.s, self.z = next_s, next_z
        dtypes = {"m": np.int64, "skill": np.int64}
        data = {k: np.asarray(v, dtype=dtypes.get(k, np.float32)) for k, v in rows.items()}
        for key in ("s", "z", "a", "next_s", "next_z"):
            data[key] = data[key].reshape(n, -1)
        data["episodes"] = episodes
        return data

    def close(self) -> None:
        self.env.close()


def _serve(conn: Connection, config_dict: dict[str, Any]) -> None:
    collector = None
    ignore_stop_signals()  # the trainer decides when to stop (ebeac.interrupt); it closes the pipe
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
                proc = ctx.Process(target=_serve, args=(child, config.to_dict()), daemon=True)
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
        ``weights`` (:func:`actor_weights`); returns at once."""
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
