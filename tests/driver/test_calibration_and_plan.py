import json

import numpy as np
import pytest

from driver import Calibration, DriverError, load_plan
from tests.driver.conftest import EXAMPLE_PLAN


def test_calibration_file_round_trip(tmp_path):
    cal = Calibration(offsets_rad=(0.1, -0.2, 0.0, 0.05, 0.3, -0.01), servo_ids=(1, 2, 3, 4, 5, 6),
                      protocol=1, created_utc="2024-01-01T00:00:00+00:00")
    path = cal.save(tmp_path / "sub" / "cal.json")
    back = Calibration.load(path)
    assert back == cal
    assert json.loads(path.read_text())["schema"] == "tentacle.calibration/1"


def test_missing_calibration_says_how_to_make_one(tmp_path):
    with pytest.raises(DriverError, match="tentacle calibrate") as exc:
        Calibration.load(tmp_path / "nope.json")
    assert exc.value.fault == "not_calibrated"


@pytest.mark.parametrize(
    "content, key",
    [
        ("{not json", "unreadable"),
        (json.dumps({"schema": "other"}), "schema"),
        (json.dumps({"schema": "tentacle.calibration/1", "servo_ids": [1, 2, 3, 4, 5, 6]}), "offsets_rad"),
        (json.dumps({"schema": "tentacle.calibration/1", "offsets_rad": [0] * 5,
                     "servo_ids": [1, 2, 3, 4, 5, 6]}), "offsets_rad"),
    ],
)
def test_malformed_calibration_names_the_problem(tmp_path, content, key):
    p = tmp_path / "cal.json"
    p.write_text(content)
    with pytest.raises(DriverError, match=key):
        Calibration.load(p)


def test_calibration_for_other_servos_is_refused():
    cal = Calibration(offsets_rad=(0.0,) * 6, servo_ids=(1, 2, 3, 4, 5, 6))
    with pytest.raises(DriverError, match="recalibrate"):
        cal.check_ids((11, 12, 13, 14, 15, 16))


def test_example_plan_loads():
    plan = load_plan(EXAMPLE_PLAN)
    assert plan.path.shape == (4, 6) and np.allclose(plan.path[0], plan.start)
    assert plan.scene is None and plan.model == "capsules"


def _variant(tmp_path, **changes):
    data = json.loads(EXAMPLE_PLAN.read_text())
    for k, v in changes.items():
        if v is None:
            data.pop(k, None)
        else:
            data[k] = v
    p = tmp_path / "plan.json"
    p.write_text(json.dumps(data))
    return p


@pytest.mark.parametrize(
    "changes, key",
    [
        ({"schema": "tentacle.plan/0"}, "'schema'"),
        ({"path": None}, "'path'"),
        ({"status": "failed"}, "'status'"),
        ({"arm": {"lengths": [0.05] * 6, "limits": [1.0] * 6}}, "'arm.lengths'"),
        ({"start": [0.0] * 5}, "'start'"),
        ({"path": [[0.0] * 6]}, "'path'"),
        ({"path": [[0.1, -0.2, 0.15, 0.05, 0.1, -0.05], [0.0, 3.0, 0, 0, 0, 0]]}, "'path'"),
        ({"start": [0.0] * 6}, "'path'"),  # path does not begin at start
        ({"scene": 3}, "'scene'"),
    ],
)
def test_plan_errors_name_the_key(tmp_path, changes, key):
    with pytest.raises(ValueError, match=key):
        load_plan(_variant(tmp_path, **changes))


def test_scene_path_is_relative_to_the_plan(tmp_path):
    plan = load_plan(_variant(tmp_path, scene="scenes/shelf.yaml"))
    assert plan.scene == (tmp_path / "scenes" / "shelf.yaml").resolve()
