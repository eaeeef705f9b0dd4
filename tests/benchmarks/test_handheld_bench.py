"""benchmarks.handheld: one family's plan under a steady hand, in two modes."""

import math

import numpy as np

from tentacle import env
from tentacle.benchmarks import handheld
from tentacle.ik import Arm

ARM = Arm()


def test_a_steady_hand_trial_in_pipes_compensated_and_not():
    scene = env.Scene.load(handheld.ROOT / "examples" / "scenes" / "pipes-01.yaml")
    planning = env.CollisionChecker(scene, ARM, clearance_m=handheld.PLAN_CLEARANCE_M)
    checker = env.CollisionChecker(scene, ARM, clearance_m=handheld.CYCLE_CLEARANCE_M)
    fcl = env.CollisionChecker(scene, ARM, backend="fcl")
    traj, fixed_s = handheld.motions(scene, ARM, planning, np.random.default_rng(1))["plan"]
    motion = handheld.hand_motion(scene, traj, "steady", 0)
    reach = handheld.reachable_fraction(traj, motion, scene, ARM, checker)
    rows = {m: handheld.trial("pipes", "plan", "steady", 0, m, traj, fixed_s, scene, ARM, checker, fcl,
                              motion, reach) for m in ("compensated", "uncompensated")}
    comp, raw = rows["compensated"], rows["uncompensated"]
    assert comp["status"] == raw["status"] == "completed"
    assert 0.9 <= reach <= 1.0
    assert comp["collisions"] == 0 and comp["level5_fraction"] >= 0.9
    assert math.isnan(raw["level5_fraction"])
    # a steady hand (2 mm drift): compensated, the tool keeps to its path better than the
    # hand's own motion, which the uncompensated tool follows
    assert comp["tool_error_p99_m"] < raw["tool_error_p99_m"]
    assert comp["tool_error_p99_m"] < 0.004
    assert comp["duration_s"] >= traj.duration_s and raw["fixed_base_duration_s"] == fixed_s
