"""`wheatnav imu` summaries (exact on hand-built logs, real Pixel 4 numbers, bad files in a batch)
and `wheatnav run --gyro`'s gyro wiring."""

import json
import math

import pytest

from wheatnav.cli.main import main
from wheatnav.cli.run import _Gyro
from wheatnav.imu.gnsslogger import SensorSample, format_line
from wheatnav.interfaces import Odometry

PIXEL4 = "../shared/data/nmea/phone-gnsslogger/data/unit_test/google_decimeter_2021/Pixel4_GnssLog.txt"


def flat_log(rates_dps, hz=100.0):
    out = []
    for i, r in enumerate(rates_dps):
        ns = 10**9 + round(i * 1e9 / hz)
        out.append(format_line(SensorSample("Accel", 1, ns, 0.0, 0.0, 9.81)))
        out.append(format_line(SensorSample("Gyro", 1, ns, 0.0, 0.0, math.radians(r))))
    return b"".join(out)


def test_summary_exact_on_a_hand_built_log(tmp_path, capsys):
    p = tmp_path / "a.txt"
    p.write_bytes(flat_log([1.0, 3.0] * 50) + b"Gyro,1,2,x,0,0\nAccel,1,2,0,0\nFix,gps,1\n")
    assert main(["imu", str(p), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["records"]["Gyro"] == {"count": 100, "rate_hz": pytest.approx(100.0)}
    y = s["yaw_rate"]
    assert y["samples"] == 100 and y["mean_dps"] == pytest.approx(2.0) and y["std_dps"] == pytest.approx(1.0)
    assert y["turn_deg"] == pytest.approx(2.0 * 0.99)  # trapezoid of 1,3,1,3... over 0.99 s
    assert s["bad_lines"] == 2 and s["rejected"] == {"number": 1, "fields": 1} and s["other_lines"] == {"Fix": 1}
    assert s["tilt_deg"]["z"] == pytest.approx(0.0)


def test_real_pixel4_summary(capsys):
    assert main(["imu", PIXEL4]) == 0
    line = capsys.readouterr().out
    assert "Gyro 22 (409.4 Hz)" in line and "+y up, 6.0 deg off vertical" in line and "0 bad lines" in line
    assert main(["imu", PIXEL4, "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    y = s["yaw_rate"]
    assert y["samples"] == 21 and -0.1 < y["mean_dps"] < 0.05 and 0.5 < y["std_dps"] < 1.5


def test_bad_files_one_line_each_batch_goes_on(tmp_path, capsys):
    good = tmp_path / "good.txt"
    good.write_bytes(flat_log([5.0] * 10))
    junk = tmp_path / "junk.txt"
    junk.write_bytes(b"Gyro,1,2,zz,0,0\n\x00\xff\xfe\n")
    rc = main(["imu", str(tmp_path / "missing.txt"), str(junk), str(tmp_path), str(good)])
    out, err = capsys.readouterr()
    assert rc == 1
    assert out.count("\n") == 1 and out.startswith(str(good))
    lines = err.strip().splitlines()
    assert len(lines) == 4 and "Traceback" not in err
    assert "missing.txt" in lines[0] and "junk.txt: no GnssLogger sensor records" in lines[1]
    assert "2 bad lines" in lines[1] and "is a directory" in lines[2] and "3 of 4 files failed" in lines[3]


def test_run_gyro_bad_spec_is_one_line(tmp_path, capsys):
    rc = main(["run", "--camera", "0", "--controller", "arduino:/dev/null", "--field", "20x12",
               "--gyro", str(tmp_path / "nope.txt")])
    err = capsys.readouterr().err
    assert rc == 2 and err.strip() == f"wheatnav run: error: {tmp_path / 'nope.txt'}: no such file"
    rc = main(["run", "--camera", "0", "--controller", "arduino:/dev/null", "--field", "20x12",
               "--gyro", "udp://:5000"])
    assert rc == 2 and "unknown scheme" in capsys.readouterr().err


def test_run_gyro_learns_the_bias_while_the_wheels_stand(tmp_path):
    p = tmp_path / "g.txt"
    p.write_bytes(flat_log([0.2] * 300 + [10.2] * 100))  # 3 s parked, 1 s turning; bias 0.2 deg/s
    clock = {"t": 0.0}
    g = _Gyro(str(p), lambda: clock["t"])
    still, moving = Odometry(0.0, 0.0, 0.0), Odometry(0.0, 0.5, 10.0)
    assert g.read(still).yaw_rate_dps == pytest.approx(0.2)  # first sample, nothing learnt yet
    for k in range(1, 30):  # the run loop at 10 Hz while parked
        clock["t"] = k * 0.1
        g.read(still)
    for k in range(30, 40):
        clock["t"] = k * 0.1
        s = g.read(moving, commanded_still=False)
    assert s.yaw_rate_dps == pytest.approx(10.0, abs=1e-6) and s.t_s == pytest.approx(3.9)
    assert g.samples == 40
    assert "bias +0.200 deg/s from 1 standstills" in g.summary()
    g.close()


def test_run_gyro_standing_needs_the_command_too(tmp_path):
    p = tmp_path / "g.txt"
    p.write_bytes(flat_log([0.2] * 300 + [5.0] * 10))
    clock = {"t": 0.0}
    g = _Gyro(str(p), lambda: clock["t"])
    creeping = Odometry(0.0, 0.03, 0.0)  # under STILL_MPS but commanded to move: not a standstill
    for k in range(30):
        clock["t"] = k * 0.1
        g.read(creeping, commanded_still=False)
    clock["t"] = 3.1
    g.read(creeping, commanded_still=False)
    assert g.source.bias.bias_dps == 0.0 and g.source.bias.updates == 0
    g.close()



def test_run_gyro_warns_when_the_loop_is_too_slow_for_it(tmp_path, capsys):
    p = tmp_path / "g.txt"
    p.write_bytes(flat_log([1.0] * 10))
    args = ["run", "--camera", str(tmp_path / "no_camera.avi"), "--controller", "arduino:/dev/null",
            "--field", "20x12", "--gyro", str(p)]
    assert main(args + ["--fps", "1"]) == 2  # then the missing camera ends the run
    err = capsys.readouterr().err
    assert "--gyro with --fps 1 < 2" in err and "no_camera.avi" in err
    assert main(args + ["--fps", "5"]) == 2
    assert "--gyro with --fps" not in capsys.readouterr().err
