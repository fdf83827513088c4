"""Where two AsyncVectorEnv workers lose their speed-up: the per-step round trip to a worker process.

    python benchmarks/vector_env_latency.py [--steps 2000]

Measures Pick-and-Lift (default heuristics, random actions) steps/s in process, with one AsyncVectorEnv worker and
with two, in one run (``env_throughput.single`` and ``env_throughput.vector``). One worker does the same
simulation as in process, so ``round_trip_ms = 1000/async1 − 1000/in_process`` is the pipe-and-wake-up cost the
lock-step vector env adds to every step. JSON on the last line.
"""

from __future__ import annotations

import argparse
import json

from env_throughput import DEFAULT_HEURISTICS, single, vector

ENV = "drake_env/PickAndLift-v0"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="env steps per measurement")
    args = parser.parse_args()
    local = single(ENV, args.steps, DEFAULT_HEURISTICS)
    one = vector(ENV, args.steps, workers=1, heuristics=DEFAULT_HEURISTICS)
    two = vector(ENV, args.steps, workers=2, heuristics=DEFAULT_HEURISTICS)
    out = {
        "in_process_steps_per_s": round(local, 1),
        "async1_steps_per_s": round(one, 1),
        "async2_steps_per_s": round(two, 1),
        "async2_over_in_process": round(two / local, 3),
        "async2_over_async1": round(two / one, 3),
        "round_trip_ms": round(1000 / one - 1000 / local, 3),
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
