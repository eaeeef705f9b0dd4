"""The driver's CLI commands, run in-process on the simulated bus (``--port sim``)."""

import argparse
import json

import pytest

from tentacle.commands import calibrate, execute, servo
from tests.driver.conftest import EXAMPLE_PLAN


def run(argv):
    parser = argparse.ArgumentParser(prog="tentacle")
    sub = parser.add_subparsers(dest="command")
    for mod in (execute, calibrate, servo):
        mod.register(sub)
    args = parser.parse_args(argv)
    return args.func(args)


def test_servo_ping(capsys):
    assert run(["servo", "ping", "--port", "sim", "--protocol", "1"]) == 0
    out = capsys.readouterr().out
    assert out.count(" 310 ") == 6


def test_calibrate_writes_the_file(tmp_path, capsys):
    path = tmp_path / "cal.json"
    assert run(["calibrate", "--port", "sim", "--output", str(path)]) == 0
    data = json.loads(path.read_text())
    assert data["schema"] == "tentacle.calibration/1" and len(data["offsets_rad"]) == 6
    assert "saved" in capsys.readouterr().out


def test_execute_dry_run(capsys):
    assert run(["execute", str(EXAMPLE_PLAN), "--port", "/dev/null", "--dry-run", "--uncalibrated",
                "--no-scene-check"]) == 0
    captured = capsys.readouterr()
    assert "nothing sent" in captured.out and "NOT checked for collisions" in captured.out
    assert "names no scene" in captured.err


def test_execute_refuses_without_calibration(tmp_path, monkeypatch):
    from tentacle.driver import DriverError

    monkeypatch.setenv("TENTACLE_CALIBRATION", str(tmp_path / "missing.json"))
    with pytest.raises(DriverError, match="tentacle calibrate --port /dev/ttyUSB9"):
        run(["execute", str(EXAMPLE_PLAN), "--port", "/dev/ttyUSB9", "--no-scene-check"])


def test_execute_on_the_simulated_bus(tmp_path, capsys):
    # A short plan without a scene: the simulated arm starts at the plan's start, no approach.
    data = json.loads(EXAMPLE_PLAN.read_text())
    data["path"] = data["path"][:2]
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps(data))
    assert run(["execute", str(plan), "--port", "sim", "--protocol", "2", "--no-scene-check"]) == 0
    out = capsys.readouterr().out
    assert "tracking error max (deg)" in out and "final error" in out
