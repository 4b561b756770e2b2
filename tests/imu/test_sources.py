"""YawRateSource implementations: log replay (own timing or sample by sample) and live TCP with
reconnection, against real sockets served from a thread in the test."""

import math
import socket
import threading
import time

import pytest

from wheatnav.imu.gnsslogger import SensorSample, format_line
from wheatnav.imu.sources import (
    LinkState,
    LogYawRateSource,
    TcpYawRateSource,
    ZeroRateSource,
    _Mean,
    open_yaw_source,
)
from wheatnav.interfaces import YawRate, YawRateSource

PIXEL4 = "../shared/data/nmea/phone-gnsslogger/data/unit_test/google_decimeter_2021/Pixel4_GnssLog.txt"


def lines(rates_dps, hz=100.0, t0_ns=5 * 10**9):
    """Flat phone (z up): one Accel + one Gyro line per sample."""
    out = []
    for i, r in enumerate(rates_dps):
        ns = t0_ns + round(i * 1e9 / hz)
        out.append(format_line(SensorSample("Accel", 1, ns, 0.0, 0.0, 9.81)))
        out.append(format_line(SensorSample("Gyro", 1, ns, 0.0, 0.0, math.radians(r))))
    return b"".join(out)


class Clock:
    """A settable clock (the caller's time, seconds)."""

    def __init__(self, t=100.0):
        self.t = t

    def __call__(self):
        return self.t


def test_mean_is_the_trapezoid_over_the_interval():
    m = _Mean()
    m.add(YawRate(0.0, 0.0))
    assert m.take() == YawRate(0.0, 0.0)
    assert m.take() is None  # nothing new
    m.add(YawRate(0.1, 10.0))
    m.add(YawRate(0.2, 10.0))
    m.add(YawRate(0.2, 99.0))  # same time again: ignored
    got = m.take()
    assert got.t_s == 0.2 and got.yaw_rate_dps == pytest.approx(7.5)  # (0.5 + 1) deg over 0.2 s
    m.add(YawRate(0.3, 20.0))
    assert m.take().yaw_rate_dps == pytest.approx(15.0)
    m.add(YawRate(5.0, 30.0))  # after a 4.7 s gap: not bridged
    m.add(YawRate(5.1, 30.0))
    assert m.take().yaw_rate_dps == pytest.approx(30.0) and m.gaps == 1


def test_log_replay_sample_by_sample(tmp_path):
    p = tmp_path / "log.txt"
    p.write_bytes(b"# Gyro,utcTimeMillis,elapsedRealtimeNanos,GyroXRadPerSec,GyroYRadPerSec,GyroZRadPerSec\n"
                  + lines([1.0, 2.0, 3.0]) + b"Gyro,1,2,junk,0,0\nRaw,1,2\n")
    src = LogYawRateSource(p, t0_s=10.0)
    assert isinstance(src, YawRateSource)
    got = []
    while (s := src.read()) is not None:
        got.append(s)
    assert [round(s.t_s, 9) for s in got] == [10.0, 10.01, 10.02]
    assert [s.yaw_rate_dps for s in got] == pytest.approx([1.0, 2.0, 3.0], abs=1e-12)
    assert src.finished and src.stats.rejected == {"number": 1} and src.stats.other == {"Raw": 1}
    src.close()


def test_log_replay_at_its_own_timing(tmp_path):
    p = tmp_path / "log.txt"
    p.write_bytes(lines([10.0] * 50 + [20.0] * 50))  # 1 s at 100 Hz
    clock = Clock(100.0)
    src = LogYawRateSource(p, realtime=True, clock=clock)
    first = src.read()
    assert first == YawRate(100.0, 10.0) and src.read() is None  # log time 0 only
    clock.t = 100.25
    s = src.read()
    assert s.t_s == pytest.approx(100.25) and s.yaw_rate_dps == pytest.approx(10.0)
    clock.t = 101.5  # past the end: the rest, time-weighted
    s = src.read()
    assert s.t_s == pytest.approx(100.99)
    # 0.25..0.49 at 10, 0.49..0.50 ramp, 0.50..0.99 at 20: (2.4 + 0.15 + 9.8) / 0.74 s
    assert s.yaw_rate_dps == pytest.approx((0.24 * 10 + 0.01 * 15 + 0.49 * 20) / 0.74)
    assert src.read() is None and src.finished


def test_log_replay_real_pixel4():
    src = LogYawRateSource(PIXEL4)
    got = []
    while (s := src.read()) is not None:
        got.append(s)
    assert len(got) == 21 and got[0].t_s == 0.0
    assert got[-1].t_s == pytest.approx(0.0488, abs=1e-3)  # 410 Hz
    assert src.stats.records["Gyro"] == 22 and src.stats.rejected_total == 0


