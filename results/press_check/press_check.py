"""Do trained policies earn the reward's "grasped" stage by holding the cube or by pressing on it?

    python results/press_check/press_check.py RUN_DIR [RUN_DIR ...] [--episodes 10] [--policy pi_s]

The Pick-and-Lift reward counts a step as grasped when both finger pads carry >= 1 N of contact force
(``drake_env.base.ArmCubeEnv.is_grasped``), whatever its direction: closed fingers pressing down on top of the cube
count too. This replays each run's evaluation episodes (deterministic policy, the run's evaluation seeds and
numerics, ``ebeac.eval.evaluate``) and, at every step the env calls grasped, asks the `grasp` heuristic family whether
the cube is geometrically between the pads (``heuristics.families.grasp_signals``). Prints one line per run and a
JSON object: grasped steps, the fraction of them with the cube between the pads, and the episodes whose return is
in Range 2 (> 0) while most of their grasped steps were presses.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np


def check(run_dir: str, episodes: int, policy: str) -> dict:
    from ebeac.eval.evaluate import run_episode
    from ebeac.eval.policy import load_agent
    from ebeac.rollout.envs import make_env
    from ebeac.torch_setup import run_numerics
    from heuristics import HeuristicSet

    agent = load_agent(run_dir)
    cfg = agent.config
    env = make_env(cfg.env_id, cfg.effective_heuristics)
    grasp = HeuristicSet.parse("grasp")
    base = cfg.seed + cfg.eval_seed_offset
    grasped = between = 0
    press_episodes = range2 = 0
    returns = []
    with run_numerics(cfg):
        for k in range(episodes):
            counts = {"grasped": 0, "between": 0}

            def on_step(env, obs, reward, info, counts=counts):
                if info.get("is_grasped"):
                    state = obs["state"] if isinstance(obs, dict) else obs
                    counts["grasped"] += 1
                    counts["between"] += int(grasp(state)[0] > 0.5)

            ret, *_ = run_episode(env, lambda o: agent.act(o, True, policy), base + k, on_step)
            returns.append(ret)
            grasped += counts["grasped"]
            between += counts["between"]
            if ret > 0:
                range2 += 1
                press_episodes += int(counts["grasped"] > 0 and counts["between"] < counts["grasped"] / 2)
    env.close()
    return {
        "run": run_dir,
        "policy": policy,
        "episodes": episodes,
        "mean_return": round(float(np.mean(returns)), 2),
        "grasped_steps": grasped,
        "between_fraction": round(between / grasped, 3) if grasped else math.nan,
        "range2_episodes": range2,
        "range2_episodes_mostly_pressing": press_episodes,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--policy", default="pi_s")
    args = parser.parse_args()
    out = []
    for run in args.runs:
        r = check(run, args.episodes, args.policy)
        grasped, frac = r["grasped_steps"], r["between_fraction"]
        positive, pressing = r["range2_episodes"], r["range2_episodes_mostly_pressing"]
        print(
            f"{run}: {grasped} grasped steps, {frac:.3f} with the cube between the pads; "
            f"{positive} episodes with return > 0, {pressing} of them mostly pressing",
            flush=True,
        )
        out.append(r)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
