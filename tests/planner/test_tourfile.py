"""tour.json (tentacle.tour/1): round trips and every malformed file refused in one line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tentacle import env
from tentacle.planner import PlanFileError, TOUR_SCHEMA, Tour, plan_tour, read_tour, write_tour
from tests.conftest import generated_scene


@pytest.fixture(scope="module")
def planned(arm, tmp_path_factory):
    scene = generated_scene("clutter", 0, n_targets=3)
    folder = tmp_path_factory.mktemp("tour")
    scene_path = folder / "scene.yaml"
    scene.save(scene_path)
    result = plan_tour(scene, rng=np.random.default_rng(5), arm=arm)
    assert result.complete
    tour_path = folder / "tour.json"
    write_tour(result, tour_path, scene_path=scene_path, seed=5)
    return scene, result, tour_path


def test_round_trip_keeps_every_leg(planned):
    scene, result, path = planned
    tf = read_tour(path, scene=scene)
    assert tf.scene == scene.name and tf.order == result.order
    assert tf.duration_s == pytest.approx(result.duration_s, rel=1e-15)
    assert tf.scene_path == path.with_name("scene.yaml").resolve()
    assert tf.seed == 5 and tf.planner == "RRTConnect" and tf.strategy == "all-ranges"
    for a, b in zip(tf.legs, result.legs):
        assert a.target == b.target and a.status == "solved"
        np.testing.assert_array_equal(a.path, b.path)
        np.testing.assert_array_equal(a.goal, b.goal)
        assert a.branch == b.branch and a.duration_s == b.duration_s
    np.testing.assert_array_equal(tf.path, result.path)
    for leg, stop in zip(tf.legs, tf.stops):  # where the arm dwells
        np.testing.assert_array_equal(tf.path[stop], leg.goal)
    again = path.with_name("again.json")  # same folder: the same relative scene_file
    tf.write(again)
    assert json.loads(again.read_text()) == json.loads(path.read_text())


def test_schema_keys_are_the_issues(planned):
    _, _, path = planned
    data = json.loads(path.read_text())
    assert data["schema"] == TOUR_SCHEMA == "tentacle.tour/1"
    for key in ("scene", "order", "legs", "skipped", "duration_s"):
        assert key in data
    for leg in data["legs"]:
        assert {"target", "status", "path", "goal", "duration_s"} <= set(leg)
        assert all(len(q) == 6 for q in leg["path"])


def _minimal(start=(0.0,) * 6):
    a = list(start)
    b = [0.1, 0.2, 0.0, 0.0, 0.0, 0.0]
    c = [0.3, 0.2, 0.1, 0.0, 0.0, 0.0]
    return {"schema": "tentacle.tour/1", "scene": "s", "order": ["x", "y"],
            "legs": [{"target": "x", "status": "solved", "path": [a, b], "goal": b, "duration_s": 1.0},
                     {"target": "y", "status": "solved", "path": [b, c], "goal": c, "duration_s": 2.0}],
            "skipped": [{"target": "z", "reason": "no collision-free IK configuration"}],
            "duration_s": 3.0}


def test_minimal_file_with_only_the_fixed_keys_reads(tmp_path):
    p = tmp_path / "t.json"
    p.write_text(json.dumps(_minimal()))
    tf = Tour.read(p)
    np.testing.assert_array_equal(tf.start, np.zeros(6))
    assert [(s.target, s.reason) for s in tf.skipped] == [("z", "no collision-free IK configuration")]
    assert tf.arm is not None and tf.scene_path is None


def _set(data, dotted, value):
    keys = dotted.split(".")
    d = data
    for k in keys[:-1]:
        d = d[int(k)] if k.isdigit() else d[k]
    last = keys[-1]
    if value is _DELETE:
        del d[last]
    else:
        d[int(last) if last.isdigit() else last] = value


_DELETE = object()
_FAR = [0.0, 3.5, 0.0, 0.0, 0.0, 0.0]  # joint 2 beyond its limit


@pytest.mark.parametrize("edit, key", [
    (("schema", "tentacle.plan/1"), "schema"),
    (("legs", _DELETE), "legs"),
    (("legs.1.path.0", [0.2, 0.2, 0.0, 0.0, 0.0, 0.0]), "legs[1].path"),  # does not chain
    (("legs.0.path.1", _FAR), "legs[0].path"),  # outside the joint limits
    (("legs.0.goal", [0.0] * 6), "legs[0].goal"),
    (("legs.0.status", "timeout"), "legs[0].status"),
    (("legs.0.path", [[0.0] * 6]), "legs[0].path"),
    (("legs.0.path.1.2", "x"), "legs[0].path"),
    (("order", ["y", "x"]), "order"),
    (("order", ["x", "x"]), "order"),
    (("duration_s", -1.0), "duration_s"),
    (("skipped.0", {"target": "z"}), "skipped[0]"),
    (("skipped.0.target", "x"), "skipped"),
    (("legs.0.branch", [1, 1]), "legs[0].branch"),
])
def test_malformed_files_are_refused_naming_the_key(tmp_path, edit, key):
    data = _minimal()
    _set(data, *edit)
    p = tmp_path / "t.json"
    p.write_text(json.dumps(data))
    with pytest.raises(PlanFileError) as exc:
        Tour.read(p)
    msg = str(exc.value)
    assert f"'{key}'" in msg and str(p) in msg and "\n" not in msg
    assert isinstance(exc.value, ValueError)


@pytest.mark.parametrize("text", ["{", "[]", '{"schema": "tentacle.tour/1"}',
                                  json.dumps(_minimal()).replace("1.0", "NaN", 1)])
def test_unreadable_files_are_refused(tmp_path, text):
    p = tmp_path / "t.json"
    p.write_text(text)
    with pytest.raises(PlanFileError):
        Tour.read(p)


def test_a_tour_of_another_start_is_not_the_scenes(tmp_path, planned):
    scene, _, _ = planned
    p = tmp_path / "t.json"
    p.write_text(json.dumps(_minimal()))
    with pytest.raises(PlanFileError, match="not the start of scene"):
        Tour.read(p, scene=scene)
