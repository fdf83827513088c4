"""Environment factory: Gymnasium ids, the heuristic wrapper, vector envs, and splitting observations into (s, z).

``ebeac`` sees environments only through the Gymnasium API. The optional packages ``drake_env`` (registers the
``drake_env/...`` ids) and ``heuristics`` (z = f(s)) are imported lazily, so SAC on any Box env works without them.

How the heuristic wrapper is chosen (:func:`make_env`): if the env's observation space is already
``Dict(state=Box, heuristic=Box)`` it is used as is; otherwise, when the heuristic spec is non-empty, the env is
wrapped in ``heuristics.HeuristicObservation(env, spec)``; with an empty spec a Box env is used as is (z has size 0).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ebeac.interrupt import ignore_stop_signals

SAME_STEP_AUTORESET = tuple(int(x) for x in gym.__version__.split(".")[:2]) >= (1, 1)
"""Gymnasium >= 1.1 vector envs can autoreset in the same step and report ``final_obs``; we require that mode."""


class EnvSpecError(ValueError):
    """Unknown environment id or heuristic set (a user mistake: reported in one line, exit status 2)."""


def _import_namespace(env_id: str) -> None:
    """Import the package that registers a namespaced id (``drake_env/PickAndLift-v0`` → ``import drake_env``)."""
    if "/" in env_id and ":" not in env_id and env_id not in gym.registry:
        namespace = env_id.split("/", 1)[0]
        try:
            importlib.import_module(namespace)
        except ImportError as exc:
            raise EnvSpecError(
                f"environment {env_id!r} needs package {namespace!r}, which cannot be imported: {exc}"
            ) from None


def check_env_id(env_id: str) -> None:
    """Raise :class:`EnvSpecError` (one line) if ``env_id`` is not a registered Gymnasium id."""
    _import_namespace(env_id)
    try:
        gym.spec(env_id)
    except gym.error.Error as exc:
        raise EnvSpecError(f"unknown environment {env_id!r}: {exc}") from None


def check_env_pair(env_id: str, heuristics: str, algo: str, needs_z: bool) -> None:
    """Raise :class:`EnvSpecError` (one line) if ``algo`` cannot work on ``env_id``: an unregistered id, an action
    space that is not a ``Box`` (these learners are continuous-action), or, for an algorithm with π_z (``needs_z``),
    an env with no heuristic layout for ``heuristics``. Builds one env to look at its spaces, and closes it."""
    check_env_id(env_id)
    try:
        env = make_env(env_id, heuristics if needs_z else "")
    except EnvSpecError:
        raise
    except (ValueError, TypeError, gym.error.Error) as exc:
        if needs_z and not isinstance(exc, gym.error.Error):
            raise EnvSpecError(
                f"{algo} needs heuristic features z, and {env_id} has no heuristic layout ({exc}); use a drake_env "
                f"env (drake_env/PickAndLift-v0, drake_env/Reach-v0, any drake_env/...-v1 task), or sac/diayn, which "
                f"work on any Box env"
            ) from None
        raise EnvSpecError(f"{env_id} cannot be made: {exc}") from None
    try:
        space = env.action_space
        if not isinstance(space, spaces.Box):
            raise EnvSpecError(
                f"{env_id} has a {space} action space; {algo} needs a continuous Box action space (Discrete, "
                f"MultiDiscrete and other spaces are not supported)"
            )
        if needs_z and obs_dims(env.observation_space)[1] == 0:
            raise EnvSpecError(
                f"{env_id} with heuristics {heuristics!r} gives no heuristic features z, which {algo} needs; "
                f"give a non-empty --heuristics set"
            )
    finally:
        env.close()


def parse_heuristics(spec: str) -> tuple[str, ...]:
    """Validate a comma-separated heuristic set with ``heuristics.HeuristicSet.parse``; returns the names.

    An empty spec gives ``()``. Unknown or repeated names raise :class:`EnvSpecError` naming the valid ones.
    """
    if not spec.strip():
        return ()
    try:
        heuristics = importlib.import_module("heuristics")
    except ImportError as exc:
        raise EnvSpecError(f"--heuristics {spec!r} needs the 'heuristics' package: {exc}") from None
    try:
        return tuple(heuristics.HeuristicSet.parse(spec).names)
    except ValueError as exc:
        raise EnvSpecError(f"bad heuristic set {spec!r}: {exc}") from None


def is_dict_obs(space: spaces.Space) -> bool:
    return isinstance(space, spaces.Dict) and "state" in space.spaces and "heuristic" in space.spaces


def make_env(env_id: str, heuristics: str = "", render_mode: str | None = None, **kwargs: Any) -> gym.Env:
    """``gym.make(env_id)``, wrapped in ``heuristics.HeuristicObservation`` when ``heuristics`` is non-empty.

    ``kwargs`` go to ``gym.make`` (e.g. ``action_mode`` of the Drake envs).
    """
    _import_namespace(env_id)
    env = gym.make(env_id, render_mode=render_mode, **kwargs)
    if is_dict_obs(env.observation_space):
        return env
    if not isinstance(env.observation_space, spaces.Box):
        raise EnvSpecError(
            f"{env_id}: observation space must be Box or Dict(state, heuristic), got {env.observation_space}"
        )
    if heuristics.strip():
        wrapper = importlib.import_module("heuristics").HeuristicObservation
        env = wrapper(env, heuristics)
    return env


def env_fn(env_id: str, heuristics: str, **kwargs: Any) -> Callable[[], gym.Env]:
    def thunk() -> gym.Env:
        return make_env(env_id, heuristics, **kwargs)

    return thunk


def make_vector_env(
    env_id: str, heuristics: str, num_envs: int, asynchronous: bool | None = None, **kwargs: Any
) -> gym.vector.VectorEnv:
    """SyncVectorEnv for one env, AsyncVectorEnv (one process each) above, both with same-step autoreset.

    ``asynchronous`` forces one or the other (True: worker processes even for one env, so that the caller can
    compute while the envs step).

    Same-step autoreset: when sub-env i ends, ``step`` returns its reset observation and puts the true final
    observation in ``info["final_obs"][i]`` (used as s'), and its last info in ``info["final_info"]``.
    """
    if not SAME_STEP_AUTORESET:
        raise RuntimeError(f"gymnasium >= 1.1 is required (same-step autoreset), found {gym.__version__}")
    fns = [env_fn(env_id, heuristics, **kwargs) for _ in range(num_envs)]
    mode = gym.vector.AutoresetMode.SAME_STEP
    if not (num_envs > 1 if asynchronous is None else asynchronous):
        return gym.vector.SyncVectorEnv(fns, autoreset_mode=mode)
    return gym.vector.AsyncVectorEnv([_in_worker(fn) for fn in fns], autoreset_mode=mode)


def _in_worker(fn: Callable[[], gym.Env]) -> Callable[[], gym.Env]:
    """``fn`` run in a vector-env worker process, which ignores SIGINT/SIGTERM: a Ctrl-C reaches the whole process
    group, and the trainer stops its workers itself after writing its checkpoint (``ebeac.interrupt``)."""

    def thunk() -> gym.Env:
        ignore_stop_signals()
        return fn()

    return thunk


def obs_dims(space: spaces.Space) -> tuple[int, int]:
    """(dim s, dim z) of a single-env observation space (z is 0 for a Box space)."""
    if is_dict_obs(space):
        return int(np.prod(space["state"].shape)), int(np.prod(space["heuristic"].shape))
    return int(np.prod(space.shape)), 0


def split_obs(obs: Any, batched: bool) -> tuple[np.ndarray, np.ndarray]:
    """(s, z) float32 arrays from a Box or Dict observation; shapes ``(N, ds), (N, dz)`` (N = 1 if not batched)."""
    if isinstance(obs, dict):
        s = np.asarray(obs["state"], dtype=np.float32)
        z = np.asarray(obs["heuristic"], dtype=np.float32)
    else:
        s = np.asarray(obs, dtype=np.float32)
        z = None
    if not batched:
        s = s.reshape(1, -1)
    else:
        s = s.reshape(s.shape[0], -1)
    z = np.zeros((s.shape[0], 0), np.float32) if z is None else z.reshape(s.shape[0], -1)
    return s, z


def final_next_obs(next_obs: Any, infos: dict, done: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(s', z') for a vector step: the returned observation, replaced by ``final_obs`` where an episode ended."""
    s, z = split_obs(next_obs, batched=True)
    if done.any():
        s, z = s.copy(), z.copy()
        for i in np.flatnonzero(done):
            fs, fz = split_obs(infos["final_obs"][i], batched=False)
            s[i], z[i] = fs[0], fz[0]
    return s, z


def episode_success(info: dict, index: int | None = None) -> float:
    """``info["is_success"]`` as 0/1 (``nan`` when the env does not report it); ``index`` selects a vector entry."""
    if "is_success" not in info:
        return float("nan")
    if index is None:
        return float(bool(info["is_success"]))
    mask = info.get("_is_success")
    if mask is not None and not mask[index]:
        return float("nan")
    return float(bool(info["is_success"][index]))
