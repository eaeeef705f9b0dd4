"""The arm's collision geometry: link frames and the per-link shapes (capsules or carved).

Link k (k = 0..6) runs from chain point k to chain point k+1 of ``Arm.joint_points``
(l0: B0-J1, l1: J1-J2, ..., l6: J6-T). Its frame has the origin at the proximal point,
x along the link and z along the axis of the joint at its distal end's family (+z for
l0..l3's proximal joints, ``u x z`` for l4..l6), see :func:`link_transforms`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import math

import numpy as np
from numba import njit

from tentacle.ik.arm import Arm, as_configurations

N_LINKS = 7
LINK_NAMES = tuple(f"l{k}" for k in range(N_LINKS))
#: Link pairs tested for self-collision: at least two apart (adjacent links share a joint).
SELF_PAIRS = tuple((i, j) for i in range(N_LINKS) for j in range(i + 2, N_LINKS))
#: Capsule radius of every link unless told otherwise (issue 3).
DEFAULT_RADIUS_M = 0.008


@njit(cache=True, error_model="numpy")
def _link_frames(a, Q, T):
    """Compiled body of :func:`link_transforms` (per-call numpy overhead dominated the
    planner's edge checks)."""
    for i in range(Q.shape[0]):
        for k in range(N_LINKS):
            for r in range(4):
                for c in range(4):
                    T[i, k, r, c] = 0.0
            T[i, k, 3, 3] = 1.0
        # l0: from B0 = (-a0, 0, 0), identity rotation
        T[i, 0, 0, 0] = 1.0
        T[i, 0, 1, 1] = 1.0
        T[i, 0, 2, 2] = 1.0
        T[i, 0, 0, 3] = -a[0]
        x = 0.0
        y = 0.0
        ang = 0.0
        for k in range(1, 4):  # l1..l3 in the base plane, origin at J1..J3
            ang += Q[i, k - 1]
            c = math.cos(ang)
            s = math.sin(ang)
            T[i, k, 0, 0] = c
            T[i, k, 0, 1] = -s
            T[i, k, 1, 0] = s
            T[i, k, 1, 1] = c
            T[i, k, 2, 2] = 1.0
            T[i, k, 0, 3] = x
            T[i, k, 1, 3] = y
            x += a[k] * c
            y += a[k] * s
        cp = math.cos(ang)
        sp = math.sin(ang)
        z = 0.0
        phi = 0.0
        for k in range(4, 7):  # l4..l6 in the tip plane, origin at J4..J6
            phi += Q[i, k - 1]
            c = math.cos(phi)
            s = math.sin(phi)
            T[i, k, 0, 0] = c * cp  # x = cos(phi) u + sin(phi) z
            T[i, k, 1, 0] = c * sp
            T[i, k, 2, 0] = s
            T[i, k, 0, 1] = -s * cp  # y = axis x x
            T[i, k, 1, 1] = -s * sp
            T[i, k, 2, 1] = c
            T[i, k, 0, 2] = sp  # axis = u x z
            T[i, k, 1, 2] = -cp
            T[i, k, 0, 3] = x
            T[i, k, 1, 3] = y
            T[i, k, 2, 3] = z
            x += a[k] * c * cp
            y += a[k] * c * sp
            z += a[k] * s


def link_transforms(arm: Arm, q) -> np.ndarray:
    """Poses of the 7 link frames in the arm base frame.

    Parameters
    ----------
    arm : Arm
    q : (6,) or (N, 6) float, radians

    Returns
    -------
    T_base_link : (7, 4, 4) or (N, 7, 4, 4) float
        Link k: origin at chain point k, x along the link (towards point k+1). For
        k <= 3 the z axis is the base +z; for k >= 4 it is ``u x z`` (the axis of
        joints 4-6, about which a positive angle raises the tip), with y = z x x.
    """
    Q, single = as_configurations(q)
    T = np.empty((Q.shape[0], N_LINKS, 4, 4))
    _link_frames(np.asarray(arm.lengths, dtype=float), np.ascontiguousarray(Q), T)
    return T[0] if single else T


def relative_link_transform(arm: Arm, k: int, n: int, theta: float) -> np.ndarray:
    """Pose of link ``n`` (a neighbour of ``k``) in link ``k``'s frame at joint angle ``theta``.

    The joint between them is joint ``max(k, n)`` (1-based); every other joint is at 0,
    which does not matter since only that joint moves one frame relative to the other.
    """
    if abs(k - n) != 1:
        raise ValueError(f"links {k} and {n} are not adjacent")
    q = np.zeros(6)
    q[max(k, n) - 1] = theta
    T = link_transforms(arm, q)
    Tk = T[k]
    Rt = Tk[:3, :3].T
    Tkn = np.eye(4)
    Tkn[:3, :3] = Rt @ T[n][:3, :3]
    Tkn[:3, 3] = Rt @ (T[n][:3, 3] - Tk[:3, 3])
    return Tkn


@dataclass(frozen=True)
class LinkGeometry:
    """Collision shapes of the 7 links, each in its own link frame.

    Attributes
    ----------
    model : str
        ``"capsules"`` or ``"carved"``.
    segments : (7, 2) float, metres
        ``(x0, x1)`` of each link's bounding capsule along its link x axis.
    radii : (7,) float, metres
        Radius of each link's bounding capsule (the capsule itself for ``"capsules"``). The
        pre-filter uses these capsules; every link shape lies inside its capsule.
    meshes : tuple of 7 ``(vertices (V, 3), faces (F, 3))`` or None
        The carved shapes (``"carved"`` only), link frame, metres.
    cover : tuple of 7 ``env.cover.LinkCover`` or None
        Capsules containing each carved shape (``"carved"`` only): what the compiled checker
        certifies on (``env.coverphase``); None leaves carved links to FCL, sampled.
    """

    model: str
    segments: np.ndarray = field(repr=False)
    radii: np.ndarray
    meshes: tuple | None = field(default=None, repr=False)
    cover: tuple | None = field(default=None, repr=False)

    def fcl_geometry(self, k: int):
        """A new python-fcl geometry of link ``k`` and its (4, 4) pose in the link frame."""
        import fcl

        x0, x1 = self.segments[k]
        if self.model == "capsules":
            # fcl capsules are centred on their frame with the axis along local z.
            T = np.eye(4)
            T[:3, :3] = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
            T[:3, 3] = [0.5 * (x0 + x1), 0.0, 0.0]
            return fcl.Capsule(float(self.radii[k]), float(x1 - x0)), T
        v, f = self.meshes[k]
        g = fcl.BVHModel()
        g.beginModel(len(v), len(f))
        g.addSubModel(np.asarray(v, float), np.asarray(f, np.int64))
        g.endModel()
        return g, np.eye(4)


def capsule_geometry(arm: Arm, radius_m=DEFAULT_RADIUS_M) -> LinkGeometry:
    """One capsule per link along its segment; ``radius_m`` a float or 7 floats (metres)."""
    radii = np.broadcast_to(np.asarray(radius_m, dtype=float), (N_LINKS,)).copy()
    if not np.all(np.isfinite(radii)) or np.any(radii <= 0.0):
        raise ValueError(f"radius_m must be positive, got {radius_m!r}")
    segments = np.stack([np.zeros(N_LINKS), arm.lengths_array], axis=1)
    return LinkGeometry("capsules", segments, radii)


def mesh_geometry(meshes, cover=None) -> LinkGeometry:
    """Carved (or any) link meshes, link frames; bounding capsules fitted along link x.

    Parameters
    ----------
    meshes : 7 pairs ``(vertices (V, 3), faces (F, 3))`` or 7 objects with
        ``.vertices`` and ``.faces`` (e.g. trimesh.Trimesh), metres, link frames
    cover : 7 ``env.cover.LinkCover`` or None
        Their capsule covers (``env.cover.cover_link``), kept as they are.
    """
    pairs = []
    for m in meshes:
        if hasattr(m, "vertices"):
            pairs.append((np.asarray(m.vertices, float), np.asarray(m.faces, np.int64)))
        else:
            pairs.append((np.asarray(m[0], float), np.asarray(m[1], np.int64)))
    if len(pairs) != N_LINKS:
        raise ValueError(f"need {N_LINKS} link meshes, got {len(pairs)}")
    segments = np.zeros((N_LINKS, 2))
    radii = np.zeros(N_LINKS)
    for k, (v, _) in enumerate(pairs):
        if len(v) == 0:
            raise ValueError(f"link mesh {k} is empty")
        x0, x1 = float(v[:, 0].min()), float(v[:, 0].max())
        # Distance of every vertex to the segment [x0, x1] on the x axis bounds the mesh
        # (a convex capsule containing every vertex contains their hull, hence the mesh).
        xc = np.clip(v[:, 0], x0, x1)
        r = np.sqrt((v[:, 0] - xc) ** 2 + v[:, 1] ** 2 + v[:, 2] ** 2).max()
        segments[k] = (x0, x1)
        radii[k] = max(float(r), 1e-9)
    if cover is not None and len(cover) != N_LINKS:
        raise ValueError(f"need {N_LINKS} link covers, got {len(cover)}")
    return LinkGeometry("carved", segments, radii, tuple(pairs),
                        None if cover is None else tuple(cover))
