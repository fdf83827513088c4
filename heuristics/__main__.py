"""``python -m heuristics``: the heuristic families as a markdown table (for the README).

``python -m heuristics --env drake_env/Stack-v1`` prints it for that task: which object and goal the families read
(:mod:`heuristics.view`), and each family's values at the task's seeded start (``--seed``).
"""

from __future__ import annotations

import argparse
import sys

from .registry import available, get


def table(values: dict[str, list[float]] | None = None) -> str:
    head = "| name | dim | components (units in the names) | knowledge encoded |"
    rule = "|---|---|---|---|"
    if values is not None:
        head, rule = head + " at the start |", rule + "---|"
    rows = [head, rule]
    for name in available():
        h = get(name)
        comps = ", ".join(f"`{c}`" for c in h.components)
        row = f"| `{h.name}` | {h.dim} | {comps} | {h.knowledge} |"
        if values is not None:
            row += " " + ", ".join(f"{v:.3g}" for v in values[name]) + " |"
        rows.append(row)
    return "\n".join(rows)


def task_table(env_id: str, seed: int = 0) -> str:
    """The table for one registered env, with the view it reads and the values at its seeded start."""
    import gymnasium as gym

    from .wrapper import HeuristicObservation

    if "/" in env_id:
        __import__(env_id.split("/", 1)[0])  # registers the namespace's ids
    env = HeuristicObservation(gym.make(env_id), "all")
    try:
        obs, _ = env.reset(seed=seed)
        hs, view = env.heuristic_set, env.heuristic_set.view
        values = {name: obs["heuristic"][hs.slices[name]].tolist() for name in hs.names}
        layout = getattr(env.unwrapped, "observation_layout", {})
        names = {(v.start, v.stop): k for k, v in layout.items()}  # (slices are unhashable before Python 3.12)

        def name(sl, default):
            return names.get((sl.start, sl.stop), default)

        obj, goal = name(view.obj_pos, "cube_pos"), name(view.goal, "target_pos")
        extra = f" + {list(view.goal_offset)} m" if any(view.goal_offset) else ""
        com = f"`{name(view.obj_com, '?')}`" if view.obj_com is not None else "constant (its centre)"
        lines = [
            f"{env_id}: observation of {view.dim} values; active object `{obj.removesuffix('_pos')}` "
            f"(half-extents {list(view.half)} m, CoM: {com}), goal point `{goal}`{extra}; values at reset(seed={seed})",
            "",
            table(values),
        ]
        return "\n".join(lines)
    finally:
        env.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m heuristics", description="Print the heuristic families.")
    parser.add_argument("--env", help="a registered env id (drake_env/PickAndLift-v1, ...): its view and values")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.env is None:
        print(table())
        return 0
    try:
        print(task_table(args.env, args.seed))
    except Exception as exc:  # a user's mistake (unknown id, env without a view): one line, exit status 2
        print(f"python -m heuristics: {args.env}: {exc}".splitlines()[0], file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
