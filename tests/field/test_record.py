"""Boundary recording: interactive marks, stops, edge mode; CLI record/show."""

import subprocess
import sys

import numpy as np
import pytest

from wheatnav.field.boundary import BoundaryError, load_boundary
from wheatnav.field.enu import Origin, enu_to_geodetic
from wheatnav.field.record import BoundaryRecorder
from wheatnav.gps.fix import Fix
from wheatnav.gps.nmeagen import epoch_sentences

ORIGIN = Origin(33.1, 115.1)
CORNERS = np.array([(0.0, 0.0), (-40.0, 0.0), (-40.0, 25.0), (0.0, 25.0)])  # 40 x 25 m, walked clockwise


def _fix(x, y):
    lat, lon, _ = enu_to_geodetic(x, y, 0.0, ORIGIN)
    return Fix(time=None, lat_deg=float(lat), lon_deg=float(lon), mode=3)


def _walk_with_stops(rng, stop_s=10, noise=0.3):
    """(t, x, y) at 1 Hz: stand at each corner, walk to the next."""
    out, t = [], 0.0
    for i, c in enumerate(CORNERS):
        for _ in range(stop_s):
            out.append((t, *(c + rng.normal(0, noise, 2))))
            t += 1
        nxt = CORNERS[(i + 1) % 4]
        for s in np.linspace(0, 1, 30)[1:-1]:
            out.append((t, *(c + s * (nxt - c) + rng.normal(0, noise, 2))))
            t += 1
    return out


def test_interactive_marks_average_fixes():
    rng = np.random.default_rng(0)
    rec = BoundaryRecorder(average_s=5.0)
    marks = 0
    for t, x, y in _walk_with_stops(rng):
        rec.add_fix(_fix(x, y), t)
        if t in (8.0, 46.0, 84.0, 122.0):  # Enter pressed near the end of each stop
            rec.mark_corner(t)
            marks += 1
    b = rec.boundary("corners")
    assert marks == 4 and len(rec.corners) == 4 and rec.corners[0].n_fixes == 6
    assert b.rectangle.length_m == pytest.approx(40.0, abs=0.5)
    assert b.rectangle.width_m == pytest.approx(25.0, abs=0.5)
    assert b.area_m2 == pytest.approx(1000.0, rel=0.03)


def test_mark_before_first_fix_uses_following_fixes():
    rec = BoundaryRecorder(average_s=3.0)
    assert rec.mark_corner(0.0) is None
    for t in range(5):
        rec.add_fix(_fix(1.0, 2.0), float(t))
    assert len(rec.corners) == 1 and rec.corners[0].x_m == pytest.approx(0.0, abs=1e-6)


def test_corners_from_stops_and_edge_mode():
    rng = np.random.default_rng(1)
    rec = BoundaryRecorder(stop_s=8.0, stop_radius_m=1.5, every_m=2.0)
    for t, x, y in _walk_with_stops(rng):
        rec.add_fix(_fix(x, y), t)
    corners = rec.corners_from_stops()
    assert len(corners) == 4
    b = rec.boundary("corners")
    assert b.rectangle.length_m == pytest.approx(40.0, abs=0.4) and b.rectangle.width_m == pytest.approx(25.0, abs=0.4)
    e = rec.boundary("edge")
    assert e.rectangle.length_m == pytest.approx(40.0, abs=1.0) and e.rectangle.width_m == pytest.approx(25.0, abs=1.0)


def test_not_enough_corners_and_no_fix():
    rec = BoundaryRecorder()
    with pytest.raises(BoundaryError, match="no GPS fix"):
        rec.boundary()
    rec.add_fix(_fix(0, 0), 0.0)
    rec.mark_corner(0.0)
    with pytest.raises(BoundaryError, match="1 corners marked"):
        rec.boundary()


