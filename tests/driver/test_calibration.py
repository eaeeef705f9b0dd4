"""Calibration files: round trip, missing, malformed (each message names the problem)."""

import json

import pytest

from tentacle.driver import Calibration, DriverError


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
        # NaN is not JSON, but Python's json writes and reads it: the message must be plain
        ('{"schema": "tentacle.calibration/1", "offsets_rad": [0, NaN, 0, 0, 0, 0], '
         '"servo_ids": [1, 2, 3, 4, 5, 6]}', r"6 finite values \(radians\), got \[0, nan, 0, 0, 0, 0\]$"),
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


def test_missing_calibration_names_the_port(tmp_path):
    with pytest.raises(DriverError, match="tentacle calibrate --port /dev/ttyUSB3"):
        Calibration.load(tmp_path / "nope.json", port="/dev/ttyUSB3")


def test_save_leaves_no_temporary_file(tmp_path):
    Calibration(offsets_rad=(0.0,) * 6).save(tmp_path / "cal.json")
    assert [p.name for p in tmp_path.iterdir()] == ["cal.json"]
