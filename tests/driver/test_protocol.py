"""Byte-exactness of driver.protocol against what dynamixel-sdk itself sends and accepts."""

import dynamixel_sdk as sdk
import pytest
from hypothesis import given, settings, strategies as st

from tentacle.driver import protocol as P


class CapturePort:
    """Stands in for the serial port under the SDK's packet handlers: records what they write
    and serves canned bytes to their receive loop (it tests the SDK's framing, not our driver)."""

    def __init__(self, rx=b""):
        self.is_using = False
        self.written = []
        self.rx = bytearray(rx)
        self.baudrate = 1_000_000

    def clearPort(self):
        pass

    def writePort(self, packet):
        self.written.append(bytes(packet))
        return len(packet)

    def readPort(self, n):
        out, self.rx = bytes(self.rx[:n]), self.rx[n:]
        return out

    def setPacketTimeout(self, n):
        pass

    def setPacketTimeoutMillis(self, ms):
        pass

    def isPacketTimeout(self):
        return not self.rx

    def getBaudRate(self):
        return self.baudrate


def test_crc16_known_value():
    # The example of ROBOTIS' protocol 2.0 documentation: ping to id 1.
    assert P.encode_instruction(2, 1, P.INST_PING).hex() == "fffffd0001030001194e"
    assert P.crc16(bytes.fromhex("fffffd0001030001")) == 0x4E19


@pytest.mark.parametrize("proto", [1, 2])
def test_instructions_match_the_sdk(proto):
    ph = sdk.PacketHandler(float(proto))
    port = CapturePort()
    ph.writeTxOnly(port, 3, 30 if proto == 1 else 116, 2, [0x34, 0x12])
    ph.readTx(port, 7, 36 if proto == 1 else 132, 4)
    port.is_using = False  # readTx leaves the port to the readRx that would follow
    ph.syncWriteTxOnly(port, 30, 2, [1, 0x00, 0x08, 2, 0xFF, 0x07], 6)
    a = 1 if proto == 1 else 2
    addr = lambda v: v.to_bytes(a, "little")  # noqa: E731
    expected = [
        P.encode_instruction(proto, 3, P.INST_WRITE, addr(30 if proto == 1 else 116) + b"\x34\x12"),
        P.encode_instruction(proto, 7, P.INST_READ, addr(36 if proto == 1 else 132) + (
            b"\x04" if proto == 1 else b"\x04\x00")),
        P.encode_instruction(proto, P.BROADCAST_ID, P.INST_SYNC_WRITE,
                             (b"\x1e\x02" if proto == 1 else b"\x1e\x00\x02\x00") + bytes([1, 0, 8, 2, 0xFF, 7])),
    ]
    assert port.written == expected


@given(dxl_id=st.integers(0, 252), err=st.integers(0, 0x7F), params=st.binary(max_size=40),
       proto=st.sampled_from([1, 2]))
@settings(max_examples=200, deadline=None)
def test_status_round_trip_and_sdk_accepts_it(dxl_id, err, params, proto):
    pkt = P.encode_status(proto, dxl_id, err, params)
    dec = P.Decoder(proto, status=True).feed(b"\x00\xfe" + pkt)
    assert dec == [P.Packet(proto, dxl_id, P.INST_STATUS, err, params, True)]
    ph = sdk.PacketHandler(float(proto))
    if proto == 1:
        rx, result = ph.rxPacket(CapturePort(pkt))
        assert result == sdk.COMM_SUCCESS and bytes(rx[5:-1]) == params and rx[4] == err
    else:
        rx, result = ph.rxPacket(CapturePort(pkt), False)
        assert result == sdk.COMM_SUCCESS and bytes(rx[9:9 + len(params)]) == params and rx[8] == err


@given(body=st.binary(max_size=60))
@settings(max_examples=300, deadline=None)
def test_stuffing_round_trip(body):
    prefix = b"\xff\xff\xfd\x00\x01\x10\x00"
    s = P.stuff(prefix, body)
    assert P.unstuff(prefix, s) == body
    pkt = P.encode_instruction(2, 1, P.INST_WRITE, body)
    assert P.Decoder(2).feed(pkt)[0].params == body


def test_stuffed_status_is_what_the_sdk_unstuffs():
    params = bytes([0xFF, 0xFF, 0xFD, 0x00])  # present position 0x00FDFFFF: must be stuffed
    pkt = P.encode_status(2, 1, 0, params)
    assert b"\xff\xff\xfd\xfd" in pkt
    ph = sdk.PacketHandler(2.0)
    rx, result = ph.rxPacket(CapturePort(pkt), False)
    assert result == sdk.COMM_SUCCESS and bytes(rx[9:13]) == params


def test_decoder_flags_corruption_and_resynchronises():
    good = P.encode_instruction(1, 2, P.INST_PING)
    bad = bytearray(P.encode_instruction(1, 3, P.INST_PING))
    bad[-1] ^= 1
    out = P.Decoder(1).feed(b"\x17\xff" + bytes(bad) + good[:3])
    out += P.Decoder(1).feed(good)
    assert [p.valid for p in out] == [False, True]
    d2 = P.Decoder(2)
    bad2 = bytearray(P.encode_instruction(2, 3, P.INST_PING))
    bad2[-2] ^= 0xFF
    res = d2.feed(bytes(bad2) + P.encode_instruction(2, 4, P.INST_PING))
    assert [(p.id, p.valid) for p in res] == [(3, False), (4, True)]


def test_bad_arguments():
    with pytest.raises(ValueError):
        P.encode_instruction(3, 1, P.INST_PING)
    with pytest.raises(ValueError):
        P.encode_instruction(1, 300, P.INST_PING)
