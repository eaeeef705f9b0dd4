"""``tentacle plan``: exit codes, plan.json and the picture."""

from __future__ import annotations

import json

import pytest

from tentacle.cli import main


@pytest.fixture(scope="module")
def scene_file(clutter, tmp_path_factory):
    scene, _ = clutter
    path = tmp_path_factory.mktemp("scene") / "clutter.yaml"
    scene.save(path)
    return path


def test_solved_exits_0_and_writes_plan_and_png(scene_file, tmp_path, capsys):
    out, png = tmp_path / "plan.json", tmp_path / "plan.png"
    rc = main(["plan", str(scene_file), "--target", "t0", "--seed", "1", "--time", "1",
               "--out", str(out), "--png", str(png)])
    assert rc == 0, capsys.readouterr()
    assert json.loads(out.read_text())["status"] == "solved"
    assert png.stat().st_size > 10_000
    assert "solved" in capsys.readouterr().out


def test_not_solved_exits_2_with_a_reason(clutter, tmp_path, capsys):
    scene, _ = clutter
    bad = tmp_path / "bad-start.yaml"
    scene.replace(start=(3.0,) * 6).save(bad)  # outside the joint limits
    out = tmp_path / "plan.json"
    rc = main(["plan", str(bad), "--target", "t0", "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 2 and "not solved" in text and "limits" in text
    assert len(text.strip().splitlines()) == 1
    assert json.loads(out.read_text())["status"] == "invalid_start"


@pytest.mark.parametrize("extra", [["--target", "nope"], ["--target", "t0", "--planner", "X"],
                                   ["--target", "t0", "--strategy", "X"],
                                   ["--target", "t0", "--param", "bogus=1"],
                                   ["--target", "t0", "--time", "-1"]])
def test_bad_input_exits_1(scene_file, tmp_path, extra, capsys):
    rc = main(["plan", str(scene_file), "--out", str(tmp_path / "p.json"), *extra])
    assert rc == 1
    assert "error" in capsys.readouterr().err


def test_every_target_table(scene_file, tmp_path, capsys):
    rc = main(["plan", str(scene_file), "--all", "--seed", "2", "--out", str(tmp_path / "p.json")])
    text = capsys.readouterr().out
    assert rc in (0, 2) and "solved" in text
    assert len(list(tmp_path.glob("p-*.json"))) == 3
