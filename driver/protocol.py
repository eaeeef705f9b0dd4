"""Dynamixel packet encoding and decoding, protocol 1.0 and 2.0, byte for byte.

Used by the simulated bus (``driver.simbus``) and by tests that compare it with what the
real dynamixel-sdk sends. Protocol 1.0: ``FF FF ID LEN INST|ERR PARAMS CHECKSUM``;
protocol 2.0: ``FF FF FD 00 ID LEN_L LEN_H INST [ERR] PARAMS CRC_L CRC_H`` with byte
stuffing (``FF FF FD`` in the body is followed by an extra ``FD``) and the CRC-16
(polynomial 0x8005) computed over the stuffed packet.
"""

from __future__ import annotations

from dataclasses import dataclass

BROADCAST_ID = 0xFE

INST_PING = 0x01
INST_READ = 0x02
INST_WRITE = 0x03
INST_REG_WRITE = 0x04
INST_ACTION = 0x05
INST_FACTORY_RESET = 0x06
INST_REBOOT = 0x08
INST_STATUS = 0x55
INST_SYNC_READ = 0x82
INST_SYNC_WRITE = 0x83
INST_BULK_READ = 0x92
INST_BULK_WRITE = 0x93

# Protocol 1.0 status error bits.
P1_ERR_VOLTAGE = 0x01
P1_ERR_ANGLE_LIMIT = 0x02
P1_ERR_OVERHEATING = 0x04
P1_ERR_RANGE = 0x08
P1_ERR_CHECKSUM = 0x10
P1_ERR_OVERLOAD = 0x20
P1_ERR_INSTRUCTION = 0x40

# Protocol 2.0 status error: bit 7 is the hardware alert, the low 7 bits an error number.
P2_ERR_ALERT = 0x80
P2_ERRNUM_RESULT_FAIL = 1
P2_ERRNUM_INSTRUCTION = 2
P2_ERRNUM_CRC = 3
P2_ERRNUM_DATA_RANGE = 4
P2_ERRNUM_DATA_LENGTH = 5
P2_ERRNUM_DATA_LIMIT = 6
P2_ERRNUM_ACCESS = 7
# Protocol 2.0 "Hardware Error Status" register bits.
P2_HW_INPUT_VOLTAGE = 0x01
P2_HW_OVERHEATING = 0x04
P2_HW_MOTOR_ENCODER = 0x08
P2_HW_ELECTRICAL_SHOCK = 0x10
P2_HW_OVERLOAD = 0x20


def _crc_table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


_CRC_TABLE = _crc_table()


def crc16(data: bytes) -> int:
    """CRC-16 of protocol 2.0 (polynomial 0x8005, initial value 0, not reflected)."""
    crc = 0
    for b in data:
        crc = ((crc << 8) ^ _CRC_TABLE[((crc >> 8) ^ b) & 0xFF]) & 0xFFFF
    return crc


def checksum1(body: bytes) -> int:
    """Protocol 1.0 checksum: the inverted low byte of the sum of ID, LEN, INST and params."""
    return (~sum(body)) & 0xFF


def stuff(prefix: bytes, body: bytes) -> bytes:
    """Byte-stuff a protocol 2.0 body (instruction onwards, without CRC).

    ``prefix`` is what precedes the body in the packet (header, id, length); like the SDK, a
    ``FF FF FD`` that starts in the length bytes is stuffed too.
    """
    out = bytearray()
    full = bytes(prefix) + bytes(body)
    base = len(prefix)
    for i, b in enumerate(body):
        out.append(b)
        k = base + i
        if b == 0xFD and k >= 2 and full[k - 1] == 0xFF and full[k - 2] == 0xFF:
            out.append(0xFD)
    return bytes(out)


def unstuff(prefix: bytes, body: bytes) -> bytes:
    """Undo :func:`stuff`: drop the ``FD`` that follows each ``FF FF FD``."""
    out = bytearray()
    full = bytes(prefix) + bytes(body)
    base = len(prefix)
    i = 0
    while i < len(body):
        out.append(body[i])
        k = base + i
        if body[i] == 0xFD and k >= 2 and full[k - 1] == 0xFF and full[k - 2] == 0xFF:
            if i + 1 < len(body) and body[i + 1] == 0xFD:
                i += 1  # skip the stuffed byte
        i += 1
    return bytes(out)


def _check_id(dxl_id: int) -> None:
    if not 0 <= dxl_id <= 0xFE:
        raise ValueError(f"servo id must lie in 0..254, got {dxl_id}")


