"""Host-side codec: exact CRC, round trips (hypothesis), stream resync and error counting."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wheatnav.motor import protocol as p

i16 = st.integers(-32768, 32767)
u8 = st.integers(0, 255)
u16 = st.integers(0, 65535)


def test_crc_check_value():
    # the published check value of CRC-16/CCITT-FALSE
    assert p.crc16(b"123456789") == 0x29B1
    assert p.crc16(b"") == 0xFFFF


def test_frame_bytes_by_hand():
    raw = p.encode_frame(7, p.MsgType.PING)
    body = bytes([0, 7, 0x01])
    crc = p.crc16(body)
    assert raw == b"\xa5\x5a" + body + bytes([crc & 0xFF, crc >> 8])
    assert len(raw) == p.OVERHEAD


@given(seq=u8, msg_type=u8, payload=st.binary(max_size=p.MAX_PAYLOAD))
def test_frame_round_trip(seq, msg_type, payload):
    raw = p.encode_frame(seq, msg_type, payload)
    assert p.decode_frame(raw) == p.Frame(seq, msg_type, payload)
    assert len(raw) == p.OVERHEAD + len(payload)


@given(payload=st.binary(max_size=p.MAX_PAYLOAD), data=st.data())
def test_any_single_bit_flip_is_detected(payload, data):
    raw = bytearray(p.encode_frame(3, p.MsgType.DRIVE, payload))
    pos = data.draw(st.integers(0, len(raw) - 1))
    raw[pos] ^= 1 << data.draw(st.integers(0, 7))
    with pytest.raises(p.ProtocolError) as err:
        p.decode_frame(bytes(raw))
    assert err.value.raw == bytes(raw)


@given(steer=i16, speed=i16, cutter=st.booleans())
def test_drive_round_trip(steer, speed, cutter):
    d = p.Drive(steer, speed, cutter)
    assert p.Drive.decode(d.encode()) == d
    frame = p.decode_frame(p.encode_frame(1, p.MsgType.DRIVE, d.encode()))
    assert p.decode_message(frame) == d


@given(
    vals=st.tuples(u8, st.integers(0, 3), u8, u8, i16, i16, i16, i16, i16, st.integers(0, 2**32 - 1),
                   u16, u16, u16, u16, u16, u16, u16)
)
def test_telemetry_round_trip(vals):
    t = p.Telemetry(*vals)
    raw = t.encode()
    assert len(raw) == 32 <= p.MAX_PAYLOAD
    assert p.Telemetry.decode(raw) == t


@given(pv=u8, ma=u8, mi=u8, pa=u8, mode=st.integers(0, 1), vmax=u16, smax=u16, t10=u8)
def test_pong_round_trip(pv, ma, mi, pa, mode, vmax, smax, t10):
    pong = p.Pong(pv, ma, mi, pa, mode, vmax, smax, t10 * 10)
    assert p.Pong.decode(pong.encode()) == pong
    assert pong.version == f"{ma}.{mi}.{pa}"


def test_pong_with_foreign_magic_is_rejected():
    raw = bytearray(p.Pong(1, 1, 0, 0, 0, 1000, 3000, 250).encode())
    raw[:4] = b"XXXX"
    with pytest.raises(p.ProtocolError, match="magic"):
        p.Pong.decode(bytes(raw))


@settings(max_examples=60)
@given(
    frames=st.lists(st.tuples(u8, u8, st.binary(max_size=p.MAX_PAYLOAD)), max_size=8),
    junk=st.lists(st.binary(max_size=40), min_size=9, max_size=9),
    cuts=st.lists(st.integers(0, 400), max_size=6),
)
def test_reader_finds_every_frame_between_junk(frames, junk, cuts):
    """Frames separated by junk (which may even hold sync bytes) all come out, in order."""
    # junk must not end a frame early or hide a frame inside: strip sync pairs from it
    junk = [j.replace(p.SYNC, b"\xa5\x00") for j in junk]
    stream = b""
    for (seq, typ, pay), j in zip(frames, junk, strict=False):
        stream += j.rstrip(b"\xa5") + p.encode_frame(seq, typ, pay)
    stream += junk[-1]
    reader = p.FrameReader()
    got = []
    last = 0
    for c in sorted(set(cuts)) + [len(stream)]:
        got += reader.feed(stream[last:c])
        last = max(last, c)
    got += reader.feed(stream[last:])
    assert [(f.seq, f.type, f.payload) for f in got] == frames
    assert reader.stats.frames == len(frames)


def test_reader_resyncs_inside_a_corrupt_frame():
    good = p.encode_frame(9, p.MsgType.TELEMETRY, bytes(32))
    bad = bytearray(p.encode_frame(8, p.MsgType.DRIVE, bytes(20)))
    bad[-1] ^= 0xFF
    # the good frame starts inside the bad one's claimed length
    stream = bytes(bad[:10]) + good + b"\x00" * 30
    reader = p.FrameReader()
    frames = reader.feed(stream)
    assert [f.seq for f in frames] == [9]
    assert reader.stats.crc_errors == 1


def test_reader_counts_errors_and_keeps_going():
    reader = p.FrameReader()
    bad_crc = bytearray(p.encode_frame(1, 2, b"abc"))
    bad_crc[5] ^= 1
    stream = b"noise" + bytes(bad_crc) + b"\xa5\x5a\xff" + p.encode_frame(2, 3, b"ok")
    frames = reader.feed(stream)
    assert [(f.seq, f.payload) for f in frames] == [(2, b"ok")]
    assert reader.stats.crc_errors == 1
    assert reader.stats.length_errors == 1


def test_encode_rejects_bad_arguments():
    with pytest.raises(ValueError, match="seq 256"):
        p.encode_frame(256, 1)
    with pytest.raises(ValueError, match="33 bytes"):
        p.encode_frame(0, 1, bytes(33))
    with pytest.raises(ValueError, match="speed_mmps 40000"):
        p.Drive(0, 40000).encode()


def test_decode_message_errors_keep_raw_bytes():
    with pytest.raises(p.ProtocolError, match="0x7F") as err:
        p.decode_message(p.Frame(1, 0x7F, b"\x01\x02"))
    assert err.value.raw == b"\x01\x02"
    with pytest.raises(p.LengthError):
        p.decode_message(p.Frame(1, p.MsgType.TELEMETRY, bytes(31)))
    with pytest.raises(p.LengthError):
        p.decode_message(p.Frame(1, p.MsgType.PING, b"x"))


def test_firmware_header_agrees_with_python():
    """protocol.h and protocol.py must define the same constants."""
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "firmware/src/protocol.h").read_text()
    consts = {}
    for line in text.splitlines():
        parts = line.split()
        if len(parts) >= 3 and parts[0] == "#define":
            try:
                consts[parts[1]] = int(parts[2], 0)
            except ValueError:
                pass
    assert consts["PROTO_SYNC0"] == p.SYNC[0] and consts["PROTO_SYNC1"] == p.SYNC[1]
    assert consts["PROTO_VERSION"] == p.PROTOCOL_VERSION
    assert consts["PROTO_MAX_PAYLOAD"] == p.MAX_PAYLOAD
    for t in p.MsgType:
        assert consts[f"MSG_{t.name}"] == t.value
    for s in p.ControllerState:
        assert consts[f"STATE_{s.name}"] == s.value
    for f in p.TelemetryFlag:
        assert consts[f"TFLAG_{f.name}"] == f.value
    for r in p.NackReason:
        assert consts[f"NACK_{r.name}"] == r.value
