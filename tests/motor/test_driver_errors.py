"""Bad input to the host driver: clear one-line messages, NOT_CONNECTED, never a hang."""

from __future__ import annotations

import os
import threading
import time

import pytest
import serial

from wheatnav.interfaces import ActuatorState, DriveCommand
from wheatnav.motor import open_actuator, parse_spec
from wheatnav.motor.arduino import ArduinoActuator


def assert_not_connected(act, pattern: str, max_s: float):
    t0 = time.monotonic()
    assert act.state() == ActuatorState.NOT_CONNECTED
    assert act.last_error is not None and "\n" not in act.last_error
    assert pattern in act.last_error, act.last_error
    act.send(DriveCommand(steering_deg=3.0, speed_mps=0.5))  # never raises, never blocks
    assert act.odometry() is None
    act.close()
    assert time.monotonic() - t0 < max_s


def test_missing_port():
    t0 = time.monotonic()
    act = open_actuator("arduino:/dev/does-not-exist-ttyUSB9")
    assert time.monotonic() - t0 < 1.0
    assert_not_connected(act, "cannot open serial port /dev/does-not-exist-ttyUSB9: no such device", 3.0)
    assert act.last_error.startswith("arduino:/dev/does-not-exist-ttyUSB9: ")


def test_not_a_serial_device(tmp_path):
    f = tmp_path / "notes.txt"
    f.write_text("hello")
    assert_not_connected(open_actuator(f"arduino:{f}"), "not a serial device", 3.0)
    assert_not_connected(open_actuator(f"arduino:{tmp_path}"), "is a directory", 3.0)


def test_busy_port(sim):
    holder = serial.Serial(sim.pty, 115200, exclusive=True)
    try:
        act = ArduinoActuator(sim.pty)
        assert_not_connected(act, "busy", 3.0)
    finally:
        holder.close()


class FakeDevice:
    """The far end of a pty that speaks something else (or nothing)."""

    def __init__(self, chatter: bytes | None):
        self.master, slave = os.openpty()
        self.path = os.ttyname(slave)
        self._slave = slave
        self._stop = threading.Event()
        self._chatter = chatter
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.is_set():
            if self._chatter:
                try:
                    os.write(self.master, self._chatter)
                except OSError:
                    return
            time.sleep(0.05)

    def close(self):
        self._stop.set()
        self._thread.join()
        os.close(self.master)
        os.close(self._slave)


@pytest.mark.parametrize(
    ("chatter", "pattern"),
    [
        (b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47\r\n", "wrong protocol"),
        (b"\xa5\x5a\x03\x01\x82abc\x00\x00", "wrong protocol"),  # our sync, bad CRC
        (None, "no answer"),
    ],
)
def test_device_with_the_wrong_protocol(chatter, pattern):
    dev = FakeDevice(chatter)
    try:
        t0 = time.monotonic()
        act = ArduinoActuator(dev.path, handshake_s=0.8)
        assert time.monotonic() - t0 < 3.0
        assert_not_connected(act, pattern, 3.0)
    finally:
        dev.close()


def test_firmware_version_mismatch(sim):
    """The real firmware (1.0.0) against a host that needs 2.x."""
    act = ArduinoActuator(sim.pty, expected_major=2, handshake_s=1.0)
    assert_not_connected(act, "firmware version mismatch: controller runs firmware 1.0.0", 3.0)
    # nothing moved while the host kept trying
    assert sim.status()["lduty"] == 0


def test_bad_specs():
    for spec, pattern in [
        ("ardiuno:/dev/ttyUSB0", "unknown kind"),
        ("arduino:", "missing serial port"),
        ("arduino:/dev/ttyUSB0?baud=fast", "not a int"),
        ("arduino:/dev/ttyUSB0?bauds=9600", "unknown option 'bauds'"),
        ("arduino:/dev/ttyUSB0?baud=-5", "must be positive"),
        ("/dev/ttyUSB0", "expected arduino:PORT"),
        ("sim", "simulated vehicle"),
    ]:
        with pytest.raises(ValueError, match=pattern):
            open_actuator(spec)
    assert parse_spec("arduino:/dev/ttyACM0?baud=57600") == ("arduino", "/dev/ttyACM0", {"baud": 57600})
    assert parse_spec("mavlink:udpout:127.0.0.1:14550?target=2") == (
        "mavlink",
        "udpout:127.0.0.1:14550",
        {"target": 2},
    )


def test_device_vanishing_mid_run(make_sim):
    """USB cable pulled: the pty disappears under the driver."""
    sim = make_sim("servo")
    act = ArduinoActuator(sim.pty, reconnect_s=0.2)
    try:
        act.send(DriveCommand(steering_deg=0.0, speed_mps=0.3))
        assert act.state() != ActuatorState.NOT_CONNECTED, act.last_error
        sim.proc.kill()
        sim.proc.wait()
        t0 = time.monotonic()
        while act.state() != ActuatorState.NOT_CONNECTED and time.monotonic() - t0 < 3:
            time.sleep(0.02)
        assert act.state() == ActuatorState.NOT_CONNECTED
        assert time.monotonic() - t0 < 1.5
        time.sleep(0.5)  # let it try to reconnect to the vanished port
        assert act.last_error and "\n" not in act.last_error
        assert act.last_error.startswith(f"arduino:{sim.pty}: ")
        print(act.last_error)
        act.send(DriveCommand(steering_deg=1.0, speed_mps=0.1))
    finally:
        t0 = time.monotonic()
        act.close()
        assert time.monotonic() - t0 < 2.5
