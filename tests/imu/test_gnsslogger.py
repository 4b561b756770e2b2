"""GnssLogger sensor lines: exact parses, errors keeping the raw bytes, round trips, the stream reader."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wheatnav.imu import gnsslogger as gl
from wheatnav.imu.gnsslogger import (
    FieldCountError,
    NonFiniteError,
    OrientationSample,
    SensorFieldError,
    SensorFormatError,
    SensorLogError,
    SensorLogReader,
    SensorSample,
    format_line,
    layout_from_header,
    parse_line,
    read_sensor_bytes,
)

# Lines as the Pixel 4 (GnssLogger v2.0.4.2) and Pixel 7 (v3.0.6.4) write them.
GYRO = b"Gyro,1589494244866,19637961858449,-0.0027686008,-0.006197959,-6.7132956E-4"
UNCAL_GYRO = (b"UncalGyro,1699400576750,16118836475732,-0.06261369,-0.09315695,0.036651913,"
              b"-0.0020643917,-0.0038384064,-0.0013324362")
ACCEL = b"Accel,1589494244845,19637940404074,0.17786033,10.1592455,1.0529282"
ORIENT = b"OrientationDeg,1699400576750,16118836475732,245.0,0.0,-2.0"


def test_gyro_line_exact_values():
    r = parse_line(GYRO + b"\r\n")
    assert r == SensorSample("Gyro", 1589494244866, 19637961858449, -0.0027686008, -0.006197959, -6.7132956e-4)
    assert r.t_s == pytest.approx(19637.961858449, abs=1e-9)
    assert r.calibrated() == r.xyz


def test_uncal_gyro_keeps_drift_and_calibrates():
    r = parse_line(UNCAL_GYRO)
    assert r.kind == "UncalGyro" and r.bias == (-0.0020643917, -0.0038384064, -0.0013324362)
    cx, cy, cz = r.calibrated()
    assert cx == pytest.approx(-0.06261369 + 0.0020643917, abs=1e-15)
    assert cz == pytest.approx(0.036651913 + 0.0013324362, abs=1e-15)


def test_orientation_and_accel():
    assert parse_line(ORIENT) == OrientationSample(1699400576750, 16118836475732, 245.0, 0.0, -2.0)
    a = parse_line(ACCEL.decode())  # str accepted too
    assert a.kind == "Accel" and a.xyz == (0.17786033, 10.1592455, 1.0529282)


@pytest.mark.parametrize("line", [
    b"", b"   ", b"# Gyro,utcTimeMillis,elapsedRealtimeNanos,GyroXRadPerSec", b"#",
    b"Raw,1589494244997,19638100000000,18,0.0,-1273476396523813498",
    b"Fix,gps,37.42,-122.07,5.1,0.0,3.9,0.0,1589494245000",
    b"NMEA,$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47,1699400577561",
    b"Status,1589494245000,30,0,1,5,1575420030,29.0,188.0,25.0,1,1,1",
    b"Nav,1,257,1,-1,3,-117,-121", b","])
def test_other_records_are_none_not_errors(line):
    assert parse_line(line) is None


@pytest.mark.parametrize("line, cls, reason", [
    (b"Gyro,1589494244866,19637961858449,-0.0027686008,-0.006197959", FieldCountError, "fields"),
    (GYRO + b",0.1,0.2", FieldCountError, "fields"),
    (b"UncalGyro,1,2,0.1,0.2,0.3", FieldCountError, "fields"),
    (b"Gyro,1589494244866,19637961858449,-0.00276x6008,-0.006197959,0.0", SensorFieldError, "number"),
    (b"Gyro,1589494244866,,-0.0027686008,-0.006197959,0.0", SensorFieldError, "number"),
    (b"Gyro,1589494244866.5,19637961858449,0.1,0.2,0.3", SensorFieldError, "number"),
    (b"Gyro,1589494244866,19637961858449,NaN,-0.006197959,0.0", NonFiniteError, "nonfinite"),
    (b"Accel,1589494244866,19637961858449,0.1,Infinity,9.8", NonFiniteError, "nonfinite"),
    (b"Accel,1589494244866,19637961858449,0.1,-inf,9.8", NonFiniteError, "nonfinite"),
    (b"Gyro,1589494244866,19637961858449,0.1,0.2\x00\xff,0.3", SensorFormatError, "format"),
    (b"Gyro," + b"1" * 5000, SensorFormatError, "format"),
])
def test_errors_are_value_errors_that_keep_the_raw_bytes(line, cls, reason):
    with pytest.raises(cls) as ei:
        parse_line(line + b"\n")
    exc = ei.value
    assert isinstance(exc, SensorLogError) and isinstance(exc, ValueError)
    assert exc.reason == reason
    assert exc.raw and line.startswith(exc.raw[:80])


def test_float_written_integral_times_and_trailing_comma():
    r = parse_line(b"Gyro,1589494244866.0,19637961858449,0.1,0.2,0.3,")
    assert r.utc_time_ms == 1589494244866 and r.z == 0.3


def test_header_reorders_columns():
    header = b"# Gyro,elapsedRealtimeNanos,GyroZRadPerSec,GyroYRadPerSec,GyroXRadPerSec,utcTimeMillis,Extra"
    lay = layout_from_header(header)
    assert lay is not None and lay.width == 6
    r = parse_line(b"Gyro,200,0.3,0.2,0.1,1000,junk-not-read", {"Gyro": lay})
    assert r == SensorSample("Gyro", 1000, 200, 0.1, 0.2, 0.3)
    assert layout_from_header(b"# Gyro,utcTimeMillis,elapsedRealtimeNanos") is None  # lacks columns
    assert layout_from_header(b"# Raw,utcTimeMillis,TimeNanos") is None
    # The Pixel 4's v2 header spells MagXmicroT: names match case-insensitively.
    assert layout_from_header(b"# Mag,utcTimeMillis,elapsedRealtimeNanos,MagXmicroT,MagYmicroT,MagZmicroT") \
        == gl.DEFAULT_LAYOUTS["Mag"]


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
ints = st.integers(min_value=-(2**62), max_value=2**62)


@settings(max_examples=200, deadline=None)
@given(kind=st.sampled_from(gl.SENSOR_KINDS), utc=ints, ns=ints, v=st.lists(finite, min_size=6, max_size=6))
def test_round_trip_any_record(kind, utc, ns, v):
    if kind == "OrientationDeg":
        rec = OrientationSample(utc, ns, v[0], v[1], v[2])
    else:
        bias = tuple(v[3:]) if kind.startswith("Uncal") else None
        rec = SensorSample(kind, utc, ns, v[0], v[1], v[2], bias)
    line = format_line(rec)
    assert line.endswith(b"\n") and line.count(b"\n") == 1
    assert parse_line(line) == rec


def test_round_trip_real_lines():
    for line in (GYRO, UNCAL_GYRO, ACCEL, ORIENT):
        rec = parse_line(line)
        assert parse_line(format_line(rec)) == rec


def test_format_refuses_bad_records():
    with pytest.raises(ValueError, match="not finite"):
        format_line(SensorSample("Gyro", 1, 2, math.nan, 0.0, 0.0))
    with pytest.raises(ValueError, match="needs a bias"):
        format_line(SensorSample("UncalGyro", 1, 2, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="kind"):
        format_line(SensorSample("Baro", 1, 2, 0.0, 0.0, 0.0))


LOG = b"\n".join([
    b"# Header Description:", b"#", GYRO, ACCEL, b"Raw,1,2,3", b"Fix,gps,1,2",
    b"Gyro,1,2,0.1",  # fields
    b"Gyro,1,2,0.1,zz,0.3",  # number
    b"Accel,1,2,NaN,0.0,9.8",  # nonfinite
    b"Gyro,1,2,\xff\xfe,0,0",  # format
    UNCAL_GYRO + b"\r", ORIENT, b"", b",",
]) + b"\n"


def test_reader_skips_and_counts_each_kind_of_bad_line():
    records, stats = read_sensor_bytes(LOG)
    assert [r.kind for r in records] == ["Gyro", "Accel", "UncalGyro", "OrientationDeg"]
    assert dict(stats.rejected) == {"fields": 1, "number": 1, "nonfinite": 1, "format": 1}
    assert stats.rejected_total == 4
    assert dict(stats.other) == {"Raw": 1, "Fix": 1, "(empty)": 1}
    assert stats.comments == 2
    assert stats.samples[0][0] == "fields" and stats.samples[0][2] == b"Gyro,1,2,0.1"


@settings(max_examples=60, deadline=None)
@given(cuts=st.lists(st.integers(min_value=0, max_value=len(LOG)), max_size=8))
def test_reader_is_independent_of_chunking(cuts):
    want, want_stats = read_sensor_bytes(LOG)
    r = SensorLogReader()
    got = []
    prev = 0
    for c in sorted(cuts) + [len(LOG)]:
        got += r.feed(LOG[prev:c])
        prev = c
    got += r.finish()
    assert got == want and r.stats.rejected == want_stats.rejected


def test_truncated_last_line_and_runaway_line():
    r = SensorLogReader()
    out = r.feed(b"X" * 5000)  # no line end: dropped, counted once, buffer bounded
    out += r.feed(b"Y" * 5000 + b"\n" + GYRO)
    assert len(r._buf) <= gl.MAX_LINE_BYTES and r.stats.rejected["overflow"] == 1
    out += r.finish()
    assert [x.kind for x in out] == ["Gyro"]


def test_line_ends_lf_crlf_and_bare_cr():
    for eol in (b"\n", b"\r\n", b"\r"):
        records, stats = read_sensor_bytes(eol.join([GYRO, ACCEL, ORIENT]) + eol)
        assert [r.kind for r in records] == ["Gyro", "Accel", "OrientationDeg"] and not stats.rejected


def test_reader_uses_header_layouts():
    data = b"# Accel,elapsedRealtimeNanos,utcTimeMillis,AccelXMps2,AccelYMps2,AccelZMps2\nAccel,5,7,0,0,9.5\n"
    (rec,), _ = read_sensor_bytes(data)
    assert (rec.utc_time_ms, rec.elapsed_realtime_ns, rec.z) == (7, 5, 9.5)


@settings(max_examples=150, deadline=None)
@given(data=st.binary(max_size=3000))
def test_reader_never_raises_on_any_bytes(data):
    """Junk of any kind is skipped and counted; a good line after it still parses."""
    r = SensorLogReader()
    out = r.feed(data)
    out += r.feed(b"\n" + GYRO + b"\n")
    out += r.finish()
    assert out and out[-1] == parse_line(GYRO)
    assert all(isinstance(x, SensorSample | OrientationSample) for x in out)
