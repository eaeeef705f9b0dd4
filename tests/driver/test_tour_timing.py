"""driver.tour_timing: a tour's legs as one trajectory, holding still at every target."""

from __future__ import annotations

import numpy as np
import pytest

from tentacle import ik
from tentacle.driver import JointLimits, time_parameterize
from tentacle.driver.execute import check_trajectory
from tentacle.driver.tour_timing import time_tour
from tentacle.driver.transmission import Transmission


@pytest.fixture(scope="module")
def legs():
    rng = np.random.default_rng(3)
    m = ik.Arm().limits_array * 0.6
    Q = rng.uniform(-m, m, size=(7, 6))
    return [Q[0:3], Q[2:5], Q[4:7]]  # three legs of two segments, chained


@pytest.mark.parametrize("mode", ["exact", "blended"])
def test_legs_then_holds_add_up_and_the_arm_rests_at_each_target(legs, mode):
    limits = JointLimits.from_servos(ik.Arm())
    dwell = 0.237  # rounded up to whole control periods (0.24 s at 100 Hz)
    traj = time_tour(legs, limits, mode, 100.0, dwell)
    alone = [time_parameterize(P, limits, mode, 100.0) for P in legs]
    assert traj.duration_s == pytest.approx(sum(a.duration_s for a in alone) + 3 * 0.24, abs=1e-9)
    t_end = 0.0
    for P, a in zip(legs, alone):
        t_end += a.duration_s
        ts = np.linspace(t_end, t_end + 0.24, 7)
        q, qd, qdd = traj.sample(ts)
        np.testing.assert_allclose(q, np.repeat(P[-1][None], 7, axis=0), atol=1e-9)
        assert np.all(qd == 0) and np.all(qdd == 0)
        t_end += 0.24
    # the legs themselves are the legs timed alone
    q, _, _ = traj.sample(np.linspace(0, alone[0].duration_s, 50))
    np.testing.assert_allclose(q, alone[0].sample(np.linspace(0, alone[0].duration_s, 50))[0],
                               atol=1e-12)
    t, q, qd, qdd = traj.samples()
    assert len(t) == int(round(traj.duration_s * 100)) + 1
    check_trajectory(traj, Transmission(), (-(2**20), 2**20), tuple(range(1, 7)),
                     limits.motor)


def test_zero_dwell_is_the_legs_back_to_back(legs):
    limits = JointLimits.from_servos(ik.Arm())
    traj = time_tour(legs, limits, dwell_s=0.0)
    assert traj.n_segments == sum(len(P) - 1 for P in legs)


@pytest.mark.parametrize("paths, dwell, match", [
    ([], 0.5, "at least one leg"),
    ("unchained", 0.5, "does not begin"),
    ("ok", -1.0, "dwell"),
    ("ok", float("nan"), "dwell"),
])
def test_bad_tours_raise(legs, paths, dwell, match):
    if paths == "unchained":
        paths = [legs[0], legs[1] + 0.01]
    elif paths == "ok":
        paths = legs
    with pytest.raises(ValueError, match=match):
        time_tour(paths, JointLimits.from_servos(ik.Arm()), dwell_s=dwell)
