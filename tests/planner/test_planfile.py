"""plan.json: the documented keys, a round trip, relative scene paths, and every rejection
that the executor's and the viewer's readers made before they went through Plan."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from tentacle.core.errors import TentacleError
from tentacle.core.tolerances import PLAN_START_TOL_RAD
from tentacle.planner import SCHEMA, Plan, PlanFileError, PlanSettings, plan, read_plan, write_plan

KEYS = {"schema", "scene", "arm", "base", "model", "start", "target", "level", "achieved",
        "status", "reason", "planner", "strategy", "seed", "goal", "path", "path_raw",
        "candidates", "statistics",
        # added keys of issues 21 (how the edges were checked) and 22 (a copied plan finds its scene)
        "edges", "edge_resolution_rad", "scene_absolute"}
STAT_KEYS = {"planning_time_s", "simplification_time_s", "ik_time_s", "collision_checks",
             "goals_offered", "goals_valid", "path_length_raw_rad", "path_length_rad"}
EXAMPLE = Path(__file__).parents[1] / "driver" / "data" / "example_plan.json"


@pytest.fixture(scope="module")
def solved(clutter, arm):
    scene, checker = clutter
    return plan(scene, scene.targets[0].name, rng=np.random.default_rng(3), checker=checker,
                arm=arm, settings=PlanSettings(simplify_time_s=0.05))


def test_written_plan_has_the_schema_keys_and_round_trips(solved, tmp_path, clutter):
    scene, _ = clutter
    scene_file = tmp_path / "scenes" / "s.yaml"
    scene_file.parent.mkdir()
    scene.save(scene_file)
    out = tmp_path / "plans" / "p.json"
    out.parent.mkdir()
    write_plan(solved, out, scene_path=scene_file, seed=3)
    data = json.loads(out.read_text())
    assert set(data) == KEYS and STAT_KEYS <= set(data["statistics"])
    assert data["schema"] == SCHEMA and data["scene"] == "../scenes/s.yaml"
    assert data["status"] == "solved" and data["seed"] == 3 and data["model"] == "capsules"
    assert len(data["arm"]["lengths"]) == 7 and len(data["arm"]["limits"]) == 6
    for c in data["candidates"]:
        assert set(c) == {"q", "source", "range", "valid", "offered", "reason"}
        assert c["source"] in ("midpoint", "range", "numeric")
    back = read_plan(out)
    assert isinstance(back, Plan) and back.solved
    np.testing.assert_array_equal(back.path, solved.path)
    np.testing.assert_array_equal(back.start, solved.start)
    np.testing.assert_array_equal(back.goal, solved.goal)
    assert back.scene_path == scene_file.resolve()
    np.testing.assert_allclose(data["base"]["position"], scene.base_position)
    np.testing.assert_allclose(data["base"]["rpy"], scene.base_rpy, atol=1e-12)
    np.testing.assert_allclose(back.T_world_base, scene.T_world_base, atol=1e-12)
    assert back.arm == solved.arm and len(back.candidates) == len(solved.candidates)
    # writing what was read gives the same file, byte for byte
    again = tmp_path / "plans" / "again.json"
    back.write(again)
    assert json.loads(again.read_text()) == data


def test_unknown_keys_are_kept(tmp_path):
    data = json.loads(EXAMPLE.read_text())
    data["tour"] = {"future": 1}
    f = tmp_path / "p.json"
    f.write_text(json.dumps(data))
    p = Plan.read(f)
    assert p.extra == {"tour": {"future": 1}}
    p.write(tmp_path / "q.json")
    assert json.loads((tmp_path / "q.json").read_text())["tour"] == {"future": 1}


def test_unsolved_plan_is_written_with_empty_path(arm, tmp_path):
    from tests.planner.fakes import BoxChecker, FakeScene, FakeTarget

    p, d = arm.fk(np.array([0.5, -0.4, 0.3, 0.6, -0.5, 0.4]))
    scene = FakeScene(targets=(FakeTarget("t", tuple(p), tuple(d)),))
    checker = BoxChecker(arm, [(np.full(6, -0.1), np.full(6, 0.1))])
    r = plan(scene, "t", checker=checker, arm=arm, rng=np.random.default_rng(0))
    out = write_plan(r, tmp_path / "p.json")
    back = read_plan(out)
    assert back.status == "invalid_start" and np.all(np.isnan(back.goal)) and back.reason
    assert back.path.shape == (0, 6)
    with pytest.raises(PlanFileError, match="key 'status': is 'invalid_start'"):
        back.require_solved()


def _variant(tmp_path, **changes) -> Path:
    data = json.loads(EXAMPLE.read_text())
    for k, v in changes.items():
        if v is None:
            data.pop(k, None)
        else:
            data[k] = v
    p = tmp_path / "plan.json"
    p.write_text(json.dumps(data))
    return p


START = [0.10, -0.20, 0.15, 0.05, 0.10, -0.05]


@pytest.mark.parametrize("changes, match", [
    # what driver.plan.load_plan rejected
    ({"schema": "tentacle.plan/0"}, "key 'schema'"),
    ({"path": None}, "key 'path': missing"),
    ({"arm": {"lengths": [0.05] * 6, "limits": [1.0] * 6}}, "key 'arm.lengths'"),
    ({"arm": {"lengths": [0.05] * 7, "limits": [-1.0] * 6}}, "key 'arm'"),
    ({"start": [0.0] * 5}, "key 'start'"),
    ({"path": [START]}, "key 'path': must have at least 2 waypoints"),
    ({"path": [START, [0.0, 3.0, 0, 0, 0, 0]]}, "key 'path': waypoint 1 joint 2"),
    ({"start": [0.0] * 6}, "key 'path': does not begin at 'start'"),
    ({"scene": 3}, "key 'scene'"),
    # what tentacle.content.read_plan rejected
    ({"base": {"position": [0, 0], "rpy": [0, 0, 0]}}, "key 'base.position'"),
    ({"base": [0, 0, 0]}, "key 'base'"),
    ({"target": {"name": "t", "position": [0, 0, 0], "direction": [0, 0, 0]}},
     "key 'target.direction': must be non-zero"),
    ({"path": [[0.0] * 5, [0.0] * 5]}, "key 'path'"),
    ({"goal": [0.0] * 3}, "key 'goal'"),
    # what planner.planfile.read_plan rejected
    ({"candidates": None}, "key 'candidates': missing"),
    ({"path_raw": [[0.0] * 4]}, "key 'path_raw'"),
    # and now: wrong types
    ({"level": "5"}, "key 'level'"),
    ({"seed": 1.5}, "key 'seed'"),
    ({"candidates": [{"q": [0] * 6}]}, r"key 'candidates\[0\]'"),
])
def test_every_bad_key_is_named(tmp_path, changes, match):
    with pytest.raises(PlanFileError, match=match):
        Plan.read(_variant(tmp_path, **changes))


@pytest.mark.parametrize("key", ["start", "goal", "path", "path_raw"])
def test_non_finite_numbers_are_refused(tmp_path, key):
    data = json.loads(EXAMPLE.read_text())
    value = np.array(data[key], float)
    value.flat[1] = math.nan
    data[key] = value.tolist()
    f = tmp_path / "p.json"
    f.write_text(json.dumps(data))  # json writes NaN as a bare NaN token
    with pytest.raises(PlanFileError, match="NaN is not a number a plan may hold"):
        Plan.read(f)
    data[key] = np.where(np.isnan(value), 1e400, value).tolist()  # inf, as 1e400
    f.write_text(json.dumps(data).replace("Infinity", "1e400"))
    with pytest.raises(PlanFileError, match=f"key '{key}': contains non-finite values"):
        Plan.read(f)


def test_one_start_tolerance(tmp_path):
    for offset, ok in ((0.5 * PLAN_START_TOL_RAD, True), (2 * PLAN_START_TOL_RAD, False)):
        data = json.loads(EXAMPLE.read_text())
        data["start"][3] += offset
        f = tmp_path / "p.json"
        f.write_text(json.dumps(data))
        if ok:
            Plan.read(f)
        else:
            with pytest.raises(PlanFileError, match="does not begin at 'start'"):
                Plan.read(f)


@pytest.mark.parametrize("text, match", [
    ("[]", "must be a JSON object"), ('{"schema": "x"}', "schema"),
    ('{"schema": "tentacle.plan/1"}', "missing"), ("{", "not valid JSON")])
def test_bad_plan_files_are_one_error_type(tmp_path, text, match):
    f = tmp_path / "p.json"
    f.write_text(text)
    with pytest.raises(PlanFileError, match=match) as info:
        read_plan(f)
    assert isinstance(info.value, TentacleError) and isinstance(info.value, ValueError)


def test_binary_and_missing_files(tmp_path):
    f = tmp_path / "p.json"
    f.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(PlanFileError, match="not a text file"):
        read_plan(f)
    with pytest.raises(PlanFileError, match="cannot read"):
        read_plan(tmp_path / "none.json")


def test_a_failing_write_keeps_the_old_file(tmp_path):
    p = Plan.read(EXAMPLE)
    f = tmp_path / "p.json"
    f.write_text("old")
    bad = Plan(**{**p.__dict__, "extra": {"x": object()}})
    with pytest.raises(TypeError):
        bad.write(f)
    assert f.read_text() == "old" and [x.name for x in tmp_path.iterdir()] == ["p.json"]


def test_the_scene_is_found_beside_the_file_then_where_it_was_then_from_here(tmp_path, monkeypatch):
    from tentacle.planner.planfile import resolve_scene

    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    scene = tmp_path / "a" / "s.yaml"
    scene.write_text("x")
    plan = tmp_path / "b" / "p.json"  # relative "../a/s.yaml" holds from b/
    assert resolve_scene("../a/s.yaml", None, plan) == scene.resolve()
    moved = tmp_path / "b" / "c" / "p.json"  # copied one folder deeper: relative broken
    assert resolve_scene("../a/s.yaml", str(scene), moved) == scene
    # a hand-edited relative path names another scene: the old absolute one does not stand in
    assert resolve_scene("../a/other.yaml", str(scene), moved) == (moved.parent / "../a/other.yaml").resolve()
    monkeypatch.chdir(tmp_path / "b")  # an old file (no absolute path), run from where it holds
    assert resolve_scene("../a/s.yaml", None, moved) == scene.resolve()
    assert resolve_scene(None, None, moved) is None
