"""The coupled-tendon transmission: motor angles ``phi = C q + offset`` and its exact inverse.

Implements paper section II-A.1: one motor per pulley, each tendon passing over the pulleys
of the joints before it, so ``C`` is lower triangular. Ticks (4096 per revolution, 2048 at
the nominal motor zero) appear only in :func:`ticks_from_angle` / :func:`angle_from_ticks`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tentacle.driver.errors import DriverInputError

TICKS_PER_REV = 4096
TICK_ZERO = 2048
RAD_PER_TICK = 2.0 * np.pi / TICKS_PER_REV


def _as_batch(x, name: str) -> tuple[np.ndarray, bool]:
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 1 and arr.shape[0] == 6:
        return arr[None, :], True
    if arr.ndim == 2 and arr.shape[1] == 6:
        return arr, False
    raise DriverInputError(f"{name} must have shape (6,) or (N, 6), got {arr.shape}")


def ticks_from_angle(phi) -> np.ndarray:
    """Servo goal ticks from motor angles.

    Parameters
    ----------
    phi : (...,) float, radians, motor angle relative to the nominal zero (tick 2048)

    Returns
    -------
    ticks : (...,) int64, rounded to the nearest tick
    """
    return np.rint(TICK_ZERO + np.asarray(phi, dtype=float) / RAD_PER_TICK).astype(np.int64)


def angle_from_ticks(ticks) -> np.ndarray:
    """Motor angles (radians, relative to tick 2048) from servo ticks; inverse of :func:`ticks_from_angle`."""
    return (np.asarray(ticks, dtype=float) - TICK_ZERO) * RAD_PER_TICK


def coupling_from_pulleys(ratios=None, signs=None) -> np.ndarray:
    """The lower-triangular coupling matrix of the tendon routing.

    Parameters
    ----------
    ratios : (6,) float or (6, 6) float, optional
        Pulley ratio joint-pulley radius / motor-pulley radius. A (6,) vector gives one
        ratio per joint pulley (the same for every tendon crossing it); a (6, 6) array
        gives ``ratios[i, j]`` for tendon ``i`` over joint ``j`` (only ``j <= i`` is used).
        Default all ones (equal pulley radii).
    signs : (6,) or (6, 6) of +-1, optional
        Wrapping direction of each tendon over each pulley, same layout as ``ratios``.

    Returns
    -------
    C : (6, 6) float, lower triangular with a nonzero diagonal
    """
    r = np.ones((6, 6)) if ratios is None else np.asarray(ratios, dtype=float)
    s = np.ones((6, 6)) if signs is None else np.asarray(signs, dtype=float)
    if r.shape == (6,):
        r = np.broadcast_to(r, (6, 6))
    if s.shape == (6,):
        s = np.broadcast_to(s, (6, 6))
    if r.shape != (6, 6) or s.shape != (6, 6):
        raise DriverInputError(f"ratios and signs must have shape (6,) or (6, 6), got {r.shape} and {s.shape}")
    if not np.all(np.isfinite(r)) or np.any(r[np.tril_indices(6)] <= 0.0):
        raise DriverInputError("pulley ratios must be finite and positive")
    if not np.all(np.isin(s, (-1.0, 1.0))):
        raise DriverInputError("pulley signs must be +1 or -1")
    return np.tril(r * s)


@dataclass(frozen=True)
class Transmission:
    """Maps joint angles to motor angles and back.

    Parameters
    ----------
    coupling : (6, 6) float
        ``C``, lower triangular with a nonzero diagonal (see :func:`coupling_from_pulleys`).
        Row ``i`` is motor ``i``'s tendon; column ``j`` joint ``j``.
    offset_rad : (6,) float, radians
        Motor angle at the arm's zero pose, relative to tick 2048 (the calibration).
    """

    coupling: tuple[tuple[float, ...], ...] = field(
        default=tuple(tuple(row) for row in np.tril(np.ones((6, 6))).tolist())
    )
    offset_rad: tuple[float, ...] = (0.0,) * 6

    def __post_init__(self):
        C = np.asarray(self.coupling, dtype=float)
        off = np.asarray(self.offset_rad, dtype=float)
        if C.shape != (6, 6):
            raise DriverInputError(f"coupling must have shape (6, 6), got {C.shape}")
        if not np.allclose(C, np.tril(C), atol=0.0):
            raise DriverInputError("coupling must be lower triangular (a tendon crosses only the joints before it)")
        if not np.all(np.isfinite(C)) or np.any(np.diag(C) == 0.0):
            raise DriverInputError("coupling must be finite with a nonzero diagonal")
        if off.shape != (6,) or not np.all(np.isfinite(off)):
            raise DriverInputError(f"offset_rad must be 6 finite values, got shape {off.shape}")
        object.__setattr__(self, "coupling", tuple(tuple(float(v) for v in row) for row in C))
        object.__setattr__(self, "offset_rad", tuple(float(v) for v in off))

    @classmethod
    def from_pulleys(cls, ratios=None, signs=None, offset_rad=(0.0,) * 6) -> "Transmission":
        """Build from pulley ratios and signs (see :func:`coupling_from_pulleys`)."""
        C = coupling_from_pulleys(ratios, signs)
        return cls(coupling=tuple(tuple(r) for r in C.tolist()), offset_rad=tuple(offset_rad))

    def with_offsets(self, offset_rad) -> "Transmission":
        """The same routing with new calibration offsets (radians)."""
        return Transmission(coupling=self.coupling, offset_rad=tuple(np.asarray(offset_rad, float)))

    @property
    def C(self) -> np.ndarray:
        """(6, 6) float: the coupling matrix."""
        return np.array(self.coupling)

    @property
    def offsets(self) -> np.ndarray:
        """(6,) float: the calibration offsets in radians."""
        return np.array(self.offset_rad)

    def motor_from_joint(self, q) -> np.ndarray:
        """Motor angles ``phi = C q + offset``.

        Parameters
        ----------
        q : (6,) or (N, 6) float, radians

        Returns
        -------
        phi : (6,) or (N, 6) float, radians relative to tick 2048
        """
        Q, single = _as_batch(q, "q")
        phi = Q @ self.C.T + self.offsets
        return phi[0] if single else phi

    def joint_from_motor(self, phi) -> np.ndarray:
        """Joint angles ``q = C^-1 (phi - offset)`` by forward substitution (exact inverse)."""
        P, single = _as_batch(phi, "phi")
        C = self.C
        rhs = P - self.offsets
        Q = np.zeros_like(rhs)
        for i in range(6):  # C is lower triangular: solve row by row, no matrix inverse
            Q[:, i] = (rhs[:, i] - Q[:, :i] @ C[i, :i]) / C[i, i]
        return Q[0] if single else Q

    def motor_rate_from_joint_rate(self, qd) -> np.ndarray:
        """Motor rates ``C qd`` (velocities, accelerations or jerks; no offset)."""
        Q, single = _as_batch(qd, "qd")
        out = Q @ self.C.T
        return out[0] if single else out

    def joint_rate_bound(self, motor_bound) -> np.ndarray:
        """Per-joint box bounds that keep every motor within its bound.

        Each joint gets the most restrictive share over the motors whose tendon crosses it:
        ``b_j = min_{i : C_ij != 0} B_i / sum_k |C_ik|``. Then for any joint rates with
        ``|x_j| <= b_j``, ``|(C x)_i| <= sum_j |C_ij| b_j <= B_i`` for every motor ``i``.

        Parameters
        ----------
        motor_bound : (6,) float, positive (rad/s, rad/s^2 or rad/s^3 at the motors)

        Returns
        -------
        joint_bound : (6,) float, same unit at the joints
        """
        B = np.asarray(motor_bound, dtype=float)
        if B.shape != (6,) or np.any(B <= 0.0):
            raise DriverInputError(f"motor_bound must be 6 positive values, got {B!r}")
        A = np.abs(self.C)
        share = B / A.sum(axis=1)  # (6,) per motor
        out = np.empty(6)
        for j in range(6):
            out[j] = share[A[:, j] > 0.0].min()
        return out
