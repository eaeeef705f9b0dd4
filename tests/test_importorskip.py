"""``pytest.importorskip`` is for optional extras only: a required dependency that is missing
must fail the suite, not skip part of it (a broken install would look like a green run)."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# distribution name -> import name, where they differ
IMPORT_NAME = {"python-fcl": "fcl", "pyyaml": "yaml", "manifold3d": "manifold3d",
               "dynamixel-sdk": "dynamixel_sdk", "pyserial": "serial"}


def _required_imports() -> set[str]:
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    names = {re.split(r"[<>=\[ ;]", d, maxsplit=1)[0].strip().lower() for d in deps}
    return {IMPORT_NAME.get(n, n.replace("-", "_")) for n in names}


def test_required_dependencies_are_never_importorskipped():
    required = _required_imports()
    assert {"numpy", "numba", "fcl", "trimesh", "yaml"} <= required
    found = []
    for f in sorted((ROOT / "tests").rglob("*.py")):
        for m in re.finditer(r"importorskip\(\s*[\"']([\w.]+)[\"']", f.read_text()):
            if m.group(1).split(".")[0] in required:
                found.append(f"{f.relative_to(ROOT)}: {m.group(1)}")
    assert not found, f"required dependencies skipped instead of failing: {found}"
