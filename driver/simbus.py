"""A simulated bus of MX-64 servos on a pseudo-terminal, in its own process, for tests and demos.

Speaks protocol 1.0 or 2.0 byte for byte (``driver.protocol``): checksum, CRC-16, byte
stuffing, status packets and broadcast rules; servos move toward their goal at a bounded
speed with a first-order position loop; faults can be injected (no reply, corrupt reply,
error bits, unplugged, stuck). It runs in a separate process because dynamixel-sdk
busy-polls the port and would starve a server thread of the GIL.
"""

from __future__ import annotations

import json
import logging
import math
import os
import select
import socket
import subprocess
import sys
import time
import tty
from dataclasses import asdict, dataclass, field
from multiprocessing.connection import Connection
from pathlib import Path

from tentacle.driver import protocol as P
from tentacle.driver.control_table import (
    OPERATING_MODE_EXTENDED,
    OPERATING_MODE_POSITION,
    ControlTable,
    control_table,
    to_signed,
    to_unsigned,
)

log = logging.getLogger(__name__)

FAULTS = ("no_reply", "corrupt", "overload", "overheating", "voltage", "angle_limit", "unplugged", "stuck")
# Encoder readings of the simulated arm at power-up: it rests at its zero pose, and the
# tendon tensioning left each motor a few ticks from 2048 (what calibration measures).
DEFAULT_INITIAL_TICKS = (2085, 1996, 2066, 2039, 2109, 2025)
NO_LOAD_RPM = 63.0
POSITION_GAIN_PER_S = 40.0
_POLL_S = 0.002
# The server process imports only this module and driver.protocol / driver.control_table:
# empty ``tentacle`` and ``tentacle.driver`` packages stand in for their __init__.py
# (numpy, ruckig, the SDK).
_BOOTSTRAP = (
    "import sys, types; top = types.ModuleType('tentacle'); top.__path__ = []; "
    "pkg = types.ModuleType('tentacle.driver'); pkg.__path__ = [sys.argv[1]]; top.driver = pkg; "
    "sys.modules.update({'tentacle': top, 'tentacle.driver': pkg}); "
    "from tentacle.driver.simbus import _main; _main(sys.argv[2:])"
)
_START_TIMEOUT_S = 20.0


@dataclass(frozen=True)
class SimulatedBusConfig:
    """Settings of a simulated bus.

    Attributes
    ----------
    protocol : {1, 2}
    ids : tuple of int, the servo ids on the bus
    initial_ticks : tuple of int, encoder reading of each servo at start
    speed_rpm : float, the servos' top speed (no-load 63 rpm of the MX-64 at 12 V)
    position_gain_per_s : float, bandwidth of the servo's first-order position loop
    model_number : int or None, report another model (to test the driver's model check)
    virtual_time : bool, the servos move only when the bus's clock (``SimulatedBus.clock()``)
        sleeps, by the time it sleeps, instead of with the wall clock: a simulated run takes
        the time of its computation and its servo motion is the same at any machine load
    """

    protocol: int = 2
    ids: tuple[int, ...] = (1, 2, 3, 4, 5, 6)
    initial_ticks: tuple[int, ...] = DEFAULT_INITIAL_TICKS
    speed_rpm: float = NO_LOAD_RPM
    position_gain_per_s: float = POSITION_GAIN_PER_S
    model_number: int | None = None
    virtual_time: bool = False

    def __post_init__(self):
        if self.protocol not in (1, 2):
            raise ValueError(f"protocol must be 1 or 2, got {self.protocol!r}")
        if len(self.initial_ticks) != len(self.ids):
            raise ValueError("initial_ticks needs one value per servo id")
        if len(set(self.ids)) != len(self.ids) or not all(0 <= i <= 252 for i in self.ids):
            raise ValueError(f"ids must be distinct in 0..252, got {self.ids}")


