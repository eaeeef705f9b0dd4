"""``tentacle render`` refuses to draw a plan or tour in a scene it was not made in, as
``tentacle execute`` refuses to run it (issue 22, papercuts)."""

from __future__ import annotations

import shutil

import pytest
import yaml

from tentacle.cli import main
from tests.tentacle.conftest import SCENE, make_plan


@pytest.fixture
def plan_and_scene(tmp_path):
    scene = tmp_path / SCENE.name
    shutil.copy(SCENE, scene)
    plan = tmp_path / "plan.json"
    make_plan(scene, plan)
    return plan, scene


def _edit_scene(scene, **changes):
    data = yaml.safe_load(scene.read_text())
    for key, value in changes.items():
        data[key] = value
    scene.write_text(yaml.safe_dump(data))


@pytest.mark.parametrize("changes, key", [
    ({"start": [0.3, 0.1, -0.2, 0.1, 0.2, -0.1]}, "start"),
    ({"base": {"position": [0.0, 0.0, 0.5], "rpy": [0.0, 0.0, 0.0]}}, "base"),
])
def test_render_refuses_a_plan_whose_scene_changed(plan_and_scene, tmp_path, capsys, changes, key):
    plan, scene = plan_and_scene
    png = tmp_path / "p.png"
    from tentacle.content import load

    assert load(plan).scene is not None  # drawn in the scene it was made in
    _edit_scene(scene, **changes)
    for command in (["render", str(plan), "-o", str(png)],
                    ["execute", str(plan), "--port", "sim", "--dry-run"]):
        assert main(command) == 1
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and f"key '{key}'" in err and "scene" in err, err
    assert not png.exists()  # nothing half-written
