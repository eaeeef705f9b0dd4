"""The Dynamixel MX-64 servo bus, through the real dynamixel-sdk: connect, stream goals, read back.

Issue 5 part 3. Works on protocol 1.0 (MX-64T, model 310) and 2.0 (MX-64, model 311). Every
instruction goes through dynamixel-sdk's packet handlers and pyserial; faults (timeouts,
corrupt replies after bounded retries, error bits, a servo that stops answering) raise a
``DriverError`` naming the servo. Ticks appear here and nowhere above this module.

Known traps of dynamixel-sdk 4.1.0 handled here: ``GroupSyncRead`` only exists on protocol
2.0, ``GroupBulkRead.txPacket()`` raises ``TypeError`` on protocol 1.0 and both group readers
drop each servo's error byte, so group reads are issued with the packet handler's own
``syncReadTx`` / ``bulkReadTx`` and collected with ``readRx`` servo by servo; a group read
stops at the first silent servo after the SDK's ~34 ms timeout, so a failed group read is
retried servo by servo to name the culprit; and the SDK busy-polls the port, so our port
handler waits on the file descriptor between polls instead of spinning.
"""

from __future__ import annotations

import logging
import math
import select
import time
from dataclasses import dataclass

import dynamixel_sdk as sdk
import numpy as np

from tentacle.driver import protocol as P
from tentacle.driver.control_table import (
    OPERATING_MODE_EXTENDED,
    OPERATING_MODE_POSITION,
    ControlTable,
    control_table,
    to_signed,
    to_unsigned,
)
from tentacle.driver.errors import DriverError, DriverInputError

log = logging.getLogger(__name__)

DEFAULT_IDS = (1, 2, 3, 4, 5, 6)
DEFAULT_BAUD = 1_000_000
DEFAULT_RETRIES = 3
# Longest wait on the port's file descriptor between two polls of the SDK's receive loop.
_READ_WAIT_S = 0.001
# Wait before retrying a failed exchange, for a late reply to arrive and be discarded.
_DRAIN_S = 0.005

_P1_BITS = (
    (P.P1_ERR_OVERLOAD, "overload"),
    (P.P1_ERR_OVERHEATING, "overheating"),
    (P.P1_ERR_ANGLE_LIMIT, "angle_limit"),
    (P.P1_ERR_VOLTAGE, "voltage"),
    (P.P1_ERR_RANGE, "range"),
    (P.P1_ERR_INSTRUCTION, "instruction"),
)
_P2_HW_BITS = (
    (P.P2_HW_OVERLOAD, "overload"),
    (P.P2_HW_OVERHEATING, "overheating"),
    (P.P2_HW_INPUT_VOLTAGE, "voltage"),
    (P.P2_HW_ELECTRICAL_SHOCK, "electrical_shock"),
    (P.P2_HW_MOTOR_ENCODER, "motor_encoder"),
)
_P2_ERRNUMS = {
    P.P2_ERRNUM_RESULT_FAIL: "result_fail",
    P.P2_ERRNUM_INSTRUCTION: "instruction",
    P.P2_ERRNUM_DATA_RANGE: "range",
    P.P2_ERRNUM_DATA_LENGTH: "data_length",
    P.P2_ERRNUM_DATA_LIMIT: "angle_limit",
    P.P2_ERRNUM_ACCESS: "access",
}


class _WaitingPortHandler(sdk.PortHandler):
    """The SDK's port handler, but waiting on the descriptor instead of spinning when idle."""

    def readPort(self, length):  # noqa: N802 (the SDK's name)
        if self.ser.in_waiting == 0:
            select.select([self.ser.fileno()], [], [], _READ_WAIT_S)
        return self.ser.read(length)


@dataclass(frozen=True)
class ServoBusConfig:
    """How to talk to the six servos.

    Attributes
    ----------
    port : str, serial device (e.g. ``/dev/ttyUSB0`` or a simulated bus's pty)
    protocol : {1, 2}
    baud : int, bits per second
    ids : 6 ints, servo id of joint/motor 1..6
    retries : int, attempts per servo after a failed exchange before giving up
    multi_turn : bool
        Put the servos in multi-turn (protocol 1: both angle limits 4095) or extended
        position mode (protocol 2: operating mode 4). The default coupling makes motor 6 turn
        by the sum of all joint angles, more than one revolution: multi-turn is needed.
    velocity_cap_rad_s : float or None
        Per-servo speed cap written at connect (Moving Speed / Profile Velocity), a safety
        net under the streamed trajectory; None leaves the servo unlimited.
    """

    port: str
    protocol: int = 2
    baud: int = DEFAULT_BAUD
    ids: tuple[int, ...] = DEFAULT_IDS
    retries: int = DEFAULT_RETRIES
    multi_turn: bool = True
    velocity_cap_rad_s: float | None = 2.0 * math.pi * 63.0 / 60.0

    def __post_init__(self):
        if self.protocol not in (1, 2):
            raise DriverInputError(f"protocol must be 1 or 2, got {self.protocol!r}")
        ids = tuple(int(i) for i in self.ids)
        if len(ids) != 6 or len(set(ids)) != 6 or not all(0 <= i <= 252 for i in ids):
            raise DriverInputError(f"ids must be 6 distinct servo ids in 0..252, got {self.ids}")
        object.__setattr__(self, "ids", ids)
        if self.retries < 1:
            raise DriverInputError("retries must be at least 1")


