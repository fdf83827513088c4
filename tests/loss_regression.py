"""Fixed-seed regression of the learners' first 200 updates: record once, compare after every speed change.

Evidence that an optimisation of :meth:`ebeac.algos.agent.Agent.update` left the maths alone: every diagnostic it
returns (critic, actor, temperature and discriminator losses, Q means, entropies, temperatures) for the first
``UPDATES`` gradient steps of ``sac``, ``ebeac``, ``diayn`` and ``ebeac-diayn``, from a fixed seed, on a replay
buffer of fixed random data with Pick-and-Lift's sizes (s: 39, z: 15 for ``distance,alignment,grasp``, a: 4), at the
default network sizes (hidden 256, depth 2, batch 256). One torch thread, CPU.

The recording ``tests/data/loss_recording.json`` was made with the eager, unfused learner (before issue 5's speed
work), twice: in float64 and in float32. Fused kernels and batched matmuls change the order of floating-point sums,
and training amplifies such rounding differences: in float32 they stay within 3e-6 (absolute) for 50 updates, then
grow to 1e-4..1e-2 relative by update 200 (measured with the fused learner; its first update agrees to 2e-7).
So the comparison runs all ``UPDATES`` in float64 (rounding near 1e-16: even amplified, the fused learner stays
within 3e-14) and the first
``FLOAT32_UPDATES`` in float32 (the precision training uses), both within ``RTOL``/``ATOL``. A change of the maths
(or of the order of random draws) shows up as errors of order one.

    python tests/loss_regression.py record    # overwrite the recording (only when the maths is meant to change)
    python tests/loss_regression.py compare   # print the worst deviation per algorithm; exit 1 if out of tolerance
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

RECORDING = Path(__file__).parent / "data" / "loss_recording.json"
ALGOS = ("sac", "ebeac", "diayn", "ebeac-diayn")
UPDATES = 200
FLOAT32_UPDATES = 50
RTOL, ATOL = 1e-4, 1e-5
SIZES = dict(state_dim=39, heuristic_dim=15, action_dim=4, batch_size=256, hidden=256, depth=2, skills=5)
"""Pick-and-Lift's s and a; z of ``distance,alignment,grasp`` (checked in the test); the default network sizes."""
BUFFER_ROWS = 4096
SEED = 0


def synthetic_buffer(heuristic_dim: int):
    """A replay buffer of ``BUFFER_ROWS`` fixed random rows (10% terminal, m and skill uniform)."""
    from ebeac.rollout.buffer import ReplayBuffer

    n, ds, da, k = BUFFER_ROWS, SIZES["state_dim"], SIZES["action_dim"], SIZES["skills"]
    rng = np.random.default_rng(SEED)
    buf = ReplayBuffer(n, ds, heuristic_dim, da, seed=SEED)
    buf.add(
        m=rng.integers(0, 2, n),
        s=rng.normal(size=(n, ds)).astype(np.float32),
        z=rng.uniform(-1, 1, size=(n, heuristic_dim)).astype(np.float32),
        a=rng.uniform(-1, 1, size=(n, da)).astype(np.float32),
        r=rng.normal(size=n).astype(np.float32),
        next_s=rng.normal(size=(n, ds)).astype(np.float32),
        next_z=rng.uniform(-1, 1, size=(n, heuristic_dim)).astype(np.float32),
        terminated=(rng.random(n) < 0.1).astype(np.float32),
        skill=rng.integers(0, k, n),
    )
    return buf


def run_updates(
    algo: str, updates: int = UPDATES, dtype: torch.dtype = torch.float64, **config_overrides
) -> dict[str, list[float]]:
    """Diagnostics of the first ``updates`` gradient steps of ``algo`` with networks and batches in ``dtype``:
    ``{key: [value per update]}``."""
    from ebeac.algos import registry
    from ebeac.algos.agent import Agent
    from ebeac.config import TrainConfig

    dz = SIZES["heuristic_dim"] if registry.get(algo).needs_z else 0
    config = TrainConfig(
        algo=algo,
        heuristics="distance,alignment,grasp",
        hidden=SIZES["hidden"],
        depth=SIZES["depth"],
        batch_size=SIZES["batch_size"],
        skills=SIZES["skills"],
        init_temperature=1.0,  # the defaults when the recording was made
        gamma=0.99,
        **config_overrides,
    )
    buf = synthetic_buffer(dz)
    torch.manual_seed(SEED)
    da = SIZES["action_dim"]
    agent = Agent(config, SIZES["state_dim"], dz, -np.ones(da, np.float32), np.ones(da, np.float32)).to(dtype)
    rows = []
    for _ in range(updates):
        batch = buf.sample(config.batch_size)
        rows.append(agent.update(type(batch)(*(t.to(dtype) if t.is_floating_point() else t for t in batch))))
    return {key: torch.stack([row[key] for row in rows]).double().tolist() for key in agent.info_keys()}


def record(path: Path = RECORDING) -> dict:
    data = {
        "about": "first updates of each learner from tests/loss_regression.py; made with the eager unfused learner",
        "torch": str(torch.__version__),
        "threads": torch.get_num_threads(),
        "updates": UPDATES,
        "sizes": SIZES,
        "float64": {algo: run_updates(algo, UPDATES, torch.float64) for algo in ALGOS},
        "float32": {algo: run_updates(algo, UPDATES, torch.float32) for algo in ALGOS},
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1) + "\n")
    return data


def compare(algos=ALGOS, path: Path = RECORDING) -> dict[str, dict[str, float]]:
    """Per ``algo/dtype``: the worst ``|new − recorded| − ATOL − RTOL·|recorded|`` (≤ 0: within tolerance), with
    its key, and the worst absolute and relative deviations over every key and compared update."""
    recording = json.loads(path.read_text())
    out = {}
    for dtype, updates in ((torch.float64, UPDATES), (torch.float32, FLOAT32_UPDATES)):
        name = str(dtype).removeprefix("torch.")
        for algo in algos:
            recorded = recording[name][algo]
            new = run_updates(algo, updates, dtype)
            assert sorted(new) == sorted(recorded), (algo, sorted(new), sorted(recorded))
            excess, abs_dev, rel_dev, worst_key = -np.inf, 0.0, 0.0, ""
            for key, values in recorded.items():
                ref, got = np.asarray(values[:updates]), np.asarray(new[key])
                # the recording is finite everywhere; a NaN would pass every comparison below (nan > x is False)
                assert np.isfinite(got).all() and got.shape == ref.shape, (algo, name, key, got)
                diff = np.abs(got - ref)
                e = float(np.max(diff - ATOL - RTOL * np.abs(ref)))
                if e > excess:
                    excess, worst_key = e, key
                abs_dev = max(abs_dev, float(diff.max()))
                rel_dev = max(rel_dev, float(np.max(diff / np.maximum(np.abs(ref), 1e-12))))
            out[f"{algo}/{name}"] = {"excess": excess, "worst_key": worst_key, "max_abs": abs_dev, "max_rel": rel_dev}
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=("record", "compare"))
    parser.add_argument("--threads", type=int, default=1, help="torch threads (the recording uses 1)")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    if args.action == "record":
        record()
        print(f"wrote {RECORDING}")
        return 0
    result = compare()
    print(json.dumps(result, indent=1))
    return 0 if all(r["excess"] <= 0 for r in result.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
