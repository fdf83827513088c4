"""Diagnose a Pick-and-Place run: per deterministic π_s episode of its last checkpoint, what it reached and what kept
it from success.  python results/learnability-v1/diagnose_place.py RUN_DIR [EPISODES]"""

import sys

import numpy as np

from ebeac.eval.policy import load_agent
from ebeac.rollout.envs import make_env

policy = load_agent(sys.argv[1])
cfg = policy.config
env = make_env(cfg.env_id, cfg.effective_heuristics)
for k in range(int(sys.argv[2]) if len(sys.argv) > 2 else 5):
    obs, info = env.reset(seed=10**6 + k)  # the evaluation seeds (run seed + 10**6 + k for seed 0)
    rec = []
    while True:
        obs, r, term, trunc, info = env.step(policy.act(obs, True, "pi_s"))
        keys = ("stage", "is_grasped", "is_placed", "is_released", "cube_to_goal_m")
        rec.append((*(info[key] for key in keys), r))
        if term or trunc:
            break
    stage, grasped, placed, released, d_goal, rewards = (np.array(col) for col in zip(*rec, strict=True))
    first = int(np.argmax(grasped)) if grasped.any() else None
    print(
        f"ep {k}: len {len(rec)} return {rewards.sum():.1f} success {info['is_success']} grasped {grasped.sum()} steps "
        f"(first {first}) max stage {stage.max()} placed {placed.sum()} released {released.sum()} "
        f"min d_goal {d_goal.min() * 100:.1f} cm final d_goal {d_goal[-1] * 100:.1f} cm, stage at end {stage[-1]}"
    )
