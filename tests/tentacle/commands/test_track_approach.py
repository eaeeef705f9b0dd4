"""``tentacle track``'s summary (issue 22 item 8): the run lasts ``--duration`` whatever the
rate, and the approach from the start pose is reported apart from the tracking error."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tentacle import env
from tentacle import ik
from tentacle.cli import main
from tentacle.driver import BaseMotion, JointLimits, time_parameterize, track
from tentacle.driver.tracking import cycle_durations_s, summarize

ROOT = Path(__file__).resolve().parents[3]
SHELF = str(ROOT / "examples" / "scenes" / "shelf-01.yaml")
ARM = ik.Arm()
P_TARGET = np.array([0.2405, -0.033, 0.022])  # reachable in front of the base (base frame)
D_TARGET = np.array([1.0, 0.0, 0.0])


def _free_scene() -> env.Scene:
    return env.Scene(name="free", targets=(env.Target("t", tuple(P_TARGET), tuple(D_TARGET)),))


def _still(duration_s: float) -> BaseMotion:
    t = np.arange(0.0, duration_s + 1e-9, 1e-3)
    return BaseMotion(t, np.zeros((len(t), 3)), np.tile([0.0, 0.0, 0.0, 1.0], (len(t), 1)))


@pytest.mark.parametrize("rate_hz, duration_s, n_cycles", [
    (200.0, 1.0, 201),   # the last cycle, at exactly 1 s, holds for nothing
    (3.0, 1.0, 4),
    (0.5, 1.5, 1),       # one cycle, longer than the run: the run still lasts 1.5 s
])
def test_the_summary_lasts_the_duration_whatever_the_rate(rate_hz, duration_s, n_cycles):
    r = track(_free_scene(), "t", _still(2.0), rate_hz=rate_hz, duration_s=duration_s, settings=None)
    s = r.summary
    assert s.n_cycles == n_cycles
    assert s.duration_s == pytest.approx(duration_s, abs=1e-12)
    assert sum(s.time_at_level_s.values()) == pytest.approx(duration_s, abs=1e-12)


def test_cycle_durations_cut_only_the_last_cycle():
    np.testing.assert_allclose(cycle_durations_s(4, 2.0, 1.7), [0.5, 0.5, 0.5, 0.2])
    np.testing.assert_allclose(cycle_durations_s(3, 2.0, None), [0.5, 0.5, 0.5])
    assert cycle_durations_s(0, 2.0, 1.0).shape == (0,)


@pytest.fixture(scope="module")
def from_zero():
    """The arm starts at its zero pose, 1-2 s of servo motion from the target."""
    return track(_free_scene(), "t", _still(2.5), rate_hz=100.0, q0=np.zeros(6))


def test_the_approach_is_the_first_move_and_ends_when_ruckig_says(from_zero):
    rec, s = from_zero.records, from_zero.summary
    app = rec["approach"]
    k = int(np.argmin(app))  # the first cycle after the approach
    assert 0 < k < len(rec) and np.all(app[:k]) and not np.any(app[k:])
    # the approach is ruckig's rest-to-rest move from the start to the first target (the base
    # stands still, so the target does too), timed offline here under the same motor limits
    q_target = rec["q_target"][0]
    move = time_parameterize(np.vstack([np.zeros(6), q_target]), JointLimits.from_servos(ARM), "exact")
    assert s.approach_s == pytest.approx(move.duration_s, abs=0.01 + 1e-9)
    assert s.n_approach_cycles == k
    # at the end of the approach the arm is on the target; before, it was far from it
    assert rec["position_error_m"][k] < 1e-3 < rec["position_error_m"][0]


def test_the_tracking_error_leaves_the_approach_out(from_zero):
    rec, s = from_zero.records, from_zero.summary
    app = rec["approach"]
    err = rec["position_error_m"]
    assert s.position_error_m["max"] == pytest.approx(err[~app].max(), abs=0.0)
    assert s.position_error_m["p90"] == pytest.approx(np.percentile(err[~app], 90), abs=1e-15)
    assert s.approach_position_error_m["max"] == pytest.approx(err[app].max(), abs=0.0)
    assert s.position_error_m["max"] < 1e-3 < s.approach_position_error_m["max"]
    # the same figures from the records alone
    again = summarize(rec, from_zero.rate_hz, duration_s=2.5)
    assert again.position_error_m == s.position_error_m and again.approach_s == s.approach_s


def test_starting_on_the_target_has_no_approach():
    r = track(_free_scene(), "t", _still(0.5), rate_hz=100.0)
    assert r.summary.n_approach_cycles == 0 and r.summary.approach_s == 0.0
    assert not r.records["approach"].any()


def test_cli_reports_the_approach_apart(capsys):
    code = main(["track", SHELF, "--target", "cell01-back", "--duration", "2", "--port", "sim",
                 "--rate", "100"])
    out = capsys.readouterr().out
    assert code == 0, out
    lines = out.splitlines()
    approach = next(x for x in lines if x.startswith("approach from the start pose:"))
    after = next(x for x in lines if x.startswith("tool position error (mm), after the approach:"))
    worst_approach = float(approach.split("error max ")[1].split(" mm")[0])
    worst_after = float(after.split("max ")[-1])
    assert worst_after < worst_approach  # the 9 cm from the zero pose are not tracking error


def test_cli_refuses_a_period_longer_than_the_duration(capsys):
    assert main(["track", SHELF, "--target", "cell01-back", "--rate", "1e-6", "--duration", "2"]) == 1
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.strip().splitlines() == [
        "tentacle track: error: --rate 1e-06 Hz is one cycle every 1e+06 s, longer than the 2 s "
        "to track: raise --rate or --duration"]
