"""Android GnssLogger sensor records: parsing, formatting and a stream reader.

Google's GnssLogger app (also the format of the Google Smartphone Decimeter Challenge logs)
writes one record per line, the record type first, and documents each type's columns in
``#`` header lines at the top of the file::

    # Gyro,utcTimeMillis,elapsedRealtimeNanos,GyroXRadPerSec,GyroYRadPerSec,GyroZRadPerSec
    # UncalGyro,utcTimeMillis,elapsedRealtimeNanos,UncalGyroXRadPerSec,...,DriftXRadPerSec,...
    # Accel,utcTimeMillis,elapsedRealtimeNanos,AccelXMps2,AccelYMps2,AccelZMps2
    # UncalAccel,utcTimeMillis,elapsedRealtimeNanos,UncalAccelXMps2,...,BiasXMps2,...
    # Mag,utcTimeMillis,elapsedRealtimeNanos,MagXMicroT,MagYMicroT,MagZMicroT
    # UncalMag,utcTimeMillis,elapsedRealtimeNanos,UncalMagXMicroT,...,BiasXMicroT,...
    # OrientationDeg,utcTimeMillis,elapsedRealtimeNanos,yawDeg,rollDeg,pitchDeg

Vectors are in Android's device frame (x right along the screen's short side, y up along the
long side, z out of the screen; right-handed, rotations counter-clockwise positive seen from
the axis' tip). At rest the accelerometer reads about +9.81 m/s^2 along the axis that points
up. Other record types (``Raw``, ``Fix``, ``Status``, ``NMEA``, ``Nav``, ``Agc``...) are not
sensor records: `parse_line` returns ``None`` for them.

Every error is a `SensorLogError` (a ``ValueError``) that keeps the raw bytes, like
`wheatnav.gps.nmea.NmeaError`. `SensorLogReader` never raises on data: it skips and counts.
"""

from __future__ import annotations

import math
import re
from collections import Counter
from dataclasses import dataclass, field

from wheatnav.textlog import next_eol

MAX_LINE_BYTES = 4096
"""Longest line accepted. A GnssLogger ``Raw`` record is ~300 bytes; be generous but bounded."""

_NONPRINTABLE = re.compile(rb"[^\x20-\x7e\t]")

# Column names of each sensor record type, as GnssLogger v2/v3 write them. Names are matched
# case-insensitively: the Pixel 4 log (v2.0.4.2) spells "MagXmicroT", v3 "MagXMicroT".
_VEC = {
    "Gyro": ("GyroXRadPerSec", "GyroYRadPerSec", "GyroZRadPerSec"),
    "UncalGyro": ("UncalGyroXRadPerSec", "UncalGyroYRadPerSec", "UncalGyroZRadPerSec",
                  "DriftXRadPerSec", "DriftYRadPerSec", "DriftZRadPerSec"),
    "Accel": ("AccelXMps2", "AccelYMps2", "AccelZMps2"),
    "UncalAccel": ("UncalAccelXMps2", "UncalAccelYMps2", "UncalAccelZMps2",
                   "BiasXMps2", "BiasYMps2", "BiasZMps2"),
    "Mag": ("MagXMicroT", "MagYMicroT", "MagZMicroT"),
    "UncalMag": ("UncalMagXMicroT", "UncalMagYMicroT", "UncalMagZMicroT",
                 "BiasXMicroT", "BiasYMicroT", "BiasZMicroT"),
    "OrientationDeg": ("yawDeg", "rollDeg", "pitchDeg"),
}
_TIME = ("utcTimeMillis", "elapsedRealtimeNanos")
SENSOR_KINDS = tuple(_VEC)
"""Record types this module decodes."""

DEFAULT_COLUMNS: dict[str, tuple[str, ...]] = {k: _TIME + v for k, v in _VEC.items()}
"""The data columns (after the record type) of each sensor record, in file order."""


class SensorLogError(ValueError):
    """A sensor record that cannot be used. ``raw`` keeps the offending bytes; ``reason`` is the
    short counter key a stream reader files it under."""

    reason = "format"

    def __init__(self, message: str, raw: bytes = b""):
        super().__init__(message)
        self.raw = bytes(raw)


class SensorFormatError(SensorLogError):
    """Broken line: not printable text, too long, or the wrong number of fields for its type."""


