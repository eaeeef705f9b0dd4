"""The driver's exception: every refused trajectory and every servo fault raises a ``DriverError``.

Bad arguments (wrong shapes, unknown names, out-of-range settings) raise a
``DriverInputError``, which is also a ``ValueError``.
"""

from __future__ import annotations

from tentacle.core.errors import TentacleError


class DriverError(TentacleError):
    """A trajectory was refused or a servo fault stopped the motion.

    Parameters
    ----------
    message : str
        One-line human-readable reason.
    servo_id : int or None
        The servo concerned, when there is one.
    fault : str
        A short machine-readable fault name: ``"no_reply"``, ``"corrupt_reply"``,
        ``"overload"``, ``"overheating"``, ``"angle_limit"``, ``"voltage"``,
        ``"joint_limit"``, ``"motor_limit"``, ``"model_mismatch"``, ``"not_calibrated"``,
        ``"collision"``, ``"not_at_start"``, ``"tracking"``, ``"port"``, ...
    """

    def __init__(self, message: str, *, servo_id: int | None = None, fault: str = "driver"):
        super().__init__(message)
        self.servo_id = servo_id
        self.fault = fault


class DriverInputError(TentacleError, ValueError):
    """A bad argument to the driver (shape, range, unknown name): the message names it."""