def ticks_at_pose(q, transmission=None, zero_ticks=DEFAULT_INITIAL_TICKS) -> tuple[int, ...]:
    """Encoder readings of a simulated arm resting at joint angles ``q``.

    The arm keeps the power-up offsets of ``zero_ticks`` (its readings at the zero pose), so
    :func:`power_up_calibration` stays its calibration wherever it starts.

    Parameters
    ----------
    q : (6,) float, radians
    transmission : driver.transmission.Transmission, optional (default equal pulleys)
    zero_ticks : 6 ints, the readings at the zero pose

    Returns
    -------
    tuple of 6 int, for :attr:`SimulatedBusConfig.initial_ticks`
    """
    import numpy as np

    from tentacle.driver.errors import DriverInputError
    from tentacle.driver.transmission import Transmission, angle_from_ticks, ticks_from_angle

    q = np.asarray(q, dtype=float)
    if q.shape != (6,) or not np.all(np.isfinite(q)):
        raise DriverInputError(f"q must be 6 finite joint angles in radians, got {q.tolist()}")
    tr = (transmission or Transmission()).with_offsets(angle_from_ticks(np.asarray(zero_ticks)))
    return tuple(int(t) for t in ticks_from_angle(tr.motor_from_joint(q)))


def power_up_calibration(config: "SimulatedBusConfig", zero_ticks=DEFAULT_INITIAL_TICKS):
    """The calibration of a simulated arm: its encoder readings at the zero pose.

    What ``tentacle calibrate`` would measure if the arm were put at its zero pose; valid
    wherever :func:`ticks_at_pose` started it.
    """
    import numpy as np

    from tentacle.driver.calibration import Calibration
    from tentacle.driver.transmission import angle_from_ticks

    return Calibration(offsets_rad=tuple(angle_from_ticks(np.asarray(zero_ticks))),
                       servo_ids=config.ids, protocol=config.protocol, created_utc="simulated")


