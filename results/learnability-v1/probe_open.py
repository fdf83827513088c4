"""From a Pick-and-Place run's last checkpoint: play its deterministic π_s for 60 steps of an evaluation episode, then
hold the arm still and open the gripper step by step, printing the reward (the v4 diagnosis of
docs/plans/learnability-v1.md: is anything but the policy keeping the fingers closed on the goal?).
    python results/learnability-v1/probe_open.py RUN_DIR [EPISODE ...]"""

import sys

import numpy as np

from ebeac.eval.policy import load_agent
from ebeac.rollout.envs import make_env

policy = load_agent(sys.argv[1])
env = make_env(policy.config.env_id, policy.config.effective_heuristics)
L = env.unwrapped.observation_layout


def state(obs):
    return np.asarray(obs["state"] if isinstance(obs, dict) else obs)


for k in [int(a) for a in sys.argv[2:]] or [9, 4]:
    obs, info = env.reset(seed=10**6 + k)  # the evaluation seeds of a seed-0 run
    for _ in range(60):
        action = policy.act(obs, True, "pi_s")
        obs, r, term, trunc, info = env.step(action)
    fingers = np.round(state(obs)[L["finger_pos"]] * 100, 2)
    print(f"episode {k}, step 60: on goal {info['is_on_goal']}, fingers {fingers} cm, gripper action {action[3]:.2f}, "
          f"reward {r:.3f}")  # fmt: skip
    for g in (0.5, 0.0, -0.5, -1.0, -1.0, -1.0):
        obs, r, term, trunc, info = env.step(np.array([0, 0, 0, g], np.float32))
        fingers = np.round(state(obs)[L["finger_pos"]] * 100, 2)
        print(f"  gripper {g:+.1f}: fingers {fingers} cm, on goal {info['is_on_goal']}, placed {info['is_placed']}, "
              f"released {info['is_released']}, success {info['is_success']}, reward {r:.3f}")  # fmt: skip
        if term:
            break
