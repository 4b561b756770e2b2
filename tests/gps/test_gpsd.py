"""Real gpsd on loopback, fed by gpsfake from a log, read through our gpsd source."""

import shutil
import subprocess
import time
from pathlib import Path

import pytest

from wheatnav.gps.fix import Fix, iso_time
from wheatnav.gps.nmeagen import walk
from wheatnav.gps.reader import read_nmea_bytes
from wheatnav.gps.sources import open_source


def _connect(spec, deadline_s):
    last = None
    while time.monotonic() < deadline_s:
        try:
            return open_source(spec)
        except OSError as exc:  # gpsd not listening yet
            last = exc
            time.sleep(0.1)
    raise AssertionError(f"gpsd never came up: {last}")


def _gpsfake_fixes(log, port, cycle_s, stop_at, timeout_s=6.0):
    gpsfake = shutil.which("gpsfake")
    if gpsfake is None:
        pytest.fail("gpsfake not installed: apt-get install gpsd gpsd-clients (Makefile APT_PACKAGES)")
    proc = subprocess.Popen([gpsfake, "-1", "-c", str(cycle_s), "-P", str(port), "-q", str(log)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    got = {}
    try:
        src = _connect(f"gpsd://127.0.0.1:{port}", time.monotonic() + 20)
        for s in src.states(timeout_s=timeout_s):
            if isinstance(s, Fix) and s.time is not None:
                got[iso_time(s.time)] = s
            if stop_at in got:
                break
        src.close()
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
    return got


def test_gpsfake_real_rtk_log_matches_our_decoding(free_port):
    """A real Trimble RTK log (10 Hz) through gpsfake + gpsd vs our own reading of the file."""
    log = Path(__file__).resolve().parents[2].parent / "shared/data/nmea/gpsd/daemon/nmea-rtk.log"
    if not log.exists():
        pytest.fail(f"real data missing: {log}")
    ours = {iso_time(s.time): s for s in read_nmea_bytes(log.read_bytes())[0] if isinstance(s, Fix)}
    last = max(ours)
    got = _gpsfake_fixes(log, free_port(), 0.01, last)
    assert len(got) >= 60, f"only {len(got)} TPV fixes from gpsd"  # gpsd skips ~1 s while syncing
    assert last in got
    # gpsd joins the stream mid-epoch: its first epoch may lack the GGA (2D from RMC alone).
    first = min(got)
    bad = [(t, g.mode, ours[t].mode) for t, g in got.items()
           if t != first and not (abs(g.lat_deg - ours[t].lat_deg) <= 1e-6 and abs(g.lon_deg - ours[t].lon_deg) <= 1e-6
                   and g.mode == ours[t].mode)]
    assert not bad, (len(got), bad[:5])


def test_gpsfake_gpsd_tpv_match_our_file_decoding(tmp_path, free_port):
    # gpsd drops the first epochs while it syncs (about one second of log): 60 epochs, check >= 30.
    data, truth = walk(60)
    log = tmp_path / "walk.log"
    log.write_bytes(data)
    ours = {iso_time(s.time): s for s in read_nmea_bytes(data)[0] if isinstance(s, Fix)}
    assert len(ours) == 60
    last = max(ours)
    # -1 single shot; -c seconds between sentences; -P own port (no clash with a system gpsd
    # on 2947); gpsfake starts a private gpsd with its own control socket.
    got = _gpsfake_fixes(log, free_port(), 0.02, last)
    assert len(got) >= 30, f"only {len(got)} TPV fixes from gpsd"
    first = min(got)  # gpsd may join mid-epoch
    for t, g in got.items():
        mine = ours[t]
        assert abs(g.lat_deg - mine.lat_deg) <= 1e-6 and abs(g.lon_deg - mine.lon_deg) <= 1e-6
        if t != first:
            assert g.mode == mine.mode == 3
            assert g.alt_m == pytest.approx(30.5)
    assert last in got  # nothing lost at the end
