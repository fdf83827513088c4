"""An upper bound on what fusing the bias additions could gain: our SAC update with every layer's bias deleted.

    python benchmarks/bias_bound.py [--rounds 4] [--updates 150] [--precision medium]

Not a learner (the maths is wrong without biases): it times ``Agent.update`` at Pick-and-Lift's sizes (one torch
thread, the default networks, batch 256, ``learner_throughput.ours``' data) with ``StackedMLP.forward`` as trained
and with a bias-free copy of it, in turns, ``--rounds`` times. Any fusion of the bias passes into the matmuls (or
into the ReLUs) gains at most the ratio printed. JSON on the last line: ``updates_per_s`` per mode (median) and
``bias_free_over_trained``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import torch
from learner_throughput import ours


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("--updates", type=int, default=150)
    parser.add_argument("--precision", default="medium", help="torch.set_float32_matmul_precision value")
    args = parser.parse_args()
    import ebeac.algos.networks as nw

    torch.set_num_threads(1)
    torch.set_float32_matmul_precision(args.precision)
    steps = ours("sac", 20_000, {})
    trained = nw.StackedMLP.forward

    def bias_free(self, x, extra=None):
        if x.dim() == 2:
            x = x.expand(self.n, -1, -1)
        h = torch.bmm(x, self.w_in)
        if extra is not None:
            h = h.baddbmm_(extra, self.w_extra)
        for w in self.weights:
            h = torch.bmm(torch.relu_(h), w)
        return h

    modes = {"trained": trained, "bias_free": bias_free}
    rates: dict[str, list[float]] = {m: [] for m in modes}
    steps(30)
    for _ in range(args.rounds):
        for name, forward in modes.items():
            nw.StackedMLP.forward = forward
            steps(5)
            t0 = time.perf_counter()
            steps(args.updates)
            rates[name].append(args.updates / (time.perf_counter() - t0))
    nw.StackedMLP.forward = trained
    out = {f"{m}_updates_per_s": round(statistics.median(r), 1) for m, r in rates.items()}
    ratio = statistics.median(rates["bias_free"]) / statistics.median(rates["trained"])
    out["bias_free_over_trained"] = round(ratio, 3)
    out.update(rounds={m: [round(x, 1) for x in r] for m, r in rates.items()}, precision=args.precision)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
