"""Handheld execution (issue 26): the world reference, compensation against a slow
recomputation, the uncompensated baseline, dwells, events, the motion checks and run.csv."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial.transform import Rotation

from tentacle import env, ik
from tentacle.driver import BaseMotion, DriverError, JointLimits, Transmission, time_parameterize
from tentacle.driver.handheld import (
    RUN_COLUMNS,
    TIMING_SCALE,
    HandheldSettings,
    RunLog,
    WorldReference,
    check_hand_motion,
    retreat_ladder,
    run_handheld,
)
from tentacle.driver.tour_timing import time_tour
from tentacle.driver.tracking import RECORD_DTYPE, TrackingStep
from tentacle.env.geometry import transform_from_pose

ARM = ik.Arm()
LIMITS = JointLimits.from_servos(ARM, Transmission())
SLOW = LIMITS.scaled(TIMING_SCALE, TIMING_SCALE, TIMING_SCALE)
T_PLAN = transform_from_pose((0.1, -0.2, 0.8), (0.0, 0.0, 0.3))
# Two configurations well inside the workspace (elbows bent), both reachable at level 5.
QA = np.array([0.3, -0.9, 1.3, 0.2, 0.6, 0.1])
QB = np.array([0.6, -0.7, 1.1, -0.1, 0.8, 0.3])
QC = np.array([0.1, -1.0, 1.4, 0.3, 0.5, -0.1])
FREE = env.Scene(name="free", base_position=(0.1, -0.2, 0.8), base_rpy=(0.0, 0.0, 0.3))
CHECKER = env.CollisionChecker(FREE, ARM)
EXPECTED_COLUMNS = ["time_s", "ref_time_s", "level", *[f"q_{k}" for k in range(6)],
                    *[f"base_position_m_{k}" for k in range(3)], *[f"base_rpy_rad_{k}" for k in range(3)],
                    "tool_error_m", "direction_error_rad", "event"]


def motion(offset_fn, duration_s=30.0, rate_hz=1000.0, rpy_fn=None, T0=T_PLAN) -> BaseMotion:
    """The plan's base displaced by ``offset_fn(t) -> (N, 3)`` metres (world), optionally
    rotated by ``rpy_fn(t) -> (N, 3)`` radians."""
    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    R0 = Rotation.from_matrix(T0[:3, :3])
    R = R0 if rpy_fn is None else Rotation.from_euler("xyz", rpy_fn(t)) * R0
    q = np.tile(R0.as_quat(), (len(t), 1)) if rpy_fn is None else R.as_quat()
    return BaseMotion(t, T0[:3, 3] + offset_fn(t), q)


def still(t):
    return np.zeros((len(t), 3))


def drift(t):  # 3 mm, 0.3 Hz: slow, well inside the servos' reach
    return 0.003 * np.stack([np.sin(2 * np.pi * 0.3 * t), np.cos(2 * np.pi * 0.3 * t) - 1.0,
                             0.5 * np.sin(2 * np.pi * 0.2 * t)], axis=1)


@pytest.fixture(scope="module")
def traj():
    return time_parameterize(np.array([QA, QB, QC]), SLOW, "exact", 200.0)


def slow_reference(traj, tau):
    """The world tool pose, recomputed from its definition (FK at the plan's base)."""
    q = traj.sample(tau)[0]
    p, d = ARM.fk(q)
    return T_PLAN[:3, :3] @ p + T_PLAN[:3, 3], T_PLAN[:3, :3] @ d


# -- the reference --------------------------------------------------------------------------

@settings(max_examples=25, deadline=None)
@given(st.floats(0.0, 1.0))
def test_reference_is_the_plans_fk_at_its_base(traj, f):
    ref = WorldReference.of(traj, T_PLAN, ARM)
    tau = f * traj.duration_s
    p, d = ref.pose(tau)
    p_slow, d_slow = slow_reference(traj, tau)
    np.testing.assert_allclose(p, p_slow, atol=1e-12)
    np.testing.assert_allclose(d, d_slow, atol=1e-12)


def test_still_hand_streams_the_plan(traj):
    r = run_handheld(traj, motion(still), T_PLAN, ARM, checker=CHECKER, limits=LIMITS)
    assert r.status == "completed"
    lg = r.log
    np.testing.assert_allclose(lg.q, traj.sample(lg.ref_time_s)[0], atol=1e-3)
    assert lg.tool_error_m.max() < 5e-4  # ruckig reaches each planned state to within its discretisation
    assert np.all(lg.level == 5) and r.summary.n_pauses == 0
    # the reference clock ran at full speed: the fixed-base duration plus the settling
    assert r.summary.duration_s == pytest.approx(traj.duration_s + 0.3, abs=0.02)


def test_compensated_error_is_small_and_matches_a_slow_recomputation(traj):
    m = motion(drift)
    r = run_handheld(traj, m, T_PLAN, ARM, checker=CHECKER, limits=LIMITS)
    assert r.status == "completed"
    lg = r.log
    for k in range(0, len(lg), 7):  # the logged error, recomputed from its definition
        p_ref, d_ref = slow_reference(traj, lg.ref_time_s[k])
        T = m.pose(lg.time_s[k])
        p, d = ARM.fk(lg.q[k])
        assert lg.tool_error_m[k] == pytest.approx(np.linalg.norm(T[:3, :3] @ p + T[:3, 3] - p_ref), abs=1e-9)
        cos = np.clip(np.dot(T[:3, :3] @ d, d_ref), -1.0, 1.0)
        assert lg.direction_error_rad[k] == pytest.approx(math.acos(cos), abs=1e-6)
        np.testing.assert_allclose(lg.base_position_m[k], T[:3, 3], atol=1e-12)
    assert r.summary.fraction_at_level5 == 1.0
    # the hand moves up to ~6 mm; compensated, the tool stays within 2 mm of its path
    assert r.summary.position_error_m["p99"] < 0.002


def test_uncompensated_error_is_the_hand_motion(traj):
    m = motion(drift)
    r = run_handheld(traj, m, T_PLAN, ARM, settings=HandheldSettings(compensate=False))
    lg = r.log
    assert r.status == "completed" and np.all(lg.level == -1)
    offsets = np.linalg.norm(lg.base_position_m - T_PLAN[:3, 3], axis=1)
    # a pure translation of the base moves the tool by exactly as much
    np.testing.assert_allclose(lg.tool_error_m, offsets, atol=1e-9)
    np.testing.assert_allclose(lg.q, traj.sample(lg.ref_time_s)[0], atol=1e-12)
    assert offsets.max() > 0.004


def test_a_tours_dwell_holds_the_target_in_the_world():
    tr = time_tour([np.array([QA, QB]), np.array([QB, QC])], SLOW, "exact", 200.0, dwell_s=0.4)
    ref = WorldReference.of(tr, T_PLAN, ARM)
    assert len(ref.dwells_s) == 2 and len(ref.goals_s) == 3  # each dwell begins at a goal; the end
    r = run_handheld(tr, motion(lambda t: 0.5 * drift(t)), T_PLAN, ARM, checker=CHECKER, limits=LIMITS)
    assert r.status == "completed" and r.in_dwell.sum() >= 2 * 0.4 * 200 - 2
    assert r.summary.dwell_position_error_max_m < 0.0015
    # during a dwell the reference does not move in the world, whatever the base does
    for a, b in ref.dwells_s:
        np.testing.assert_allclose(ref.pose(a)[0], ref.pose(b)[0], atol=1e-12)


def test_replaced_reference_keeps_the_past_and_shifts_the_rest():
    tr = time_tour([np.array([QA, QB]), np.array([QB, QC])], SLOW, "exact", 200.0, dwell_s=0.4)
    ref = WorldReference.of(tr, T_PLAN, ARM)
    tau = 0.5 * ref.goals_s[0]
    q_now = tr.sample(tau)[0]
    new = time_parameterize(np.array([q_now, QB]), SLOW, "exact", 200.0)
    out = ref.replaced(tau, new, T_PLAN)
    shift = tau + new.duration_s - ref.goals_s[0]
    assert out.duration_s == pytest.approx(ref.duration_s + shift)
    np.testing.assert_allclose(out.pose(0.5 * tau)[0], ref.pose(0.5 * tau)[0], atol=1e-12)
    np.testing.assert_allclose(out.pose(tau + new.duration_s)[0], ref.pose(ref.goals_s[0])[0], atol=1e-9)
    np.testing.assert_allclose(out.pose(out.duration_s)[0], ref.pose(ref.duration_s)[0], atol=1e-12)
    assert out.goals_s[0] == pytest.approx(ref.goals_s[0] + shift)


# -- degradation and events -----------------------------------------------------------------

def away_and_back(t):
    """Out of reach (30 cm away) between 0.3 s and 2.3 s, then back."""
    a = np.clip((t - 0.3) / 0.3, 0, 1) - np.clip((t - 2.0) / 0.3, 0, 1)
    return np.stack([0.3 * a, 0 * t, 0 * t], axis=1)


def test_out_of_reach_pauses_the_reference_and_replans(traj):
    calls = []

    def replanner(start, T, p, d):
        calls.append((np.array(start), np.array(T)))
        return None  # nothing found: the loop waits for the hand

    s = HandheldSettings(replan_after_s=0.5)
    r = run_handheld(traj, motion(away_and_back), T_PLAN, ARM, checker=CHECKER, limits=LIMITS,
                     replanner=replanner, settings=s)
    kinds = [e.kind for e in r.events]
    assert r.status == "completed"
    assert "pause" in kinds and "resume" in kinds and "level" in kinds and "replan_failed" in kinds
    assert calls and not np.allclose(calls[0][1], T_PLAN)  # planned at the base where it was
    lg = r.log
    # while paused the reference clock stood still; the run lasted longer than at a fixed base
    assert r.summary.duration_s > traj.duration_s + 1.0
    assert np.all(np.diff(lg.ref_time_s) >= -1e-12)
    assert sum(1 for e in lg.event if "pause" in e) == kinds.count("pause")
    # back in reach at the end: level 5 again and on the path
    assert lg.level[-1] == 5 and lg.tool_error_m[-1] < 0.002


class BlockedChecker:
    """``env.CollisionChecker``'s interface: a free scene where the tool tip may not enter a
    ball (world frame) around ``centre_m``, with the base where it is."""

    def __init__(self, centre_m, radius_m):
        self.centre, self.radius = np.asarray(centre_m), radius_m

    def is_valid_many(self, Q, T_world_base=T_PLAN):
        T = np.asarray(T_world_base)
        tips = np.array([T[:3, :3] @ ARM.fk(q)[0] + T[:3, 3] for q in np.atleast_2d(Q)])
        return np.linalg.norm(tips - self.centre, axis=1) > self.radius


def ik_replanner(start, T, p, d):
    """The straight line to the goal's level-5 solution nearest QC, in the base frame T."""
    from tentacle.core.frames import pose_base_from_world

    res = ik.solve(ARM, *pose_base_from_world(T, p, d))
    if res.level != 5:
        return None
    Q = np.concatenate([r.at_many(np.linspace(r.s_min, r.s_max, 201)) for r in res.ranges])
    return np.array([start, Q[np.argmin(np.abs(Q - QC).max(axis=1))]])


def test_a_blocked_route_is_replanned_and_the_new_route_taken(traj):
    blocked = BlockedChecker(T_PLAN[:3, :3] @ ARM.fk(QB)[0] + T_PLAN[:3, 3], 0.01)
    s = HandheldSettings(replan_after_s=0.3, max_replans=1)
    r = run_handheld(traj, motion(drift), T_PLAN, ARM, checker=blocked, limits=LIMITS,
                     replanner=ik_replanner, settings=s)
    kinds = [e.kind for e in r.events]
    assert "pause" in kinds and kinds.count("replan") == 1, kinds
    assert r.summary.n_replans == 1 and r.summary.replan_latency_s[0] > 0.0
    assert r.status == "completed"
    # the commanded tool never entered the forbidden ball, and the goal was reached
    assert all(blocked.is_valid_many(q[None], r.log.T_world_base(k))[0] for k, q in enumerate(r.log.q))
    assert r.log.tool_error_m[-1] < 0.002
    p_goal = slow_reference(traj, traj.duration_s)[0]
    T = motion(drift).pose(r.log.time_s[-1])
    p, _ = ARM.fk(r.log.q[-1])
    assert np.linalg.norm(T[:3, :3] @ p + T[:3, 3] - p_goal) < 0.002


# -- bad input and the log --------------------------------------------------------------------

def test_motion_checks():
    with pytest.raises(DriverError, match="sampled at"):
        check_hand_motion(motion(still, rate_hz=20.0), T_PLAN)
    with pytest.raises(DriverError, match="starts 6.0 cm"):
        check_hand_motion(motion(lambda t: np.tile([0.06, 0, 0], (len(t), 1))), T_PLAN)
    with pytest.raises(DriverError, match="12.0 deg"):
        check_hand_motion(motion(still, rpy_fn=lambda t: np.tile([0, 0, math.radians(12)], (len(t), 1))), T_PLAN)
    check_hand_motion(motion(lambda t: np.tile([0.04, 0, 0], (len(t), 1))), T_PLAN)  # within 5 cm


def test_run_log_columns_and_round_trip(traj, tmp_path):
    r = run_handheld(traj, motion(away_and_back, duration_s=8.0), T_PLAN, ARM, checker=CHECKER,
                     limits=LIMITS, settings=HandheldSettings(replan_after_s=0.5))
    path = r.log.write(tmp_path / "run.csv")
    assert path.read_text().splitlines()[0].split(",") == EXPECTED_COLUMNS == list(RUN_COLUMNS)
    back = RunLog.read(path)
    assert len(back) == len(r.log)
    for name in ("time_s", "ref_time_s", "level", "q", "base_position_m", "base_rpy_rad", "tool_error_m",
                 "direction_error_rad"):
        np.testing.assert_array_equal(getattr(back, name), getattr(r.log, name))
    assert back.event == r.log.event and any(back.event)
    np.testing.assert_allclose(back.T_world_base(0), T_PLAN, atol=1e-12)
    (tmp_path / "bad.csv").write_text("time_s,x\n0,1\n")
    with pytest.raises(DriverError, match="not a handheld run log"):
        RunLog.read(tmp_path / "bad.csv")


def test_track_logs_the_base_orientation(tmp_path):
    from tentacle.driver import track

    p, d = ARM.fk(QA)
    tgt = env.Target("t", tuple(T_PLAN[:3, :3] @ p + T_PLAN[:3, 3]), tuple(T_PLAN[:3, :3] @ d))
    scene = env.Scene(name="free", base_position=(0.1, -0.2, 0.8), base_rpy=(0.0, 0.0, 0.3), targets=(tgt,))
    m = motion(still, duration_s=0.2, rpy_fn=lambda t: np.stack([0 * t, 0.02 * t, 0 * t], axis=1))
    r = track(scene, "t", m, rate_hz=100, checker=CHECKER, q0=QA)
    header = r.save_csv(tmp_path / "track.csv").read_text().splitlines()[0].split(",")
    assert [f"base_rpy_rad_{k}" for k in range(3)] == [h for h in header if h.startswith("base_rpy")]
    for rec in r.records:
        R = m.pose(rec["time_s"])[:3, :3]
        np.testing.assert_allclose(transform_from_pose((0, 0, 0), rec["base_rpy_rad"])[:3, :3], R, atol=1e-12)


# -- the retreat --------------------------------------------------------------------------------

class BallChecker:
    """Collides when the tool tip (world frame, the base at ``T_world_base``) is within
    ``radius_m`` of ``centre_m``."""

    def __init__(self, centre_m, radius_m):
        self.centre, self.radius = np.asarray(centre_m, dtype=float), float(radius_m)

    def is_valid_many(self, Q, T_world_base):
        T = np.asarray(T_world_base)
        tips = np.array([T[:3, :3] @ ARM.fk(q)[0] + T[:3, 3] for q in np.atleast_2d(Q)])
        return np.linalg.norm(tips - self.centre, axis=1) > self.radius


def compensated_loop(traj, checker):
    from tentacle.driver.handheld import _Compensated

    s = HandheldSettings()
    step = TrackingStep(ARM, 200.0, LIMITS, s.track, checker, traj.waypoints[0], traj.space,
                        reference_limits=traj.limits)
    return _Compensated(WorldReference.of(traj, T_PLAN, ARM), motion(still), step, s, None, traj.limits, 200.0)


@pytest.mark.parametrize("radius_m, expected_m", [(0.003, 0.005), (0.007, 0.01), (0.015, 0.02), (0.03, 0.04)])
def test_the_retreat_is_the_shortest_free_one_on_the_ladder(traj, radius_m, expected_m):
    """A ball around the reference tip: the retreat along the tool axis first clear of it is
    the smallest ladder step beyond its radius (every step here is reachable exactly)."""
    p, d = slow_reference(traj, 0.0)
    loop = compensated_loop(traj, BallChecker(p, radius_m))
    ladder = retreat_ladder(loop.s.max_retreat_m)
    assert ladder == pytest.approx((0.005, 0.01, 0.02, 0.04, 0.08))
    assert loop._free_retreat(T_PLAN, T_PLAN, p, d, traj.waypoints[0], ladder) == pytest.approx(expected_m)
    # the loop tries one rung per held cycle, shortest first, and takes the first free one
    rec = np.zeros((), dtype=RECORD_DTYPE)
    rec["held"], rec["q"] = True, traj.waypoints[0]  # the held arm's tip is in the ball
    ev = []
    for _ in ladder:
        loop._retreat(0.0, T_PLAN, T_PLAN, p, d, traj.waypoints[0], rec, ev)
        if loop.retreat_m:
            break
    assert loop.retreat_m == pytest.approx(expected_m) and [e.kind for e in ev] == ["retreat"]


def test_no_free_retreat_leaves_the_aim_where_it_is(traj):
    """Nothing within the ladder is free (the ball is larger than the longest retreat): the
    aim stays on the reference rather than backing off to where the IK cannot follow."""
    p, d = slow_reference(traj, 0.0)
    checker = BallChecker(p, 0.5)
    loop = compensated_loop(traj, checker)
    ladder = retreat_ladder(loop.s.max_retreat_m)
    assert loop._free_retreat(T_PLAN, T_PLAN, p, d, traj.waypoints[0], ladder) is None
    rec = np.zeros((), dtype=RECORD_DTYPE)
    rec["held"], rec["q"] = True, traj.waypoints[0]
    ev = []
    for _ in range(2 * len(ladder)):
        loop._retreat(0.0, T_PLAN, T_PLAN, p, d, traj.waypoints[0], rec, ev)
    assert loop.retreat_m == 0.0 and ev == []


# -- the reference clock -----------------------------------------------------------------------

@settings(max_examples=30, deadline=None)
@given(f=st.floats(0.0, 1.0), u=st.floats(0.0, 1.0))
def test_the_clock_ramps_no_faster_than_the_servos_can_follow(traj, f, u):
    """The ramp rate is the largest (up to 1 / ramp_s, at least a twentieth of it) at which
    the acceleration and jerk the clock adds fit in the reference's headroom."""
    loop = compensated_loop(traj, CHECKER)
    _, qd, qdd = traj.sample(f * traj.duration_s)
    loop.plan_state, loop.u = (qd, qdd), u
    loop.speed = u * u * (3 - 2 * u)
    r = loop._ramp_rate()
    fastest = 1.0 / loop.s.ramp_s
    assert 0.05 * fastest - 1e-12 <= r <= fastest + 1e-12
    sp, split = loop.step.split.ref_space, loop.step.split
    v, a = np.abs(sp.from_joint(qd)), np.abs(sp.from_joint(qdd))

    def fits(rate):
        acc = loop.speed ** 2 * a + 6 * u * (1 - u) * rate * v
        jerk = 6 * abs(1 - 2 * u) * rate ** 2 * v
        return np.all(acc <= sp.acceleration * (1 + 1e-9)) and np.all(jerk <= split.jerk_room * (1 + 1e-9))

    if r > 0.05 * fastest * (1 + 1e-9):
        assert fits(r)  # within both bounds...
    if r < fastest * (1 - 1e-9):
        assert not fits(1.01 * r)  # ...and the largest that is


def test_a_safety_stop_stops_the_reference_clock(traj):
    """When the step stops the arm (its filters reset to rest on this cycle's reference
    state), the clock stops at once with a pause event, and resumes from rest."""
    from tentacle.driver.handheld import _Rows

    loop = compensated_loop(traj, CHECKER)
    rows = _Rows()
    for k in range(40):  # under way at full speed
        loop.cycle(k / 200.0, rows)
    assert loop.speed == 1.0
    real_step = loop.step.step

    def stopping_step(*args, **kwargs):
        real_step(*args, **kwargs)
        loop.step.stopped = True

    loop.step.step = stopping_step
    tau = loop.tau
    loop.cycle(40 / 200.0, rows)
    assert loop.speed == 0.0 and loop.u == 0.0 and "pause" in rows.cols["event"][-1]
    loop.step.step = real_step
    loop.cycle(41 / 200.0, rows)  # the reference restarts from rest: a first ramp step only
    assert 0.0 < loop.tau - (tau + 1 / 200.0) < 1e-5
    for k in range(42, 400):
        loop.cycle(k / 200.0, rows)
    assert loop.speed == 1.0 and any("resume" in e for e in rows.cols["event"])


def _brief_pause_at_full_speed(traj, filter_reference: bool):
    """A still hand; the reference clock is forced to slow for 20 cycles (the step reports
    level 4) at full speed, then runs on: the command against the plan's state."""
    from tentacle.driver.handheld import _Compensated, _Rows

    s = HandheldSettings()
    step = TrackingStep(ARM, 200.0, LIMITS, s.track, CHECKER, traj.waypoints[0], traj.space,
                        reference_limits=traj.limits, filter_reference=filter_reference)
    loop = _Compensated(WorldReference.of(traj, T_PLAN, ARM), motion(still), step, s, None, traj.limits, 200.0)
    real_step = loop.step.step

    def level4_step(t, T, p, d, rec, **kw):
        real_step(t, T, p, d, rec, **kw)
        if 0.3 <= t < 0.4:
            rec["level"], loop.step.holding = 4, False

    loop.step.step = level4_step
    rows = _Rows()
    k = 0
    while not loop.done and k < 4000:
        loop.cycle(k / 200.0, rows)
        k += 1
    lg = rows.log()
    return np.max(np.abs(lg.q - traj.sample(lg.ref_time_s)[0])), loop


def test_the_command_stays_on_the_plan_through_a_change_of_the_clock(traj):
    """With nothing to correct, the command is the plan's state at the reference time, also
    while the clock slows and speeds up again (the reference part is the reference's own
    state; the first pass chased it with a second online ruckig, which is kept selectable)."""
    dev, loop = _brief_pause_at_full_speed(traj, filter_reference=False)
    assert any(e.kind == "level" for e in loop.events)
    assert dev < 1e-3  # the correction filter's rest state: rounding only


class _Gap:
    """A checker whose clearance is q[0] metres: valid when it exceeds ``margin_m``."""

    def __init__(self, margin_m):
        self.margin_m = margin_m

    def is_valid_many(self, Q, T_world_base):
        return np.atleast_2d(Q)[:, 0] > self.margin_m


@pytest.mark.parametrize("prev, cmd, sent", [
    (0.005, 0.004, True),    # free with the margin
    (0.005, 0.001, False),   # from free into the margin: stop
    (0.0015, 0.001, True),   # inside the margin, no contact: on toward the free target
    (0.0015, -0.001, False),  # inside the margin into contact: stop
    (-0.002, -0.001, True),  # pushed into contact by the hand: the way out
])
def test_a_command_may_move_inside_the_margin_but_never_into_contact(prev, cmd, sent):
    step = TrackingStep(ARM, 200.0, LIMITS, HandheldSettings().track, _Gap(0.002), QA,
                        contact=_Gap(0.0))
    step.q_cmd_prev = np.r_[prev, QA[1:]]
    assert step._escaping(np.r_[cmd, QA[1:]], T_PLAN) is sent
    # without a contact test, the first pass's rule: inside the margin counts as contact
    step.contact = None
    assert step._escaping(np.r_[cmd, QA[1:]], T_PLAN) is (cmd > 0.002 or prev <= 0.002)


@settings(max_examples=40, deadline=None)
@given(st.floats(0.0, 1.0))
def test_the_speed_cap_splits_the_bounds_between_reference_and_correction(cap):
    from tentacle.driver.ruckig_input import TimingSpace
    from tentacle.driver.tracking import _SplitFilter

    full, ref = TimingSpace.of(LIMITS, "motor"), TimingSpace.of(SLOW, "motor")
    split = _SplitFilter(ref, full, 1 / 200.0)
    c, r = split.correction_bounds(cap), split.reference_bounds(cap)
    for k, f in enumerate((full.velocity, full.acceleration, full.jerk)):
        np.testing.assert_allclose(c[k] + r[k], f, rtol=1e-12)  # the two parts share the bounds
        assert np.all(c[k] > 0.0)
    # at full speed, the static split; slower, the reference needs cap^k of its own bounds
    for k, (cs, rs) in enumerate(zip((split.corr_space.velocity, split.corr_space.acceleration, split.corr_space.jerk),
                                     (ref.velocity, ref.acceleration, ref.jerk))):
        np.testing.assert_allclose(split.correction_bounds(1.0)[k], cs, rtol=1e-12)
        np.testing.assert_allclose(r[k] - split.reference_bounds(0.0)[k], cap ** (k + 1) * np.asarray(rs), rtol=1e-9, atol=1e-12)


def test_a_lagging_tool_slows_the_clock_and_the_command_keeps_the_bounds(traj):
    """The hand jumps 5 mm at 0.2 s: the tool lags, the clock's speed bound falls and the
    correction gets the headroom; the clock never runs faster than its bound, the bound
    comes back to 1 once the tool is on its path again, and the command's motor velocity
    and acceleration stay within the servos' bounds throughout."""
    from tentacle.driver.handheld import _Compensated, _Rows
    from tentacle.driver.ruckig_input import TimingSpace

    def jump(t):
        return 0.005 * np.clip((t - 0.2) / 0.05, 0.0, 1.0)[:, None] * np.array([[1.0, -0.6, 0.3]])

    s = HandheldSettings()
    step = TrackingStep(ARM, 200.0, LIMITS, s.track, CHECKER, traj.waypoints[0], traj.space,
                        reference_limits=traj.limits)
    loop = _Compensated(WorldReference.of(traj, T_PLAN, ARM), motion(jump), step, s, None, traj.limits, 200.0)
    rows, caps, given, speeds = _Rows(), [], [], []
    for k in range(1200):
        loop.cycle(k / 200.0, rows)
        caps.append(loop.cap)
        given.append(loop.step.split.cap)  # what the correction's bounds assume of the clock
        speeds.append(loop.speed)
        if loop.done and k > 400:
            break
    caps, given, speeds = np.array(caps), np.array(given), np.array(speeds)
    assert caps.min() < 0.9 and caps[-1] == 1.0
    # each cycle's reference ran no faster than the bound its correction was given
    assert np.all(speeds[1:] <= given[:-1] + 1e-12)
    sp = TimingSpace.of(LIMITS, "motor")
    recs = np.array(loop.records)
    assert np.all(np.abs(recs["qd"] @ sp.matrix.T) <= sp.velocity * (1 + 1e-6))
    assert np.all(np.abs(recs["qdd"] @ sp.matrix.T) <= sp.acceleration * (1 + 1e-6))
