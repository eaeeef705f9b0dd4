"""The numba cache is keyed on every source a kernel compiles in (core/jitcache.py).

The cross-module test runs a copy of the package in subprocesses: it compiles a fastcheck
kernel that inlines narrowphase's ``seg_seg_dist``, loads it back from the cache, then edits
the copied narrowphase only and sees the fastcheck kernel's result change.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tentacle.core import jitcache
from tentacle.env import fastcheck, narrowphase
from tentacle.ik import kernel, poly

ROOT = Path(__file__).resolve().parents[2]

# _pair_distance of links 0 and 2: unit segments 1 m apart, zero radii -> 1.0
PROBE = """
import json, numpy as np
import tentacle.env
from tentacle.env import fastcheck
A = np.zeros((7, 3)); B = np.zeros((7, 3))
B[0] = (1.0, 0.0, 0.0); A[2] = (0.0, 1.0, 0.0); B[2] = (1.0, 1.0, 0.0)
d = fastcheck._pair_distance(A, B, np.zeros(fastcheck.A_SIZE), 0, 2, 1e9)
st = fastcheck._pair_distance.stats
print(json.dumps({"d": d, "hits": sum(st.cache_hits.values()), "misses": sum(st.cache_misses.values()),
                  "file": tentacle.env.__file__}))
"""


def _copy_package(dst: Path) -> Path:
    """The installed layout of the package (tentacle/, tentacle/core, ...), without caches."""
    site = dst / "site"
    ignore = shutil.ignore_patterns("__pycache__")
    shutil.copytree(ROOT / "tentacle", site / "tentacle", ignore=ignore)
    for sub in ("core", "ik", "env"):
        shutil.copytree(ROOT / sub, site / "tentacle" / sub, ignore=ignore)
    return site


def _probe(site: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(site), NUMBA_CACHE_DIR="")
    env.pop("NUMBA_DISABLE_JIT", None)
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, cwd=site, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_editing_narrowphase_changes_the_cached_fastcheck_kernel(tmp_path):
    site = _copy_package(tmp_path)
    first = _probe(site)
    assert Path(first["file"]).resolve().is_relative_to(site.resolve())  # the copy ran
    assert first["d"] == pytest.approx(1.0, abs=1e-12) and first["misses"] == 1
    again = _probe(site)
    assert again["d"] == pytest.approx(1.0, abs=1e-12)
    assert again["hits"] == 1 and again["misses"] == 0  # the cache is used when nothing changed

    src = site / "tentacle" / "env" / "narrowphase.py"
    text = src.read_text()
    doc = '    """Distance between segments p0-p1 and q0-q1 (Ericson 5.1.9, degenerate cases handled)."""\n'
    assert text.count(doc) == 1
    src.write_text(text.replace(doc, doc + "    return 42.0\n"))
    edited = _probe(site)
    assert edited["d"] == pytest.approx(42.0)  # the edit of narrowphase reached fastcheck's kernel
    assert edited["misses"] == 1 and edited["hits"] == 0


def test_every_jitted_module_is_keyed_on_its_whole_group():
    for mod in (fastcheck, narrowphase):
        group = jitcache.group_of(mod.__file__)
        assert group is not None and Path(narrowphase.__file__).resolve() in group.files
        assert Path(fastcheck.__file__).resolve() in group.files
    ik_group = jitcache.group_of(kernel.__file__)
    assert ik_group is not None and Path(poly.__file__).resolve() in ik_group.files
    assert jitcache.group_of(__file__) is None
    # numba picks the group locator for these functions, with the group's stamp
    loc = fastcheck.edge_kernel._cache._impl.locator
    assert loc.get_source_stamp() == ("tentacle.core.jitcache/1", jitcache.group_of(fastcheck.__file__).stamp())


def test_every_module_with_jitted_code_is_in_a_group():
    """A jitted module outside every group would be keyed on its own file alone (stale risk)."""
    for pkg in ("ik", "env"):
        for f in sorted((ROOT / pkg).glob("*.py")):
            if "@njit" in f.read_text() or "numba.njit" in f.read_text():
                assert jitcache.group_of(f) is not None, f"{pkg}/{f.name} has jitted code outside a group"


def test_a_group_stamp_follows_every_file(tmp_path):
    for name in ("a", "b"):
        (tmp_path / f"{name}.py").write_text(f"X = '{name}'\n")
    group = jitcache.key_on_sources("test group", str(tmp_path / "a.py"), ("a", "b"), 1.0)
    s0 = group.stamp()
    (tmp_path / "b.py").write_text("X = 'B'\n")
    assert group.stamp() != s0
    with pytest.raises(FileNotFoundError, match="missing"):
        jitcache.key_on_sources("test group", str(tmp_path / "a.py"), ("a", "missing"), 1.0)


def _run_probe(cache_dir: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir))
    env.pop("NUMBA_DISABLE_JIT", None)
    script = "import logging; logging.basicConfig(format='%(message)s')\n" + PROBE
    return subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True,
                          timeout=300)


def test_a_cold_cache_says_so_once_on_stderr(tmp_path):
    cold = _run_probe(tmp_path)
    assert cold.returncode == 0, cold.stderr
    lines = [ln for ln in cold.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, cold.stderr
    assert "compiling tentacle's collision kernels (cold numba cache)" in lines[0]
    assert "s, once" in lines[0] and str(tmp_path) in lines[0]  # how long, and where the cache is
    warm = _run_probe(tmp_path)
    assert warm.returncode == 0 and warm.stderr.strip() == ""
    assert json.loads(warm.stdout.splitlines()[-1])["hits"] == 1


#: Sibling modules a jitted module may import without being in its group: nothing of them is
#: compiled into a kernel (scene: the object classes, used by the Python side only).
NOT_COMPILED_IN = {"env": {"scene", "errors"}, "ik": set()}


def test_what_a_jitted_module_imports_from_its_package_is_in_its_group():
    """A constant or function imported from a sibling is frozen into the kernels: the sibling
    must be in the group, or an edit of it would leave them stale."""
    import re

    for pkg, exempt in NOT_COMPILED_IN.items():
        for f in sorted((ROOT / pkg).glob("*.py")):
            group = jitcache.group_of(f)
            if group is None or f.name == "jitcache.py":
                continue
            names = set(re.findall(rf"^from tentacle\.{pkg}\.(\w+) import", f.read_text(), re.M))
            names |= {m for line in re.findall(rf"^from tentacle\.{pkg} import (.+)$", f.read_text(), re.M)
                      for m in re.split(r"[,\s]+", line) if m}
            for name in names - exempt:
                assert (ROOT / pkg / f"{name}.py").resolve() in group.files, \
                    f"{pkg}/{f.name} imports {name}, which is not in its group"