@dataclass
class _Servo:
    """One simulated servo: its control table and its mechanics (server process only)."""

    id: int
    ct: ControlTable
    pos: float
    speed_rpm: float
    gain: float
    mem: bytearray = field(default_factory=bytearray)
    no_reply: int = 0  # replies still to drop; -1 = all
    corrupt: int = 0  # replies still to corrupt; -1 = all
    unplugged: bool = False
    stuck: bool = False
    hw: set = field(default_factory=set)  # injected hardware faults
    angle_error: bool = False  # protocol 1: latched until a valid goal arrives
    registered: tuple | None = None

    def __post_init__(self):
        ct = self.ct
        self.mem = bytearray(ct.size)
        self.set(0, 2, ct.model_number)
        if ct.protocol == 1:
            self.set(2, 1, 39)
            self.set(3, 1, self.id)
            self.set(4, 1, 1)  # 1 Mbps
            self.set(5, 1, 0)
            self.set(ct.cw_angle_limit, 2, 0)
            self.set(ct.ccw_angle_limit, 2, 4095)
            self.set(11, 1, 80)
            self.set(12, 1, 60)
            self.set(13, 1, 160)
            self.set(14, 2, 1023)
            self.set(16, 1, 2)
            self.set(17, 1, 36)
            self.set(18, 1, 36)
            self.set(22, 1, 1)
            self.set(28, 1, 32)
            self.set(34, 2, 1023)
            self.set(42, 1, 120)
            self.set(43, 1, 35)
            self.set(48, 2, 32)
        else:
            self.set(6, 1, 41)
            self.set(7, 1, self.id)
            self.set(8, 1, 3)  # 1 Mbps
            self.set(ct.operating_mode, 1, OPERATING_MODE_POSITION)
            self.set(12, 1, 255)
            self.set(13, 1, 2)
            self.set(31, 1, 80)
            self.set(32, 2, 160)
            self.set(34, 2, 95)
            self.set(36, 2, 885)
            self.set(38, 2, 1941)
            self.set(40, 4, 32767)
            self.set(44, 4, 285)
            self.set(ct.max_position_limit, 4, 4095)
            self.set(ct.min_position_limit, 4, 0)
            self.set(63, 1, 52)
            self.set(68, 1, 2)
            self.set(84, 2, 850)
            self.set(144, 2, 120)
            self.set(146, 1, 35)
        self._set_goal(int(round(self.pos)))
        self._publish()

    # -- registers -------------------------------------------------------------------------
    def get(self, addr: int, size: int) -> int:
        return int.from_bytes(self.mem[addr: addr + size], "little")

    def set(self, addr: int, size: int, value: int) -> None:
        self.mem[addr: addr + size] = to_unsigned(value, size).to_bytes(size, "little")

    @property
    def torque(self) -> bool:
        return bool(self.mem[self.ct.torque_enable])

    @property
    def multi_turn(self) -> bool:
        ct = self.ct
        if ct.protocol == 1:
            return self.get(ct.cw_angle_limit, 2) == 4095 and self.get(ct.ccw_angle_limit, 2) == 4095
        return self.mem[ct.operating_mode] == OPERATING_MODE_EXTENDED

    def goal_range(self) -> tuple[int, int]:
        ct = self.ct
        if self.multi_turn:
            return ct.multi_turn_range
        if ct.protocol == 1:
            return self.get(ct.cw_angle_limit, 2), self.get(ct.ccw_angle_limit, 2)
        return self.get(ct.min_position_limit, 4), self.get(ct.max_position_limit, 4)

    @property
    def goal(self) -> int:
        ct = self.ct
        return to_signed(self.get(ct.goal_position, ct.goal_position_size), ct.goal_position_size)

    def _set_goal(self, ticks: int) -> None:
        self.set(self.ct.goal_position, self.ct.goal_position_size, ticks)

    def _publish(self) -> None:
        """Copy the mechanical state into the present-position register."""
        ct = self.ct
        ticks = int(round(self.pos))
        if not self.multi_turn:
            ticks %= 4096
        self.set(ct.present_position, ct.present_position_size, ticks)
        self.mem[46 if ct.protocol == 1 else 122] = int(abs(self.goal - self.pos) > 1.0)

    # -- mechanics ---------------------------------------------------------------------------
    def step(self, dt: float) -> None:
        if dt <= 0.0:
            return
        if self.torque and not self.stuck and not self.unplugged:
            ct = self.ct
            cap_rpm = self.speed_rpm
            units = self.get(ct.velocity_limit, ct.velocity_limit_size)
            if units:
                cap_rpm = min(cap_rpm, units * ct.velocity_unit_rpm)
            vmax = cap_rpm / 60.0 * 4096.0  # ticks per second
            err = self.goal - self.pos
            move = err * (1.0 - math.exp(-self.gain * dt))
            lim = vmax * dt
            self.pos += max(-lim, min(lim, move))
        self._publish()

    # -- faults ----------------------------------------------------------------------------
    def shutdown_faults(self) -> set:
        return self.hw & {"overload", "overheating"}

    def error_byte(self, errnum: int = 0) -> int:
        if self.ct.protocol == 1:
            e = errnum
            e |= P.P1_ERR_OVERLOAD if "overload" in self.hw else 0
            e |= P.P1_ERR_OVERHEATING if "overheating" in self.hw else 0
            e |= P.P1_ERR_VOLTAGE if "voltage" in self.hw else 0
            e |= P.P1_ERR_ANGLE_LIMIT if (self.angle_error or "angle_limit" in self.hw) else 0
            return e
        if errnum == 0 and "angle_limit" in self.hw:
            errnum = P.P2_ERRNUM_DATA_LIMIT
        alert = P.P2_ERR_ALERT if self.hw & {"overload", "overheating", "voltage"} else 0
        return alert | errnum

    def hardware_status(self) -> int:
        bits = 0
        bits |= P.P2_HW_OVERLOAD if "overload" in self.hw else 0
        bits |= P.P2_HW_OVERHEATING if "overheating" in self.hw else 0
        bits |= P.P2_HW_INPUT_VOLTAGE if "voltage" in self.hw else 0
        return bits

    def inject(self, fault: str, count: int | None) -> None:
        n = -1 if count is None else int(count)
        if fault == "no_reply":
            self.no_reply = n
        elif fault == "corrupt":
            self.corrupt = n
        elif fault == "unplugged":
            self.unplugged = True
        elif fault == "stuck":
            self.stuck = True
        elif fault in ("overload", "overheating", "voltage", "angle_limit"):
            self.hw.add(fault)
            if fault in ("overload", "overheating"):
                self.mem[self.ct.torque_enable] = 0  # alarm shutdown
        elif fault == "clear":
            self.no_reply = self.corrupt = 0
            self.unplugged = self.stuck = self.angle_error = False
            self.hw.clear()
        else:
            raise ValueError(f"unknown fault {fault!r}; choose from {FAULTS + ('clear',)}")
        if self.ct.protocol == 2:
            self.set(self.ct.hardware_error, 1, self.hardware_status())

    def status(self, error: int, params: bytes = b"") -> bytes | None:
        """The status packet this servo sends, after fault injection (None = silence)."""
        if self.unplugged:
            return None
        if self.no_reply:
            if self.no_reply > 0:
                self.no_reply -= 1
            return None
        pkt = bytearray(P.encode_status(self.ct.protocol, self.id, error, params))
        if self.corrupt:
            if self.corrupt > 0:
                self.corrupt -= 1
            pkt[-1] ^= 0x5A  # a flipped checksum / CRC byte
        return bytes(pkt)

    # -- instructions -------------------------------------------------------------------------
    def read(self, addr: int, n: int) -> tuple[int, bytes]:
        if addr < 0 or n < 1 or addr + n > self.ct.size:
            return self._errnum(range_=True), b""
        self._publish()
        return 0, bytes(self.mem[addr: addr + n])

    def _errnum(self, range_=False, access=False, limit=False, instruction=False) -> int:
        if self.ct.protocol == 1:
            if instruction:
                return P.P1_ERR_INSTRUCTION
            if limit:
                return P.P1_ERR_ANGLE_LIMIT
            return P.P1_ERR_RANGE if (range_ or access) else 0
        if instruction:
            return P.P2_ERRNUM_INSTRUCTION
        if access:
            return P.P2_ERRNUM_ACCESS
        if limit:
            return P.P2_ERRNUM_DATA_LIMIT
        return P.P2_ERRNUM_DATA_RANGE if range_ else 0

    def write(self, addr: int, data: bytes) -> int:
        """Apply a write; return the error number / bits for the status packet."""
        if self.unplugged:
            return 0
        ct = self.ct
        n = len(data)
        if n == 0 or addr < 0 or addr + n > ct.size:
            return self._errnum(range_=True)
        read_only = ((0, 3), (36, 47)) if ct.protocol == 1 else ((0, 7), (70, 71), (120, ct.size))
        if any(addr < hi and addr + n > lo for lo, hi in read_only):
            return self._errnum(access=True)
        if ct.protocol == 2 and addr < ct.eeprom_end and self.torque:
            return self._errnum(access=True)
        goal_lo, goal_hi = ct.goal_position, ct.goal_position + ct.goal_position_size
        new = bytearray(self.mem)
        new[addr: addr + n] = data
        if addr < goal_hi and addr + n > goal_lo:
            size = ct.goal_position_size
            raw = int.from_bytes(new[goal_lo:goal_hi], "little")
            value = to_signed(raw, size) if self.multi_turn else raw
            lo, hi = self.goal_range()
            if not lo <= value <= hi:
                if ct.protocol == 1:
                    self.angle_error = True
                return self._errnum(limit=True)
            if ct.protocol == 1:
                self.angle_error = False
        te = ct.torque_enable
        if addr <= te < addr + n:
            if new[te] and self.shutdown_faults():
                new[te] = 0  # a shut-down servo refuses torque until the fault clears
            if new[te] and not self.mem[te]:
                # Enabling torque takes the present position as the goal: no jump.
                self.mem = new
                self._set_goal(int(round(self.pos)) if self.multi_turn else int(round(self.pos)) % 4096)
                return 0
        self.mem = new
        return 0


