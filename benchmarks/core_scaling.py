"""How much two independent processes get out of this machine's two cores, by kind of work.

    python benchmarks/core_scaling.py [--seconds 8] [--kinds python,matmul,env]

For each kind of work, one process runs it alone for ``--seconds``, then two identical processes run it side by
side (no communication at all: separate interpreters, no pipes, no shared memory). ``scaling`` is the two
processes' summed rate over the lone one's (2.0: the cores are independent). Kinds:

* ``python``: a pure-Python integer loop (little floating point, small working set);
* ``matmul``: float32 256×256 matmuls with one torch thread (AVX-512/AMX floating point);
* ``env``: ``drake_env/PickAndLift-v0`` steps with the default heuristics and random actions (Drake + Pinocchio).

If two AsyncVectorEnv workers scale worse than ``env`` here, the loss is in the vector-env plumbing; if ``env``
itself scales like that, it is the machine (e.g. two vCPUs that share one physical core or its floating-point
units). JSON on the last line.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import time


def _python(seconds: float) -> float:
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        x = 0
        for i in range(10_000):
            x += i * i
        n += 1
    return n / (time.perf_counter() - t0)


def _matmul(seconds: float) -> float:
    import torch

    torch.set_num_threads(1)
    a, b = torch.randn(256, 256), torch.randn(256, 256)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(20):
            a @ b
        n += 20
    return n / (time.perf_counter() - t0)


def _env(seconds: float) -> float:
    import numpy as np

    from ebeac.rollout.envs import make_env

    env = make_env("drake_env/PickAndLift-v0", "distance,alignment,grasp")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(50):  # warm-up
        env.step(rng.uniform(-1, 1, 4).astype(np.float32))
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        _, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        n += 1
        if term or trunc:
            env.reset()
    env.close()
    return n / (time.perf_counter() - t0)


KINDS = {"python": _python, "matmul": _matmul, "env": _env}


def _worker(kind: str, seconds: float, start, out) -> None:
    start.wait()
    out.put(KINDS[kind](seconds))


def rates(kind: str, procs: int, seconds: float) -> list[float]:
    ctx = mp.get_context("spawn")  # fresh interpreters: nothing shared with this one
    start, out = ctx.Barrier(procs + 1), ctx.Queue()
    ps = [ctx.Process(target=_worker, args=(kind, seconds, start, out)) for _ in range(procs)]
    for p in ps:
        p.start()
    start.wait()
    result = [out.get() for _ in ps]
    for p in ps:
        p.join()
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=8.0)
    parser.add_argument("--kinds", default="python,matmul,env")
    args = parser.parse_args()
    summary = {}
    for kind in args.kinds.split(","):
        alone = rates(kind, 1, args.seconds)[0]
        pair = rates(kind, 2, args.seconds)
        summary[kind] = {
            "alone_per_s": round(alone, 1),
            "side_by_side_per_s": [round(r, 1) for r in pair],
            "scaling": round(sum(pair) / alone, 3),
        }
        print(kind, json.dumps(summary[kind]), flush=True)
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
