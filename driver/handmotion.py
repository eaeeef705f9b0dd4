"""Base motion sources for handheld tracking: timestamped base poses from a CSV file, or a
synthetic hand (slow drift, 8-12 Hz physiological tremor, occasional larger moves) (paper I).

Both give a :class:`BaseMotion`: samples of ``T_world_base`` interpolated in time
(positions linearly, orientations by normalised quaternion interpolation, exact enough for
samples a few milliseconds apart).
"""

from __future__ import annotations

import csv
import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from tentacle.driver.errors import DriverError, DriverInputError

log = logging.getLogger(__name__)

#: Columns of a base-motion CSV. Position columns are required; orientation columns are
#: optional (URDF roll-pitch-yaw, world frame) and default to the scene's nominal base.
CSV_POSITION_COLUMNS = ("time_s", "x_m", "y_m", "z_m")
CSV_RPY_COLUMNS = ("roll_rad", "pitch_rad", "yaw_rad")
SYNTHETIC_RATE_HZ = 1000.0  # sampling of the synthetic hand (well above the tremor band)
_UNIT_Q_TOL = 1e-6


def _quat_from_matrix(R) -> np.ndarray:
    """(N, 4) quaternions (x, y, z, w) from (N, 3, 3) rotations."""
    return Rotation.from_matrix(R).as_quat()


@dataclass(frozen=True, eq=False)
class BaseMotion:
    """A timestamped stream of base poses, queried at any time.

    Attributes
    ----------
    times_s : (N,) float, seconds, strictly increasing, N >= 2
    positions_m : (N, 3) float, metres, world frame: the base origin (joint 1)
    quaternions : (N, 4) float, unit (x, y, z, w): the base orientation in the world
    source : str, where it came from (file name or "synthetic seed S")
    """

    times_s: np.ndarray
    positions_m: np.ndarray
    quaternions: np.ndarray
    source: str = "<array>"

    def __post_init__(self):
        t = np.asarray(self.times_s, dtype=float)
        p = np.asarray(self.positions_m, dtype=float)
        q = np.asarray(self.quaternions, dtype=float)
        if t.ndim != 1 or t.shape[0] < 2:
            raise DriverInputError(f"times_s must have shape (N,) with N >= 2, got {t.shape}")
        if p.shape != (t.shape[0], 3):
            raise DriverInputError(f"positions_m must have shape {(t.shape[0], 3)}, got {p.shape}")
        if q.shape != (t.shape[0], 4):
            raise DriverInputError(f"quaternions must have shape {(t.shape[0], 4)}, got {q.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p)) and np.all(np.isfinite(q))):
            raise DriverInputError("base motion samples must be finite")
        if np.any(np.diff(t) <= 0.0):
            raise DriverInputError("times_s must be strictly increasing")
        q = q / np.linalg.norm(q, axis=1, keepdims=True)
        # Same hemisphere as the previous sample, so interpolation takes the short way.
        for k in range(1, q.shape[0]):
            if np.dot(q[k], q[k - 1]) < 0.0:
                q[k] = -q[k]
        object.__setattr__(self, "times_s", t)
        object.__setattr__(self, "positions_m", p)
        object.__setattr__(self, "quaternions", q)

    @property
    def duration_s(self) -> float:
        """Time from the first to the last sample, seconds."""
        return float(self.times_s[-1] - self.times_s[0])

    @property
    def start_s(self) -> float:
        return float(self.times_s[0])

    def pose(self, t_s: float) -> np.ndarray:
        """(4, 4) float ``T_world_base`` at time ``t_s`` (clamped to the recorded span)."""
        t = self.times_s
        x = min(max(float(t_s), t[0]), t[-1])
        k = int(np.searchsorted(t, x, side="right")) - 1
        k = min(max(k, 0), t.shape[0] - 2)
        a = (x - t[k]) / (t[k + 1] - t[k])
        p = (1.0 - a) * self.positions_m[k] + a * self.positions_m[k + 1]
        q = (1.0 - a) * self.quaternions[k] + a * self.quaternions[k + 1]
        qx, qy, qz, qw = q / math.sqrt(float(q @ q))
        T = np.eye(4)
        T[:3, :3] = (
            (1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)),
            (2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)),
            (2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)),
        )
        T[:3, 3] = p
        return T

    def to_csv(self, path) -> Path:
        """Write the samples in the CSV format :func:`load_base_motion` reads."""
        path = Path(path)
        rpy = Rotation.from_quat(self.quaternions).as_euler("xyz")  # extrinsic x-y-z = URDF rpy
        with path.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(CSV_POSITION_COLUMNS + CSV_RPY_COLUMNS)
            for t, p, r in zip(self.times_s, self.positions_m, rpy):
                w.writerow([f"{t:.6f}", *(f"{v:.9f}" for v in p), *(f"{v:.9f}" for v in r)])
        log.info("wrote %d base poses to %s", len(self.times_s), path)
        return path


