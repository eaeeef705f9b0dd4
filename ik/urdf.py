"""A URDF of the arm's chain, in the kinematic convention of ``ik.arm``.

Joints 1-3 rotate about +z; joints 4-6 about -y of the link before them (so that a
positive angle lifts the tip section from u toward +z, as ``phi_4 = q4`` requires);
each link frame's +x runs along its link. The fixed frame ``tool`` sits at the tip T
with +x along the end-effector direction.
"""

from __future__ import annotations

from xml.sax.saxutils import escape

from tentacle.ik.arm import Arm


#: The MX-64T's stall torque (N m) at 12 V, written as each joint's ``effort``.
STALL_TORQUE_NM = 6.0


def urdf_from_arm(arm: Arm, name: str = "tentacle", radius_m: float = 0.008, *,
                  velocity_rad_s, comment: str = "") -> str:
    """URDF text of the arm (metres, radians).

    Parameters
    ----------
    arm : Arm
    name : str, the robot name
    radius_m : float, the links' cylinder radius (metres)
    velocity_rad_s : 6 floats, each joint's ``<limit velocity>`` (rad/s). The arm model has no
        rate limits: they come from the servos and the transmission (the CLI passes
        ``driver.JointLimits.from_servos(arm).velocity_rad_s``).
    comment : str, written as an XML comment at the top of the robot (e.g. where the limits
        come from)
    """
    a = arm.lengths
    m = arm.limits
    v = [float(x) for x in velocity_rad_s]
    if len(v) != 6 or not all(x > 0.0 and x < float("inf") for x in v):
        raise ValueError(f"velocity_rad_s must be 6 positive finite values, got {velocity_rad_s!r}")
    if "--" in comment:
        raise ValueError("comment must not contain '--' (XML comments cannot)")
    parts = [f'<?xml version="1.0"?>\n<robot name="{escape(name)}">']
    if comment:
        parts.append(f"  <!-- {comment} -->")

    def link(lname, length, offset_x=0.0):
        parts.append(
            f'  <link name="{lname}">\n'
            f'    <visual><origin xyz="{offset_x + length / 2:.9g} 0 0" rpy="0 1.5707963267949 0"/>'
            f'<geometry><cylinder radius="{radius_m:.9g}" length="{length:.9g}"/></geometry>'
            f'</visual>\n  </link>'
        )

    # base_link is the frame of joint 1; l0 is drawn from (-a0, 0, 0) to the origin.
    link("base_link", a[0], offset_x=-a[0])
    axes = ["0 0 1"] * 3 + ["0 -1 0"] * 3
    parent = "base_link"
    for i in range(6):
        child = f"link{i + 1}"
        link(child, a[i + 1])
        offset = 0.0 if i == 0 else a[i]
        parts.append(
            f'  <joint name="joint{i + 1}" type="revolute">\n'
            f'    <parent link="{parent}"/><child link="{child}"/>\n'
            f'    <origin xyz="{offset:.12g} 0 0" rpy="0 0 0"/><axis xyz="{axes[i]}"/>\n'
            f'    <limit lower="{-m[i]:.12g}" upper="{m[i]:.12g}" effort="{STALL_TORQUE_NM:g}" velocity="{v[i]:.6g}"/>\n'
            f'  </joint>'
        )
        parent = child
    parts.append('  <link name="tool"/>')
    parts.append(
        f'  <joint name="tool_joint" type="fixed">\n'
        f'    <parent link="link6"/><child link="tool"/>\n'
        f'    <origin xyz="{a[6]:.12g} 0 0" rpy="0 0 0"/>\n  </joint>'
    )
    parts.append("</robot>\n")
    return "\n".join(parts)
