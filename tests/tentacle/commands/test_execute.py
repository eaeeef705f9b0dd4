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
    assert run(["execute", str(EXAMPLE_PLAN), "--port", "/dev/null", "--dry-run", "--uncalibrated"]) == 0
    assert "nothing sent" in capsys.readouterr().out


def test_execute_refuses_without_calibration(tmp_path, monkeypatch):
    from driver import DriverError

    monkeypatch.setenv("TENTACLE_CALIBRATION", str(tmp_path / "missing.json"))
    with pytest.raises(DriverError, match="tentacle calibrate"):
        run(["execute", str(EXAMPLE_PLAN), "--port", "/dev/ttyUSB9"])


def test_execute_on_the_simulated_bus(tmp_path, capsys):
    # A plan starting at the simulated arm's power-up pose (its zero), so no approach is needed.
    data = json.loads(EXAMPLE_PLAN.read_text())
    data["start"] = [0.0] * 6
    data["path"] = [[0.0] * 6, [0.1, -0.1, 0.05, 0.1, 0.0, -0.05]]
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps(data))
    assert run(["execute", str(plan), "--port", "sim", "--protocol", "2"]) == 0
    out = capsys.readouterr().out
    assert "tracking error max (deg)" in out and "final error" in out
