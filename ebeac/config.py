"""Configuration dataclasses for the learners and the trainer (CleanRL style: one docstring per field).

The command line (:mod:`ebeac.run.cli`) is generated from :class:`TrainConfig`; ``config.json`` in a run directory is
``dataclasses.asdict`` of it, so a run can be reproduced from that file alone.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from typing import Any

from ebeac.algos import registry
from ebeac.machine import usable_cores

ALGOS: tuple[str, ...] = registry.names()
"""Valid values of :attr:`TrainConfig.algo` (the names in :mod:`ebeac.algos.registry`)."""

MATMUL_PRECISIONS: tuple[str, ...] = ("highest", "high", "medium")
"""Valid values of :attr:`TrainConfig.matmul_precision` (those of ``torch.set_float32_matmul_precision``)."""


def _spare_cores() -> int:
    """The cores this process may use, less one for the collector process (at least 1, at most 8)."""
    return max(1, min(8, usable_cores() - 1))


PRESETS: dict[str, dict[str, Any]] = {
    "smoke": dict(
        total_steps=600,
        learning_starts=200,
        eval_every=600,
        eval_episodes=1,
        batch_size=64,
        hidden=64,
        skills=2,
    ),
    "fast": dict(utd=0.5, matmul_precision="medium", collectors=1, torch_threads=_spare_cores()),
    "fast-shared": dict(utd=0.5, matmul_precision="medium"),
}
"""Named overrides of the defaults.

