"""The hand-pose filter (driver.basefilter): against the continuous filter it discretises
(scipy.signal), on positions and rotations; ramps followed without steady-state error."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy import signal
from scipy.spatial.transform import Rotation

from tentacle.driver import DriverInputError
from tentacle.driver.basefilter import DAMPING, BasePoseFilter

RATE_HZ = 200.0


def pose(p, rotvec=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    T[:3, 3] = p
    return T


def run(f: BasePoseFilter, poses) -> np.ndarray:
    return np.array([f.update(T) for T in poses])


def continuous(cutoff_hz: float, t, x) -> np.ndarray:
    """The continuous filter H(s) = (2 zeta w s + w^2) / (s^2 + 2 zeta w s + w^2) on x(t)."""
    w = 2 * math.pi * cutoff_hz
    H = signal.lti([2 * DAMPING * w, w * w], [1.0, 2 * DAMPING * w, w * w])
    return signal.lsim(H, x - x[0], t)[1] + x[0]


def tolerance(f_hz: float, amp: float) -> float:
    """The filter holds each input over a cycle and returns the state one cycle on (lsim
    interpolates the input and gives the state now): half a cycle of phase at ``f_hz`` on
    the output (whose gain peaks at 1.23 at the cutoff with this damping), plus 1 % of the
    amplitude."""
    return amp * (1.3 * math.pi * f_hz / RATE_HZ + 0.01)


@settings(max_examples=50, deadline=None)
@given(kind=st.sampled_from(["position", "rotation"]), cutoff=st.floats(0.5, 4.0),
       f_hz=st.floats(0.05, 15.0), amp=st.floats(1e-4, 0.2), axis=st.integers(0, 2))
def test_matches_the_continuous_filter(kind, cutoff, f_hz, amp, axis):
    """On a position along one axis, and on a rotation about one fixed axis (there the
    rotation filter is the scalar filter on the angle)."""
    t = np.arange(0.0, 4.0, 1.0 / RATE_HZ)
    x = amp * np.sin(2 * math.pi * f_hz * t)
    e = np.eye(3)[axis]
    if kind == "position":
        out = run(BasePoseFilter(cutoff, RATE_HZ), [pose(e * v) for v in x])
        got = out[:, :3, 3]
        assert np.max(np.abs(got - np.outer(got @ e, e))) == 0.0  # the other axes stay still
    else:
        out = run(BasePoseFilter(cutoff, RATE_HZ), [pose((0.0, 0.0, 0.0), e * v) for v in x])
        got = Rotation.from_matrix(out[:, :3, :3]).as_rotvec()
    assert np.max(np.abs(got @ e - continuous(cutoff, t, x))) <= tolerance(f_hz, amp)


def test_tremor_is_attenuated_and_drift_kept():
    t = np.arange(0.0, 6.0, 1.0 / RATE_HZ)
    tremor = 1e-3 * np.sin(2 * math.pi * 10.0 * t)
    drift = 4e-3 * np.sin(2 * math.pi * 0.2 * t)
    out = run(BasePoseFilter(1.5, RATE_HZ), [pose((a + b, 0.0, 0.0)) for a, b in zip(tremor, drift)])
    late = t > 2.0
    resid = out[late, 0, 3] - drift[late]
    w, Om = 2 * math.pi * 1.5, 2 * math.pi * 10.0
    gain = abs((2 * DAMPING * w * 1j * Om + w * w) / (-Om * Om + 2 * DAMPING * w * 1j * Om + w * w))
    # what is left: the tremor times the filter's gain at 10 Hz (0.21) plus a little drift lag
    assert np.max(np.abs(resid)) <= 1e-3 * gain + 0.2e-3
    assert np.max(np.abs(resid)) >= 0.5e-3 * gain


def test_ramp_followed_without_steady_state_error():
    t = np.arange(0.0, 5.0, 1.0 / RATE_HZ)
    v = np.array([0.02, -0.01, 0.005])  # m/s
    w = np.array([0.0, 0.0, 0.3])  # rad/s about z
    out = run(BasePoseFilter(1.0, RATE_HZ), [pose(v * s, w * s) for s in t])
    # each update returns the state one cycle on with the input held over it: on a ramp
    # that is half a cycle ahead, v dt / 2 (and none of the 2 zeta / w = 0.22 s of lag a
    # low-pass would have)
    half = 0.5 / RATE_HZ
    # (to 1 um: the staircase's sawtooth, v dt / 2, passes at the filter's 1 % gain at 200 Hz)
    assert np.allclose(out[-1, :3, 3], v * (t[-1] + half), rtol=0, atol=1e-6)
    R_err = Rotation.from_matrix(out[-1, :3, :3].T @ Rotation.from_rotvec(w * (t[-1] + half)).as_matrix())
    assert R_err.magnitude() <= 1e-5


def test_first_pose_is_passed_through():
    T = pose((0.1, 0.2, 0.3), (0.1, -0.2, 0.3))
    assert np.array_equal(BasePoseFilter(1.5, RATE_HZ).update(T), T)


@pytest.mark.parametrize("cutoff, rate", [(0.0, 200.0), (-1.0, 200.0), (math.nan, 200.0), (1.5, 0.0),
                                          (50.0, 200.0)])
def test_bad_settings_are_refused(cutoff, rate):
    with pytest.raises(DriverInputError):
        BasePoseFilter(cutoff, rate)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3), st.floats(0.0, math.pi - 1e-6))
def test_rotation_log_and_exp_match_scipy(axis, angle):
    from tentacle.driver.basefilter import _exp, _log

    a = np.array(axis)
    if np.linalg.norm(a) < 1e-3:
        return
    v = a / np.linalg.norm(a) * angle
    R = Rotation.from_rotvec(v).as_matrix()
    np.testing.assert_allclose(_exp(v), R, atol=1e-12)
    np.testing.assert_allclose(Rotation.from_rotvec(_log(R)).as_matrix(), R, atol=1e-9)
    if angle < math.pi - 1e-3:
        np.testing.assert_allclose(_log(R), v, atol=1e-9)
