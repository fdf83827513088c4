"""Small learning tests (slow; CI runs them): SAC and EBE-AC learn drake_env/Reach-v0 to >= 90% success, and so
does EBE-AC collecting with two collector processes (``--collectors 2``: a lagged behaviour policy)."""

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
        total_steps=4000,
        learning_starts=500,
        eval_every=2000,
        eval_episodes=10,
        init_temperature=0.1,
        collectors=collectors,
        replays=False,
        tensorboard=False,
        progress=False,
        run_dir=str(tmp_path / f"{algo}-{collectors}"),
    )
    row = Trainer(cfg).train()
    assert row["env_steps"] == 4000
    assert row["eval_headline_success"] >= 0.9, row
    if algo == "ebeac":
        assert 0.0 < row["pi_z_fraction"] < 0.3  # ε = 0.1 of the steps were collected by π_z
