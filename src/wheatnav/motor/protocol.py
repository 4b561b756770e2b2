"""Codec of the wheatnav motor-controller link (host side, pure Python).

Frame layout (multi-byte fields little-endian), see ``docs/motor-protocol.md`` and
``firmware/src/protocol.h``::

    0xA5 0x5A | LEN | SEQ | TYPE | PAYLOAD[LEN] | CRC16 (lo, hi)

The CRC is CRC-16/CCITT-FALSE (polynomial 0x1021, init 0xFFFF, not reflected) over
LEN, SEQ, TYPE and PAYLOAD. ``LEN`` is at most :data:`MAX_PAYLOAD`.
"""

from __future__ import annotations

import binascii
import enum
import struct
from dataclasses import dataclass, field

SYNC = b"\xa5\x5a"
PROTOCOL_VERSION = 1
MAX_PAYLOAD = 32
HEADER_LEN = 5  # sync(2) len seq type
OVERHEAD = HEADER_LEN + 2  # + crc
MAGIC = b"WNMC"


class MsgType(enum.IntEnum):
    """Message types (host -> controller below 0x80, controller -> host from 0x80)."""

    PING = 0x01
    DRIVE = 0x02
    STOP = 0x03
    ESTOP_RESET = 0x04
    ESTOP = 0x05
    GET_STATUS = 0x06
    PONG = 0x81
    TELEMETRY = 0x82
    NACK = 0x83


class ControllerState(enum.IntEnum):
    """Firmware state as reported in telemetry."""

    STOPPED = 0
    RUNNING = 1
    ESTOP = 2
    FAULT = 3


class TelemetryFlag(enum.IntFlag):
    """Bits of :attr:`Telemetry.flags`."""

    ESTOP_INPUT = 0x01
    TIMEOUT = 0x02
    CUTTER = 0x04
    STEER_DC = 0x08
    POT_FAULT = 0x10
    STALL_FAULT = 0x20
    SW_ESTOP = 0x40


class NackReason(enum.IntEnum):
    UNKNOWN_TYPE = 1
    BAD_LENGTH = 2
    ESTOP_ACTIVE = 3


DRIVE_FLAG_CUTTER = 0x01


class ProtocolError(ValueError):
    """A frame or payload that cannot be decoded; ``raw`` keeps the offending bytes."""

    def __init__(self, message: str, raw: bytes = b""):
        super().__init__(message)
        self.raw = bytes(raw)


class CrcError(ProtocolError):
    """The frame's CRC does not match its contents."""


class LengthError(ProtocolError):
    """The length byte is out of range or does not fit the message type."""


class SyncError(ProtocolError):
    """The bytes do not start with the sync pattern."""


