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