class _Server:
    """The bus: decodes instruction packets from the pty and answers for its servos."""

    def __init__(self, config: SimulatedBusConfig, fd: int):
        self.cfg = config
        self.fd = fd
        ct = control_table(config.protocol)
        self.servos = {
            i: _Servo(i, ct, float(t), config.speed_rpm, config.position_gain_per_s)
            for i, t in zip(config.ids, config.initial_ticks)
        }
        if config.model_number is not None:
            for s in self.servos.values():
                s.set(0, 2, config.model_number)
        self.decoder = P.Decoder(config.protocol)
        self.last = time.monotonic()
        self.packets = 0

    def tick(self) -> None:
        if self.cfg.virtual_time:  # the servos move only in advance()
            return
        now = time.monotonic()
        dt, self.last = now - self.last, now
        self._step(dt)

    def _step(self, dt: float) -> None:
        for s in self.servos.values():
            s.step(dt)

    def advance(self, duration_s: float) -> None:
        """Virtual time: move the servos by ``duration_s``, in steps no longer than a poll
        (the wall-clock server steps at least that often)."""
        n = max(1, math.ceil(duration_s / _POLL_S))
        for _ in range(n):
            self._step(duration_s / n)

    def send(self, data: bytes | None) -> None:
        if data:
            os.write(self.fd, data)

    def handle(self, pkt: P.Packet) -> None:
        self.packets += 1
        proto = self.cfg.protocol
        target = self.servos.get(pkt.id)
        if not pkt.valid:
            if target is not None:
                err = P.P1_ERR_CHECKSUM if proto == 1 else P.P2_ERRNUM_CRC
                self.send(target.status(target.error_byte(err)))
            return
        inst, prm = pkt.instruction, pkt.params
        if pkt.id == P.BROADCAST_ID:
            self._broadcast(inst, prm)
            return
        if target is None or target.unplugged:
            return
        if inst == P.INST_PING:
            params = b""
            if proto == 2:
                params = bytes(target.mem[0:2]) + bytes([target.mem[6]])
            self.send(target.status(target.error_byte(), params))
        elif inst == P.INST_READ:
            addr, n = self._addr_len(prm)
            err, data = target.read(addr, n)
            self.send(target.status(target.error_byte(err), data))
        elif inst in (P.INST_WRITE, P.INST_REG_WRITE):
            a = 1 if proto == 1 else 2
            if len(prm) <= a:
                self.send(target.status(target.error_byte(target._errnum(range_=True))))
                return
            addr = int.from_bytes(prm[:a], "little")
            if inst == P.INST_WRITE:
                err = target.write(addr, prm[a:])
            else:
                target.registered, err = (addr, bytes(prm[a:])), 0
            self.send(target.status(target.error_byte(err)))
        elif inst == P.INST_ACTION:
            err = 0
            if target.registered is not None:
                err = target.write(*target.registered)
                target.registered = None
            if proto == 1:
                self.send(target.status(target.error_byte(err)))
        elif inst == P.INST_REBOOT and proto == 2:
            target.inject("clear", None)
            target.mem[target.ct.torque_enable] = 0
            self.send(target.status(target.error_byte()))
        else:
            self.send(target.status(target.error_byte(target._errnum(instruction=True))))

    def _addr_len(self, prm: bytes) -> tuple[int, int]:
        if self.cfg.protocol == 1:
            return (prm[0], prm[1]) if len(prm) >= 2 else (-1, 0)
        if len(prm) < 4:
            return -1, 0
        return int.from_bytes(prm[0:2], "little"), int.from_bytes(prm[2:4], "little")

    def _broadcast(self, inst: int, prm: bytes) -> None:
        proto = self.cfg.protocol
        if inst == P.INST_PING and proto == 2:
            for s in sorted(self.servos.values(), key=lambda s: s.id):
                if not s.unplugged:
                    self.send(s.status(s.error_byte(), bytes(s.mem[0:2]) + bytes([s.mem[6]])))
        elif inst == P.INST_WRITE:
            a = 1 if proto == 1 else 2
            addr = int.from_bytes(prm[:a], "little")
            for s in self.servos.values():
                s.write(addr, prm[a:])
        elif inst == P.INST_ACTION:
            for s in self.servos.values():
                if s.registered is not None:
                    s.write(*s.registered)
                    s.registered = None
        elif inst == P.INST_SYNC_WRITE:
            if proto == 1:
                addr, n, rest = prm[0], prm[1], prm[2:]
            else:
                addr = int.from_bytes(prm[0:2], "little")
                n = int.from_bytes(prm[2:4], "little")
                rest = prm[4:]
            for k in range(0, len(rest) - n, n + 1):
                s = self.servos.get(rest[k])
                if s is not None:
                    s.write(addr, rest[k + 1: k + 1 + n])
        elif inst == P.INST_SYNC_READ and proto == 2:
            addr = int.from_bytes(prm[0:2], "little")
            n = int.from_bytes(prm[2:4], "little")
            self.tick()
            for i in prm[4:]:
                s = self.servos.get(i)
                if s is not None and not s.unplugged:
                    err, data = s.read(addr, n)
                    self.send(s.status(s.error_byte(err), data))
        elif inst == P.INST_BULK_READ:
            self.tick()
            if proto == 1:  # 0x00, then (length, id, address) per servo
                items = [(prm[k + 1], prm[k + 2], prm[k]) for k in range(1, len(prm) - 2, 3)]
            else:  # (id, address L/H, length L/H) per servo
                items = [
                    (prm[k], int.from_bytes(prm[k + 1: k + 3], "little"), int.from_bytes(prm[k + 3: k + 5], "little"))
                    for k in range(0, len(prm) - 4, 5)
                ]
            for i, addr, n in items:
                s = self.servos.get(i)
                if s is not None and not s.unplugged:
                    err, data = s.read(addr, n)
                    self.send(s.status(s.error_byte(err), data))

    def control(self, msg: tuple):
        kind = msg[0]
        if kind == "advance":
            if not self.cfg.virtual_time:
                raise ValueError("advance needs a bus in virtual time")
            self.advance(float(msg[1]))
            return None
        if kind == "inject":
            _, i, fault, count = msg
            if i not in self.servos:
                raise ValueError(f"no servo {i} on the simulated bus")
            self.servos[i].inject(fault, count)
            return None
        if kind == "set_position":
            _, i, ticks = msg
            s = self.servos[i]
            s.pos = float(ticks)
            s._set_goal(int(ticks))
            s._publish()
            return None
        if kind == "state":
            self.tick()
            return {
                i: {
                    "present_ticks": s.pos,
                    "goal_ticks": s.goal,
                    "torque": s.torque,
                    "multi_turn": s.multi_turn,
                    "faults": sorted(s.hw),
                    "packets": self.packets,
                }
                for i, s in self.servos.items()
            }
        raise ValueError(f"unknown control message {kind!r}")


