"""The layers point one way (README, Layout): no module imports a package above its own."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: What each package may import of the project's packages (itself always).
ALLOWED = {
    "core": set(),
    "ik": {"core"},
    "env": {"core", "ik"},
    "planner": {"core", "ik", "env"},
    "driver": {"core", "ik", "env"},
    "benchmarks": {"core", "ik", "env", "planner", "driver"},
    "tentacle": {"core", "ik", "env", "planner", "driver", "benchmarks"},
}


def _package_of(module: str) -> str:
    """The layer a dotted module name belongs to: ``tentacle.env.scene`` -> ``env``."""
    parts = module.split(".")
    if parts[0] != "tentacle":
        return parts[0]
    return parts[1] if len(parts) > 1 and parts[1] in ALLOWED else "tentacle"


def _imports(path: Path) -> set[str]:
    """Project layers imported anywhere in a module (also inside functions)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {_package_of(a.name) for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module == "tentacle":  # from tentacle import env, ik
                out |= {a.name if a.name in ALLOWED else "tentacle" for a in node.names}
            else:
                out.add(_package_of(node.module))
    return out & set(ALLOWED)


def test_only_tentacle_is_imported_at_the_top_level():
    """One import name: no module imports the subpackages by their folder names."""
    bad = []
    for f in sorted(ROOT.glob("*/**/*.py")):
        if f.relative_to(ROOT).parts[0] not in set(ALLOWED) | {"tests", "docs"}:
            continue
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module] if isinstance(node, ast.ImportFrom) and node.level == 0
                     and node.module else [])
            bad += [f"{f.relative_to(ROOT)}: {n}" for n in names
                    if n.split(".")[0] in set(ALLOWED) - {"tentacle"}]
    assert not bad, bad


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_no_package_imports_one_above_it(package):
    bad = {}
    for f in sorted((ROOT / package).rglob("*.py")):
        above = _imports(f) - ALLOWED[package] - {package}
        if above:
            bad[str(f.relative_to(ROOT))] = sorted(above)
    assert not bad, f"{package} imports above its layer: {bad}"


def _module_graph(package: str) -> dict[str, set[str]]:
    """Module -> the modules of the same package it imports (anywhere, also in functions)."""
    folder = ROOT / package
    mods = {f.stem for f in folder.glob("*.py") if f.stem != "__init__"}
    graph = {}
    for m in sorted(mods):
        out = set()
        for node in ast.walk(ast.parse((folder / f"{m}.py").read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                parts = node.module.split(".")
                if parts[:2] == ["tentacle", package]:
                    if len(parts) > 2:
                        out.add(parts[2])
                    else:  # from tentacle.env import scene, collision
                        out |= {a.name for a in node.names if a.name in mods}
            elif isinstance(node, ast.Import):
                for a in node.names:
                    parts = a.name.split(".")
                    if parts[:2] == ["tentacle", package] and len(parts) > 2:
                        out.add(parts[2])
        graph[m] = (out & mods) - {m}
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` (as a list of modules, first == last), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                return stack[stack.index(n):] + [n]
            if n not in state:
                found = visit(n)
                if found:
                    return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


def test_cycle_finder_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set(), "c": {"a", "b"}}) is None


@pytest.mark.parametrize("package", ["env", "planner"])
def test_no_import_cycle_within_the_package(package):
    """Loaders load, checkers check: scene -> witness -> collision -> scene is gone (issue 22)."""
    assert _cycle(_module_graph(package)) is None