def test_open_yaw_source_specs(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such file"):
        open_yaw_source(str(tmp_path / "missing.txt"))
    with pytest.raises(ValueError, match="unknown scheme"):
        open_yaw_source("udp://:5000")
    with pytest.raises(ValueError, match="needs a port"):
        open_yaw_source("tcp://127.0.0.1")
    with pytest.raises(ValueError, match="empty"):
        open_yaw_source("")
    p = tmp_path / "log.txt"
    p.write_bytes(lines([1.0]))
    assert isinstance(open_yaw_source(str(p)), LogYawRateSource)
    src = open_yaw_source("tcp://127.0.0.1:9")
    assert isinstance(src, TcpYawRateSource)
    src.close()


class PhoneServer(threading.Thread):
    """A phone app serving sensor lines: each connection gets the next script of chunks, then closes."""

    def __init__(self, scripts):
        super().__init__(daemon=True)
        self.srv = socket.socket()
        self.srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.srv.bind(("127.0.0.1", 0))
        self.srv.listen(1)
        self.port = self.srv.getsockname()[1]
        self.scripts = list(scripts)
        self.release = threading.Event()

    def run(self):
        for i, chunks in enumerate(self.scripts):
            conn, _ = self.srv.accept()
            with conn:
                for c in chunks:
                    conn.sendall(c)
                    time.sleep(0.01)
                if i == 0:
                    self.release.wait(5.0)  # hold the first connection until the test says
        self.srv.close()


def poll(src, want, timeout_s=5.0):
    got = []
    deadline = time.monotonic() + timeout_s
    while len(got) < want and time.monotonic() < deadline:
        s = src.read()
        if s is None:
            time.sleep(0.005)
        else:
            got.append(s)
    return got


def test_tcp_client_reads_reconnects_and_reports_the_link():
    data = lines([10.0] * 20)
    # The first connection splits lines across sends and holds a bad line; the second is clean.
    first = [data[:37], data[37:500], b"Gyro,1,2,NaN,0,0\n", data[500:]]
    srv = PhoneServer([first, [lines([-5.0] * 10, t0_ns=9 * 10**9)]])
    srv.start()
    src = TcpYawRateSource("127.0.0.1", srv.port, retry_s=0.05)
    t = time.monotonic()
    assert src.read() is None  # connecting, never blocks
    assert time.monotonic() - t < 0.05
    got = poll(src, 2)
    assert src.link is LinkState.UP and src.connects == 1
    got += poll(src, 20, timeout_s=0.5)  # the rest, as means over the reads
    assert all(s.yaw_rate_dps == pytest.approx(10.0) for s in got)
    assert src.stats.rejected == {"nonfinite": 1}
    srv.release.set()  # the phone app closes the first connection
    deadline = time.monotonic() + 5.0
    while src.link is LinkState.UP and time.monotonic() < deadline:
        src.read()
        time.sleep(0.005)
    assert src.link is LinkState.DOWN and src.error == "closed by the phone"
    got2 = poll(src, 1)
    assert src.connects == 2 and got2 and got2[-1].yaw_rate_dps == pytest.approx(-5.0)
    srv.join(5.0)
    src.close()


def test_tcp_refused_is_a_link_state_not_an_exception():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there now
    src = TcpYawRateSource("127.0.0.1", port, retry_s=10.0)
    deadline = time.monotonic() + 2.0
    while src.link is not LinkState.DOWN and time.monotonic() < deadline:
        assert src.read() is None
        time.sleep(0.005)
    assert src.link is LinkState.DOWN and "refused" in src.error
    assert src.read() is None and src.link is LinkState.DOWN  # waits retry_s before retrying
    src.close()


def test_tcp_listen_mode_phone_connects_and_clock_is_mapped():
    clock = Clock(1000.0)
    src = TcpYawRateSource("", 0, clock=clock)
    assert src.port > 0 and src.read() is None and src.link is LinkState.CONNECTING
    phone = socket.create_connection(("127.0.0.1", src.port))
    # Phone clock 5 s since boot; arrival on our clock 1000 s: the offset is 995 s.
    phone.sendall(lines([4.0] * 5))  # 5.00 .. 5.04 s
    got = poll(src, 1)
    assert src.link is LinkState.UP
    got += poll(src, 5, timeout_s=0.3)
    # The newest sample is taken to have arrived without delay; the batch keeps its spacing.
    assert got[-1].t_s == pytest.approx(1000.0) and got[-1].yaw_rate_dps == pytest.approx(4.0)
    clock.t = 1000.5  # a later, slower packet does not move the offset (min delay wins)
    phone.sendall(lines([4.0], t0_ns=5_100_000_000))
    got = poll(src, 1)
    assert got[-1].t_s == pytest.approx(1000.06, abs=1e-3)
    phone.close()
    deadline = time.monotonic() + 2.0
    while src.link is LinkState.UP and time.monotonic() < deadline:
        src.read()
        time.sleep(0.005)
    assert src.link is LinkState.DOWN and src.error == "closed by the phone"
    src.close()


def test_zero_rate_source_removes_the_standstill_bias(tmp_path):
    p = tmp_path / "log.txt"
    p.write_bytes(lines([0.1] * 300 + [10.1] * 100))  # 3 s parked, then a 10 deg/s turn; bias 0.1
    src = ZeroRateSource(LogYawRateSource(p))
    src.set_stationary(True)
    for _ in range(300):
        src.read()
    src.set_stationary(False)
    turn = [src.read() for _ in range(100)]
    assert src.bias.bias_dps == pytest.approx(0.1, abs=1e-9)
    assert all(s.yaw_rate_dps == pytest.approx(10.0, abs=1e-9) for s in turn)
    assert src.read() is None