class FieldCountError(SensorFormatError):
    """A sensor record with more or fewer fields than its type has columns."""

    reason = "fields"


class SensorFieldError(SensorLogError):
    """A field of a sensor record that is not a number (``"0.1x"``, empty)."""

    reason = "number"


class NonFiniteError(SensorFieldError):
    """A field that reads ``NaN`` or ``Infinity`` (Java's float text for a broken sample)."""

    reason = "nonfinite"


@dataclass(frozen=True)
class SensorSample:
    """One 3-axis sensor record (``Gyro``, ``UncalGyro``, ``Accel``, ``UncalAccel``, ``Mag``,
    ``UncalMag``).

    Attributes
    ----------
    kind : str
        Record type.
    utc_time_ms : int
        Wall-clock time, Unix milliseconds (the phone's clock; may step).
    elapsed_realtime_ns : int
        Android's monotonic sensor timestamp, nanoseconds since boot: the clock to difference.
    x, y, z : float
        Device-frame reading: rad/s (gyro), m/s^2 (accel), microtesla (mag).
    bias : (float, float, float) or None
        The ``Drift``/``Bias`` columns of an ``Uncal*`` record (same unit), None otherwise.
    """

    kind: str
    utc_time_ms: int
    elapsed_realtime_ns: int
    x: float
    y: float
    z: float
    bias: tuple[float, float, float] | None = None

    @property
    def t_s(self) -> float:
        """``elapsed_realtime_ns`` in seconds."""
        return self.elapsed_realtime_ns * 1e-9

    @property
    def xyz(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.z)

    def calibrated(self) -> tuple[float, float, float]:
        """The reading with the phone's own bias/drift estimate removed (``Uncal*`` records:
        value - bias, as Android defines the calibrated sensor); the reading itself otherwise."""
        if self.bias is None:
            return self.xyz
        return (self.x - self.bias[0], self.y - self.bias[1], self.z - self.bias[2])


@dataclass(frozen=True)
class OrientationSample:
    """An ``OrientationDeg`` record: the phone's own fused attitude, whole degrees in practice.

    Attributes
    ----------
    utc_time_ms, elapsed_realtime_ns : int
        As in `SensorSample`.
    yaw_deg, roll_deg, pitch_deg : float
        Android's ``getOrientation`` angles, degrees.
    """

    utc_time_ms: int
    elapsed_realtime_ns: int
    yaw_deg: float
    roll_deg: float
    pitch_deg: float

    kind = "OrientationDeg"

    @property
    def t_s(self) -> float:
        return self.elapsed_realtime_ns * 1e-9


Record = SensorSample | OrientationSample


@dataclass(frozen=True)
class Layout:
    """Where each column of one record type sits: ``index[name]`` = field position after the type.

    Built from the defaults or from a file's ``#`` header line (`layout_from_header`), so a
    logger version that adds or reorders columns still parses.
    """

    kind: str
    width: int
    index: tuple[int, ...]  # positions of DEFAULT_COLUMNS[kind], in that order

    @classmethod
    def default(cls, kind: str) -> Layout:
        n = len(DEFAULT_COLUMNS[kind])
        return cls(kind, n, tuple(range(n)))


DEFAULT_LAYOUTS: dict[str, Layout] = {k: Layout.default(k) for k in SENSOR_KINDS}


def layout_from_header(line: bytes | str) -> Layout | None:
    """The layout a ``# <Kind>,<col>,...`` header line declares, or None.

    None when the line is no header of a sensor type, or lacks one of the columns this module
    needs (then the defaults stay in force).
    """
    if isinstance(line, bytes):
        line = line.decode("latin-1")
    text = line.strip()
    if not text.startswith("#"):
        return None
    parts = [p.strip() for p in text[1:].split(",")]
    kind = parts[0] if parts else ""
    if kind not in DEFAULT_COLUMNS:
        return None
    cols = [p.lower() for p in parts[1:]]
    try:
        index = tuple(cols.index(name.lower()) for name in DEFAULT_COLUMNS[kind])
    except ValueError:
        return None
    return Layout(kind, len(cols), index)


