"""Loaders load, checkers check (issue 22, item 2): ``Scene.load`` reads data only, and the
witnesses are certified by the commands with the arm each command was given."""

from __future__ import annotations

import pytest

from tentacle import env
from tentacle.cli import main

LONG = ["--lengths", *["0.06"] * 7]


@pytest.fixture(scope="module")
def long_arm_scene(tmp_path_factory):
    """A scene generated (and its witnesses certified) for an arm of 0.06 m links."""
    out = tmp_path_factory.mktemp("scene") / "s.yaml"
    assert main(["scene", "generate", "shelf", "--seed", "1", "--targets", "2", "-o", str(out),
                 *LONG]) == 0
    return out


def test_scene_load_builds_no_checker(long_arm_scene, monkeypatch):
    def refuse(*a, **k):
        raise AssertionError("Scene.load built a collision checker")

    monkeypatch.setattr(env.collision.CollisionChecker, "__init__", refuse)
    scene = env.Scene.load(long_arm_scene)
    assert all(t.witness is not None for t in scene.targets)


def test_scene_check_certifies_with_the_commands_arm(long_arm_scene, capsys):
    """Certified for the long arm: good for it, and refused, in one line, for the default
    arm (before, loading checked every scene against the default arm, whatever --lengths)."""
    assert main(["scene", "check", str(long_arm_scene), *LONG]) == 0
    out = capsys.readouterr().out
    assert "2/2 targets ok" in out
    assert main(["scene", "check", str(long_arm_scene)]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "witness" in err and "does not reach the target" in err


def test_other_commands_load_a_scene_of_another_arm(long_arm_scene, tmp_path, capsys):
    """plan with the long arm loads the long arm's scene (no hidden default-arm check)."""
    scene = env.Scene.load(long_arm_scene)
    out = tmp_path / "p.json"
    rc = main(["plan", str(long_arm_scene), "--target", scene.targets[0].name, "--seed", "0",
               "--time", "0.5", "--out", str(out), *LONG])
    cap = capsys.readouterr()
    assert rc in (0, 2) and out.is_file(), cap.out + cap.err


def test_check_witnesses_uses_the_callers_checker(long_arm_scene):
    from tentacle import ik

    scene = env.Scene.load(long_arm_scene)
    env.check_witnesses(scene, env.CollisionChecker(scene, ik.Arm(lengths=(0.06,) * 7)))
    with pytest.raises(env.SceneError, match="does not reach the target"):
        env.check_witnesses(scene, env.CollisionChecker(scene, ik.Arm()))
