"""``python -m heuristics``: the heuristic families as a markdown table (for the README)."""

from __future__ import annotations

import sys

from .registry import available, get


def table() -> str:
    rows = ["| name | dim | components (units in the names) | knowledge encoded |", "|---|---|---|---|"]
    for name in available():
        h = get(name)
        comps = ", ".join(f"`{c}`" for c in h.components)
        rows.append(f"| `{h.name}` | {h.dim} | {comps} | {h.knowledge} |")
    return "\n".join(rows)


def main() -> int:
    print(table())
    return 0


if __name__ == "__main__":
    sys.exit(main())
