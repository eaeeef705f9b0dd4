"""benchmarks/startup.py reads ``-X importtime`` output right, writes the mesh twin it times
and refuses a baseline checkout without a venv."""

import subprocess
import sys

import pytest

from tentacle.benchmarks.startup import (SCENE, Tree, baseline_tree, cold_cache, import_times,
                                         write_mesh_scene)

SAMPLE = """import time: self [us] | cumulative | imported package
import time:       100 |        100 |   json.decoder
import time:       200 |        300 | json
import time:        50 |         50 |     b.c
import time:        70 |        120 |   b
import time:       400 |        520 | a
"""


def test_outermost_imports_are_totalled_and_each_module_is_found():
    times, total = import_times(SAMPLE)
    assert total == pytest.approx((300 + 520) * 1e-6, rel=1e-12)
    assert times["b"] == pytest.approx(120e-6, rel=1e-12) and "missing" not in times
    assert times["json.decoder"] == pytest.approx(100e-6, rel=1e-12)


def test_it_reads_a_real_interpreter_output():
    r = subprocess.run([sys.executable, "-X", "importtime", "-c", "import json"], capture_output=True,
                       text=True, check=True)
    times, total = import_times(r.stderr)
    assert "json" in times and 0.0 < times["json"] <= total


def test_the_mesh_scene_is_clutter_01_with_every_object_a_mesh_file(tmp_path):
    from tentacle import env

    path = write_mesh_scene(tmp_path / "m")
    twin, scene = env.Scene.load(path), env.Scene.load(SCENE)
    assert [o.name for o in twin.objects] == [o.name for o in scene.objects]
    assert all(isinstance(o, env.Mesh) and (path.parent / o.file).is_file() for o in twin.objects)
    assert [t.name for t in twin.targets] == [t.name for t in scene.targets]
    for m, o in zip(twin.objects, scene.objects):  # same pose
        assert m.position == pytest.approx(o.position, abs=1e-12)


def test_a_baseline_without_a_venv_is_refused_in_one_line(tmp_path):
    with pytest.raises(SystemExit, match="no .*python"):
        baseline_tree(tmp_path)


def test_a_cold_trial_sees_no_cache_and_leaves_the_cache_as_it_was(tmp_path):
    cache = tmp_path / "ik" / "__pycache__"
    cache.mkdir(parents=True)
    (cache / "k.nbi").write_text("index")
    (cache / "k.nbc").write_text("code")
    (cache / "m.pyc").write_text("bytecode")  # not numba's: stays where it is
    with cold_cache(Tree("t", sys.executable, tmp_path)):
        assert sorted(p.name for p in cache.iterdir()) == ["m.pyc"]
        (cache / "new.nbi").write_text("compiled in the trial")
    assert sorted(p.name for p in cache.iterdir()) == ["k.nbc", "k.nbi", "m.pyc"]
    assert (cache / "k.nbi").read_text() == "index"