``smoke`` finishes in under a minute on Pick-and-Lift (v1, the default env). ``fast`` is one run using the whole
2-core machine: half an update per env step, bfloat16 matmul inputs where the CPU has bf16 hardware (a no-op
elsewhere), and one collector process stepping the env on one core while the learner updates on the others
(``torch_threads`` = the cores this process may use, less one: 1 on a 2-core machine). Measured on the AMD EPYC (no
bf16), EBE-AC on Pick-and-Lift-v0, env steps/s (``benchmarks/train_throughput.py --utd 0.5 --precision highest --modes
sequential,overlap,collectors1 --threads 1,2``, ``results/amd/train_throughput_modes.txt``, medians of two rounds on
a shared machine): in process with 1
learner thread 44, with 2 threads 67, overlap 39 / 57, one collector 69 with 1 learner thread (1.56x) and 64 with
2 (threads and the collector then share the cores). ``fast-shared`` is the same without the collector, for two runs
side by side (one core each; what sweeps do): the setting that reached 80% success on PickAndLift-v0 within 18–26
minutes on the Xeon with two runs sharing the machine (RESULTS.md)."""


@dataclass
class TrainConfig:
    """Everything needed to rerun a training run. Defaults are a full experiment."""

    algo: str = "ebeac"
    """Learner: ``sac`` | ``ebeac`` | ``diayn`` (SAC + DIAYN add-on) | ``ebeac-diayn`` | ``crossq``
    (:mod:`ebeac.algos.registry`)."""
    env_id: str = "drake_env/PickAndLift-v1"
    """Gymnasium id. ``drake_env/...`` ids are registered by importing ``drake_env`` (done lazily). Choice:
    ``PickAndLift-v1``, whose grasp means holding the cube between the pads (``drake_env.grasp``). ``PickAndLift-v0``
    (the default until 2026-12-23) also counts the pads pressing on the cube from above as a grasp, which pays
    over +0.5 a step without holding it (``tests/test_grasp.py``). v0 stays registered and unchanged: every run's
    ``config.json`` names its env, every committed sweep file names one, and a sweep trial whose settings (its
    ``config.json``, or that lost, its checkpoint's copy) differ from its sweep file's is refused."""
    heuristics: str = "distance,alignment,grasp"
    """Comma-separated heuristic set building z = f(s), in that order. Ignored (treated as empty) by sac/diayn."""
    epsilon: float | None = None
    """Eq. 5: probability of acting with π_z at each environment step. None: 0.1 (ebeac), 0.2 (ebeac-diayn)."""
    total_steps: int = 300_000
    """Environment steps (transitions, summed over vector envs) to collect."""
    seed: int = 1
    """Seed of torch, numpy generators, replay sampling and environments."""
    num_envs: int = 1
    """Parallel training environments (SyncVectorEnv for 1, AsyncVectorEnv above)."""
    overlap: bool = False
    """Step the training envs in worker processes *while* the learner does the gradient steps owed for the previous
    transition (``step_async`` → updates → ``step_wait``). Deterministic and exactly resumable like the default;
    every update sees the same buffer as without overlap, but the action of step t + 1 is chosen before (not after)
    the updates owed for step t: the behaviour policy lags one step's updates. Pays when an env step is a sizeable
    part of an update's time (``benchmarks/train_throughput.py``); needs a free core."""
    collectors: int = 0
    """Collector processes (0: collect in the learner's process). Each runs its own env and a copy of the policies
    and collects ``collect_chunk`` steps per round, acting with the weights the learner had at the round's start,
    while the learner does the gradient steps owed for the previous round: the behaviour policy lags up to one
    round's updates (like Ape-X's actors) and one message per chunk replaces a round trip per step. ε-draws,
    skills, warm-up and policy noise come from each collector's own generators, seeded from (seed, segment,
    collector), so runs stay deterministic and exactly resumable. Replaces ``num_envs``/``overlap``; needs free
    cores (``benchmarks/collector_throughput.py``)."""
    collect_chunk: int = 50
    """Steps each collector takes per round when ``collectors`` > 0 (the last round of a segment may be shorter)."""
    device: str = "auto"
    """Torch device; ``auto`` picks cuda when available."""
    torch_deterministic: bool = True
    """Set ``torch.backends.cudnn.deterministic`` and friends (exact CPU reruns and resumes)."""
    torch_threads: int = 1
    """``torch.set_num_threads`` for the learner; 0 leaves torch's default (one per core). Choice: 1. On the 2-core
    reference machine, idle, 2 threads make an update 1.4x (SAC) to 1.7x (EBE-AC) faster; but the env workers (one
    process per env) need the cores too, and on busy cores a thread waiting for the other makes updates up to 50x
    slower (``benchmarks/learner_throughput.py``). Results do not depend on it (float rounding aside)."""

    matmul_precision: str = "highest"
    """``torch.set_float32_matmul_precision`` for training: ``highest`` (float32 maths, the reference) | ``high`` |
    ``medium`` (on CPUs with bf16 hardware, AVX512-BF16 or AMX, oneDNN multiplies float32 matrices with bfloat16
    inputs and float32 accumulation, like TF32 on GPUs: 1.2–1.4x faster updates on the Intel Xeon here,
    ``benchmarks/learner_throughput.py --precision highest,medium``; rounding of ~3 significant digits in each
    matmul, see ``tests/test_learner_maths.py``). On a CPU without bf16 hardware (the AMD EPYC here) ``medium``
    computes exactly what ``highest`` does: no faster, bit for bit the same."""

    buffer_size: int = 1_000_000
    """Replay capacity in transitions (numpy arrays; pages are only committed as they fill)."""
    batch_size: int = 256
    """Minibatch size of every gradient step."""
    actor_lr: float = 3e-4
    """Adam learning rate of the actors."""
    critic_lr: float = 3e-4
    """Adam learning rate of the critics."""
    temperature_lr: float = 3e-4
    """Adam learning rate of the log-temperatures (log α; log w_s, log w_z)."""
    discriminator_lr: float = 3e-4
    """Adam learning rate of the DIAYN discriminator q(c|s)."""
    gamma: float = 0.98
    """Discount factor γ. Choice: 0.98 (the paper gives none). Measured on Pick-and-Lift (EBE-AC, seed 0, UTD 0.5,
    RESULTS.md): with 0.99, π_z's critic diverged (mean Q_z 150 → 670 between 65k and 115k steps, far above the
    largest achievable return, ~110) and π_s reached 50% success by 115k steps; with 0.98, Q_z stayed near 130 and
    π_s reached 80% at 115k. With time limits bootstrapped, holding the cube is worth up to 1/(1 − γ) per-step
    rewards: 100 at 0.99, close to the 110 success bonus, 50 at 0.98. HER's manipulation tasks use 0.98 too."""
    tau: float = 0.005
    """Polyak coefficient of the target critics (Alg. 1 l.19)."""
    utd: float = 1.0
    """Gradient steps per environment step (update-to-data ratio); fractional values accumulate."""
    learning_starts: int = 5_000
    """Environment steps of uniform random actions before the first gradient step."""
    hidden: int = 256
    """Width of every hidden layer of actors, critics and discriminator."""
    depth: int = 2
    """Number of hidden layers."""
    init_temperature: float = 0.1
    """Initial α (SAC) and initial w_s, w_z (EBE-AC). Choice: 0.1, not SAC's customary 1.0: these tasks pay
    rewards of order 0.1–1 per step, and an initial entropy bonus of 1 × (≈4 nats) swamps them for thousands of
    updates while log α decays."""
    normalize_obs: bool = True
    """Feed networks (x − mean) / std of s and z (running statistics of collected data, clipped to ±10).
    Choice: the paper is silent; standard in robot RL (HER, SB3 VecNormalize). See ``Agent.observe``."""
    target_entropy: float | None = None
    """SAC target entropy; None means −dim(A) (Haarnoja et al. 2018b)."""

    delta: float = 0.0
    """Eq. 15 margin δ in h_s − h_z ≥ δ (paper: 0). Choice: exposed as a config field."""
    h_z_min: float = 0.0
    """Eq. 16 lower bound H_z in h_z ≥ H_z (paper: 0). Choice: exposed as a config field."""

    skills: int = 5
    """DIAYN: number of skills K (c ~ Uniform{0..K-1} per episode)."""
    diayn_lambda: float = 1.0
    """DIAYN: weight λ of the bonus log q(c|s') − log p(c) added to the env reward at sample time."""

    eval_every: int = 10_000
    """Environment steps between evaluations (and checkpoints; a training segment, see ``ebeac.run.trainer``)."""
    eval_episodes: int = 10
    """Deterministic episodes per evaluated policy (per skill with DIAYN)."""
    eval_seed_offset: int = 10**6
    """Evaluation episode k is reset with seed ``seed + eval_seed_offset + k``, identical at every evaluation."""
    run_dir: str | None = None
    """Output directory; None: ``runs/<algo>-<env>-s<seed>-<time>``."""
    tensorboard: bool = True
    """Write TensorBoard event files into the run directory."""
    replays: bool = True
    """At each evaluation, write an HTML Meshcat replay of the headline policy's first episode into
    ``replays/`` (drake_env envs only; ignored elsewhere). Each file is self-contained (about 6 MB)."""
    replay_keep: int = 3
    """Keep this many latest replays (older ones are deleted; 0 keeps all)."""
    eval_video: bool = False
    """At each evaluation, also write an mp4 of the headline policy's first episode into ``videos/``."""
    progress: bool = True
    """Show a tqdm progress bar."""

    extra: dict[str, Any] = field(default_factory=dict)
    """Free-form metadata stored with the run (e.g. sweep trial id); not used by training."""

    def __post_init__(self) -> None:
        if self.epsilon is None:
            spec = registry.REGISTRY.get(self.algo)
            self.epsilon = spec.default_epsilon if spec is not None else 0.0

    @property
    def spec(self) -> registry.AlgoSpec:
        """The algorithm's :class:`~ebeac.algos.registry.AlgoSpec` (``ValueError`` for an unknown ``algo``)."""
        return registry.get(self.algo)

    @property
    def effective_heuristics(self) -> str:
        """The heuristic set the learner actually uses: ``heuristics`` for EBE-AC algos, else ``""``."""
        spec = registry.REGISTRY.get(self.algo)
        return self.heuristics if spec is not None and spec.needs_z else ""

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise ``ValueError`` naming them."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            import difflib

            near = {k: difflib.get_close_matches(k, names, n=1) for k in unknown}
            hints = "; ".join(f"{k}: did you mean {m[0]}?" for k, m in near.items() if m)
            raise ValueError(
                f"unknown config keys {unknown}{' (' + hints + ')' if hints else ''}; the keys are TrainConfig's "
                "fields, which ebeac-train --help lists as flags (--total-steps is total_steps)"
            )
        return cls(**data)

    def validate(self) -> None:
        """Raise ``ValueError`` with one line saying what is wrong and what is valid."""
        for f in dataclasses.fields(self):
            kinds, what = _FIELD_KINDS.get(str(f.type), ((object,), ""))
            value = getattr(self, f.name)
            bad_bool = isinstance(value, bool) and bool not in kinds
            if bad_bool or not isinstance(value, kinds):
                raise ValueError(f"{f.name} must be {what}, got {value!r}")
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"{f.name} must be a finite number, got {value!r}")
        spec = self.spec  # ValueError naming the valid ones
        assert self.epsilon is not None
        if not 0.0 <= self.epsilon <= 1.0:
            raise ValueError(f"epsilon must be in [0, 1], got {self.epsilon}")
        if not spec.needs_z and self.epsilon != 0.0:
            with_z = ", ".join(n for n, s in registry.REGISTRY.items() if s.needs_z)
            raise ValueError(
                f"epsilon applies to the EBE-AC algos only ({with_z}); {self.algo} has no π_z to mix in, "
                f"got epsilon={self.epsilon}"
            )
        if spec.needs_z and not self.heuristics.strip():
            raise ValueError(f"algo {self.algo!r} needs a non-empty --heuristics set (e.g. distance,alignment,grasp)")
        positive = ("total_steps", "num_envs", "batch_size", "hidden", "depth", "eval_every", "buffer_size")
        for name in positive:
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.collectors < 0 or self.collect_chunk < 1:
            raise ValueError(
                f"need collectors >= 0 and collect_chunk >= 1, got {self.collectors} and {self.collect_chunk}"
            )
        if self.collectors and (self.num_envs > 1 or self.overlap):
            raise ValueError("collectors > 0 replaces num_envs > 1 and overlap (collectors always overlap): use one")
        if self.torch_threads < 0:
            raise ValueError(f"torch_threads must be >= 0 (0: torch's default), got {self.torch_threads}")
        if self.eval_episodes < 0 or self.learning_starts < 0 or self.utd < 0:
            raise ValueError("eval_episodes, learning_starts and utd must be >= 0")
        if not 0.0 < self.tau <= 1.0 or not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"need 0 < tau <= 1 and 0 <= gamma <= 1, got tau={self.tau}, gamma={self.gamma}")
        if spec.needs_skills and self.skills < 1:
            raise ValueError(f"skills must be >= 1 for {self.algo}, got {self.skills}")
        if self.matmul_precision not in MATMUL_PRECISIONS:
            raise ValueError(
                f"unknown matmul_precision {self.matmul_precision!r}; valid: {', '.join(MATMUL_PRECISIONS)}"
            )
        if self.replay_keep < 0:
            raise ValueError(f"replay_keep must be >= 0, got {self.replay_keep}")
        if self.init_temperature <= 0:
            raise ValueError(f"init_temperature must be > 0, got {self.init_temperature}")
        for name in ("actor_lr", "critic_lr", "temperature_lr", "discriminator_lr"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.seed < 0 or self.seed + self.eval_seed_offset < 0:
            raise ValueError(
                f"need seed >= 0 and seed + eval_seed_offset >= 0 (numpy seeds), got {self.seed} and "
                f"{self.seed + self.eval_seed_offset}"
            )
        if self.diayn_lambda < 0:
            raise ValueError(f"diayn_lambda must be >= 0, got {self.diayn_lambda}")


_FIELD_KINDS: dict[str, tuple[tuple[type, ...], str]] = {
    "int": ((int,), "an integer"),
    "float": ((int, float), "a number"),
    "float | None": ((int, float, type(None)), "a number or null"),
    "bool": ((bool,), "true or false"),
    "str": ((str,), "a string"),
    "str | None": ((str, type(None)), "a string or null"),
    "dict[str, Any]": ((dict,), "a mapping"),
}
"""Accepted Python types of :class:`TrainConfig` fields by annotation (config files and ``--set`` values are JSON)."""


def config_differences(a: dict[str, Any], b: dict[str, Any], ignore=()) -> list[tuple[str, Any, Any]]:
    """``(field, value in a, value in b)`` for every :class:`TrainConfig` field where two configurations (dicts, as in
    ``config.json``) differ, outside ``ignore``. Both are normalised through :class:`TrainConfig` and JSON first, so
    a missing field counts as its default and tuples equal lists; ``TypeError``/``ValueError`` for an unreadable one.
    """

    def normal(data: dict[str, Any]) -> dict[str, Any]:
        return json.loads(json.dumps(TrainConfig.from_dict(dict(data)).to_dict()))

    x, y = normal(a), normal(b)
    return [(k, x.get(k), y.get(k)) for k in sorted(set(x) | set(y)) if k not in ignore and x.get(k) != y.get(k)]


def describe_differences(diffs: list[tuple[str, Any, Any]], other: str) -> str:
    """``key=a (other: b), ...`` for at most four of :func:`config_differences`' entries."""
    shown = ", ".join(f"{k}={x!r} ({other}: {y!r})" for k, x, y in diffs[:4])
    return shown + (" ..." if len(diffs) > 4 else "")
