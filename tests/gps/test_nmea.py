"""NMEA framing, checksum, decoding and encoding."""

import datetime as dt

import pytest

from wheatnav.gps import nmea

GGA = b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47"


def test_checksum_known_value():
    assert nmea.checksum(GGA[1:-3]) == 0x47


def test_parse_gga_fields_exact():
    s = nmea.parse_sentence(GGA + b"\r\n")
    assert (s.talker, s.kind, s.has_checksum) == ("GP", "GGA", True)
    g = nmea.decode(s)
    assert g.time_s == 12 * 3600 + 35 * 60 + 19
    assert g.lat_deg == pytest.approx(48 + 7.038 / 60, abs=1e-12)
    assert g.lon_deg == pytest.approx(11 + 31.0 / 60, abs=1e-12)
    assert (g.quality, g.satellites, g.hdop, g.alt_m, g.geoid_sep_m) == (1, 8, 0.9, 545.4, 46.9)


@pytest.mark.parametrize("talker", ["GP", "GN", "GL", "GA", "BD", "GB", "QZ", "GI"])
def test_every_talker_round_trips(talker):
    fields = ["092750.000", "5321.6802", "N", "00630.3372", "W", "1", "8", "1.03", "61.7", "M", "55.2", "M", "", ""]
    raw = nmea.encode_sentence(talker, "GGA", fields)
    s = nmea.parse_sentence(raw)
    assert (s.talker, s.kind, list(s.fields)) == (talker, "GGA", fields)
    assert nmea.decode(s).lon_deg == pytest.approx(-(6 + 30.3372 / 60), abs=1e-12)


def test_encode_decode_position_round_trip_sub_millimetre():
    for lat, lon in [(33.102072, 115.114294), (-45.877567167, 170.500111333), (0.0, -0.000001), (89.99, -179.99)]:
        f = nmea.format_latlon(lat, lon, digits=7)
        s = nmea.parse_sentence(nmea.encode_sentence("GN", "GGA", ["000000", *f, "1", "10", "1.0", "1.0", "M", "", "M", "", ""]))
        g = nmea.decode(s)
        assert abs(g.lat_deg - lat) < 1e-9 and abs(g.lon_deg - lon) < 1e-9


def test_bad_checksum_keeps_raw_bytes():
    bad = GGA[:-2] + b"48"
    with pytest.raises(nmea.ChecksumError) as info:
        nmea.parse_sentence(bad)
    assert info.value.raw == bad
    assert isinstance(info.value, nmea.NmeaError) and isinstance(info.value, ValueError)


def test_missing_checksum_policy():
    body = GGA[:-3]
    assert nmea.parse_sentence(body).has_checksum is False
    with pytest.raises(nmea.ChecksumError):
        nmea.parse_sentence(body, require_checksum=True)


def _ck(body: bytes) -> bytes:
    return b"$" + body + b"*%02X" % nmea.checksum(body)


@pytest.mark.parametrize("raw", [b"GPGGA,1,2*00", b"$", b"$GP\x01GGA*00", _ck(b"G"), _ck(b"gpgga,1"),
                                 _ck(b"GPGGA,1$GPRMC"), b"$" + b"A" * 2000])
def test_format_errors(raw):
    with pytest.raises(nmea.FormatError):
        nmea.parse_sentence(raw)


def test_field_error_on_junk_number_keeps_raw():
    raw = nmea.encode_sentence("GP", "GGA", ["123519", "48O7.038", "N", "01131.000", "E", "1", "08", "0.9", "545.4", "M", "", "M", "", ""])
    s = nmea.parse_sentence(raw)
    with pytest.raises(nmea.FieldError) as info:
        nmea.decode(s)
    assert b"48O7.038" in info.value.raw


def test_rmc_date_speed_magvar():
    s = nmea.parse_sentence(b"$GPRMC,225446,A,4916.45,N,12311.12,W,000.5,054.7,191194,020.3,E*68")
    r = nmea.decode(s)
    assert r.date == dt.date(1994, 11, 19) and r.status == "A"
    assert r.speed_knots == 0.5 and r.track_deg == 54.7 and r.magvar_deg == 20.3


def test_gsa_standard_nmea41_and_24_prn_layouts():
    std = nmea.decode(nmea.parse_sentence(b"$GPGSA,A,3,04,05,,09,12,,,24,,,,,2.5,1.3,2.1*39"))
    assert (std.fix_type, std.prns, std.pdop, std.hdop, std.vdop) == (3, (4, 5, 9, 12, 24), 2.5, 1.3, 2.1)
    v41 = nmea.decode(nmea.parse_sentence(nmea.encode_sentence(
        "GN", "GSA", ["A", "3", "14", "23", "", "", "", "", "", "", "", "", "", "", "1.18", "0.66", "0.98", "1"])))
    assert (v41.prns, v41.pdop, v41.hdop, v41.vdop) == ((14, 23), 1.18, 0.66, 0.98)
    wide = nmea.decode(nmea.parse_sentence(nmea.encode_sentence(
        "GP", "GSA", ["A", "3", *(["01"] + [""] * 23), "3.0", "2.0", "1.0"])))
    assert (wide.pdop, wide.hdop, wide.vdop) == (3.0, 2.0, 1.0)


def test_gst_and_vtg():
    g = nmea.decode(nmea.parse_sentence(b"$GPGST,172814.0,0.006,0.023,0.020,273.6,0.023,0.020,0.031*6A"))
    assert (g.lat_err_m, g.lon_err_m, g.alt_err_m) == (0.023, 0.020, 0.031)
    v = nmea.decode(nmea.parse_sentence(b"$GPVTG,054.7,T,034.4,M,005.5,N,010.2,K*48"))
    assert (v.track_true_deg, v.speed_knots, v.speed_kmh) == (54.7, 5.5, 10.2)


def test_unsupported_and_proprietary_decode_to_none():
    assert nmea.decode(nmea.parse_sentence(_ck(b"GPGSV,1,1,01,01,40,083,46"))) is None
    p = nmea.parse_sentence(_ck(b"PGRME,15.0,M,45.0,M,25.0,M"))
    assert p.talker == "P" and nmea.decode(p) is None
