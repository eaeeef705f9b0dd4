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


def _imports(path: Path) -> set[str]:
    """Top-level project packages imported anywhere in a module (also inside functions)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module.split(".")[0])
    return out & set(ALLOWED)


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_no_package_imports_one_above_it(package):
    bad = {}
    for f in sorted((ROOT / package).rglob("*.py")):
        above = _imports(f) - ALLOWED[package] - {package}
        if above:
            bad[str(f.relative_to(ROOT))] = sorted(above)
    assert not bad, f"{package} imports above its layer: {bad}"