def load_base_motion(path, T_world_base_nominal=None) -> BaseMotion:
    """Read a CSV of timestamped base poses.

    Parameters
    ----------
    path : str or Path
        Header row with ``time_s, x_m, y_m, z_m`` and optionally ``roll_rad, pitch_rad,
        yaw_rad`` (URDF rpy of the base in the world, radians); then one row per sample,
        times strictly increasing, at least two rows. Extra columns are ignored.
    T_world_base_nominal : (4, 4) float, optional
        Orientation used when the file has no orientation columns (default identity).

    Raises
    ------
    DriverError
        Fault ``"motion_file"``, naming the file, the row and the column.
    """
    path = Path(path)

    def fail(msg: str) -> DriverError:
        return DriverError(f"{path}: {msg}", fault="motion_file")

    try:
        text = path.read_text()
    except OSError as exc:
        raise fail(f"cannot read base motion file: {exc.strerror or exc}") from exc
    rows = list(csv.reader(line for line in text.splitlines() if line.strip()))
    if not rows:
        raise fail("empty base motion file (expected a header " + ",".join(CSV_POSITION_COLUMNS) + ")")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in CSV_POSITION_COLUMNS if c not in header]
    if missing:
        raise fail(f"missing column(s) {missing}; the header is {header}")
    has_rpy = [c in header for c in CSV_RPY_COLUMNS]
    if any(has_rpy) and not all(has_rpy):
        raise fail(f"orientation needs all of {list(CSV_RPY_COLUMNS)} or none")
    cols = list(CSV_POSITION_COLUMNS) + (list(CSV_RPY_COLUMNS) if all(has_rpy) else [])
    idx = [header.index(c) for c in cols]
    data = np.empty((len(rows) - 1, len(cols)))
    for r, row in enumerate(rows[1:], start=2):
        if len(row) < len(header):
            raise fail(f"row {r} has {len(row)} fields, the header has {len(header)}")
        for j, (c, i) in enumerate(zip(cols, idx)):
            try:
                v = float(row[i])
            except ValueError:
                raise fail(f"row {r}, column {c}: {row[i]!r} is not a number") from None
            if not math.isfinite(v):
                raise fail(f"row {r}, column {c}: {row[i]!r} is not finite")
            data[r - 2, j] = v
    if data.shape[0] < 2:
        raise fail(f"needs at least 2 samples, found {data.shape[0]}")
    bad = np.flatnonzero(np.diff(data[:, 0]) <= 0.0)
    if len(bad):
        r = int(bad[0]) + 3
        raise fail(f"row {r}: time_s {data[r - 2, 0]} s does not increase (previous row "
                   f"{data[r - 3, 0]} s)")
    if data.shape[1] == 7:
        quats = Rotation.from_euler("xyz", data[:, 4:7]).as_quat()
    else:
        R0 = np.eye(3) if T_world_base_nominal is None else np.asarray(T_world_base_nominal)[:3, :3]
        quats = np.tile(_quat_from_matrix(R0[None])[0], (data.shape[0], 1))
    return BaseMotion(data[:, 0], data[:, 1:4], quats, source=str(path))


