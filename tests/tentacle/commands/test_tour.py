"""``tentacle tour``: exit codes, tour.json, the table, bad input in one line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tentacle import env
from tentacle.planner import read_tour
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
    (["--time", "0"], "--time"), (["--seed", "-1"], "--seed"), (["--model", "x"], "--model"),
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


# -- render and view of a tour (tentacle.content dispatches on the file's schema) ---------

@pytest.fixture(scope="module")
def tour_file(scene_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("tour") / "tour.json"
    assert main(["tour", str(scene_file), "--seed", "4", "--out", str(out)]) == 0
    return out


def test_render_draws_a_tour_with_numbered_targets(tour_file, tmp_path, capsys):
    from tentacle.content import load

    c = load(tour_file)
    tf = read_tour(tour_file)
    assert c.plan.numbers == {name: k for k, name in enumerate(tf.order, start=1)}
    assert c.ik is None and c.scene is not None
    png = tmp_path / "tour.png"
    assert main(["render", str(tour_file), "-o", str(png)]) == 0
    assert png.stat().st_size > 10_000
    assert "tour" in capsys.readouterr().out


def test_the_tour_plays_leg_after_leg_stopping_at_each_target(tour_file):
    from tentacle.content import load
    from tentacle.viewer import Viewer
    from tests.tentacle.cdp import free_port

    c = load(tour_file)
    tf = c.plan  # the Tour itself
    v = Viewer(c, host="127.0.0.1", port=free_port())
    try:
        names = set(v.node_names())
        assert {f"/scene/targets/{n}" for n in tf.order} <= names
        assert "/plan/tip_trace" in names and v.time_slider is not None
        times = c.trajectory.waypoint_times_s
        for leg, stop in zip(tf.legs, tf.stops):
            np.testing.assert_allclose(v.set_time(times[stop]), leg.goal, atol=1e-9)
    finally:
        v.close()


@pytest.mark.parametrize("command", ["render", "view"])
def test_a_malformed_tour_file_exits_1_in_one_line(tour_file, tmp_path, command, capsys):
    data = json.loads(tour_file.read_text())
    data["legs"][1]["path"][0][0] += 0.1  # the second leg no longer starts where the first ends
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    args = [command, str(bad)] + (["-o", str(tmp_path / "x.png")] if command == "render" else [])
    assert main(args) == 1
    err = capsys.readouterr().err
    assert "legs[1].path" in err and len(err.strip().splitlines()) == 1


# -- execute a tour on the simulated bus ------------------------------------------------

def test_a_tour_executes_on_the_simulated_bus_end_to_end(tour_file, capsys):
    tf = read_tour(tour_file)
    rc = main(["execute", str(tour_file), "--port", "sim", "--dwell", "0.2"])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert f"tour: {len(tf.legs)} legs" in text and "executed" in text
    final = [line for line in text.splitlines() if line.startswith("final error")][0]
    assert max(float(v) for v in final.split(":")[1].split()) < 0.5  # degrees


def test_the_tour_dry_run_checks_everything_and_sends_nothing(tour_file, capsys):
    assert main(["execute", str(tour_file), "--port", "sim", "--dry-run"]) == 0
    text = capsys.readouterr().out
    assert "collision-free in its scene" in text and "nothing sent" in text


@pytest.mark.parametrize("edit, key", [
    (lambda d: d["legs"][1]["path"][0].__setitem__(0, d["legs"][1]["path"][0][0] + 0.1),
     "legs[1].path"),  # the second leg does not start where the first ends
    (lambda d: d["legs"][0]["path"][-1].__setitem__(1, 3.5), "legs[0].path"),  # beyond a limit
])
def test_execute_refuses_a_broken_tour_before_anything_moves(tour_file, tmp_path, edit, key,
                                                            capsys):
    data = json.loads(tour_file.read_text())
    edit(data)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**data, "scene_file": str(read_tour(tour_file).scene_path)}))
    assert main(["execute", str(bad), "--port", "sim"]) == 1
    out = capsys.readouterr()
    assert key in out.err and len(out.err.strip().splitlines()) == 1
    assert "executed" not in out.out and "approach" not in out.out


def test_dwell_is_for_tours_only(clutter, tmp_path, capsys):
    scene, _ = clutter
    path = tmp_path / "s.yaml"
    scene.save(path)
    plan = tmp_path / "plan.json"
    assert main(["plan", str(path), "--target", "t0", "--seed", "1", "--out", str(plan)]) == 0
    assert main(["execute", str(plan), "--port", "sim", "--dwell", "0.5"]) == 1
    assert "--dwell" in capsys.readouterr().err


def test_users_carved_links_tour_certified(scene_file, carved_dir, tmp_path, capsys):
    out = tmp_path / "tour.json"
    rc = main(["tour", str(scene_file), "--targets", "t0,t1", "--seed", "1", "--links",
               str(carved_dir), "--out", str(out)])
    assert rc == 0, capsys.readouterr()
    doc = json.loads(out.read_text())
    assert doc["model"] == "carved" and doc["edges"] == "certified"


def test_carved_links_with_capsules_is_one_line(scene_file, carved_dir, tmp_path, capsys):
    out = tmp_path / "tour.json"
    rc = main(["tour", str(scene_file), "--links", str(carved_dir), "--model", "capsules",
               "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 1 and len(err.strip().splitlines()) == 1 and "--links" in err
    assert not out.exists()
