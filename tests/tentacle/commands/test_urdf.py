"""``tentacle urdf``'s joint velocities (issue 22 item 8: it said 6.6 rad/s, the servo's no-load
rating, while the servos are held to 3.30 rad/s per motor): per-joint limits that keep every
motor within its limit whichever way the joints move together, and a comment saying so."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from tentacle import ik
from tentacle.cli import main
from tentacle.driver import JointLimits
from tentacle.ik.urdf import urdf_from_arm


def _urdf(capsys, *extra) -> str:
    assert main(["urdf", *extra]) == 0
    return capsys.readouterr().out


def _velocities(text: str) -> np.ndarray:
    root = ET.fromstring(text)
    return np.array([float(root.find(f"joint[@name='joint{i}']/limit").get("velocity")) for i in range(1, 7)])


@pytest.mark.parametrize("extra", [(), ("--lengths", "0.04", "0.06", "0.045", "0.05", "0.07", "0.04", "0.03")])
def test_every_joint_at_its_urdf_velocity_keeps_every_motor_within_its_limit(capsys, extra):
    v = _velocities(_urdf(capsys, *extra))
    lim = JointLimits.from_servos(ik.Arm())
    np.testing.assert_allclose(v, lim.velocity_rad_s, rtol=1e-5)
    C, motor = lim.transmission.C, np.array(lim.motor.velocity_rad_s)
    signs = np.array(np.meshgrid(*[[-1.0, 1.0]] * 6)).reshape(6, -1).T  # every direction of the box
    assert np.all(np.abs((signs * v) @ C.T) <= motor * (1 + 1e-5))
    # and it is the largest such box of equal shares: all joints together reach motor 6's limit
    assert np.max(np.abs(v @ C.T)) == pytest.approx(motor.max(), rel=1e-5)


def test_the_urdf_says_where_its_limits_come_from(capsys):
    text = _urdf(capsys)
    comment = text.split("<!--")[1].split("-->")[0]
    assert "3.30 rad/s per motor" in comment and "per-joint limits only" in comment
    ET.fromstring(text)  # still well-formed


def test_the_writer_refuses_bad_velocities():
    with pytest.raises(ValueError, match="velocity_rad_s"):
        urdf_from_arm(ik.Arm(), velocity_rad_s=[1.0] * 5)
    with pytest.raises(ValueError, match="velocity_rad_s"):
        urdf_from_arm(ik.Arm(), velocity_rad_s=[1.0] * 5 + [0.0])
    with pytest.raises(ValueError, match="comment"):
        urdf_from_arm(ik.Arm(), velocity_rad_s=[1.0] * 6, comment="a -- b")
