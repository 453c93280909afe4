"""The tree obeys docs/DESIGN.md "Who may import whom": every import of gmn, gmn.export and gmn_edge
modules, at module level or inside a function, points down the layer table, and none closes a cycle."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# Source folder -> the package name it is installed as (pyproject.toml's package-dir).
SOURCES = {"gmn": ROOT / "gmn", "gmn.export": ROOT / "export", "gmn_edge": ROOT / "edge_runtime" / "gmn_edge"}

# docs/DESIGN.md, "Who may import whom": layer -> (its modules, the layers it may import besides itself).
BELOW_EVAL = ("base", "data", "models", "envs")
LAYERS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "base": (("gmn", "gmn.io", "gmn.observation", "gmn.native", "gmn.mkl_dispatch"), ()),
    "data": (("gmn.data",), ("base",)),
    "models": (("gmn.models",), ("base", "data")),
    "envs": (("gmn.envs",), ("base", "data")),
    "rl": (("gmn.rl",), BELOW_EVAL),
    "eval": (("gmn.eval",), BELOW_EVAL),
    "train": (("gmn.train",), BELOW_EVAL + ("rl", "eval")),
    "export": (("gmn.export",), BELOW_EVAL + ("edge",)),
    "edge_sim": (("gmn.edge_sim",), BELOW_EVAL + ("eval", "edge")),
    "commands": (("gmn.cli", "gmn.quickstart", "gmn.study"), BELOW_EVAL + ("rl", "eval", "train", "export", "edge_sim", "edge")),
    "edge": (("gmn_edge",), ()),
}


def module_files() -> dict[str, Path]:
    """Installed module name -> source file, for every module of the three trees."""
    out = {}
    for package, folder in SOURCES.items():
        for path in sorted(folder.rglob("*.py")):
            parts = list(path.relative_to(folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join([package, *parts])] = path
    return out


MODULES = module_files()


def imports_of(name: str, path: Path) -> list[tuple[str, int]]:
    """(imported module, line) for each import of a module of the trees in ``name``, at module level
    or inside a function alike.

    ``from a import b`` imports the module ``a.b`` when there is one, else ``a``; relative imports
    are resolved against the package of ``name``."""
    tree = ast.parse(path.read_text(), str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module
            targets = [f"{module}.{a.name}" if f"{module}.{a.name}" in MODULES else module for a in node.names]
        else:
            continue
        for t in dict.fromkeys(targets):  # once per statement
            if t.split(".")[0] in ("gmn", "gmn_edge", "export"):
                found.append((t, node.lineno))
    return found


def layer_of(module: str) -> str | None:
    """The layer whose prefix is the longest match (``gmn`` alone is the root package itself)."""
    best, length = None, -1
    for layer, (prefixes, _) in LAYERS.items():
        for p in prefixes:
            hit = module == p if p == "gmn" else (module == p or module.startswith(p + "."))
            if hit and len(p) > length:
                best, length = layer, len(p)
    return best


GRAPH = {name: imports_of(name, path) for name, path in MODULES.items()}


def test_every_module_has_a_layer():
    assert [m for m in MODULES if layer_of(m) is None] == []


def test_imports_point_down_the_layer_table():
    bad = []
    for name, imports in GRAPH.items():
        src = layer_of(name)
        allowed = {src, *LAYERS[src][1]}
        for target, line in imports:
            if target not in MODULES:
                bad.append(f"{MODULES[name].relative_to(ROOT)}:{line} imports {target}, which is not a module of the tree")
            elif layer_of(target) not in allowed:
                bad.append(f"{MODULES[name].relative_to(ROOT)}:{line} ({src}) imports {target} ({layer_of(target)})")
    assert bad == [], "imports against docs/DESIGN.md 'Who may import whom':\n" + "\n".join(bad)


def test_no_import_cycles():
    """No cycle among the modules, counting imports inside functions too: a lazy import that closes
    a cycle is still two modules that each need the other."""
    edges = {name: sorted({t for t, _ in imports if t in MODULES and t != name}) for name, imports in GRAPH.items()}
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    cycles = []

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for nxt in edges[node]:
            if state.get(nxt) == 1:
                cycles.append(" -> ".join(path[path.index(nxt):] + [node, nxt]) if nxt in path else f"{node} -> {nxt}")
            elif nxt not in state:
                visit(nxt, path + [node])
        state[node] = 2

    for node in edges:
        if node not in state:
            visit(node, [])
    assert cycles == [], "import cycles:\n" + "\n".join(cycles)


def test_cli_targets_are_modules_of_the_tree():
    """``gmn <command>`` imports its module by name (a string the import scan above cannot see)."""
    from gmn.cli import SUBCOMMANDS

    targets = [t for v in SUBCOMMANDS.values() for t in (v.values() if isinstance(v, dict) else [v])]
    assert [t for t in targets if t.partition(":")[0] not in MODULES] == []


def test_pyproject_installs_every_package():
    tomllib = pytest.importorskip("tomllib")
    setup = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    packages = sorted(m for m, p in MODULES.items() if p.name == "__init__.py" and not m.startswith("gmn_edge"))
    assert sorted(setup["packages"]) == packages
    assert setup["package-dir"] == {"gmn.export": "export"}
