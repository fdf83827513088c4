"""The package's layout rules (ebeac/__init__.py): no import cycle, local imports included; no module over 400 lines;
``ebeac``'s folders import only from their own layer and the layers before it; the analysis modules import no torch.

The graph is read from the source (every ``import`` statement anywhere in a module, except under ``if TYPE_CHECKING:``),
plus one edge per algorithm registry entry point (``AlgoSpec.learner``), which is imported by name at run time.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("ebeac", "heuristics", "drake_env", "models")
MAX_LINES = 400

LAYERS = ("base", "algos", "rollout", "eval", "run", "analysis")
"""ebeac's layers in order; a module may import from its own layer and the ones before it (analysis: base only)."""
BASE_IN_FOLDERS = {"ebeac.algos.registry"}
"""Modules inside a folder that belong to the base layer (plain data that ``ebeac.config`` reads)."""
TORCH_FREE = {"ebeac.config", "ebeac.errors", "ebeac.files", "ebeac.machine", "ebeac.algos.registry", "ebeac.algos"}
"""Base modules without torch at import time (``ebeac.machine`` imports it inside the functions that need it): the
only ones the analysis layer may import."""


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}


def _type_checking_only(node: ast.AST, parents: dict[ast.AST, ast.AST]) -> bool:
    while node in parents:
        node = parents[node]
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            return True
    return False


def imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The project modules ``name`` imports (``from a import b`` counts as ``a.b`` when that is a module)."""
    tree = ast.parse(path.read_text())
    parents = {child: node for node in ast.walk(tree) for child in ast.iter_child_nodes(node)}
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(tree):
        if not isinstance(node, ast.Import | ast.ImportFrom) or _type_checking_only(node, parents):
            continue
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        else:
            base = node.module or ""
            if node.level:
                base = ".".join(
                    package.split(".")[: len(package.split(".")) - node.level + 1] + ([base] if base else [])
                )
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]
        for target in targets:
            while target and target not in known:  # a name inside a module: the module
                target = target.rpartition(".")[0]
            if target and target != name:
                out.add(target)
    return out


def graph() -> dict[str, set[str]]:
    mods = modules()
    known = set(mods)
    edges = {name: imports(name, path, known) for name, path in mods.items()}
    from ebeac.algos import registry

    for spec in registry.REGISTRY.values():  # entry points, imported by name
        edges["ebeac.algos.learner"].add(spec.learner.partition(":")[0])
    return edges


def find_cycle(edges: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt) :] + [nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(edges):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def layer(name: str) -> str:
    parts = name.split(".")
    if name in BASE_IN_FOLDERS or len(parts) == 2 and name not in (f"ebeac.{x}" for x in LAYERS) or name == "ebeac":
        return "base"
    return parts[1]


def test_no_import_cycle_local_imports_included():
    cycle = find_cycle(graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_the_cycle_finder_finds_a_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_no_module_over_the_limit():
    sizes = {name: len(path.read_text().splitlines()) for name, path in modules().items()}
    over = {name: n for name, n in sizes.items() if n > MAX_LINES}
    assert not over, f"modules over {MAX_LINES} lines: {over}"


def test_ebeac_folders_follow_the_dependency_rule():
    bad = []
    for name, targets in graph().items():
        if not name.startswith("ebeac"):
            continue
        mine = layer(name)
        for target in targets:
            if not target.startswith("ebeac"):
                continue
            theirs = layer(target)
            if mine == "analysis":
                ok = theirs == "analysis" or target in TORCH_FREE
            elif mine == "base":
                ok = theirs == "base" or target == "ebeac.algos"  # a base module inside algos/ imports its package
            else:
                ok = theirs != "analysis" and LAYERS.index(theirs) <= LAYERS.index(mine)
            if not ok and name != "ebeac":  # the package's lazy API names modules of every layer
                bad.append(f"{name} ({mine}) -> {target} ({theirs})")
    assert not bad, "imports against the layer order:\n" + "\n".join(sorted(bad))


@pytest.mark.parametrize("command", ["ebeac.analysis.cli", "ebeac.config", "ebeac.algos.registry"])
def test_analysis_imports_no_torch(command):
    code = f"import sys, {command}; assert 'torch' not in sys.modules, sorted(m for m in sys.modules if 'torch' in m)"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)