def describe_error(protocol: int, error: int, hardware_status: int = 0) -> list[str]:
    """Fault names in a status packet's error byte (and protocol 2's hardware error status)."""
    if protocol == 1:
        return [name for bit, name in _P1_BITS if error & bit]
    names = []
    if error & P.P2_ERR_ALERT:
        names += [name for bit, name in _P2_HW_BITS if hardware_status & bit] or ["hardware_alert"]
    num = error & 0x7F
    if num and num != P.P2_ERRNUM_CRC:
        names.append(_P2_ERRNUMS.get(num, f"error_{num}"))
    return names


class ServoBus:
    """Six MX-64 servos on one bus, driven through dynamixel-sdk.

    Parameters
    ----------
    config : ServoBusConfig
        Or pass ``port`` and the config's fields as keywords.

    Notes
    -----
    Use as a context manager, or call :meth:`open` / :meth:`connect` and :meth:`close`.
    Every instruction sent is logged (``DEBUG`` for the streamed goals, ``INFO`` otherwise).
    """

    def __init__(self, config: ServoBusConfig | str, **kwargs):
        self.config = config if isinstance(config, ServoBusConfig) else ServoBusConfig(config, **kwargs)
        self.table: ControlTable = control_table(self.config.protocol)
        self._port = None
        self._ph = None
        self._sync_write = None
        self.connected = False

    # -- port ----------------------------------------------------------------------------------
    def open(self) -> "ServoBus":
        """Open the serial port at the configured baud rate."""
        cfg = self.config
        port = _WaitingPortHandler(cfg.port)
        try:
            ok = port.setBaudRate(cfg.baud)  # opens the port
        except OSError as exc:  # serial.SerialException is an OSError
            raise DriverError(f"cannot open port {cfg.port}: {exc}", fault="port") from exc
        if not ok:
            raise DriverError(f"port {cfg.port}: baud rate {cfg.baud} is not supported", fault="port")
        self._port = port
        self._ph = sdk.PacketHandler(float(cfg.protocol))
        ct = self.table
        self._sync_write = sdk.GroupSyncWrite(port, self._ph, ct.goal_position, ct.goal_position_size)
        log.info("opened %s at %d baud, protocol %d", cfg.port, cfg.baud, cfg.protocol)
        return self

    def close(self) -> None:
        """Close the port (the servos keep their torque state)."""
        if self._port is not None:
            try:
                self._port.closePort()
            finally:
                self._port = None
                self.connected = False
                log.info("closed %s", self.config.port)

    def __enter__(self) -> "ServoBus":
        if self._port is None:
            self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _need_port(self):
        if self._port is None:
            raise DriverError("the servo bus is not open", fault="port")

    # -- single exchanges with retries ------------------------------------------------------------
    def _exchange(self, dxl_id: int, what: str, fn):
        """Run one SDK exchange with bounded retries; check the error byte."""
        last = None
        corrupt = 0
        for attempt in range(self.config.retries):
            if attempt:
                self._drain()
            try:
                result = fn()
            except (IndexError, TypeError) as exc:
                # dynamixel-sdk indexes a reply without checking its length: a late reply
                # to an earlier attempt, taken for this one, ends up here.
                log.info("servo %d: %s got a malformed reply (%r), attempt %d/%d", dxl_id, what, exc,
                         attempt + 1, self.config.retries)
                corrupt += 1
                continue
            comm, err = result[-2], result[-1]
            if comm == sdk.COMM_SUCCESS:
                self._check_error(dxl_id, err)
                if self.config.protocol == 2 and err & 0x7F == P.P2_ERRNUM_CRC or (
                    self.config.protocol == 1 and err & P.P1_ERR_CHECKSUM
                ):
                    corrupt += 1  # the servo received a corrupt instruction: send it again
                    last = comm
                    continue
                return result
            if comm == sdk.COMM_RX_CORRUPT:
                corrupt += 1
            last = comm
            log.info("servo %d: %s failed (%s), attempt %d/%d", dxl_id, what,
                     self._ph.getTxRxResult(comm), attempt + 1, self.config.retries)
        if corrupt:
            raise DriverError(
                f"servo {dxl_id}: corrupt replies to {what} ({corrupt} of {self.config.retries} attempts)",
                servo_id=dxl_id, fault="corrupt_reply",
            )
        raise DriverError(
            f"servo {dxl_id} does not answer ({what}: {self._ph.getTxRxResult(last)} after "
            f"{self.config.retries} attempts); unplugged or powered off?",
            servo_id=dxl_id, fault="no_reply",
        )

    def _drain(self) -> None:
        """Let a late reply to a failed exchange arrive, then drop it, so a retry cannot take it
        for its own reply."""
        time.sleep(_DRAIN_S)
        self._port.clearPort()

    def _check_error(self, dxl_id: int, error: int) -> None:
        if not error:
            return
        hw = 0
        if self.config.protocol == 2 and error & P.P2_ERR_ALERT:
            data, comm, _ = self._ph.readTxRx(self._port, dxl_id, self.table.hardware_error, 1)
            hw = data[0] if comm == sdk.COMM_SUCCESS and data else 0
        names = describe_error(self.config.protocol, error, hw)
        if names:
            raise DriverError(
                f"servo {dxl_id} reports {', '.join(names)} (error byte 0x{error:02x})",
                servo_id=dxl_id, fault=names[0],
            )

    def _write(self, dxl_id: int, address: int, size: int, value: int, what: str) -> None:
        self._need_port()
        log.info("servo %d: write %s = %d (address %d)", dxl_id, what, value, address)
        raw = to_unsigned(value, size)
        fn = {
            1: lambda: self._ph.write1ByteTxRx(self._port, dxl_id, address, raw),
            2: lambda: self._ph.write2ByteTxRx(self._port, dxl_id, address, raw),
            4: lambda: self._ph.write4ByteTxRx(self._port, dxl_id, address, raw),
        }[size]
        self._exchange(dxl_id, f"write {what}", fn)

    def _read(self, dxl_id: int, address: int, size: int, what: str) -> int:
        self._need_port()
        data, _, _ = self._exchange(
            dxl_id, f"read {what}", lambda: self._ph.readTxRx(self._port, dxl_id, address, size)
        )
        return int.from_bytes(bytes(data[:size]), "little")

    # -- connection -----------------------------------------------------------------------------
    def scan(self) -> dict[int, int | None]:
        """Ping every configured id once; model number per id (None if silent). Never raises on silence."""
        self._need_port()
        out = {}
        for i in self.config.ids:
            log.info("servo %d: ping", i)
            model, comm, _ = self._ph.ping(self._port, i)
            out[i] = model if comm == sdk.COMM_SUCCESS else None
        return out

    def ping(self) -> dict[int, int]:
        """Ping every servo (with retries) and check its model number; model per id."""
        self._need_port()
        out = {}
        for i in self.config.ids:
            log.info("servo %d: ping", i)
            model, _, _ = self._exchange(i, "ping", lambda i=i: self._ph.ping(self._port, i))
            if model != self.table.model_number:
                raise DriverError(
                    f"servo {i} is model {model}, expected {self.table.model_number} "
                    f"(MX-64 on protocol {self.config.protocol})",
                    servo_id=i, fault="model_mismatch",
                )
            out[i] = model
        return out

    def connect(self) -> "ServoBus":
        """Open if needed, ping and check every servo, set the position mode and speed caps."""
        if self._port is None:
            self.open()
        self.ping()
        ct = self.table
        for i in self.config.ids:
            self._configure_mode(i)
            if self.config.velocity_cap_rad_s is not None:
                rpm = self.config.velocity_cap_rad_s * 60.0 / (2.0 * math.pi)
                units = min(ct.velocity_limit_max, max(1, math.ceil(rpm / ct.velocity_unit_rpm)))
                self._write(i, ct.velocity_limit, ct.velocity_limit_size, units, "velocity cap")
            self._write(i, ct.acceleration, ct.acceleration_size, 0, "acceleration (unlimited)")
        self.connected = True
        return self

    def _configure_mode(self, i: int) -> None:
        ct = self.table
        if ct.protocol == 1:
            want = (4095, 4095) if self.config.multi_turn else (0, 4095)
            have = (self._read(i, ct.cw_angle_limit, 2, "CW angle limit"),
                    self._read(i, ct.ccw_angle_limit, 2, "CCW angle limit"))
            if have != want:
                self._write(i, ct.cw_angle_limit, 2, want[0], "CW angle limit")
                self._write(i, ct.ccw_angle_limit, 2, want[1], "CCW angle limit")
        else:
            want = OPERATING_MODE_EXTENDED if self.config.multi_turn else OPERATING_MODE_POSITION
            if self._read(i, ct.operating_mode, 1, "operating mode") != want:
                # EEPROM: writable only with the torque off.
                self._write(i, ct.torque_enable, 1, 0, "torque enable")
                self._write(i, ct.operating_mode, 1, want, "operating mode")

    @property
    def tick_range(self) -> tuple[int, int]:
        """(min, max) goal ticks the servos accept in the configured mode."""
        return self.table.multi_turn_range if self.config.multi_turn else self.table.single_turn_range

    def set_torque(self, on: bool, ids=None) -> None:
        """Torque on or off, servo by servo (checked replies)."""
        for i in ids or self.config.ids:
            self._write(i, self.table.torque_enable, 1, int(bool(on)), "torque enable")

    def release(self) -> list[int]:
        """Best-effort torque off on every servo that answers; the ids that did not."""
        failed = []
        for i in self.config.ids:
            try:
                self.set_torque(False, [i])
            except DriverError as exc:
                log.warning("servo %d: torque off failed: %s", i, exc)
                failed.append(i)
        return failed

    # -- streaming -----------------------------------------------------------------------------
    def write_goals(self, ticks) -> None:
        """Send six goal positions in one GroupSyncWrite (no reply on the bus).

        Parameters
        ----------
        ticks : (6,) int, goal ticks of servos ``ids[0..5]``

        Raises
        ------
        DriverError
            If a goal lies outside :attr:`tick_range` (fault ``"motor_limit"``); nothing is sent.
        """
        self._need_port()
        T = np.asarray(ticks)
        if T.shape != (6,):
            raise DriverInputError(f"ticks must have shape (6,), got {T.shape}")
        lo, hi = self.tick_range
        for i, t in zip(self.config.ids, T):
            if not lo <= int(t) <= hi:
                raise DriverError(
                    f"refusing to send servo {i} goal {int(t)} ticks outside [{lo}, {hi}]",
                    servo_id=i, fault="motor_limit",
                )
        size = self.table.goal_position_size
        gsw = self._sync_write
        for i, t in zip(self.config.ids, T):
            data = list(to_unsigned(int(t), size).to_bytes(size, "little"))
            if not gsw.changeParam(i, data):
                gsw.addParam(i, data)
        log.debug("sync write goal ticks %s", [int(t) for t in T])
        comm = gsw.txPacket()
        if comm != sdk.COMM_SUCCESS:
            raise DriverError(f"sync write failed: {self._ph.getTxRxResult(comm)}", fault="port")

    def read_positions(self) -> np.ndarray:
        """Present positions of the six servos, one group read (with per-servo fallback).

        Returns
        -------
        ticks : (6,) int64

        Raises
        ------
        DriverError
            A servo stopped answering, kept sending corrupt replies, or reports an error bit.
        """
        self._need_port()
        ct = self.table
        ids = self.config.ids
        addr, size = ct.present_position, ct.present_position_size
        values: dict[int, int] = {}
        if ct.protocol == 2:
            comm = self._ph.syncReadTx(self._port, addr, size, list(ids), len(ids), False)
        else:
            param = [v for i in ids for v in (size, i, addr)]
            comm = self._ph.bulkReadTx(self._port, param, len(param))
        log.debug("group read present position of %s", ids)
        if comm == sdk.COMM_SUCCESS:
            for i in ids:
                data, comm_i, err = self._ph.readRx(self._port, i, size)
                if comm_i != sdk.COMM_SUCCESS:
                    break  # the SDK's timeout has expired: the rest are re-read one by one
                self._check_error(i, err)
                values[i] = int.from_bytes(bytes(data[:size]), "little")
        if len(values) < len(ids):
            self._drain()
        for i in ids:
            if i not in values:
                values[i] = self._read(i, addr, size, "present position")
        return np.array([to_signed(values[i], size) for i in ids], dtype=np.int64)

    def read_hardware_errors(self) -> dict[int, list[str]]:
        """Fault names each servo reports (protocol 2 hardware status; protocol 1 error byte)."""
        out = {}
        for i in self.config.ids:
            if self.config.protocol == 2:
                hw = self._read(i, self.table.hardware_error, 1, "hardware error status")
                out[i] = [n for b, n in _P2_HW_BITS if hw & b]
            else:
                _, comm, err = self._ph.read1ByteTxRx(self._port, i, self.table.torque_enable)
                out[i] = describe_error(1, err) if comm == sdk.COMM_SUCCESS else ["no_reply"]
        return out
