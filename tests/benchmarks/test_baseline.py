"""benchmarks.baseline: another commit's code imports from its unpacked tree, in either layout,
without sys.path or PYTHONPATH changes (issue 22 item 8)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from tentacle.benchmarks import baseline

# The last commit with top-level packages (import ik), and the first with one import name.
OLD_LAYOUT, ONE_NAME = "6577968", "56ec450"


@pytest.mark.parametrize("commit, one_name", [(OLD_LAYOUT, False), (ONE_NAME, True)])
def test_the_child_imports_the_commits_own_ik(tmp_path, commit, one_name):
    tree = baseline.unpack(commit, tmp_path / "tree", paths=("ik", "core", "tentacle"))
    assert baseline.one_import_name(tree) is one_name
    code = baseline.ik_import(tree) + "; import sys; print(ik.__file__); print(sys.path[0] == '')"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    r = subprocess.run([sys.executable, "-c", code], cwd=tree, env=env, capture_output=True,
                       text=True, check=True)
    ik_file, cwd_first = r.stdout.split()
    assert ik_file.startswith(str(tree)), ik_file  # not this tree's installed ik
    assert cwd_first == "True"  # python's own rule for -c: the working directory comes first


def test_this_tree_is_in_the_one_import_name_layout():
    assert baseline.one_import_name(baseline.ROOT)
    assert baseline.ik_import(baseline.ROOT) == "from tentacle import ik"
