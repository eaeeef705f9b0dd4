"""Another commit's code, run side by side with this tree's in a child process.

``git archive`` unpacks the commit into a folder; the child runs with that folder as its
working directory, so ``python -c`` and ``python -m`` import the commit's packages from
there, with no ``sys.path`` or ``PYTHONPATH`` changes. A commit in the one-import-name layout
(``tentacle.ik`` is the folder ``ik/``, mapped by setuptools' ``package-dir``) gets its
folders linked under its ``tentacle/`` so that the mapping holds in the unpacked tree too;
an older commit's packages are top-level names (``import ik``), as they were then.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: The folders that setuptools maps to ``tentacle.<name>`` in the one-import-name layout.
SUBPACKAGES = ("core", "ik", "env", "planner", "driver", "benchmarks")


def one_import_name(tree: Path) -> bool:
    """Whether ``tree`` maps its folders under ``tentacle`` (``"tentacle.ik" = "ik"``)."""
    pyproject = Path(tree) / "pyproject.toml"
    return pyproject.is_file() and '"tentacle.ik" = "ik"' in pyproject.read_text()


def unpack(commit: str, dest: Path, paths: tuple[str, ...] = (), root: Path = ROOT) -> Path:
    """``commit``'s tree (or only ``paths`` of it, plus its pyproject.toml) in ``dest``,
    importable from ``dest`` as its working directory."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    wanted = list(paths) + (["pyproject.toml"] if paths else [])
    data = subprocess.run(["git", "-C", str(root), "archive", commit, *wanted],
                          capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=data, check=True)
    if one_import_name(dest):
        (dest / "tentacle").mkdir(exist_ok=True)
        for name in SUBPACKAGES:
            link = dest / "tentacle" / name
            if (dest / name).is_dir() and not link.exists():
                link.symlink_to(Path("..") / name, target_is_directory=True)
    return dest


def ik_import(tree: Path) -> str:
    """The statement that imports ``tree``'s ``ik`` package as ``ik`` (run from ``tree``)."""
    return "from tentacle import ik" if one_import_name(tree) else "import ik"
