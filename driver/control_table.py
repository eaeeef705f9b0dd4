"""Control-table addresses and units of the MX-64 on protocol 1.0 (MX-64T) and 2.0 (MX-64 2.0).

Shared by the driver and the simulated bus. Note that dynamixel-sdk 4.1.0's protocol 1.0
example scripts use protocol 2.0 addresses (64, 116, 132): these are the real ones.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ControlTable:
    """Where things live in one servo model's control table.

    Attributes
    ----------
    protocol : int
    model_number : int
    size : int, bytes in the table
    torque_enable : int, address (1 byte)
    goal_position, goal_position_size : address and size in bytes
    present_position, present_position_size : address and size in bytes
    velocity_limit, velocity_limit_size : the per-move speed cap (protocol 1 "Moving Speed",
        protocol 2 "Profile Velocity")
    velocity_unit_rpm : rpm per unit of ``velocity_limit``
    velocity_limit_max : largest value of ``velocity_limit``
    acceleration, acceleration_size : protocol 1 "Goal Acceleration", protocol 2 "Profile
        Acceleration" (0 = unlimited in both)
    hardware_error : address of protocol 2's "Hardware Error Status", None on protocol 1
    operating_mode : protocol 2 "Operating Mode" address (3 = position, 4 = extended)
    cw_angle_limit, ccw_angle_limit : protocol 1 angle limits (both 4095 = multi-turn)
    min_position_limit, max_position_limit : protocol 2 position limits (position mode)
    eeprom_end : first RAM address (protocol 2 refuses EEPROM writes with torque on)
    single_turn_range, multi_turn_range : (min, max) goal ticks in each mode
    """

    protocol: int
    model_number: int
    size: int
    torque_enable: int
    goal_position: int
    goal_position_size: int
    present_position: int
    present_position_size: int
    velocity_limit: int
    velocity_limit_size: int
    velocity_unit_rpm: float
    velocity_limit_max: int
    acceleration: int
    acceleration_size: int
    hardware_error: int | None
    operating_mode: int | None
    cw_angle_limit: int | None
    ccw_angle_limit: int | None
    min_position_limit: int | None
    max_position_limit: int | None
    eeprom_end: int
    single_turn_range: tuple[int, int]
    multi_turn_range: tuple[int, int]


MX64_PROTOCOL1 = ControlTable(
    protocol=1,
    model_number=310,
    size=74,
    torque_enable=24,
    goal_position=30,
    goal_position_size=2,
    present_position=36,
    present_position_size=2,
    velocity_limit=32,  # Moving Speed, 0.114 rpm per unit, 0 = no limit
    velocity_limit_size=2,
    velocity_unit_rpm=0.114,
    velocity_limit_max=1023,
    acceleration=73,  # Goal Acceleration, 8.583 deg/s^2 per unit, 0 = no limit
    acceleration_size=1,
    hardware_error=None,
    operating_mode=None,
    cw_angle_limit=6,
    ccw_angle_limit=8,
    min_position_limit=None,
    max_position_limit=None,
    eeprom_end=24,
    single_turn_range=(0, 4095),
    multi_turn_range=(-28672, 28672),
)

MX64_PROTOCOL2 = ControlTable(
    protocol=2,
    model_number=311,
    size=147,
    torque_enable=64,
    goal_position=116,
    goal_position_size=4,
    present_position=132,
    present_position_size=4,
    velocity_limit=112,  # Profile Velocity, 0.229 rpm per unit, 0 = no limit
    velocity_limit_size=4,
    velocity_unit_rpm=0.229,
    velocity_limit_max=32767,
    acceleration=108,  # Profile Acceleration, 214.577 rev/min^2 per unit, 0 = no limit
    acceleration_size=4,
    hardware_error=70,
    operating_mode=11,
    cw_angle_limit=None,
    ccw_angle_limit=None,
    min_position_limit=52,
    max_position_limit=48,
    eeprom_end=64,
    single_turn_range=(0, 4095),
    multi_turn_range=(-1048575, 1048575),
)

OPERATING_MODE_POSITION = 3
OPERATING_MODE_EXTENDED = 4


def control_table(protocol: int) -> ControlTable:
    """The MX-64 control table for protocol 1 or 2."""
    if protocol == 1:
        return MX64_PROTOCOL1
    if protocol == 2:
        return MX64_PROTOCOL2
    raise ValueError(f"protocol must be 1 or 2, got {protocol!r}")


def to_signed(value: int, size: int) -> int:
    """Two's-complement interpretation of an unsigned ``size``-byte register value."""
    bits = 8 * size
    value &= (1 << bits) - 1
    return value - (1 << bits) if value >> (bits - 1) else value


def to_unsigned(value: int, size: int) -> int:
    """The unsigned ``size``-byte register encoding of a signed value."""
    return int(value) & ((1 << (8 * size)) - 1)