def _nmea_walk(tmp_path):
    rng = np.random.default_rng(2)
    data = b""
    for t, x, y in _walk_with_stops(rng, stop_s=10, noise=0.1):
        lat, lon, _ = enu_to_geodetic(x, y, 0.0, ORIGIN)
        data += epoch_sentences(12 * 3600 + t, float(lat), float(lon))
    p = tmp_path / "walk.nmea"
    p.write_bytes(data)
    return p


def test_cli_record_from_stops_then_show(tmp_path):
    log = _nmea_walk(tmp_path)
    out = tmp_path / "field.geojson"
    r = subprocess.run([sys.executable, "-m", "wheatnav.cli.main", "field", "record", "--gps", str(log),
                        "--out", str(out), "--corners-from-stops"], capture_output=True, timeout=60)
    assert r.returncode == 0, r.stderr
    b = load_boundary(out)
    assert b.area_m2 == pytest.approx(1000.0, rel=0.03)
    png = tmp_path / "f.png"
    s = subprocess.run([sys.executable, "-m", "wheatnav.cli.main", "field", "show", str(out), "--png", str(png)],
                       capture_output=True, timeout=60)
    assert s.returncode == 0, s.stderr
    text = s.stdout.decode()
    assert "area: " in text and "#" in text
    length = float(text.split("rectangle: ")[1].split(" m")[0])
    assert length == pytest.approx(40.0, abs=0.6)
    import cv2

    img = cv2.imread(str(png))
    assert img.shape == (800, 800, 3) and (img < 200).any()


def test_cli_record_interactive_enter_marks(tmp_path):
    # Quitting without marking: a clear one-line error, no file written.
    log = _nmea_walk(tmp_path)
    out = tmp_path / "f.geojson"
    r = subprocess.run([sys.executable, "-m", "wheatnav.cli.main", "field", "record", "--gps", str(log),
                        "--out", str(out), "--shape", "polygon"], input=b"q\n", capture_output=True, timeout=60)
    err = r.stderr.decode().splitlines()
    assert r.returncode == 2 and err[-1].startswith("wheatnav field: error:")
    assert ("corners marked" in err[-1] or "no GPS fix" in err[-1]) and not out.exists()


def test_cli_show_corrupt_file(tmp_path):
    p = tmp_path / "bad.geojson"
    p.write_text('{"type": "Feature", ')
    r = subprocess.run([sys.executable, "-m", "wheatnav.cli.main", "field", "show", str(p)],
                       capture_output=True, timeout=60)
    err = r.stderr.decode()
    assert r.returncode == 2 and "not valid JSON" in err and len(err.strip().splitlines()) == 1


def test_cli_record_interactive_enter_over_live_tcp(tmp_path):
    """A receiver streaming over TCP; the user presses Enter at each corner."""
    import socket
    import time

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    port = srv.getsockname()[1]
    out = tmp_path / "live.geojson"
    proc = subprocess.Popen([sys.executable, "-m", "wheatnav.cli.main", "field", "record", "--gps",
                             f"tcp://127.0.0.1:{port}", "--out", str(out), "--average", "0.4"],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    srv.settimeout(20)
    conn, _ = srv.accept()
    rng = np.random.default_rng(5)
    t_gps = 12 * 3600.0
    try:
        for corner in CORNERS:
            t_end = time.monotonic() + 0.8
            while time.monotonic() < t_end:
                x, y = corner + rng.normal(0, 0.05, 2)
                lat, lon, _ = enu_to_geodetic(x, y, 0.0, ORIGIN)
                conn.sendall(epoch_sentences(t_gps, float(lat), float(lon)))
                t_gps += 0.1
                time.sleep(0.05)
            proc.stdin.write(b"\n")  # Enter: mark this corner
            proc.stdin.flush()
            time.sleep(0.1)
        proc.stdin.write(b"q\n")
        proc.stdin.flush()
        _, err = proc.communicate(timeout=30)
    finally:
        conn.close()
        srv.close()
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert err.count(b"corner ") == 4
    b = load_boundary(out)
    assert b.rectangle.length_m == pytest.approx(40.0, abs=0.3)
    assert b.rectangle.width_m == pytest.approx(25.0, abs=0.3)
