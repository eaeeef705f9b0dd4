"""The arm's kinematic model: link lengths, joint limits and forward kinematics.

Implements the chain of paper section II (figure 2): two 3-link planar sections at 90 degrees.

Convention (fixed; other parts of the toolkit rely on it)
---------------------------------------------------------
Base frame: joint 1 at the origin; the base link l0 runs from ``B0 = (-a0, 0, 0)`` to
the origin; the base plane is ``z = 0``; joints 1-3 rotate about ``+z``; ``q = 0`` is the
arm straight along ``+x``. With ``psi = q1 + q2 + q3``, link l3 points along
``u = (cos psi, sin psi, 0)``. The tip section lies in the vertical plane spanned by
``u`` and ``+z``: link k = 4, 5, 6 points along ``cos(phi_k) u + sin(phi_k) z`` with
``phi_4 = q4``, ``phi_5 = q4 + q5``, ``phi_6 = q4 + q5 + q6``. The tool tip is
``T = J6 + a6 dir(l6)`` and the end-effector direction is ``dir(l6)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tentacle.ik.errors import IKInputError

DEFAULT_LENGTHS_M = (0.05,) * 7
DEFAULT_LIMITS_DEG = (135.0, 150.0, 135.0, 125.0, 150.0, 150.0)


def as_configurations(q, what: str = "q") -> tuple[np.ndarray, bool]:
    """One configuration or a batch, as a batch.

    Parameters
    ----------
    q : (6,) or (N, 6) float, radians
    what : the name used in the error

    Returns
    -------
    Q : (N, 6) float (a view of ``q`` when it is already float)
    single : bool, whether ``q`` was one (6,) configuration

    Raises
    ------
    ValueError
        Any other shape, naming ``what`` and the shape received.
    """
    arr = np.asarray(q, dtype=float)
    if arr.ndim == 1 and arr.shape[0] == 6:
        return arr[None, :], True
    if arr.ndim == 2 and arr.shape[1] == 6:
        return arr, False
    raise IKInputError(f"{what} must have shape (6,) or (N, 6), got {arr.shape}")


@dataclass(frozen=True)
class Arm:
    """Immutable arm model.

    Parameters
    ----------
    lengths : 7 floats, metres
        ``(a0, a1, ..., a6)``: a0 is the base link l0, a6 the last link l6 ending at
        the tool tip. Any positive lengths are allowed. Default 0.05 m each.
    limits : 6 floats, radians
        Symmetric joint limits ``|q_i| <= limits[i]``, each in ``(0, pi)``. Default the
        paper's +-135, 150, 135, 125, 150, 150 degrees.
    """

    lengths: tuple[float, ...] = DEFAULT_LENGTHS_M
    limits: tuple[float, ...] = field(
        default=tuple(float(np.radians(v)) for v in DEFAULT_LIMITS_DEG)
    )

    def __post_init__(self):
        lengths = np.asarray(self.lengths, dtype=float)
        limits = np.asarray(self.limits, dtype=float)
        if lengths.shape != (7,):
            raise IKInputError(f"lengths must be 7 values (a0..a6), got shape {lengths.shape}")
        if limits.shape != (6,):
            raise IKInputError(f"limits must be 6 values (m1..m6), got shape {limits.shape}")
        if not np.all(np.isfinite(lengths)) or np.any(lengths <= 0.0):
            raise IKInputError(f"lengths must be finite and positive, got {lengths.tolist()}")
        if not np.all(np.isfinite(limits)) or np.any(limits <= 0.0) or np.any(limits >= np.pi):
            raise IKInputError(f"limits must lie in (0, pi) radians, got {limits.tolist()}")
        object.__setattr__(self, "lengths", tuple(float(v) for v in lengths))
        object.__setattr__(self, "limits", tuple(float(v) for v in limits))

    @classmethod
    def from_degrees(cls, lengths=DEFAULT_LENGTHS_M, limits_deg=DEFAULT_LIMITS_DEG) -> "Arm":
        """Build an arm with limits given in degrees."""
        return cls(lengths=tuple(lengths), limits=tuple(float(np.radians(v)) for v in limits_deg))

    @property
    def lengths_array(self) -> np.ndarray:
        """(7,) float: the link lengths in metres."""
        return np.array(self.lengths)

    @property
    def limits_array(self) -> np.ndarray:
        """(6,) float: the joint limits in radians."""
        return np.array(self.limits)

    @property
    def reach_m(self) -> float:
        """Distance from joint 1 to the tool tip with the arm straight (a1 + ... + a6)."""
        return float(sum(self.lengths[1:]))

    def within_limits(self, q, tol: float = 0.0) -> np.ndarray | bool:
        """True where every joint satisfies ``|q_i| <= m_i + tol``."""
        Q, single = as_configurations(q)
        ok = np.all(np.abs(Q) <= self.limits_array + tol, axis=1)
        return bool(ok[0]) if single else ok

    def joint_points(self, q) -> np.ndarray:
        """Points of the chain: B0, J1, ..., J6, T.

        Parameters
        ----------
        q : (6,) or (N, 6) float, radians

        Returns
        -------
        points : (8, 3) or (N, 8, 3) float, metres, base frame
        """
        Q, single = as_configurations(q)
        if single:
            return np.array(_chain_one(self.lengths, Q[0])[0])
        a = self.lengths
        n = Q.shape[0]
        pts = np.zeros((n, 8, 3))
        pts[:, 0, 0] = -a[0]
        ang = np.cumsum(Q[:, :3], axis=1)  # directions of l1, l2, l3 in the base plane
        for k in range(3):
            pts[:, k + 2, 0] = pts[:, k + 1, 0] + a[k + 1] * np.cos(ang[:, k])
            pts[:, k + 2, 1] = pts[:, k + 1, 1] + a[k + 1] * np.sin(ang[:, k])
        psi = ang[:, 2]
        ux, uy = np.cos(psi), np.sin(psi)
        phi = np.cumsum(Q[:, 3:], axis=1)  # elevations of l4, l5, l6 in the tip plane
        for k in range(3):
            c, s = np.cos(phi[:, k]), np.sin(phi[:, k])
            pts[:, k + 5, 0] = pts[:, k + 4, 0] + a[k + 4] * c * ux
            pts[:, k + 5, 1] = pts[:, k + 4, 1] + a[k + 4] * c * uy
            pts[:, k + 5, 2] = pts[:, k + 4, 2] + a[k + 4] * s
        return pts[0] if single else pts

    def fk(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Forward kinematics: tool-tip position and end-effector direction.

        Parameters
        ----------
        q : (6,) or (N, 6) float, radians

        Returns
        -------
        position : (3,) or (N, 3) float, metres
        direction : (3,) or (N, 3) float, unit
        """
        Q, single = as_configurations(q)
        if single:
            pts, d = _chain_one(self.lengths, Q[0])
            return np.array(pts[7]), np.array(d)
        pts = self.joint_points(Q)
        psi = Q[:, 0] + Q[:, 1] + Q[:, 2]
        phi6 = Q[:, 3] + Q[:, 4] + Q[:, 5]
        d = np.stack(
            [np.cos(phi6) * np.cos(psi), np.cos(phi6) * np.sin(psi), np.sin(phi6)], axis=1
        )
        p = pts[:, 7, :]
        if single:
            return p[0], d[0]
        return p, d


