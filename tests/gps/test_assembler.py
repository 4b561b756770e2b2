"""Epoch assembly: fixes, modes, no-fix states, time jumps, stale fixes."""

import datetime as dt

import pytest

from wheatnav.gps import nmea
from wheatnav.gps.fix import Fix, FixMonitor, NoFix, NoFixReason
from wheatnav.gps.reader import NmeaStream, read_nmea_bytes


def gga(t, q=1, alt="545.4", lat="4807.038", lon="01131.000", talker="GP", sats="08"):
    return nmea.encode_sentence(talker, "GGA", [t, lat, "N", lon, "E", str(q), sats, "0.9", alt, "M", "46.9", "M", "", ""])


def rmc(t, status="A", date="191194", lat="4807.038", lon="01131.000"):
    return nmea.encode_sentence("GP", "RMC", [t, status, lat, "N", lon, "E", "010.0", "090.0", date, "", ""])


def gsa(mode):
    return nmea.encode_sentence("GP", "GSA", ["A", str(mode), "04", "05", "09", "", "", "", "", "", "", "", "", "", "2.5", "1.3", "2.1"])


def gst(t):
    return nmea.encode_sentence("GP", "GST", [t, "0.5", "1.2", "0.8", "30.0", "0.6", "0.4", "1.1"])


def test_one_fix_per_epoch_with_time_and_mode():
    data = rmc("123519") + gga("123519") + gsa(3) + rmc("123520") + gga("123520") + gsa(3)
    states, stats = read_nmea_bytes(data)
    assert [type(s) for s in states] == [Fix, Fix]
    f = states[0]
    assert f.time == dt.datetime(1994, 11, 19, 12, 35, 19, tzinfo=dt.UTC)
    assert (f.mode, f.quality, f.satellites, f.hdop, f.alt_m) == (3, 1, 8, 0.9, 545.4)
    assert f.speed_mps == pytest.approx(10.0 * 1852 / 3600)
    assert stats.decoded == 6 and stats.rejected_total == 0


def test_gga_without_altitude_is_2d_and_rmc_only_is_2d():
    states, _ = read_nmea_bytes(rmc("000001") + gga("000001", alt="") + rmc("000002"))
    # gpsd: an RMC-only cycle is 3D once a GGA said more than 3 satellites are used.
    assert [s.mode for s in states] == [2, 3]
    assert states[0].alt_m is None
    states, _ = read_nmea_bytes(rmc("000001") + rmc("000002"))
    assert [s.mode for s in states] == [2, 2]


def test_first_fix_gga_with_3_satellites_and_gsa_2_stays_2d_like_gpsd():
    # garmin25lp/sl869 in gpsd's regression logs: the first fix after acquisition has a
    # GGA altitude but only 3 satellites and a "GSA 2": gpsd reports 2D; the next cycle
    # is 3D because the previous cycle gave an altitude. A GGA with under 3 satellites
    # is no fix.
    data = (rmc("000001") + gga("000001", sats="03") + gsa(2)
            + rmc("000002") + gga("000002", sats="03") + gsa(2)
            + rmc("000003") + gga("000003", sats="02"))
    states, _ = read_nmea_bytes(data)
    assert [(s.time.second, s.mode) for s in states] == [(1, 2), (2, 3), (3, 1)]


def test_quality_zero_is_a_no_fix_state_not_an_exception():
    states, _ = read_nmea_bytes(rmc("000001", status="V") + gga("000001", q=0) + gsa(1))
    assert len(states) == 1 and isinstance(states[0], NoFix)
    assert states[0].reason is NoFixReason.QUALITY_ZERO and states[0].mode == 1


def test_gsa_2d_after_gga_altitude_reports_3d_like_gpsd():
    states, _ = read_nmea_bytes(rmc("000001") + gga("000001") + gsa(2))
    assert states[0].mode == 3


def test_repeated_gga_time_latches_no_fix():
    # Receivers that lost lock keep repeating the last GGA: gpsd says no fix.
    states, _ = read_nmea_bytes(rmc("000001") + gga("000001") + rmc("000002") + gga("000001") + rmc("000003"))
    assert isinstance(states[0], Fix)
    assert any(isinstance(s, NoFix) for s in states[1:])


def test_gga_only_stream_has_no_date_so_no_time():
    states, _ = read_nmea_bytes(gga("000001") + gga("000002"))
    assert all(isinstance(s, Fix) and s.time is None for s in states)


def test_gst_error_estimates_attach_to_their_epoch():
    states, _ = read_nmea_bytes(rmc("000001") + gga("000001") + gst("000001") + rmc("000002"))
    f = states[0]
    assert (f.std_lat_m, f.std_lon_m, f.std_alt_m) == (0.6, 0.4, 1.1)
    assert f.eph_m == pytest.approx(2 * (0.6**2 + 0.4**2) ** 0.5)
    assert f.horizontal_sigma_m() == pytest.approx((0.6**2 + 0.4**2) ** 0.5 / 2**0.5)
    assert states[1].std_lat_m is None


def test_time_jump_backwards_and_gap_are_flagged():
    data = rmc("120000") + rmc("120001") + rmc("110000") + rmc("110100")
    states, _ = read_nmea_bytes(data)
    assert [s.time_jump_s for s in states] == [0.0, 0.0, -3601.0, 60.0]
    mon = FixMonitor(max_age_s=3.0)
    mon.update(states[2], now_s=10.0)
    assert mon.state(10.5).reason is NoFixReason.TIME_JUMP


