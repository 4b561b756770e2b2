"""Real third-party logs in ../shared/data/nmea: no crash, no hang; gpsd agreement; counted rejects."""

import time
from pathlib import Path

import pytest

from wheatnav.gps.fix import Fix
from wheatnav.gps.gpsdcheck import check_dir, compare_file
from wheatnav.gps.reader import read_nmea_bytes

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "nmea"
GPSD = DATA / "gpsd" / "daemon"


def _require_data():
    if not GPSD.is_dir():
        pytest.fail(f"real data missing at {DATA} (CI has it beside the clone)")


def test_every_log_parses_without_crash_or_hang():
    _require_data()
    files = [p for p in DATA.rglob("*") if p.is_file() and p.suffix in (".log", ".nmea", ".txt")]
    assert len(files) > 160
    for p in files:
        t0 = time.monotonic()
        read_nmea_bytes(p.read_bytes())
        assert time.monotonic() - t0 < 5.0, p


def test_match_gpsd_tpv_overall_and_per_file():
    _require_data()
    results = check_dir(GPSD)
    in_scope = [r for r in results if not r.binary and r.gpsd_fixes]
    total = sum(r.gpsd_fixes for r in in_scope)
    matched = sum(r.matched for r in in_scope)
    assert total > 2500
    assert matched / total >= 0.99, f"{matched}/{total}"
    # Files that matter for this project (RTK, phones, u-blox, Quectel) match exactly.
    by_name = {r.name: r for r in results}
    for name in ("nmea-rtk.log", "ublox-zed-f9p-nmea.log", "ublox-neo-m9n-nmea.log", "quectel-eg25-g.log",
                 "quectel-l76k-nmea.log", "telit-he910.log", "nmea-fuzzy-cases.log", "rst39.log",
                 "bundg_zeus_9.log", "garmin25lp.log", "sl869.log", "humminbird-M37.log"):
        assert by_name[name].rate == 1.0, (name, by_name[name].mismatches[:2])
    excluded = sorted(r.name for r in results if r.binary)
    assert {"sirf2.log", "greis-raw-2m.log", "ublox-zed-f9p-rtk.log"} <= set(excluded)
    assert "nmea-rtk.log" not in excluded


def test_malformed_sentences_rejected_and_counted():
    _require_data()
    expect = {"firefly-II.log": 23, "gpsdf.log": 46, "com-1289.log": 1}  # NMEA_CATALOG.tsv bad_checksum
    for name, n in expect.items():
        _, stats = read_nmea_bytes((GPSD / name).read_bytes())
        assert stats.rejected["checksum"] == n, name
    pg = DATA / "pynmeagps" / "tests"
    _, bad = read_nmea_bytes((pg / "pygpsdata-nmeabadck.log").read_bytes())
    assert bad.rejected["checksum"] == 2
    _, foo = read_nmea_bytes((pg / "pygpsdata-nmeafoo2.log").read_bytes())
    assert foo.rejected["field"] == 1
    phone = DATA / "phone-gnsslogger" / "data" / "unit_test" / "nmea"
    _, wrong = read_nmea_bytes((phone / "nmea_w_wrong_checksum.nmea").read_bytes())
    _, right = read_nmea_bytes((phone / "nmea_w_correct_checksum.nmea").read_bytes())
    _, none = read_nmea_bytes((phone / "nmea_no_checksum.nmea").read_bytes())
    assert (wrong.rejected["checksum"], right.rejected_total, none.no_checksum) == (2, 0, 4)


def test_fuzzy_cases_file_gives_all_fixes():
    _require_data()
    r = compare_file(GPSD / "nmea-fuzzy-cases.log")
    assert (r.gpsd_fixes, r.matched) == (14, 14)


def test_android_gnsslogger_file():
    _require_data()
    states, stats = read_nmea_bytes((DATA / "phone-gnsslogger/data/unit_test/android/nmea/pixel6.nmea").read_bytes())
    fixes = [s for s in states if isinstance(s, Fix)]
    assert len(fixes) == 48 and stats.rejected_total == 0
    assert fixes[0].time.isoformat() == "2023-11-07T23:42:57+00:00"
    assert abs(fixes[0].lat_deg - (37 + 25.590397 / 60)) < 1e-9


def test_checksum_counts_agree_with_catalog():
    """NMEA_CATALOG.tsv counts bad and missing checksums per file; we agree on most files.

    Known, explained differences: binary logs (we count resynced junk, not bad NMEA), and
    lines like st-teseo-liv4f's ``$$GNGSA...`` that we read as a valid sentence after a
    stray ``$``.
    """
    _require_data()
    import csv

    agree, rows = 0, list(csv.DictReader(open(DATA / "gpsd" / "NMEA_CATALOG.tsv"), delimiter="\t"))
    for r in rows:
        _, st = read_nmea_bytes((GPSD / r["file"]).read_bytes())
        agree += st.rejected["checksum"] == int(r["bad_checksum"]) and st.no_checksum == int(r["no_checksum"])
    assert len(rows) == 132 and agree >= 105, agree
