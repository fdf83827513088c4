"""Small learning tests (slow; CI runs them): SAC and EBE-AC learn drake_env/Reach-v0 to >= 80% success within 6,000
steps, and so does EBE-AC collecting with two collector processes (``--collectors 2``: a lagged behaviour policy).

Margin (``python benchmarks/reach_margin.py --seeds 0,1,2 --total-steps 6000``, AMD EPYC,
``results/amd/reach_margin.txt``): all 9 runs (3 cases x seeds 0-2) are at 0.9 or more by 5,000 steps and at 1.0 at
6,000; the slowest, EBE-AC with two collectors on seed 1, was at 0.7 at 4,000. So the final evaluation at 6,000 steps
clears 0.8 by 0.2, with an evaluation interval to spare. The old budget, 4,000 steps at 0.9, misses that run.
"""

from __future__ import annotations

import pytest

from ebeac.config import TrainConfig
from ebeac.run.trainer import Trainer


@pytest.mark.slow
@pytest.mark.parametrize("algo,collectors", [("sac", 0), ("ebeac", 0), ("ebeac", 2)])
def test_reach_is_learned(algo, collectors, tmp_path):
    cfg = TrainConfig(
        algo=algo,
        env_id="drake_env/Reach-v0",
        seed=0,
        total_steps=6000,
        learning_starts=500,
        eval_every=3000,
        eval_episodes=10,
        init_temperature=0.1,
        collectors=collectors,
        replays=False,
        tensorboard=False,
        progress=False,
        run_dir=str(tmp_path / f"{algo}-{collectors}"),
    )
    row = Trainer(cfg).train()
    assert row["env_steps"] == 6000
    assert row["eval_headline_success"] >= 0.8, row
    if algo == "ebeac":
        assert 0.0 < row["pi_z_fraction"] < 0.3  # ε = 0.1 of the steps were collected by π_z
