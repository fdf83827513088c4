"""Small learning tests (slow; CI runs them): SAC and EBE-AC learn drake_env/Reach-v0 to >= 80% success within 6,000
steps, and so does EBE-AC collecting with two collector processes (``--collectors 2``: a lagged behaviour policy).

Margin, AMD EPYC (each line's command; the files list every run's success at every 1,000 steps):
- SAC, 256-wide layers and batch 256 (the defaults): ``python benchmarks/reach_margin.py --seeds 0,1,2 --total-steps
  6000 --hidden 256 --batch-size 256`` (every case at the defaults), ``results/amd/reach_margin.txt``. All 3 seeds
  are at 0.9 or more by 5,000 steps and at 1.0 at 6,000.
- EBE-AC, both cases, 128-wide layers and batch 128 (an eighth of the hidden layers' arithmetic per update):
  ``python benchmarks/reach_margin.py --seeds 0,1,2,3,4 --total-steps 6000 --hidden 128 --batch-size 128``,
  ``results/amd/reach_margin_hidden128.txt``. All 10 runs are at 0.9 or more at 5,000 steps and at 6,000; the
  slowest, with two collectors on seed 1, was at 0.7 at 3,000 and 0.9 at 4,000. (The defaults gave all 6 runs of
  seeds 0-2 at 1.0 at 6,000.) SAC stays at the defaults: at 128 its 5 seeds ended at 0.8-1.0 (seed 2 at 0.8), too
  near the 0.8 asked.
So the final evaluation at 6,000 steps clears 0.8 by 0.1 or more, with an evaluation interval to spare.
"""

from __future__ import annotations

import pytest

from ebeac.config import TrainConfig
from ebeac.run.trainer import Trainer


@pytest.mark.slow
@pytest.mark.parametrize("algo,collectors,hidden", [("sac", 0, 256), ("ebeac", 0, 128), ("ebeac", 2, 128)])
def test_reach_is_learned(algo, collectors, hidden, tmp_path):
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
        hidden=hidden,
        batch_size=hidden,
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
