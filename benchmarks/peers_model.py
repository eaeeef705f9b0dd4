"""The arm as a peer planner sees it: URDF with the checker's capsules, SRDF, tool poses.

``benchmarks.peers`` hands mplib the same robot that tentacle's checker tests: the chain of
``ik.urdf.urdf_from_arm`` with, on every link, a cylinder plus two end spheres of the
checker's capsule (``env.links.LinkGeometry``), and an SRDF that disables only the
adjacent link pairs (the pairs ``env.links.SELF_PAIRS`` leaves out).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np

from tentacle.driver.limits import JointLimits
from tentacle.env.links import N_LINKS, SELF_PAIRS, LinkGeometry
from tentacle.ik.arm import Arm
from tentacle.ik.urdf import urdf_from_arm

#: The URDF link carrying each checker link l0..l6 (l0, the base link, hangs off joint 1's frame).
URDF_LINKS = ("base_link",) + tuple(f"link{k}" for k in range(1, N_LINKS))
#: The URDF frame at the tool tip, x along the end-effector direction.
TOOL_LINK = "tool"


def _xyz(v) -> str:
    return " ".join(f"{float(x):.17g}" for x in v)


def _collision(parent: ET.Element, xyz, rpy, geometry: str, **size) -> None:
    c = ET.SubElement(parent, "collision")
    ET.SubElement(c, "origin", xyz=_xyz(xyz), rpy=_xyz(rpy))
    g = ET.SubElement(c, "geometry")
    ET.SubElement(g, geometry, **{k: f"{v:.17g}" for k, v in size.items()})


def urdf_with_capsules(arm: Arm, links: LinkGeometry, name: str = "tentacle") -> str:
    """URDF text of ``arm`` whose collision geometry is the checker's capsules.

    Each capsule of ``links`` (segment ``(x0, x1)`` along its link's x axis, radius r)
    becomes a cylinder of that radius and length ``x1 - x0`` along x plus a sphere of
    radius r at each end: their union is exactly the capsule.

    Parameters
    ----------
    arm : ik.Arm
    links : env.links.LinkGeometry, model ``"capsules"`` (a checker's ``.links``)
    name : str, the robot name

    Returns
    -------
    str : URDF (metres, radians)
    """
    if links.model != "capsules":
        raise ValueError(f"only the capsule model has a URDF equivalent, got {links.model!r}")
    velocity = JointLimits.from_servos(arm).velocity_rad_s
    root = ET.fromstring(urdf_from_arm(arm, name=name, radius_m=float(np.max(links.radii)),
                                       velocity_rad_s=velocity))
    by_name = {el.get("name"): el for el in root.findall("link")}
    for k, lname in enumerate(URDF_LINKS):
        # env's l0 frame sits at B0 = (-a0, 0, 0) of base_link; l1..l6 share their URDF origin.
        shift = -arm.lengths[0] if k == 0 else 0.0
        x0, x1 = (float(v) + shift for v in links.segments[k])
        r = float(links.radii[k])
        el = by_name[lname]
        _collision(el, (0.5 * (x0 + x1), 0, 0), (0, 0.5 * math.pi, 0), "cylinder",
                   radius=r, length=x1 - x0)
        for x in (x0, x1):
            _collision(el, (x, 0, 0), (0, 0, 0), "sphere", radius=r)
    ET.indent(root, "  ")
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def adjacent_pairs() -> list[tuple[str, str]]:
    """URDF link pairs not tested for self-collision: the neighbours, which share a joint."""
    tested = set(SELF_PAIRS)
    return [(URDF_LINKS[i], URDF_LINKS[j]) for i in range(N_LINKS)
            for j in range(i + 1, N_LINKS) if (i, j) not in tested]


def srdf_adjacent(name: str = "tentacle") -> str:
    """SRDF text disabling collisions between adjacent links only."""
    root = ET.Element("robot", name=name)
    for a, b in adjacent_pairs():
        ET.SubElement(root, "disable_collisions", link1=a, link2=b, reason="Adjacent")
    ET.indent(root, "  ")
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def tool_pose(arm: Arm, q) -> np.ndarray:
    """(4, 4) float: pose of the URDF ``tool`` frame in the arm base frame at (6,) ``q``.

    Joints 1-3 turn about z and joints 4-6 about -y, so the tool frame is
    ``Rz(q1 + q2 + q3) Ry(-(q4 + q5 + q6))`` at the tool tip: x is the end-effector
    direction and y stays horizontal. This fixes the roll that a 5-DoF target leaves free.
    """
    q = np.asarray(q, dtype=float)
    if q.shape != (6,):
        raise ValueError(f"q must have shape (6,), got {q.shape}")
    psi, phi = q[:3].sum(), q[3:].sum()
    cz, sz, cy, sy = math.cos(psi), math.sin(psi), math.cos(phi), math.sin(phi)
    Rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    Ry = np.array([[cy, 0.0, -sy], [0.0, 1.0, 0.0], [sy, 0.0, cy]])  # Ry(-phi)
    T = np.eye(4)
    T[:3, :3] = Rz @ Ry
    T[:3, 3] = arm.fk(q)[0]
    return T
