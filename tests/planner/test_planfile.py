"""plan.json: the documented keys, a round trip, relative scene paths, the driver reads it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from planner import SCHEMA, PlanSettings, plan, read_plan, write_plan

KEYS = {"schema", "scene", "arm", "base", "model", "start", "target", "level", "achieved",
        "status", "planner", "strategy", "seed", "goal", "path", "path_raw", "candidates",
        "statistics"}
STAT_KEYS = {"planning_time_s", "simplification_time_s", "ik_time_s", "collision_checks",
             "goals_offered", "goals_valid", "path_length_raw_rad", "path_length_rad"}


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
    assert KEYS <= set(data) and STAT_KEYS <= set(data["statistics"])
    assert data["schema"] == SCHEMA and data["scene"] == "../scenes/s.yaml"
    assert data["status"] == "solved" and data["seed"] == 3 and data["model"] == "capsules"
    assert len(data["arm"]["lengths"]) == 7 and len(data["arm"]["limits"]) == 6
    for c in data["candidates"]:
        assert set(c) >= {"q", "source", "range", "offered", "reason"}
        assert c["source"] in ("midpoint", "range", "numeric")
    back = read_plan(out)
    np.testing.assert_array_equal(back["path"], solved.path)
    np.testing.assert_array_equal(back["start"], solved.start)
    assert back["scene"].resolve() == scene_file.resolve()
    np.testing.assert_allclose(data["base"]["position"], scene.base_position)
    np.testing.assert_allclose(data["base"]["rpy"], scene.base_rpy, atol=1e-12)


def test_the_driver_reads_the_plan(solved, tmp_path):
    driver_plan = pytest.importorskip("driver.plan")
    out = write_plan(solved, tmp_path / "p.json")
    p = driver_plan.load_plan(out)
    np.testing.assert_array_equal(p.path, solved.path)


def test_unsolved_plan_is_written_with_empty_path(arm, tmp_path):
    from tests.planner.fakes import BoxChecker, FakeScene, FakeTarget

    p, d = arm.fk(np.array([0.5, -0.4, 0.3, 0.6, -0.5, 0.4]))
    scene = FakeScene(targets=(FakeTarget("t", tuple(p), tuple(d)),))
    checker = BoxChecker(arm, [(np.full(6, -0.1), np.full(6, 0.1))])
    r = plan(scene, "t", checker=checker, arm=arm, rng=np.random.default_rng(0))
    out = write_plan(r, tmp_path / "p.json")
    data = read_plan(out)
    assert data["status"] == "invalid_start" and data["goal"] is None
    assert data["path"].shape == (0, 6)


@pytest.mark.parametrize("text, match", [
    ("[]", "object"), ('{"schema": "x"}', "schema"), ('{"schema": "tentacle.plan/1"}', "missing"),
    ("{", "JSON")])
def test_bad_plan_files_are_value_errors(tmp_path, text, match):
    f = tmp_path / "p.json"
    f.write_text(text)
    with pytest.raises(ValueError, match=match):
        read_plan(f)
