"""Learner updates/s of a git revision against the working tree, in one run: each tree's learner_throughput.py in turns.

    python benchmarks/learner_before_after.py [--rev main] [--rounds 3] -- [learner_throughput.py arguments]

The revision is exported (``git archive``) into a temporary folder and its own ``benchmarks/learner_throughput.py``
run on its own ``ebeac`` (an editable install of the working tree is bypassed for it); the working tree's runs
next, round after round, so that both see the same machine load. Each round is one ``learner_throughput.py`` call
per tree (default ``--threads 1 --rounds 1``); the median over rounds counts. JSON on the last line.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_RUN_IN_TREE = """
import runpy, sys
tree = sys.argv.pop(1)
sys.meta_path = [f for f in sys.meta_path if "editable" not in (type(f).__module__ + repr(f)).lower()]
sys.path.insert(0, tree)
import ebeac
assert ebeac.__file__.startswith(tree), ebeac.__file__
sys.argv[0] = tree + "/benchmarks/learner_throughput.py"
runpy.run_path(sys.argv[0], run_name="__main__")
"""


def measure(tree: Path, args: list[str]) -> dict:
    out = subprocess.run([sys.executable, "-c", _RUN_IN_TREE, str(tree), *args], capture_output=True, text=True,
                         check=True, cwd=tree)  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rev", default="main", help="the revision measured as 'before'")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("rest", nargs="*", help="arguments for learner_throughput.py (after --)")
    args = parser.parse_args()
    rest = args.rest or ["--threads", "1", "--rounds", "1", "--updates", "200"]
    keys = ("sac_updates_per_s", "ebeac_updates_per_s", "sb3_sac_updates_per_s")
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(["git", "archive", args.rev], cwd=ROOT, capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
        runs: dict[str, list[dict]] = {"before": [], "after": []}
        for k in range(args.rounds):
            for name, tree in (("before", Path(tmp)), ("after", ROOT)):
                result = measure(tree, rest)
                runs[name].append(result)
                print(f"round {k} {name}:", {key: round(result[key], 1) for key in keys if key in result}, flush=True)
    median = {name: {key: statistics.median(r[key] for r in rs) for key in keys if key in rs[0]}
              for name, rs in runs.items()}  # fmt: skip
    ratio = {key: median["after"][key] / median["before"][key] for key in median["after"] if key in median["before"]}
    print(json.dumps({"rev": args.rev, "args": rest, "median": median, "after_over_before": ratio}))


if __name__ == "__main__":
    main()
