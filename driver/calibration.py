"""Calibration: the motor-encoder offsets at the arm's known zero pose, stored in a file.

Paper section II-B: at power-up the controller records the offset between the known zero
angle of the arm and the encoder readings; redo it whenever the cables are re-tensioned.
Hold the arm at its zero pose, run ``tentacle calibrate``; the driver refuses to move
without a calibration unless told to.
"""

from __future__ import annotations

import json
import logging
import os
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from tentacle.core.files import write_text_atomic
from tentacle.driver.errors import DriverError, DriverInputError
from tentacle.driver.transmission import Transmission, angle_from_ticks

log = logging.getLogger(__name__)

SCHEMA = "tentacle.calibration/1"
# Offsets larger than this are accepted but look like a slipped cable or a wrong pose.
SUSPICIOUS_OFFSET_RAD = np.radians(45.0)


def default_calibration_path() -> Path:
    """``$TENTACLE_CALIBRATION`` or ``~/.config/tentacle/calibration.json``."""
    env = os.environ.get("TENTACLE_CALIBRATION")
    return Path(env) if env else Path.home() / ".config" / "tentacle" / "calibration.json"


@dataclass(frozen=True)
class Calibration:
    """Encoder offsets of the six motors at the arm's zero pose.

    Attributes
    ----------
    offsets_rad : 6 floats, radians
        Motor angle (relative to tick 2048) read at the zero pose: ``phi = C q + offset``.
    servo_ids : 6 ints, the servos the offsets belong to
    protocol : int, the protocol used when measuring (informative)
    created_utc : str, ISO 8601 time of the measurement
    """

    offsets_rad: tuple[float, ...]
    servo_ids: tuple[int, ...] = (1, 2, 3, 4, 5, 6)
    protocol: int = 2
    created_utc: str = ""

    def __post_init__(self):
        off = np.asarray(self.offsets_rad, dtype=float)
        if off.shape != (6,) or not np.all(np.isfinite(off)):
            raise DriverInputError("offsets_rad must be 6 finite values (radians), got "
                                   f"[{', '.join(f'{float(v):g}' for v in np.ravel(off))}]")
        ids = tuple(int(i) for i in self.servo_ids)
        if len(ids) != 6 or len(set(ids)) != 6:
            raise DriverInputError(f"servo_ids must be 6 distinct ids, got {list(self.servo_ids)}")
        object.__setattr__(self, "offsets_rad", tuple(float(v) for v in off))
        object.__setattr__(self, "servo_ids", ids)

    def apply(self, transmission: Transmission) -> Transmission:
        """The transmission with these offsets."""
        return transmission.with_offsets(self.offsets_rad)

    def to_dict(self) -> dict:
        return {
            "schema": SCHEMA,
            "offsets_rad": list(self.offsets_rad),
            "offsets_deg": [round(float(np.degrees(v)), 4) for v in self.offsets_rad],
            "servo_ids": list(self.servo_ids),
            "protocol": self.protocol,
            "created_utc": self.created_utc,
        }

    def save(self, path) -> Path:
        """Write the calibration as JSON (atomically: a temporary file, then a rename)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(path, json.dumps(self.to_dict(), indent=2) + "\n")
        log.info("calibration saved to %s", path)
        return path

    @classmethod
    def load(cls, path, port: str | None = None) -> "Calibration":
        """Read a calibration file.

        ``port`` (the bus the calibration is for) is named in the "missing" message.

        Raises
        ------
        DriverError
            Fault ``"not_calibrated"`` if the file is missing; ``"calibration"`` if it is
            unreadable or malformed (the message names the key).
        """
        path = Path(path)
        if not path.exists():
            raise DriverError(
                f"no calibration file at {path}: hold the arm at its zero pose and run "
                f"`tentacle calibrate --port {port or 'PORT'}` (or pass --calibration FILE)",
                fault="not_calibrated",
            )
        try:
            data = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise DriverError(f"calibration file {path} is unreadable: {exc}", fault="calibration") from exc
        if not isinstance(data, dict) or data.get("schema") != SCHEMA:
            raise DriverError(f"calibration file {path}: key 'schema' must be {SCHEMA!r}", fault="calibration")
        for key in ("offsets_rad", "servo_ids"):
            if key not in data:
                raise DriverError(f"calibration file {path}: missing key {key!r}", fault="calibration")
        try:
            return cls(
                offsets_rad=tuple(data["offsets_rad"]),
                servo_ids=tuple(data["servo_ids"]),
                protocol=int(data.get("protocol", 2)),
                created_utc=str(data.get("created_utc", "")),
            )
        except (TypeError, ValueError) as exc:
            raise DriverError(f"calibration file {path}: {exc}", fault="calibration") from exc

    def check_ids(self, servo_ids) -> None:
        """Raise ``DriverError`` if the calibration was measured on other servo ids."""
        if tuple(servo_ids) != self.servo_ids:
            raise DriverError(
                f"calibration is for servos {list(self.servo_ids)}, the bus has {list(servo_ids)}: recalibrate",
                fault="calibration",
            )


def calibrate(bus) -> Calibration:
    """Measure the offsets: read every encoder while the arm rests at its zero pose.

    Parameters
    ----------
    bus : driver.dynamixel.ServoBus, connected

    Returns
    -------
    Calibration
    """
    ticks = bus.read_positions()
    offsets = angle_from_ticks(ticks)
    for i, (sid, off) in enumerate(zip(bus.config.ids, offsets)):
        if abs(off) > SUSPICIOUS_OFFSET_RAD:
            log.warning("servo %d offset %.1f deg is large: is the arm at its zero pose?", sid, np.degrees(off))
    cal = Calibration(
        offsets_rad=tuple(offsets),
        servo_ids=bus.config.ids,
        protocol=bus.config.protocol,
        created_utc=datetime.now(timezone.utc).isoformat(timespec="seconds"),
    )
    log.info("calibrated offsets (ticks from 2048): %s", [int(t) - 2048 for t in ticks])
    return cal