def test_midnight_rollover_of_gga_after_rmc_date():
    states, _ = read_nmea_bytes(rmc("235959", date="311299") + gga("235959") + gga("000000") + gga("000001"))
    assert [s.time.isoformat() for s in states] == [
        "1999-12-31T23:59:59+00:00", "2000-01-01T00:00:00+00:00", "2000-01-01T00:00:01+00:00"]


def test_stale_fix_and_no_fix_yet():
    mon = FixMonitor(max_age_s=2.0)
    assert mon.state(0.0).reason is NoFixReason.NO_DATA
    fix = Fix(time=None, lat_deg=1.0, lon_deg=2.0, mode=3)
    mon.update(fix, now_s=100.0)
    assert mon.state(101.9) is fix
    s = mon.state(102.5)
    assert s.reason is NoFixReason.STALE and s.age_s == pytest.approx(2.5)


def test_stream_feed_split_anywhere_gives_the_same_fixes():
    data = (rmc("123519") + gga("123519") + gsa(3) + gst("123519")) * 3 + rmc("123600")
    whole, _ = read_nmea_bytes(data)
    for cut in range(1, len(data), 7):
        s = NmeaStream()
        out = s.feed(data[:cut]) + s.feed(data[cut:]) + s.finish()
        assert out == whole


def test_fix_rejects_mode_1_and_bad_positions():
    with pytest.raises(ValueError, match="mode"):
        Fix(time=None, lat_deg=0.0, lon_deg=0.0, mode=1)
    with pytest.raises(ValueError, match="out of range"):
        Fix(time=None, lat_deg=91.0, lon_deg=0.0)


def test_cycle_end_learnt_then_fix_reported_without_waiting_for_next_epoch():
    s = NmeaStream()
    # First two epochs teach the assembler that GGA ends a cycle (as gpsd learns it).
    assert s.feed(rmc("000001") + gga("000001")) == []
    first = s.feed(rmc("000002"))
    assert [f.time.second for f in first] == [1]
    at_gga = s.feed(gga("000002"))  # GGA now ends the cycle: epoch 2 reported at once
    assert [(f.time.second, f.mode) for f in at_gga] == [(2, 3)]
    now = s.feed(rmc("000003") + gga("000003"))
    assert [f.time.second for f in now] == [3]
    assert s.finish() == []  # nothing new after the cycle end: no duplicate


def test_report_window_after_cycle_end_like_gpsd():
    s = NmeaStream()
    s.feed(rmc("000001") + gga("000001", alt="", sats="03") + rmc("000002")
           + gga("000002", alt="", sats="03"))  # GGA ends cycles
    # GGA (2D, no altitude) reports; the GSA right after it extends the report (now 3D).
    out = s.feed(rmc("000003") + gga("000003", alt="", sats="03") + gsa(3))
    assert [(f.time.second, f.mode) for f in out] == [(3, 2), (3, 3)]
    # A timed sentence closes the window: what comes after it in the same second
    # (here a GSA saying 2D) is not reported, as in gpsd.
    out = s.feed(rmc("000004") + gga("000004") + rmc("000004") + gsa(2)) + s.finish()
    assert [(f.time.second, f.mode) for f in out] == [(4, 3)]


def gll(t, lat, lon="01131.000"):
    return nmea.encode_sentence("GP", "GLL", [lat, "N", lon, "E", t, "A", "A"])


def test_gll_opening_a_cycle_does_not_make_an_ender_like_gpsd():
    # gpsd flags GLL as a cycle-continuation sentence: when a GLL carries a new time
    # (a receiver that stamps GLL with the next second) it opens the cycle but does not
    # tag the sentence before it (GGA) as a cycle ender. The report for that second is
    # the GLL's; the same-second RMC/GGA after it are not reported.
    s = NmeaStream()
    out = s.feed(rmc("000001", lat="4807.000") + gga("000001", lat="4807.001") + gll("000001", "4807.002")
                 + rmc("000002", lat="4807.010") + gga("000002", lat="4807.011") + gll("000002", "4807.012"))
    # GLL ends cycles (learnt when RMC 2 opened cycle 2): second 2 reported at its GLL.
    assert [(f.time.second, round(f.lat_deg * 60 - 48 * 60, 3)) for f in out] == [(1, 7.002), (2, 7.012)]
    # Receiver now stamps GLL one second ahead.
    out = s.feed(rmc("000003", lat="4807.020") + gga("000003", lat="4807.021") + gll("000004", "4807.022")
                 + rmc("000004", lat="4807.030") + gga("000004", lat="4807.031") + gll("000005", "4807.032"))
    out += s.finish()
    got = [(f.time.second, round(f.lat_deg * 60 - 48 * 60, 3)) for f in out]
    # Second 3 (never closed by its GLL) comes out when GLL 4 closes it; seconds 4 and 5
    # are reported once each, at the GLL that opened them: GGA never became an ender
    # (it would have re-reported second 4 with the GGA's 7.031).
    assert got == [(3, 7.021), (4, 7.022), (5, 7.032)], got
