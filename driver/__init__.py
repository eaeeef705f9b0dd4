"""driver: from a planned joint path to six Dynamixel MX-64 servos (paper II-A.1, II-B)."""

from tentacle.driver.calibration import Calibration, calibrate, default_calibration_path
from tentacle.driver.errors import DriverError, DriverInputError
from tentacle.driver.execute import (
    ExecuteSettings,
    ExecutionProgress,
    ExecutionResult,
    MotionChecker,
    check_collisions,
    check_trajectory,
    execute,
    joint_positions,
)
from tentacle.driver.limits import JointLimits, MotorLimits
from tentacle.driver.preflight import preflight
from tentacle.driver.timing import Trajectory, time_parameterize
from tentacle.driver.transmission import Transmission, angle_from_ticks, coupling_from_pulleys, ticks_from_angle
from tentacle.driver.dynamixel import ServoBus, ServoBusConfig
from tentacle.driver.simbus import SimulatedBus, SimulatedBusConfig, power_up_calibration, ticks_at_pose
from tentacle.driver.handmotion import BaseMotion, HandMotionSettings, load_base_motion, synthetic_hand_motion
from tentacle.driver.guidance import Guidance, GuidanceSettings, guidance_search
from tentacle.driver.tracking import RECORD_DTYPE, TrackSettings, TrackingResult, TrackingSummary, branch_of, track
from tentacle.driver.handheld import (HandheldEvent, HandheldResult, HandheldSettings, HandheldSummary, RunLog,
                                      WorldReference, check_hand_motion, run_handheld)

__all__ = [
    "HandheldEvent",
    "HandheldResult",
    "HandheldSettings",
    "HandheldSummary",
    "RunLog",
    "WorldReference",
    "check_hand_motion",
    "run_handheld",
    "BaseMotion",
    "Guidance",
    "GuidanceSettings",
    "HandMotionSettings",
    "RECORD_DTYPE",
    "TrackSettings",
    "TrackingResult",
    "TrackingSummary",
    "branch_of",
    "guidance_search",
    "load_base_motion",
    "synthetic_hand_motion",
    "track",
    "Calibration",
    "DriverError",
    "DriverInputError",
    "ExecuteSettings",
    "ExecutionProgress",
    "ExecutionResult",
    "MotionChecker",
    "JointLimits",
    "MotorLimits",
    "ServoBus",
    "ServoBusConfig",
    "SimulatedBus",
    "SimulatedBusConfig",
    "Trajectory",
    "Transmission",
    "angle_from_ticks",
    "calibrate",
    "check_collisions",
    "check_trajectory",
    "coupling_from_pulleys",
    "default_calibration_path",
    "execute",
    "joint_positions",
    "power_up_calibration",
    "preflight",
    "ticks_at_pose",
    "ticks_from_angle",
    "time_parameterize",
]