def _serve(conn, config: SimulatedBusConfig) -> None:
    """Process entry point: open the pty, report its name, serve until told to stop."""
    master, slave = os.openpty()
    tty.setraw(slave)  # no echo, no line editing: bytes pass unchanged
    conn.send(os.ttyname(slave))
    server = _Server(config, master)
    ctl = conn.fileno()
    try:
        while True:
            ready, _, _ = select.select([master, ctl], [], [], _POLL_S)
            server.tick()
            if master in ready:
                data = os.read(master, 4096)
                for pkt in server.decoder.feed(data):
                    server.handle(pkt)
            if ctl in ready:
                # Packets written before the message are answered first: a state read after
                # a write sees it (the pty and the socket are separate channels).
                while select.select([master], [], [], 0.0)[0]:
                    for pkt in server.decoder.feed(os.read(master, 4096)):
                        server.handle(pkt)
                try:
                    msg = conn.recv()
                except EOFError:
                    return
                if msg[0] == "stop":
                    conn.send(("ok", None))
                    return
                try:
                    conn.send(("ok", server.control(msg)))
                except (ValueError, KeyError) as exc:
                    conn.send(("error", str(exc)))
    finally:
        os.close(master)
        os.close(slave)


class SimulatedBus:
    """A simulated servo bus served by its own process on a pseudo-terminal.

    Parameters
    ----------
    config : SimulatedBusConfig, optional
    **kwargs
        Shortcut for the config's fields (``protocol=1``, ``ids=...``).

    Examples
    --------
    >>> with SimulatedBus(protocol=2) as sim:          # doctest: +SKIP
    ...     bus = ServoBus(sim.port, protocol=2)
    """

    def __init__(self, config: SimulatedBusConfig | None = None, **kwargs):
        self.config = config or SimulatedBusConfig(**kwargs)
        self._proc = None
        self._conn = None
        self.port: str | None = None

    def start(self) -> "SimulatedBus":
        """Start the server process and wait for its pty name (``self.port``).

        The server is a fresh interpreter running :func:`_main` (without the driver
        package's heavy imports), talking to us over a
        socket pair, so starting it never re-imports the caller's ``__main__``.
        """
        ours, theirs = socket.socketpair()
        cmd = [sys.executable, "-c", _BOOTSTRAP, str(Path(__file__).resolve().parent),
               str(theirs.fileno()), json.dumps(asdict(self.config))]
        self._proc = subprocess.Popen(cmd, pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL)
        theirs.close()
        self._conn = Connection(ours.detach())
        try:
            if not self._conn.poll(_START_TIMEOUT_S):
                raise RuntimeError("the simulated bus did not start in time")
            self.port = self._conn.recv()
        except (EOFError, OSError) as exc:
            self.close()
            raise RuntimeError(f"the simulated bus failed to start ({exc!r})") from exc
        log.info("simulated bus (protocol %d, ids %s) on %s", self.config.protocol, self.config.ids, self.port)
        return self

    def _call(self, *msg):
        if self._conn is None:
            raise RuntimeError("the simulated bus is not running")
        try:
            self._conn.send(msg)
            status, payload = self._conn.recv()
        except (EOFError, OSError) as exc:
            raise RuntimeError("the simulated bus process has gone") from exc
        if status != "ok":
            raise ValueError(payload)
        return payload

    def inject(self, servo_id: int, fault: str, count: int | None = None) -> None:
        """Inject a fault into one servo.

        Parameters
        ----------
        servo_id : int
        fault : str
            ``"no_reply"`` (drop ``count`` replies, all if None), ``"corrupt"`` (corrupt
            ``count`` replies' checksum/CRC), ``"overload"``, ``"overheating"``,
            ``"voltage"``, ``"angle_limit"`` (error bits; overload and overheating also shut
            the torque off), ``"unplugged"`` (silent, executes nothing), ``"stuck"``
            (answers but does not move), or ``"clear"`` (remove every fault).
        count : int, optional
        """
        log.info("inject %s into servo %d (count %s)", fault, servo_id, count)
        self._call("inject", int(servo_id), fault, count)

    def set_position(self, servo_id: int, ticks: int) -> None:
        """Teleport one servo (as if moved by hand with the torque off)."""
        self._call("set_position", int(servo_id), int(ticks))

    def state(self) -> dict:
        """Per servo: present and goal ticks, torque, mode, injected faults."""
        return self._call("state")

    def clock(self) -> "SimulatedClock":
        """The clock of a bus in virtual time (a fresh one, starting at 0 s), for
        ``driver.execute(..., clock=...)``: its ``sleep`` moves the simulated servos."""
        if not self.config.virtual_time:
            raise ValueError("a simulated bus has its own clock only in virtual time "
                             "(SimulatedBusConfig(virtual_time=True))")
        return SimulatedClock(self)

    def close(self) -> None:
        """Stop the server process."""
        if self._conn is not None:
            try:
                self._conn.send(("stop",))
                if self._conn.poll(2.0):
                    self._conn.recv()
            except (OSError, EOFError):
                pass
            self._conn.close()
            self._conn = None
        if self._proc is not None:
            try:
                self._proc.wait(2.0)
            except subprocess.TimeoutExpired:
                self._proc.terminate()
                self._proc.wait(2.0)
            self._proc = None

    def __enter__(self) -> "SimulatedBus":
        return self.start() if self._proc is None else self

    def __exit__(self, *exc) -> None:
        self.close()


class SimulatedClock:
    """Virtual time of a simulated bus (``driver.clock.Clock``): ``sleep`` advances the
    servos by the duration at once, ``now`` is the time slept so far."""

    def __init__(self, bus: SimulatedBus):
        self._bus = bus
        self._t = 0.0

    def now(self) -> float:
        return self._t

    def sleep(self, duration_s: float) -> None:
        if duration_s > 0.0:
            self._t += duration_s
            self._bus._call("advance", float(duration_s))


def _main(argv: list[str]) -> None:
    fd, cfg = int(argv[0]), json.loads(argv[1])
    config = SimulatedBusConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in cfg.items()})
    _serve(Connection(fd), config)

