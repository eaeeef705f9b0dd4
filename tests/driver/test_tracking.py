"""Handheld tracking (issue 8): continuity, level changes, guidance, ruckig limits, motion files,
the loop on the simulated bus and the CLI."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tentacle import env
from tentacle import ik
from tentacle.driver import (
    BaseMotion,
    DriverError,
    HandMotionSettings,
    JointLimits,
    ServoBus,
    SimulatedBus,
    TrackSettings,
    branch_of,
    calibrate,
    guidance_search,
    load_base_motion,
    synthetic_hand_motion,
    track,
)
from tentacle.driver.handmotion import SYNTHETIC_RATE_HZ
from tentacle.driver.limits import LIMIT_ATOL, LIMIT_RTOL
from tentacle.driver.tracking import _MovedBaseChecker
from tentacle.env.geometry import transform_from_pose

CAVITY = Path(__file__).resolve().parents[2] / "examples" / "scenes" / "cavity-01.yaml"
ARM = ik.Arm()
#: A reachable pose in front of the base (base frame): the cavity's back-0 target.
P_TARGET = np.array([0.2405, -0.033, 0.022])
D_TARGET = np.array([1.0, 0.0, 0.0])


def free_scene(T_world_base=np.eye(4)) -> env.Scene:
    """No obstacles; one target at P_TARGET, D_TARGET relative to ``T_world_base``."""
    R, t = T_world_base[:3, :3], T_world_base[:3, 3]
    tgt = env.Target("t", tuple(R @ P_TARGET + t), tuple(R @ D_TARGET))
    return env.Scene(name="free", targets=(tgt,))


def piecewise_motion(times, offsets, T0=np.eye(4)) -> BaseMotion:
    """Base translations (world) at the given times, orientation of T0, interpolated at 1 kHz."""
    t = np.arange(0.0, times[-1] + 1e-9, 1e-3)
    P = np.stack([np.interp(t, times, np.asarray(offsets)[:, k]) for k in range(3)], axis=1)
    from scipy.spatial.transform import Rotation

    q = np.tile(Rotation.from_matrix(T0[:3, :3]).as_quat(), (len(t), 1))
    return BaseMotion(t, P + T0[:3, 3], q)


# -- building blocks ------------------------------------------------------------------------

def test_branch_of_matches_the_ranges():
    r = ik.solve(ARM, P_TARGET, D_TARGET)
    assert r.level == 5 and r.ranges
    for rng_ in r.ranges:
        for s in np.linspace(rng_.s_min, rng_.s_max, 5):
            b, s_back = branch_of(ARM, rng_.at(s), r.position, r.direction)
            assert b == rng_.branch
            assert s_back == pytest.approx(s, abs=1e-9)


def test_moved_base_checker_agrees_with_a_checker_built_at_that_base():
    scene = env.Scene.load(CAVITY)
    moved = _MovedBaseChecker(env.CollisionChecker(scene, ARM))
    rng = np.random.default_rng(0)
    r = ik.solve(ARM, *scene.target_in_base("back-0"))
    Q = np.vstack([r.solutions, rng.uniform(-1.0, 1.0, (20, 6))])
    for _ in range(4):
        pos = np.array(scene.base_position) + rng.normal(0.0, 0.01, 3)
        rpy = np.array(scene.base_rpy) + rng.normal(0.0, 0.05, 3)
        fresh = env.CollisionChecker(scene.replace(base_position=tuple(pos), base_rpy=tuple(rpy)), ARM)
        want = fresh.is_valid_many(Q)
        got = moved.is_valid_many(Q, transform_from_pose(pos, rpy))
        np.testing.assert_array_equal(got, want)
    # and the checker's own base pose is restored
    np.testing.assert_array_equal(moved.checker._T_world_base, scene.T_world_base)


# -- motion sources -------------------------------------------------------------------------

def test_synthetic_hand_is_reproducible_and_trembles_at_8_to_12_hz():
    T0 = transform_from_pose((0.0, 0.0, 1.0), (0.0, 0.0, 0.3))
    a = synthetic_hand_motion(T0, 4.0, np.random.default_rng(5))
    b = synthetic_hand_motion(T0, 4.0, np.random.default_rng(5))
    np.testing.assert_array_equal(a.positions_m, b.positions_m)
    np.testing.assert_allclose(a.pose(0.0)[:3, 3], T0[:3, 3], atol=0.005)
    still = synthetic_hand_motion(T0, 4.0, np.random.default_rng(5),
                                  HandMotionSettings(moves_per_s=0.0, drift_m=0.0))
    x = still.positions_m[:, 0] - still.positions_m[:, 0].mean()
    spec = np.abs(np.fft.rfft(x))
    f = np.fft.rfftfreq(len(x), 1.0 / SYNTHETIC_RATE_HZ)
    assert 8.0 <= f[np.argmax(spec)] <= 12.0
    assert 0.0003 < np.std(x) < 0.003  # "a few millimetres" peak


def test_motion_csv_round_trip(tmp_path):
    T0 = transform_from_pose((0.1, 0.2, 1.0), (0.1, -0.2, 0.3))
    m = synthetic_hand_motion(T0, 0.5, np.random.default_rng(2))
    back = load_base_motion(m.to_csv(tmp_path / "hand.csv"))
    for t in (0.0, 0.1234, 0.5):
        np.testing.assert_allclose(back.pose(t), m.pose(t), atol=1e-6)


@pytest.mark.parametrize("text, words", [
    ("", "empty"),
    ("time_s,x_m,y_m\n0,0,0\n1,0,0\n", "missing column(s) ['z_m']"),
    ("time_s,x_m,y_m,z_m\n0,0,0,0\n", "at least 2 samples"),
    ("time_s,x_m,y_m,z_m\n0,0,0,0\n0.1,0,abc,0\n", "row 3, column y_m: 'abc' is not a number"),
    ("time_s,x_m,y_m,z_m\n0,0,0,0\n0.2,0,0,0\n0.1,0,0,0\n", "row 4: time_s 0.1 s does not increase"),
    ("time_s,x_m,y_m,z_m\n0,0,0,0\n0.1,0,nan,0\n", "not finite"),
    ("time_s,x_m,y_m,z_m,roll_rad\n0,0,0,0,0\n1,0,0,0,0\n", "orientation needs all of"),
    ("time_s,x_m,y_m,z_m\n0,0,0,0\n1,0\n", "row 3 has 2 fields"),
])
def test_bad_motion_files_give_clear_errors(tmp_path, text, words):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(DriverError) as exc:
        load_base_motion(path)
    assert exc.value.fault == "motion_file"
    assert words in str(exc.value) and str(path) in str(exc.value)


def test_missing_motion_file(tmp_path):
    with pytest.raises(DriverError, match="cannot read base motion file"):
        load_base_motion(tmp_path / "nope.csv")


# -- the loop -------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def tremor_run():
    """2 s of tremor and drift, no larger moves, free space: the target stays at level 5."""
    scene = free_scene()
    motion = synthetic_hand_motion(np.eye(4), 2.0, np.random.default_rng(1),
                                   HandMotionSettings(moves_per_s=0.0))
    return track(scene, "t", motion, rate_hz=200)


def test_records_and_summary(tremor_run):
    r = tremor_run
    assert r.status == "completed" and not r.realtime
    assert len(r.records) == r.summary.n_cycles == 401
    np.testing.assert_allclose(np.diff(r.records["time_s"]), 0.005)
    assert r.summary.time_at_level_s[5] == pytest.approx(r.summary.duration_s)
    assert np.all(r.records["cycle_compute_s"] > 0.0)
    assert np.all(r.records["guidance_m"] == 0.0)  # nothing to guide at level 5
    assert r.summary.position_error_level5_m["p50"] < 0.01


def test_no_branch_flip_while_the_branch_stays_available(tremor_run):
    br = tremor_run.records["branch"]
    assert np.all(br == br[0])
    assert tremor_run.summary.branch_switches == 0
    assert tremor_run.summary.unforced_branch_switches == 0


def test_ruckig_output_within_limits_every_cycle(tremor_run):
    # Online ruckig runs at the motors (issue 17): their rates C qd, C qdd, C qddd are bounded.
    rec = tremor_run.records
    lim = JointLimits.from_servos(ARM)
    C, m = lim.transmission.C, lim.motor
    assert np.all(np.abs(rec["q"]) <= np.array(lim.position_rad) * (1 + LIMIT_RTOL) + LIMIT_ATOL)
    for name, bound in (("qd", m.velocity_rad_s), ("qdd", m.acceleration_rad_s2)):
        assert np.all(np.abs(rec[name] @ C.T) <= np.array(bound) * (1 + LIMIT_RTOL) + LIMIT_ATOL), name
    jerk = np.diff(rec["qdd"], axis=0) * tremor_run.rate_hz
    assert np.all(np.abs(jerk @ C.T) <= np.array(m.jerk_rad_s3) * (1 + 1e-3) + 1e-6)


def test_commanded_q_follows_the_ik_target_when_the_base_is_still():
    scene = free_scene()
    still = piecewise_motion([0.0, 1.0], [[0, 0, 0], [0, 0, 0]])
    r = track(scene, "t", still, rate_hz=200)
    assert r.summary.position_error_m["max"] < 1e-9
    assert np.all(r.records["qd"] == 0.0)


@pytest.fixture(scope="module")
def away_and_back():
    """The hand walks the base 12 cm away from the target (so out of reach) and back."""
    scene = free_scene()
    away = np.array([-0.12, 0.0, 0.0])
    motion = piecewise_motion([0.0, 0.2, 1.2, 1.7, 2.7, 3.2],
                              [np.zeros(3), np.zeros(3), away, away, np.zeros(3), np.zeros(3)])
    return track(scene, "t", motion, rate_hz=200), away


def test_level_drops_when_the_base_moves_away_and_recovers(away_and_back):
    r, _ = away_and_back
    lev = r.records["level"]
    t = r.records["time_s"]
    assert np.all(lev[t < 0.2] == 5)
    assert np.all(lev[(t > 1.25) & (t < 1.65)] == 2)  # far out of reach: pointing
    assert np.all(lev[t > 2.75] == 5)
    assert set(np.unique(lev)) >= {5, 2}
    # the IK's own error at level 2 is the distance the arm falls short
    far = (t > 1.25) & (t < 1.65)
    assert np.all(r.records["ik_position_error_m"][far] > 0.05)


def test_every_cycle_uses_the_exact_answer_for_its_own_target(away_and_back):
    """No stale direction: each cycle's level and IK error are those of a fresh solve of
    that cycle's target (a warm start may only move a level-3 answer within 0.5 degree)."""
    r, _ = away_and_back
    rec = r.records
    assert {4, 3} <= set(np.unique(rec["level"]).tolist())  # the walk crosses both levels
    for k in range(len(rec)):
        cold = ik.solve(ARM, P_TARGET - rec["base_position_m"][k], D_TARGET)
        assert rec["level"][k] == cold.level
        assert rec["ik_position_error_m"][k] == pytest.approx(cold.position_error, abs=1e-12)
        tol = math.radians(0.5) if cold.level == 3 else 1e-9
        assert rec["ik_direction_error_rad"][k] == pytest.approx(cold.direction_error, abs=tol)