def _int(text: str, name: str, raw: bytes) -> int:
    try:
        return int(text)
    except ValueError:
        pass
    # Some writers print integral times as floats ("1589494244844.0"): accept exact integers only.
    try:
        v = float(text)
    except ValueError:
        raise SensorFieldError(f"{name} {text[:20]!r} is not an integer", raw) from None
    if not math.isfinite(v):
        raise NonFiniteError(f"{name} is {text[:20]!r}", raw)
    if v != int(v):
        raise SensorFieldError(f"{name} {text[:20]!r} is not an integer", raw)
    return int(v)


def _float(text: str, name: str, raw: bytes) -> float:
    try:
        v = float(text)
    except ValueError:
        raise SensorFieldError(f"{name} {text[:20]!r} is not a number", raw) from None
    if not math.isfinite(v):
        raise NonFiniteError(f"{name} is {text[:20]!r}", raw)
    return v


def record_kind(raw: bytes | str) -> str:
    """The record type of a line (text before the first comma), ``"#"`` for comments, ``""`` for
    blank lines."""
    if isinstance(raw, str):
        raw = raw.encode("latin-1", "replace")
    line = raw.strip()
    if not line:
        return ""
    if line[:1] == b"#":
        return "#"
    return line.split(b",", 1)[0].decode("latin-1")


def parse_line(raw: bytes | str, layouts: dict[str, Layout] | None = None) -> Record | None:
    """Decode one GnssLogger line.

    Parameters
    ----------
    raw : bytes or str
        One line, with or without its line end.
    layouts : dict of str to Layout, optional
        Column layouts by record type (from the file's header lines); `DEFAULT_LAYOUTS` where
        a type is missing.

    Returns
    -------
    SensorSample, OrientationSample or None
        None for blank lines, ``#`` comments and record types that are not sensor records.

    Raises
    ------
    SensorFormatError
        Non-printable bytes, a line longer than `MAX_LINE_BYTES`, or (`FieldCountError`) the
        wrong number of fields for the record type.
    SensorFieldError
        A field that is not a number; `NonFiniteError` for NaN / infinite values.
    """
    if isinstance(raw, str):
        raw = raw.encode("latin-1", "replace")
    line = raw.rstrip(b"\r\n")
    if len(line) > MAX_LINE_BYTES:
        raise SensorFormatError(f"line longer than {MAX_LINE_BYTES} bytes", line[:80])
    if _NONPRINTABLE.search(line):
        raise SensorFormatError("line holds non-printable bytes", line)
    text = line.decode("ascii").strip()
    if not text or text.startswith("#"):
        return None
    parts = [p.strip() for p in text.split(",")]
    kind = parts[0]
    if kind not in DEFAULT_COLUMNS:
        return None
    layout = (layouts or DEFAULT_LAYOUTS).get(kind) or DEFAULT_LAYOUTS[kind]
    fields = parts[1:]
    # A trailing comma (some writers end every line with one) is an empty last field, not data.
    if len(fields) == layout.width + 1 and fields[-1] == "":
        fields = fields[:-1]
    if len(fields) != layout.width:
        raise FieldCountError(
            f"{kind} record has {len(fields)} fields, expected {layout.width}", line)
    names = DEFAULT_COLUMNS[kind]
    vals = [fields[i] for i in layout.index]
    utc = _int(vals[0], names[0], line)
    elapsed = _int(vals[1], names[1], line)
    nums = [_float(v, n, line) for v, n in zip(vals[2:], names[2:], strict=True)]
    if kind == "OrientationDeg":
        return OrientationSample(utc, elapsed, nums[0], nums[1], nums[2])
    bias = (nums[3], nums[4], nums[5]) if len(nums) == 6 else None
    return SensorSample(kind, utc, elapsed, nums[0], nums[1], nums[2], bias)


def format_line(record: Record) -> bytes:
    """The GnssLogger line (with ``\\n``) for a record; inverse of `parse_line`.

    Floats are written with Python's shortest round-trip ``repr``, so ``parse_line`` gives the
    same values back exactly.
    """
    if isinstance(record, OrientationSample):
        nums: tuple[float, ...] = (record.yaw_deg, record.roll_deg, record.pitch_deg)
        kind = "OrientationDeg"
    else:
        kind = record.kind
        if kind not in DEFAULT_COLUMNS or kind == "OrientationDeg":
            raise ValueError(f"sensor record kind {kind!r} is not one of {SENSOR_KINDS}")
        nums = record.xyz + (record.bias or ())
        if len(nums) != len(DEFAULT_COLUMNS[kind]) - 2:
            raise ValueError(f"{kind} record needs {'a' if kind.startswith('Uncal') else 'no'} bias")
    for v in nums:
        if not math.isfinite(v):
            raise ValueError(f"{kind} record value {v!r} is not finite")
    fields = [kind, str(int(record.utc_time_ms)), str(int(record.elapsed_realtime_ns))]
    fields += [repr(float(v)) for v in nums]
    return (",".join(fields) + "\n").encode("ascii")


