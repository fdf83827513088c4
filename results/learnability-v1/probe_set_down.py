"""Set a held cube down off the goal and watch the grasp and the reward (the v3 diagnosis of
docs/plans/learnability-v1.md): the expert grasps and lifts; then the arm moves 2 steps along +x and presses the
cube down onto the table for 4 steps, fingers closed, and lets the fingers settle.
    python results/learnability-v1/probe_set_down.py [ENV_ID ...]"""

import sys

import gymnasium as gym
import numpy as np

import drake_env  # noqa: F401
from drake_env.scripted import Expert

for env_id in sys.argv[1:] or ["drake_env/PickAndPlace-v3", "drake_env/PickAndPlace-v4"]:
    env = gym.make(env_id)
    L = env.unwrapped.observation_layout
    obs, info = env.reset(seed=3)
    expert = Expert(env)
    n = 0
    while n < 40 and not (info["is_grasped"] and obs[L["cube_pos"]][2] > 0.05):
        obs, r, *_, info = env.step(expert(obs))
        n += 1
    print(f"{env_id}: held and lifted after {n} expert steps, cube z {obs[L['cube_pos']][2]:.3f} m")
    for move in [(1, 0, 0)] * 2 + [(0, 0, -1)] * 4 + [(0, 0, 0)]:
        obs, r, *_, info = env.step(np.r_[move, 1.0].astype(np.float32))
        print(
            f"  action {move}: cube z {obs[L['cube_pos']][2]:.3f} m, to goal {info['cube_to_goal_m']:.3f} m, "
            f"holding {info['is_grasped']}, in hand {info.get('is_in_hand', '-')}, reward {r:.3f}"
        )
    env.close()