def test_guidance_points_back_toward_the_target(away_and_back):
    r, away = away_and_back
    far = (r.records["time_s"] > 1.3) & (r.records["time_s"] < 1.65)
    g = r.records["guidance_m"][far]
    dist = np.linalg.norm(g, axis=1)
    assert np.all(dist > 0.0)
    cos = (g @ -away) / (dist * np.linalg.norm(away))
    assert np.all(cos > 0.7)  # toward where it came from
    # moving the base by the guidance really restores level 5
    k = np.flatnonzero(far)[-1]
    p_base = P_TARGET - away  # target in the base frame while away
    assert ik.solve(ARM, p_base, D_TARGET).level < 5
    assert ik.solve(ARM, p_base - g[-1], D_TARGET, degrade_to=5).level == 5
    assert dist[-1] <= np.linalg.norm(away) + 0.005
    assert k > 0


def test_guidance_search_is_smallest_along_its_directions():
    p = P_TARGET + np.array([0.0, 0.0, 0.08])  # too high: degraded
    assert ik.solve(ARM, p, D_TARGET).level < 5
    g = guidance_search(ARM, p, D_TARGET, np.eye(3))
    assert g.found and g.distance_m < 0.08 + 1e-9
    assert ik.solve(ARM, p - g.translation_m, D_TARGET, degrade_to=5).level == 5
    assert g.direction[2] > 0.5  # move the base up to bring the target down
    # a shorter move along the same direction does not reach level 5
    assert ik.solve(ARM, p - 0.9 * g.translation_m, D_TARGET, degrade_to=5).level != 5