@dataclass
class SensorLogStats:
    """What a `SensorLogReader` saw.

    Attributes
    ----------
    records : Counter
        Decoded sensor records by type.
    other : Counter
        Lines of other record types (``Raw``, ``Fix``, ``NMEA``...) by type: skipped.
    comments : int
        ``#`` lines (headers among them).
    rejected : Counter
        Bad lines by reason: ``fields`` (wrong field count), ``number`` (junk number),
        ``nonfinite`` (NaN/Infinity), ``format`` (non-printable bytes), ``overflow`` (no line
        end for over `MAX_LINE_BYTES`).
    samples : list of (reason, message, raw bytes)
        The first few rejected lines, for diagnostics.
    """

    records: Counter = field(default_factory=Counter)
    other: Counter = field(default_factory=Counter)
    comments: int = 0
    rejected: Counter = field(default_factory=Counter)
    samples: list = field(default_factory=list)

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    def reject(self, reason: str, message: str, raw: bytes, keep: int) -> None:
        self.rejected[reason] += 1
        if len(self.samples) < keep:
            self.samples.append((reason, message, bytes(raw[:120])))


class SensorLogReader:
    """Incremental GnssLogger reader: bytes in, sensor records out. Never raises on data.

    Header lines (``# Gyro,utcTimeMillis,...``) update the column layout of their type; bad
    lines are skipped and counted in ``stats.rejected``.

    Parameters
    ----------
    keep_samples : int
        How many rejected lines to keep in ``stats.samples``.
    """

    def __init__(self, keep_samples: int = 20):
        self.keep_samples = keep_samples
        self.stats = SensorLogStats()
        self.layouts: dict[str, Layout] = dict(DEFAULT_LAYOUTS)
        self._buf = bytearray()
        self._skipping = False  # inside an over-long line: drop until its end

    def feed(self, data: bytes) -> list[Record]:
        """Add bytes; returns the records their complete lines hold."""
        self._buf += data
        out: list[Record] = []
        start = 0
        buf = self._buf
        while True:
            cut = next_eol(buf, start)
            if cut < 0:
                break
            line = bytes(buf[start:cut])
            start = cut + 1
            if self._skipping:
                self._skipping = False
                continue
            self._line(line, out)
        del buf[:start]
        if len(buf) > MAX_LINE_BYTES and not self._skipping:
            self.stats.reject("overflow", f"no line end within {MAX_LINE_BYTES} bytes",
                              bytes(buf[:80]), self.keep_samples)
            self._skipping = True
        if self._skipping:
            buf.clear()
        return out

    def finish(self) -> list[Record]:
        """End of data: decode what is left without a line end (a truncated last line)."""
        out: list[Record] = []
        if self._buf and not self._skipping:
            self._line(bytes(self._buf), out)
        self._buf.clear()
        self._skipping = False
        return out

    def _line(self, line: bytes, out: list[Record]) -> None:
        stats = self.stats
        line = line.rstrip(b"\r").strip(b" \t\x00")
        if not line:
            return
        if line[:1] == b"#":
            stats.comments += 1
            layout = layout_from_header(line)
            if layout is not None:
                self.layouts[layout.kind] = layout
            return
        try:
            record = parse_line(line, self.layouts)
        except SensorLogError as exc:
            stats.reject(exc.reason, str(exc), line, self.keep_samples)
            return
        if record is None:
            stats.other[record_kind(line) or "(empty)"] += 1
            return
        stats.records[record.kind] += 1
        out.append(record)


def read_sensor_bytes(data: bytes, chunk: int = 65536) -> tuple[list[Record], SensorLogStats]:
    """All sensor records of a whole log (bytes) and the reader's statistics."""
    reader = SensorLogReader()
    records: list[Record] = []
    for i in range(0, len(data), chunk):
        records.extend(reader.feed(data[i : i + chunk]))
    records.extend(reader.finish())
    return records, reader.stats