def crc16(data: bytes, init: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE of ``data`` (0x1021, init 0xFFFF); ``crc16(b"123456789") == 0x29B1``."""
    return binascii.crc_hqx(bytes(data), init)


@dataclass(frozen=True)
class Frame:
    """One decoded frame: sequence number (0..255), message type byte and payload."""

    seq: int
    type: int
    payload: bytes = b""


def encode_frame(seq: int, msg_type: int, payload: bytes = b"") -> bytes:
    """Bytes on the wire for one frame.

    Raises
    ------
    ValueError
        ``seq`` or ``msg_type`` outside 0..255, or a payload longer than :data:`MAX_PAYLOAD`.
    """
    if not 0 <= seq <= 255:
        raise ValueError(f"seq {seq} outside 0..255")
    if not 0 <= msg_type <= 255:
        raise ValueError(f"message type {msg_type} outside 0..255")
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}")
    body = bytes([len(payload), seq, msg_type]) + bytes(payload)
    return SYNC + body + struct.pack("<H", crc16(body))


def decode_frame(data: bytes) -> Frame:
    """Decode exactly one complete frame (no leading or trailing bytes).

    Raises
    ------
    SyncError, LengthError, CrcError
        With the raw bytes attached.
    """
    data = bytes(data)
    if data[:2] != SYNC:
        raise SyncError("frame does not start with sync bytes A5 5A", data)
    if len(data) < OVERHEAD:
        raise LengthError(f"frame of {len(data)} bytes is shorter than {OVERHEAD}", data)
    n = data[2]
    if n > MAX_PAYLOAD:
        raise LengthError(f"length byte {n} exceeds {MAX_PAYLOAD}", data)
    if len(data) != OVERHEAD + n:
        raise LengthError(f"frame of {len(data)} bytes, length byte says {OVERHEAD + n}", data)
    body = data[2 : HEADER_LEN + n]
    (rx_crc,) = struct.unpack_from("<H", data, HEADER_LEN + n)
    if rx_crc != crc16(body):
        raise CrcError(f"CRC {rx_crc:04X} != computed {crc16(body):04X}", data)
    return Frame(seq=data[3], type=data[4], payload=data[HEADER_LEN : HEADER_LEN + n])


@dataclass
class StreamStats:
    """Counters of a :class:`FrameReader` (bytes skipped while hunting for sync, bad frames)."""

    frames: int = 0
    skipped_bytes: int = 0
    crc_errors: int = 0
    length_errors: int = 0


@dataclass
class FrameReader:
    """Incremental frame parser for a byte stream: skips and counts garbage, never raises.

    After a bad frame it resynchronises on the next sync pattern *after* the bad
    frame's first byte, so a valid frame hidden inside garbage is still found.
    """

    stats: StreamStats = field(default_factory=StreamStats)
    _buf: bytearray = field(default_factory=bytearray)

    def feed(self, data: bytes) -> list[Frame]:
        """Add received bytes; return the complete valid frames found, in order."""
        self._buf += data
        out: list[Frame] = []
        buf = self._buf
        while True:
            i = buf.find(SYNC)
            if i < 0:
                # keep a trailing first sync byte: its partner may come next
                keep = 1 if buf[-1:] == SYNC[:1] else 0
                self.stats.skipped_bytes += len(buf) - keep
                del buf[: len(buf) - keep]
                break
            if i:
                self.stats.skipped_bytes += i
                del buf[:i]
            if len(buf) < 3:
                break
            n = buf[2]
            if n > MAX_PAYLOAD:
                self.stats.length_errors += 1
                self.stats.skipped_bytes += 1
                del buf[:1]
                continue
            if len(buf) < OVERHEAD + n:
                break
            raw = bytes(buf[: OVERHEAD + n])
            try:
                frame = decode_frame(raw)
            except CrcError:
                self.stats.crc_errors += 1
                self.stats.skipped_bytes += 1
                del buf[:1]
                continue
            del buf[: OVERHEAD + n]
            self.stats.frames += 1
            out.append(frame)
        return out

    @property
    def pending(self) -> int:
        """Bytes held waiting for the rest of a frame."""
        return len(self._buf)


# ---- messages ----


@dataclass(frozen=True)
class Drive:
    """DRIVE command: steering in centidegrees (+left), speed in mm/s (+forward), cutter."""

    steer_cdeg: int
    speed_mmps: int
    cutter: bool = False

    def encode(self) -> bytes:
        for name, v in (("steer_cdeg", self.steer_cdeg), ("speed_mmps", self.speed_mmps)):
            if not -32768 <= v <= 32767:
                raise ValueError(f"{name} {v} outside int16")
        return struct.pack(
            "<hhB", self.steer_cdeg, self.speed_mmps, DRIVE_FLAG_CUTTER if self.cutter else 0
        )

    @classmethod
    def decode(cls, payload: bytes) -> Drive:
        if len(payload) != 5:
            raise LengthError(f"DRIVE payload of {len(payload)} bytes, expected 5", payload)
        steer, speed, flags = struct.unpack("<hhB", payload)
        return cls(steer, speed, bool(flags & DRIVE_FLAG_CUTTER))


@dataclass(frozen=True)
class Pong:
    """PONG: identity and build parameters of the firmware."""

    protocol_version: int
    fw_major: int
    fw_minor: int
    fw_patch: int
    steer_mode: int  # 0 servo, 1 DC motor + potentiometer
    max_speed_mmps: int
    steer_max_cdeg: int
    timeout_ms: int
    magic: bytes = MAGIC

    _FMT = "<4sBBBBBHHB"

    @property
    def version(self) -> str:
        return f"{self.fw_major}.{self.fw_minor}.{self.fw_patch}"

    def encode(self) -> bytes:
        if self.timeout_ms % 10 or not 0 <= self.timeout_ms <= 2550:
            raise ValueError(f"timeout_ms {self.timeout_ms} not a multiple of 10 in 0..2550")
        return struct.pack(
            self._FMT,
            self.magic,
            self.protocol_version,
            self.fw_major,
            self.fw_minor,
            self.fw_patch,
            self.steer_mode,
            self.max_speed_mmps,
            self.steer_max_cdeg,
            self.timeout_ms // 10,
        )

    @classmethod
    def decode(cls, payload: bytes) -> Pong:
        if len(payload) != struct.calcsize(cls._FMT):
            raise LengthError(f"PONG payload of {len(payload)} bytes, expected 14", payload)
        magic, pv, ma, mi, pa, mode, vmax, smax, t10 = struct.unpack(cls._FMT, payload)
        if magic != MAGIC:
            raise ProtocolError(f"PONG magic {magic!r} is not {MAGIC!r}", payload)
        return cls(pv, ma, mi, pa, mode, vmax, smax, t10 * 10, magic)


@dataclass(frozen=True)
class Telemetry:
    """TELEMETRY: what the controller applies and measures, plus its error counters.

    Attributes
    ----------
    ack_seq : int
        Sequence number of the last valid frame received.
    state : int
        :class:`ControllerState` value.
    flags : int
        :class:`TelemetryFlag` bits.
    reset_cause : int
        MCUSR at boot (1 power-on, 2 external, 4 brown-out, 8 watchdog).
    steer_target_cdeg, steer_meas_cdeg : int
        Commanded and measured steering angle, centidegrees, +left (a servo build
        reports the command as measurement).
    pwm_left, pwm_right : int
        Applied rear-motor PWM, -255..255 (negative = reverse).
    pwm_steer : int
        DC build: steering motor PWM -255..255; servo build: pulse width in us (0 = off).
    uptime_ms : int
        Milliseconds since boot (wraps at 2**32).
    frames_ok, crc_errors, bad_frames, rx_overruns, timeouts, seq_gaps : int
        Error counters, 16 bit, wrapping.
    pot_adc : int
        Raw steering potentiometer reading (0..1023; 0 in a servo build).
    """

    ack_seq: int
    state: int
    flags: int
    reset_cause: int
    steer_target_cdeg: int
    steer_meas_cdeg: int
    pwm_left: int
    pwm_right: int
    pwm_steer: int
    uptime_ms: int
    frames_ok: int
    crc_errors: int
    bad_frames: int
    rx_overruns: int
    timeouts: int
    seq_gaps: int
    pot_adc: int

    _FMT = "<BBBBhhhhhIHHHHHHH"

    def encode(self) -> bytes:
        return struct.pack(
            self._FMT,
            self.ack_seq,
            self.state,
            self.flags,
            self.reset_cause,
            self.steer_target_cdeg,
            self.steer_meas_cdeg,
            self.pwm_left,
            self.pwm_right,
            self.pwm_steer,
            self.uptime_ms,
            self.frames_ok,
            self.crc_errors,
            self.bad_frames,
            self.rx_overruns,
            self.timeouts,
            self.seq_gaps,
            self.pot_adc,
        )

    @classmethod
    def decode(cls, payload: bytes) -> Telemetry:
        if len(payload) != struct.calcsize(cls._FMT):
            raise LengthError(f"TELEMETRY payload of {len(payload)} bytes, expected 32", payload)
        return cls(*struct.unpack(cls._FMT, payload))


@dataclass(frozen=True)
class Nack:
    """NACK: a well-framed message the firmware refused."""

    seq: int
    type: int
    reason: int

    def encode(self) -> bytes:
        return bytes([self.seq, self.type, self.reason])

    @classmethod
    def decode(cls, payload: bytes) -> Nack:
        if len(payload) != 3:
            raise LengthError(f"NACK payload of {len(payload)} bytes, expected 3", payload)
        return cls(payload[0], payload[1], payload[2])


_DECODERS = {MsgType.PONG: Pong, MsgType.TELEMETRY: Telemetry, MsgType.NACK: Nack, MsgType.DRIVE: Drive}
_EMPTY = {MsgType.PING, MsgType.STOP, MsgType.ESTOP_RESET, MsgType.ESTOP, MsgType.GET_STATUS}


def decode_message(frame: Frame) -> Pong | Telemetry | Nack | Drive | MsgType:
    """Payload object of a frame (a bare :class:`MsgType` for payload-less commands).

    Raises
    ------
    ProtocolError
        Unknown type or a payload that does not fit it.
    """
    try:
        t = MsgType(frame.type)
    except ValueError:
        raise ProtocolError(f"unknown message type 0x{frame.type:02X}", frame.payload) from None
    if t in _EMPTY:
        if frame.payload:
            raise LengthError(f"{t.name} carries {len(frame.payload)} payload bytes", frame.payload)
        return t
    return _DECODERS[t].decode(frame.payload)