def _encode(protocol: int, dxl_id: int, code: int, params: bytes, error: int | None) -> bytes:
    _check_id(dxl_id)
    params = bytes(params)
    if protocol == 1:
        first = code if error is None else error
        body = bytes([dxl_id, len(params) + 2, first]) + params
        if len(params) + 2 > 0xFF:
            raise ValueError("protocol 1.0 packet too long")
        return b"\xff\xff" + body + bytes([checksum1(body)])
    if protocol == 2:
        raw = bytes([code]) + (b"" if error is None else bytes([error])) + params
        prefix = b"\xff\xff\xfd\x00" + bytes([dxl_id])
        n0 = len(raw) + 2
        stuffed = stuff(prefix + bytes([n0 & 0xFF, n0 >> 8]), raw)
        n = len(stuffed) + 2
        head = prefix + bytes([n & 0xFF, (n >> 8) & 0xFF])
        packet = head + stuffed
        crc = crc16(packet)
        return packet + bytes([crc & 0xFF, crc >> 8])
    raise ValueError(f"protocol must be 1 or 2, got {protocol!r}")


def encode_instruction(protocol: int, dxl_id: int, instruction: int, params: bytes = b"") -> bytes:
    """An instruction packet.

    Parameters
    ----------
    protocol : {1, 2}
    dxl_id : int, 0..254 (254 = broadcast)
    instruction : int, e.g. :data:`INST_READ`
    params : bytes

    Returns
    -------
    packet : bytes, ready for the wire
    """
    return _encode(protocol, dxl_id, instruction, params, None)


def encode_status(protocol: int, dxl_id: int, error: int = 0, params: bytes = b"") -> bytes:
    """A status (reply) packet with the given error byte and parameters."""
    return _encode(protocol, dxl_id, INST_STATUS, params, error)


@dataclass(frozen=True)
class Packet:
    """One decoded packet.

    Attributes
    ----------
    protocol : int
    id : int
    instruction : int
        The instruction (``INST_STATUS`` for a protocol 2.0 status; for protocol 1.0 status
        packets, which carry no instruction, also ``INST_STATUS``).
    error : int or None
        The error byte of a status packet, None for an instruction.
    params : bytes
    valid : bool
        False when the checksum / CRC did not match (the fields are then as received).
    """

    protocol: int
    id: int
    instruction: int
    error: int | None
    params: bytes
    valid: bool = True


class Decoder:
    """Incremental decoder of a byte stream into packets, resynchronising on garbage.

    Parameters
    ----------
    protocol : {1, 2}
    status : bool
        True to decode status packets (replies), False for instruction packets.
    """

    def __init__(self, protocol: int, status: bool = False):
        if protocol not in (1, 2):
            raise ValueError(f"protocol must be 1 or 2, got {protocol!r}")
        self.protocol = protocol
        self.status = status
        self._buf = bytearray()

    def feed(self, data: bytes) -> list[Packet]:
        """Add received bytes; return the packets completed by them (possibly none)."""
        self._buf.extend(data)
        out: list[Packet] = []
        while True:
            pkt = self._next1() if self.protocol == 1 else self._next2()
            if pkt is None:
                return out
            out.append(pkt)

    def _next1(self) -> Packet | None:
        buf = self._buf
        while True:
            i = buf.find(b"\xff\xff")
            if i < 0:
                del buf[: max(0, len(buf) - 1)]
                return None
            del buf[:i]
            if len(buf) < 4:
                return None
            if buf[2] == 0xFF:  # a third FF: the header starts one byte later
                del buf[0]
                continue
            if buf[2] > 0xFE or buf[3] < 2:
                del buf[0]
                continue
            total = buf[3] + 4
            if len(buf) < total:
                return None
            body = bytes(buf[2: total - 1])
            valid = checksum1(body) == buf[total - 1]
            del buf[:total]
            dxl_id, first, params = body[0], body[2], body[3:]
            if self.status:
                return Packet(1, dxl_id, INST_STATUS, first, params, valid)
            return Packet(1, dxl_id, first, None, params, valid)

    def _next2(self) -> Packet | None:
        buf = self._buf
        while True:
            i = buf.find(b"\xff\xff\xfd")
            if i < 0:
                del buf[: max(0, len(buf) - 2)]
                return None
            del buf[:i]
            if len(buf) < 7:
                return None
            if buf[3] != 0x00 or buf[4] > 0xFE:
                del buf[0]
                continue
            n = buf[5] | (buf[6] << 8)
            if n < 3 or n > 1024:
                del buf[0]
                continue
            total = 7 + n
            if len(buf) < total:
                return None
            packet = bytes(buf[:total])
            del buf[:total]
            valid = crc16(packet[:-2]) == (packet[-2] | (packet[-1] << 8))
            body = unstuff(packet[:7], packet[7:-2])
            dxl_id, code = packet[4], body[0]
            if self.status:
                err = body[1] if len(body) > 1 else 0
                return Packet(2, dxl_id, code, err, body[2:], valid)
            return Packet(2, dxl_id, code, None, body[1:], valid)
