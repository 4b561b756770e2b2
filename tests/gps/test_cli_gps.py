"""`wheatnav gps read` on no-fix and quality-0 input, and the rejected-sentence summary."""

import json
import subprocess
import sys

from wheatnav.gps.nmeagen import epoch_sentences


def test_no_fix_yet_then_fix_json_all(tmp_path):
    data = b"".join(epoch_sentences(3600 + i, 33.1, 115.1, quality=0) for i in range(3))
    data += b"$GPGGA,bad*00\r\n" + epoch_sentences(3603, 33.1, 115.1) + epoch_sentences(3604, 33.1, 115.1)
    p = tmp_path / "cold.nmea"
    p.write_bytes(data)
    r = subprocess.run([sys.executable, "-m", "wheatnav.cli.main", "gps", "read", str(p), "--json", "--all"],
                       capture_output=True, timeout=60)
    assert r.returncode == 0, r.stderr
    rows = [json.loads(x) for x in r.stdout.decode().splitlines()]
    assert [row["mode"] for row in rows] == [1, 1, 1, 3, 3]
    assert [row.get("reason") for row in rows[:3]] == ["quality_zero"] * 3
    assert rows[3]["time"] == "2021-06-05T01:00:03.000Z" and rows[3]["sats"] == 12
    err = r.stderr.decode()
    assert "2 fixes, 3 no-fix epochs" in err and "1 rejected (checksum 1)" in err


def test_without_all_only_fixes_are_printed(tmp_path):
    p = tmp_path / "x.nmea"
    p.write_bytes(epoch_sentences(10, 1.0, 2.0, quality=0) + epoch_sentences(11, 1.0, 2.0))
    r = subprocess.run([sys.executable, "-m", "wheatnav.cli.main", "gps", "read", str(p)],
                       capture_output=True, timeout=60)
    lines = r.stdout.decode().splitlines()
    assert r.returncode == 0 and len(lines) == 1 and "mode 3" in lines[0] and "1.0000000 2.0000000" in lines[0]
