"""``tentacle tour``: exit codes, tour.json, the table, bad input in one line."""

from __future__ import annotations

import json

import numpy as np
import pytest

import env
from planner import read_tour
from tentacle.cli import main


@pytest.fixture(scope="module")
def scene_file(clutter, tmp_path_factory):
    scene, _ = clutter
    path = tmp_path_factory.mktemp("scene") / "clutter.yaml"
    scene.save(path)
    return path


def test_every_target_visited_exits_0(scene_file, tmp_path, capsys):
    out = tmp_path / "tour.json"
    rc = main(["tour", str(scene_file), "--seed", "1", "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0, text
    tour = read_tour(out, scene=env.Scene.load(scene_file))
    assert len(tour.legs) == 3 and not tour.skipped
    assert tour.scene_path == scene_file.resolve()
    for leg in tour.legs:
        assert leg.target in text
    assert "baseline" in text and "visited 3/3" in text


def test_given_order_is_kept(scene_file, tmp_path, capsys):
    out = tmp_path / "tour.json"
    rc = main(["tour", str(scene_file), "--targets", "t2,t0", "--order", "given",
               "--strategy", "nearest", "--seed", "2", "--out", str(out)])
    assert rc == 0, capsys.readouterr()
    assert json.loads(out.read_text())["order"] == ["t2", "t0"]


def test_skipped_target_exits_2_and_still_writes_the_file(clutter, tmp_path, capsys):
    scene, _ = clutter
    box = next(o for o in scene.objects if type(o).__name__ == "Box")
    scene = scene.replace(targets=scene.targets[:1] + (env.Target("buried", box.position,
                                                                  (0.0, 0.0, -1.0)),))
    path = tmp_path / "s.yaml"
    scene.save(path)
    out = tmp_path / "tour.json"
    rc = main(["tour", str(path), "--seed", "3", "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 2
    assert "buried" in text and "skipped" in text
    data = json.loads(out.read_text())
    assert data["skipped"][0]["target"] == "buried" and data["order"] == ["t0"]


@pytest.mark.parametrize("extra, word", [
    (["--targets", "t0,nope"], "nope"), (["--targets", "t0,t0"], "duplicate"),
    (["--targets", ""], "empty"), (["--targets", "t0,,t1"], "empty"),
    (["--strategy", "numeric"], "strategy"), (["--planner", "X"], "planner"),
    (["--time", "0"], "--time"),
])
def test_bad_input_exits_1_in_one_line(scene_file, tmp_path, extra, word, capsys):
    out = tmp_path / "tour.json"
    rc = main(["tour", str(scene_file), "--out", str(out), *extra])
    err = capsys.readouterr().err
    assert rc == 1
    assert word in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_bad_output_paths_exit_1_before_planning(scene_file, tmp_path, capsys):
    for extra in (["--out", str(tmp_path / "t.txt")],
                  ["--out", str(tmp_path / "nodir" / "t.json")],
                  ["--out", str(tmp_path / "t.json"), "--png", str(tmp_path / "t.jpg")]):
        assert main(["tour", str(scene_file), *extra]) == 1
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())