@dataclass(frozen=True)
class HandMotionSettings:
    """Parameters of the synthetic hand (defaults: a person holding a 1 kg tool still).

    Attributes
    ----------
    drift_m : float, metres, RMS per axis of the slow drift (band 0.05-0.5 Hz)
    drift_rad : float, radians, RMS per axis of the slow orientation drift
    tremor_m : float, metres, RMS per axis of the physiological tremor
    tremor_rad : float, radians, RMS per axis of the rotational tremor
    tremor_band_hz : (float, float), the tremor's frequency band (8-12 Hz)
    moves_per_s : float, mean rate of occasional larger repositioning moves (Poisson)
    move_m : (float, float), metres, range of the moves' lengths (random direction)
    move_duration_s : (float, float), seconds, range of a move's (minimum-jerk) duration
    """

    drift_m: float = 0.004
    drift_rad: float = math.radians(1.0)
    tremor_m: float = 0.0008
    tremor_rad: float = math.radians(0.1)
    tremor_band_hz: tuple[float, float] = (8.0, 12.0)
    moves_per_s: float = 0.15
    move_m: tuple[float, float] = (0.02, 0.06)
    move_duration_s: tuple[float, float] = (0.4, 1.0)

    def __post_init__(self):
        for name in ("drift_m", "drift_rad", "tremor_m", "tremor_rad", "moves_per_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise DriverInputError(f"{name} must be finite and >= 0, got {v!r}")
        for name in ("tremor_band_hz", "move_m", "move_duration_s"):
            lo, hi = getattr(self, name)
            if not (0.0 <= lo <= hi and math.isfinite(hi)):
                raise DriverInputError(f"{name} must be (low, high) with 0 <= low <= high, got {(lo, hi)}")
        if self.move_duration_s[0] <= 0.0:
            raise DriverInputError("move_duration_s must be positive")


def _band_noise(rng: np.random.Generator, t: np.ndarray, band_hz, rms: float, n: int) -> np.ndarray:
    """(len(t), 3) sum of ``n`` random sinusoids per axis in ``band_hz``, scaled to ``rms``."""
    if rms == 0.0:
        return np.zeros((t.shape[0], 3))
    f = rng.uniform(band_hz[0], band_hz[1], (3, n))
    phase = rng.uniform(0.0, 2.0 * np.pi, (3, n))
    amp = rng.rayleigh(1.0, (3, n))
    x = np.einsum("an,tan->ta", amp, np.sin(2.0 * np.pi * f[None] * t[:, None, None] + phase[None]))
    return x * (rms / np.sqrt(0.5 * np.sum(amp ** 2, axis=1)))[None, :]


def synthetic_hand_motion(T_world_base_nominal, duration_s: float, rng: np.random.Generator,
                          settings: HandMotionSettings | None = None) -> BaseMotion:
    """A realistic handheld base motion around a nominal base pose.

    Slow drift (random sinusoids in 0.05-0.5 Hz), physiological tremor (random sinusoids in
    ``tremor_band_hz`` with a slowly varying envelope) and occasional repositioning moves
    (Poisson arrivals, random direction, minimum-jerk profile; the hand stays where a move
    ends), sampled at ``SYNTHETIC_RATE_HZ``.

    Parameters
    ----------
    T_world_base_nominal : (4, 4) float, the pose the hand holds on average at t = 0
    duration_s : float, seconds, > 0
    rng : numpy.random.Generator
    settings : HandMotionSettings, optional

    Returns
    -------
    BaseMotion
        Starting at t = 0 at exactly the nominal pose plus drift and tremor.
    """
    settings = settings or HandMotionSettings()
    T0 = np.asarray(T_world_base_nominal, dtype=float)
    if T0.shape != (4, 4):
        raise DriverInputError(f"T_world_base_nominal must have shape (4, 4), got {T0.shape}")
    if not (math.isfinite(duration_s) and duration_s > 0.0):
        raise DriverInputError(f"duration_s must be positive, got {duration_s!r}")
    if not isinstance(rng, np.random.Generator):
        raise DriverInputError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    s = settings
    n = int(math.ceil(duration_s * SYNTHETIC_RATE_HZ)) + 1
    t = np.arange(n) / SYNTHETIC_RATE_HZ
    drift = _band_noise(rng, t, (0.05, 0.5), s.drift_m, 6)
    drift_rot = _band_noise(rng, t, (0.05, 0.5), s.drift_rad, 6)
    envelope = 1.0 + 0.3 * np.sin(2.0 * np.pi * rng.uniform(0.1, 0.3) * t + rng.uniform(0, 2 * np.pi))
    tremor = _band_noise(rng, t, s.tremor_band_hz, s.tremor_m, 8) * envelope[:, None]
    tremor_rot = _band_noise(rng, t, s.tremor_band_hz, s.tremor_rad, 8) * envelope[:, None]
    moves = np.zeros((n, 3))
    n_moves = rng.poisson(s.moves_per_s * duration_s)
    for t_start in np.sort(rng.uniform(0.0, duration_s, n_moves)):
        v = rng.normal(size=3)
        v *= rng.uniform(*s.move_m) / np.linalg.norm(v)
        T = rng.uniform(*s.move_duration_s)
        tau = np.clip((t - t_start) / T, 0.0, 1.0)
        moves += (10 * tau ** 3 - 15 * tau ** 4 + 6 * tau ** 5)[:, None] * v[None]
    # Offsets relative to the start so that t = 0 is the nominal pose plus tremor only.
    drift -= drift[0]
    drift_rot -= drift_rot[0]
    p = T0[:3, 3][None] + drift + tremor + moves
    R = Rotation.from_rotvec(drift_rot + tremor_rot) * Rotation.from_matrix(T0[:3, :3])
    log.info("synthetic hand motion: %.1f s, %d moves", duration_s, n_moves)
    return BaseMotion(t, p, R.as_quat(), source="synthetic")


#: The synthetic hand at three intensities (``benchmarks.handheld``): ``normal`` is the
#: default model (a person holding a 1 kg tool still, with occasional repositioning moves);
#: ``steady`` a braced hand (half the drift, a third of the tremor, no moves); ``shaky`` twice
#: the drift and tremor and twice as many moves.
HAND_INTENSITIES = {
    "steady": HandMotionSettings(drift_m=0.002, drift_rad=math.radians(0.5), tremor_m=0.00025,
                                 tremor_rad=math.radians(0.03), moves_per_s=0.0),
    "normal": HandMotionSettings(),
    "shaky": HandMotionSettings(drift_m=0.008, drift_rad=math.radians(2.0), tremor_m=0.0016,
                                tremor_rad=math.radians(0.2), moves_per_s=0.3),
}