def _chain_one(a, q) -> tuple[list, tuple]:
    """``joint_points`` and the direction of one configuration, in plain floats: the same
    sums in the same order as the batched path, without numpy's per-call cost (a control
    cycle evaluates a few single configurations, each in microseconds). Bit-identical to
    the batch where numpy's sin and cos are the C library's; a numpy built with SIMD ones
    (AVX-512) may differ in the last bits."""
    q0, q1, q2, q3, q4, q5 = (float(v) for v in q)
    pts = [(-a[0], 0.0, 0.0), (0.0, 0.0, 0.0)]
    x = y = 0.0
    ang = 0.0
    for k, qk in enumerate((q0, q1, q2)):
        ang = ang + qk
        x, y = x + a[k + 1] * math.cos(ang), y + a[k + 1] * math.sin(ang)
        pts.append((x, y, 0.0))
    psi = (q0 + q1) + q2
    ux, uy = math.cos(psi), math.sin(psi)
    z, phi = 0.0, 0.0
    for k, qk in enumerate((q3, q4, q5)):
        phi = phi + qk
        c, s = math.cos(phi), math.sin(phi)
        x, y, z = x + a[k + 4] * c * ux, y + a[k + 4] * c * uy, z + a[k + 4] * s
        pts.append((x, y, z))
    phi6 = (q3 + q4) + q5
    cp = math.cos(phi6)
    return pts, (cp * math.cos(psi), cp * math.sin(psi), math.sin(phi6))
