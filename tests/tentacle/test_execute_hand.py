"""``tentacle execute ... --hand``: end to end on the simulated bus in virtual time, the run
log, and the bad inputs (one line, exit 1, nothing moved, nothing written)."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from tentacle.cli import main
from tentacle.driver.handheld import RUN_COLUMNS, RunLog

PIPES = Path(__file__).resolve().parents[2] / "examples" / "scenes" / "pipes-01.yaml"


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("hand")
    shutil.copy(PIPES, d / "pipes-01.yaml")
    code = main(["plan", str(d / "pipes-01.yaml"), "--target", "weld00-0", "--seed", "1",
                 "--out", str(d / "plan.json")])
    assert code == 0
    return d / "plan.json"


def base_pose(plan_file):
    from tentacle.planner import read_motion

    return np.asarray(read_motion(plan_file).T_world_base)


def write_motion(path, T, rate_hz=200.0, duration_s=20.0, offset=(0.0, 0.0, 0.0), yaw_rad=0.0,
                 amplitude_m=0.002):
    from tentacle.env.geometry import rpy_from_rotation

    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    p = T[:3, 3] + np.asarray(offset) + amplitude_m * np.stack(
        [np.sin(2 * np.pi * 0.3 * t), 0 * t, 0 * t], axis=1)
    rpy = rpy_from_rotation(T[:3, :3]) + np.array([0.0, 0.0, yaw_rad])
    rows = ["time_s,x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad"]
    rows += [f"{a},{x},{y},{z},{rpy[0]},{rpy[1]},{rpy[2]}" for a, (x, y, z) in zip(t, p)]
    path.write_text("\n".join(rows) + "\n")
    return path


def test_execute_in_the_hand_on_the_simulated_bus(plan_file, tmp_path, capsys):
    log = tmp_path / "run.csv"
    motion = write_motion(tmp_path / "hand.csv", base_pose(plan_file))
    code = main(["execute", str(plan_file), "--hand", str(motion), "--port", "sim", "--log", str(log)])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "virtual time" in out and "handheld compensated: completed" in out and "world tool error" in out
    assert log.read_text().splitlines()[0].split(",") == list(RUN_COLUMNS)
    run = RunLog.read(log)
    assert np.all(run.level == 5)
    np.testing.assert_allclose(np.diff(run.time_s), 1.0 / 200.0, atol=1e-9)  # --rate defaults to 200
    assert np.percentile(run.tool_error_m, 99) < 0.003
    # the base poses logged are the motion file's
    assert np.ptp(run.base_position_m[:, 0]) > 0.002


def test_uncompensated_baseline_and_synthetic_hand(plan_file, tmp_path, capsys):
    log = tmp_path / "run.csv"
    code = main(["execute", str(plan_file), "--hand", "synthetic", "--seed", "3", "--port", "sim",
                 "--no-compensation", "--log", str(log)])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "uncompensated" in out
    run = RunLog.read(log)
    assert np.all(run.level == -1) and run.tool_error_m.max() > 0.0


@pytest.mark.parametrize("make, words", [
    (lambda p, T: p.write_text("time_s,x_m,y_m,z_m\n0,0,0,nan\n0.01,0,0,0\n"), "not finite"),
    (lambda p, T: p.write_text("time_s,x_m,y_m,z_m\n0,0,0,0\n0,0,0,0\n"), "does not increase"),
    (lambda p, T: p.write_text("time_s,x_m,y_m,z_m\n0,0,0,0\n"), "at least 2 samples"),
    (lambda p, T: write_motion(p, T, rate_hz=20.0), "under 50 Hz"),
    (lambda p, T: write_motion(p, T, offset=(0.06, 0.0, 0.0), amplitude_m=0.0), "starts 6.0 cm"),
    (lambda p, T: write_motion(p, T, yaw_rad=math.radians(15.0), amplitude_m=0.0), "15.0 deg"),
])
def test_bad_motion_is_refused_before_anything_moves(plan_file, tmp_path, capsys, make, words):
    motion = tmp_path / "hand.csv"
    make(motion, base_pose(plan_file))
    log = tmp_path / "run.csv"
    code = main(["execute", str(plan_file), "--hand", str(motion), "--port", "sim", "--log", str(log)])
    cap = capsys.readouterr()
    assert code == 1
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], cap.err
    assert "simulated bus" not in cap.out  # the bus was never opened
    assert not log.exists()


@pytest.mark.parametrize("flags, words", [
    (["--no-compensation"], "--no-compensation needs --hand"),
    (["--log", "run.csv"], "--log needs --hand"),
])
def test_hand_flags_without_hand(plan_file, tmp_path, capsys, flags, words):
    code = main(["execute", str(plan_file), "--port", "sim", *flags])
    cap = capsys.readouterr()
    assert code == 1
    assert len(cap.err.strip().splitlines()) == 1 and words in cap.err
    assert "simulated bus" not in cap.out


def test_hand_is_refused_on_hardware(plan_file, capsys):
    """The hand's motion is a model or a recording: compensating it on real servos would
    move the arm away from what the pre-flight checked, so --hand is simulated-bus only."""
    code = main(["execute", str(plan_file), "--hand", "synthetic", "--port", "/dev/ttyUSB0"])
    cap = capsys.readouterr()
    assert code == 1
    assert len(cap.err.strip().splitlines()) == 1 and "simulated bus only" in cap.err
    assert cap.out == ""


def test_view_replays_a_run_log(plan_file, tmp_path, capsys):
    from tentacle.runview import base_motion_of, records_of, replay

    log = tmp_path / "run.csv"
    motion = write_motion(tmp_path / "hand.csv", base_pose(plan_file), duration_s=10.0)
    assert main(["execute", str(plan_file), "--hand", str(motion), "--port", "sim", "--log", str(log)]) == 0
    run = RunLog.read(log)
    m = base_motion_of(run)
    for k in (0, len(run) // 2, len(run) - 1):  # the logged base poses, back as transforms
        np.testing.assert_allclose(m.pose(run.time_s[k]), run.T_world_base(k), atol=1e-9)
    rec = records_of(run)
    np.testing.assert_array_equal(rec["q"], run.q)

    class View:  # what replay drives: TrackView's update (and its rate limiter's state)
        _last = -math.inf

        def __init__(self):
            self.times = []

        def update(self, r):
            self.times.append(float(r["time_s"]))

    view, slept = View(), []
    replay(view, run, speed=1e9, loops=2, sleep=slept.append)
    assert view.times == 2 * run.time_s.tolist()
    capsys.readouterr()
    assert main(["view", str(log)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--plan PLAN.json" in err[0]