def test_collisions_are_rejected_with_the_moved_base():
    scene = env.Scene.load(CAVITY)
    motion = synthetic_hand_motion(scene.T_world_base, 1.0, np.random.default_rng(3))
    r = track(scene, "back-0", motion, rate_hz=200)
    checker = env.CollisionChecker(scene, ARM)
    moved = _MovedBaseChecker(checker)
    for rec in r.records[::40]:
        T = motion.pose(rec["time_s"])
        if not rec["held"]:
            assert moved.is_valid_many(rec["q_target"][None], T)[0]


def test_bad_arguments():
    scene = free_scene()
    m = piecewise_motion([0.0, 1.0], [[0, 0, 0], [0, 0, 0]])
    with pytest.raises(ValueError, match="base_motion"):
        track(scene, "t", "hand.csv")
    with pytest.raises(ValueError, match="rate_hz"):
        track(scene, "t", m, rate_hz=0.0)
    with pytest.raises(KeyError):
        track(scene, "nope", m)
    with pytest.raises(ValueError, match="degrade_to"):
        TrackSettings(degrade_to=1)
    with pytest.raises(ValueError, match="degrade_method"):
        TrackSettings(degrade_method="grid")


# -- on the simulated bus and from the command line -----------------------------------------

def test_tracking_on_the_simulated_bus_end_to_end():
    scene = free_scene()
    with SimulatedBus(protocol=2, virtual_time=True) as sim:
        with ServoBus(sim.port, protocol=2, retries=3) as bus:
            bus.connect()
            cal = calibrate(bus)
            motion = synthetic_hand_motion(np.eye(4), 0.6, np.random.default_rng(4),
                                           HandMotionSettings(moves_per_s=0.0))
            r = track(scene, "t", motion, rate_hz=200, bus=bus, calibration=cal, clock=sim.clock())
            state = sim.state()
    assert r.realtime and r.status == "completed"
    assert len(r.records) == 121
    # times are the clock's: one period apart (virtual time never runs late), over the duration
    np.testing.assert_allclose(np.diff(r.records["time_s"]), 1.0 / 200, rtol=1e-9)
    assert r.summary.n_late_cycles == 0
    # the arm started at its zero pose (what the servos read) and ruckig moved it from there
    np.testing.assert_allclose(r.records["q"][0], 0.0, atol=0.01)
    assert all(s["torque"] for s in state.values())


def test_cli_track(tmp_path, capsys):
    from tentacle.cli import main

    out, png = tmp_path / "track.csv", tmp_path / "track.png"
    code = main(["track", str(CAVITY), "--target", "back-0", "--motion", "synthetic", "--seed", "1",
                 "--duration", "1", "--out", str(out), "--png", str(png)])
    text = capsys.readouterr().out
    assert code == 0, text
    assert "time at level" in text and "cycle compute (ms)" in text and "branch switches" in text
    assert out.exists() and png.exists()
    header = out.read_text().splitlines()[0].split(",")
    assert "position_error_m" in header and "guidance_m_2" in header
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,x_m\n0,0\n")
    assert main(["track", str(CAVITY), "--target", "back-0", "--motion", str(bad)]) == 1
    assert "missing column(s)" in capsys.readouterr().err
