"""The margin of the Reach learning tests (tests/test_learning_reach.py): success at every evaluation of SAC, EBE-AC and
EBE-AC with two collector processes on drake_env/Reach-v0, over several seeds, with the test's settings (SAC with
256-wide layers and batch 256, EBE-AC with 128 and 128, unless ``--hidden``/``--batch-size`` set every case's).

    python benchmarks/reach_margin.py --seeds 0,1,2 --total-steps 6000 --eval-every 1000
    python benchmarks/reach_margin.py --seeds 0,1,2,3,4 --hidden 128 --batch-size 128

Prints one line per run and a JSON object on the last line: {"cpu", "hidden", "batch_size" (null: the test's),
"runs": [{"algo", "collectors", "seed", "curve": [[env_steps, episodes, success], ...]}]}.
"""

from __future__ import annotations

import argparse
import csv
import json
import tempfile
import time
from pathlib import Path

from ebeac.config import TrainConfig
from ebeac.machine import cpu_model
from ebeac.run.trainer import Trainer

CASES = [("sac", 0), ("ebeac", 0), ("ebeac", 2)]
TEST_WIDTH = {"sac": 256, "ebeac": 128}
"""The test's hidden width and batch size per algorithm (``--hidden``/``--batch-size`` override them; another
algorithm gets the defaults, 256). ``results/amd/reach_margin.txt`` was measured with 256 for every case: remake it
with ``--hidden 256 --batch-size 256``."""


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--seeds", default="0,1,2")
    p.add_argument("--total-steps", type=int, default=6000)
    p.add_argument("--eval-every", type=int, default=1000)
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--cases", default=",".join(f"{a}:{c}" for a, c in CASES))
    p.add_argument("--hidden", type=int, help="hidden layer width of every case (default: the test's)")
    p.add_argument("--batch-size", type=int, help="minibatch size of every case (default: the test's)")
    args = p.parse_args()
    cases = [(c.split(":")[0], int(c.split(":")[1])) for c in args.cases.split(",")]
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in [int(s) for s in args.seeds.split(",")]:
            for algo, collectors in cases:
                run_dir = Path(tmp) / f"{algo}-{collectors}-{seed}"
                cfg = TrainConfig(
                    algo=algo, env_id="drake_env/Reach-v0", seed=seed, total_steps=args.total_steps,
                    learning_starts=500, eval_every=args.eval_every, eval_episodes=args.eval_episodes,
                    init_temperature=0.1, collectors=collectors, replays=False, tensorboard=False, progress=False,
                    run_dir=str(run_dir), hidden=args.hidden or TEST_WIDTH.get(algo, 256),
                    batch_size=args.batch_size or TEST_WIDTH.get(algo, 256),
                )  # fmt: skip
                t0 = time.perf_counter()
                Trainer(cfg).train()
                with open(run_dir / "metrics.csv") as f:
                    curve = [
                        [int(float(r["env_steps"])), int(float(r["episodes"])), float(r["eval_headline_success"])]
                        for r in csv.DictReader(f)
                    ]
                wall = time.perf_counter() - t0
                runs.append(dict(algo=algo, collectors=collectors, seed=seed, curve=curve, wall_s=round(wall, 1)))
                print(algo, collectors, seed, curve, f"{wall:.0f} s", flush=True)
    print(json.dumps({"cpu": cpu_model(), "hidden": args.hidden, "batch_size": args.batch_size, "runs": runs}))


if __name__ == "__main__":
    main()
