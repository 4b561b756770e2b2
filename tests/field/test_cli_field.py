"""CLI: field tracks, field fence, gps check-gpsd, edge recording."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wheatnav.field.boundary import load_boundary
from wheatnav.field.enu import Origin, enu_to_geodetic
from wheatnav.gps.nmeagen import epoch_sentences

SHARED = Path(__file__).resolve().parents[2].parent / "shared" / "data"


def _run(*args, input=None):
    return subprocess.run([sys.executable, "-m", "wheatnav.cli.main", *args], input=input,
                          capture_output=True, timeout=120)


def test_tracks_json_one_track():
    r = _run("field", "tracks", str(SHARED / "gnss-tracks" / "wheat-harvesters-2021"), "--limit", "1",
             "--json", "--no-replay")
    assert r.returncode == 0, r.stderr
    row = json.loads(r.stdout.decode().splitlines()[0])
    assert row["track"] == "wheat_2_harvestor_3" and row["fields"] == row["label_fields"] == 4
    assert row["accuracy"] > 0.95


def test_check_gpsd_table():
    r = _run("gps", "check-gpsd", str(SHARED / "nmea" / "gpsd" / "daemon"))
    assert r.returncode == 0, r.stderr
    text = r.stdout.decode()
    overall = [ln for ln in text.splitlines() if ln.startswith("OVERALL")][0]
    assert float(overall.split()[-1].rstrip("%")) >= 98.0
    assert "sirf2.log" in text.splitlines()[-1]


def test_edge_recording_then_fence(tmp_path):
    o = Origin(33.1, 115.1)
    corners = np.array([(0, 0), (30, 0), (30, 20), (0, 20), (0, 0)], float)
    data, t = b"", 12 * 3600.0
    for a, b in zip(corners[:-1], corners[1:], strict=True):
        for s in np.linspace(0, 1, 20, endpoint=False):
            x, y = a + s * (b - a)
            lat, lon, _ = enu_to_geodetic(x, y, 0.0, o)
            data += epoch_sentences(t, float(lat), float(lon))
            t += 1
    log = tmp_path / "edge.nmea"
    log.write_bytes(data)
    out = tmp_path / "edge.geojson"
    r = _run("field", "record", "--gps", str(log), "--out", str(out), "--mark-every", "1.0")
    assert r.returncode == 0, r.stderr
    b = load_boundary(out)
    assert b.rectangle.length_m == pytest.approx(30.0, abs=0.2) and b.rectangle.width_m == pytest.approx(20.0, abs=0.2)
    inside = enu_to_geodetic(15.0, 10.0, 0.0, o)
    outside = enu_to_geodetic(15.0, 25.0, 0.0, o)
    r = _run("field", "fence", str(out), "--margin", "2", "--at", f"{inside[0]},{inside[1]}",
             "--at", f"{outside[0]},{outside[1]}", "--at", "nonsense")
    lines = r.stdout.decode().splitlines()
    assert r.returncode == 2 and b"nonsense" in r.stderr
    assert lines[0].split()[1] == "inside" and float(lines[0].split()[2]) == pytest.approx(10.0, abs=0.3)
    assert lines[1].split()[1] == "outside" and float(lines[1].split()[2]) == pytest.approx(-5.0, abs=0.3)


def test_fence_nan_position_is_one_bad_item(tmp_path):
    # "nan" parses as a float: it must be a bad item (one line, batch goes on), not a traceback
    o = Origin(33.1, 115.1)
    ring = [list(enu_to_geodetic(x, y, 0.0, o))[1::-1] for x, y in ((0, 0), (30, 0), (30, 20), (0, 20), (0, 0))]
    path = tmp_path / "b.geojson"
    path.write_text(json.dumps({"type": "Polygon", "coordinates": [[[float(a), float(b)] for a, b in ring]]}))
    inside = enu_to_geodetic(15.0, 10.0, 0.0, o)
    r = _run("field", "fence", str(path), input=f"nan,nan\n{inside[0]},{inside[1]}\n{inside[0]},nan\n".encode())
    err = r.stderr.decode()
    assert r.returncode == 2 and "Traceback" not in err
    assert err.count("is not LAT,LON in degrees") == 2 and "'nan,nan'" in err
    lines = r.stdout.decode().splitlines()
    assert len(lines) == 1 and lines[0].split()[1] == "inside"
    assert float(lines[0].split()[2]) == pytest.approx(10.0, abs=0.3)


def test_record_and_tracks_refuse_bad_numbers():
    log = SHARED / "nmea" / "gpsd" / "daemon" / "nmea-rtk.log"
    for flags, needle in ((["--average", "nan"], b"--average nan must be a finite number > 0"),
                          (["--stop-radius", "-1"], b"--stop-radius -1 must be a finite number > 0"),
                          (["--edge", "--timeout", "nan"], b"--timeout nan must be")):
        r = _run("field", "record", "--gps", str(log), "--out", "/nonexistent/x.geojson", *flags, input=b"")
        assert r.returncode == 2 and needle in r.stderr and b"Traceback" not in r.stderr, (flags, r.stderr)
    r = _run("field", "tracks", str(SHARED / "gnss-tracks" / "wheat-harvesters-2021"), "--limit", "-1")
    assert r.returncode == 2 and b"--limit -1 must be >= 1" in r.stderr
