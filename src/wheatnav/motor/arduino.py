"""Host driver for the wheatnav Arduino motor controller (pyserial).

:class:`ArduinoActuator` implements :class:`wheatnav.interfaces.Actuator`. A background
thread owns the serial port: it opens it (exclusively), checks the firmware with a PING,
re-sends the latest drive command every ``heartbeat_s`` (the firmware stops the motors
after 250 ms without one), decodes telemetry, and reconnects after any failure. Failures
never raise out of :meth:`send` / :meth:`state`: the state becomes ``NOT_CONNECTED`` and
:attr:`ArduinoActuator.last_error` holds one line saying why.
"""

from __future__ import annotations

import errno
import math
import threading
import time
from dataclasses import dataclass

from wheatnav.interfaces import STOP, ActuatorState, DriveCommand, Odometry
from wheatnav.motor import protocol as p

FIRMWARE_MAJOR = 1  # host speaks to firmware 1.x
MIN_COMMAND_INTERVAL_S = 0.02  # 50 commands/s at most (+ as many telemetry replies)


def command_is_finite(cmd: DriveCommand) -> bool:
    """Whether a command's speed and steering angle are finite numbers (a NaN or inf from a
    faulty computation must stop the platform, not be clamped to full speed / full lock)."""
    try:
        return math.isfinite(float(cmd.speed_mps)) and math.isfinite(float(cmd.steering_deg))
    except (TypeError, ValueError):
        return False


@dataclass(frozen=True)
class FirmwareInfo:
    """What the firmware said in its PONG, plus the measured PING round trip (seconds)."""

    version: str
    protocol_version: int
    steering: str  # "servo" or "dc"
    max_speed_mps: float
    steer_max_deg: float
    timeout_s: float
    round_trip_s: float


class ArduinoActuator:
    """Drive the Arduino motor controller over a serial port.

    Parameters
    ----------
    port : str
        Serial device, e.g. ``/dev/ttyUSB0`` (or a pty of the simavr test harness).
    baud : int
        Line rate, bits/s (the firmware's build default is 115200).
    heartbeat_s : float
        Interval at which the latest command is re-sent, seconds (< firmware timeout).
    handshake_s : float
        How long to wait for the PONG after opening the port, seconds. Opening the port of
        a real Uno/Nano resets it (DTR) and its bootloader takes about 1.5 s.
    link_timeout_s : float
        No telemetry for this long -> the link counts as lost and is reopened, seconds.
    reconnect_s : float
        Pause between connection attempts, seconds.
    expected_major : int
        Firmware major version this host accepts.
    wait : bool
        Block in the constructor until the first connection attempt has succeeded or
        failed (bounded by about ``handshake_s``).
    """

    def __init__(
        self,
        port: str,
        baud: int = 115200,
        *,
        heartbeat_s: float = 0.1,
        handshake_s: float = 2.5,
        link_timeout_s: float = 0.6,
        reconnect_s: float = 1.0,
        expected_major: int = FIRMWARE_MAJOR,
        wait: bool = True,
        name: str | None = None,
    ):
        if baud <= 0:
            raise ValueError(f"baud {baud} must be positive")
        if not 0 < heartbeat_s < 0.25:
            raise ValueError(f"heartbeat_s {heartbeat_s} must be in (0, 0.25) s")
        self.port = port
        self.baud = int(baud)
        self.name = name or f"arduino:{port}"
        self.heartbeat_s = heartbeat_s
        self.handshake_s = handshake_s
        self.link_timeout_s = link_timeout_s
        self.reconnect_s = reconnect_s
        self.expected_major = expected_major
        self.last_error: str | None = None
        self.info: FirmwareInfo | None = None
        self.connects = 0
        self.reboots = 0  # controller reboots seen while connected
        self.reader_stats = p.StreamStats()
        self._lock = threading.Condition()
        self._write_lock = threading.Lock()
        self._serial = None
        self._connected = False
        self._attempted = False
        self._telemetry: p.Telemetry | None = None
        self._telemetry_t = 0.0
        self._replies: dict[int, object] = {}
        self._pong: p.Pong | None = None
        self._pong_count = 0
        self._seq = 0
        self._command: DriveCommand | None = None  # None: nothing commanded yet (READY, motors off)
        self._command_dirty = False
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"wheatnav-motor {port}", daemon=True)
        self._thread.start()
        if wait:
            with self._lock:
                self._lock.wait_for(lambda: self._attempted, timeout=handshake_s + 2.0)

    # ---- Actuator protocol ----

    def send(self, command: DriveCommand) -> None:
        """Queue a drive command; the link thread sends it at once and then as heartbeat."""
        with self._lock:
            self._command = command
            self._command_dirty = True
        self._wake.set()

    def state(self) -> ActuatorState:
        with self._lock:
            t = self._telemetry
            fresh = self._connected and t is not None and time.monotonic() - self._telemetry_t < self.link_timeout_s
            cmd = self._command
            if not fresh and self._connected and self.last_error is None:
                self.last_error = f"{self.name}: no telemetry for {self.link_timeout_s:g} s"
        if not fresh:
            return ActuatorState.NOT_CONNECTED
        if t.state == p.ControllerState.ESTOP:
            return ActuatorState.ESTOP
        if t.state == p.ControllerState.FAULT:
            return ActuatorState.FAULT
        if t.state == p.ControllerState.RUNNING:
            return ActuatorState.READY
        # STOPPED: the firmware stopped on its own (timeout) or was told to
        if t.flags & p.TelemetryFlag.TIMEOUT or (cmd is not None and cmd.stop):
            return ActuatorState.STOPPED
        return ActuatorState.READY

    def odometry(self) -> Odometry | None:
        """Steering measured by the controller; speed estimated from the applied PWM.

        The rear motors run open loop (no encoders): speed = mean PWM / 255 x the
        firmware's full-PWM speed.
        """
        with self._lock:
            t, ts, info = self._telemetry, self._telemetry_t, self.info
        if t is None or info is None:
            return None
        pwm = 0.5 * (t.pwm_left + t.pwm_right)
        return Odometry(t_s=ts, speed_mps=pwm / 255.0 * info.max_speed_mps, steering_deg=t.steer_meas_cdeg / 100.0)

    def close(self) -> None:
        """Stop the motors (STOP frame), end the link thread and release the port."""
        if self._stop.is_set():
            return
        with self._lock:
            self._command = STOP
            self._command_dirty = True
            connected = self._connected
        if connected:
            self._request(p.MsgType.STOP, timeout_s=0.3)
        self._stop.set()
        self._wake.set()
        self._thread.join(timeout=2.0)

    # ---- extras used by the CLI and tests ----

    def telemetry(self) -> p.Telemetry | None:
        """Latest telemetry frame (None before the first one)."""
        with self._lock:
            return self._telemetry

    def wait_connected(self, timeout_s: float) -> bool:
        with self._lock:
            return self._lock.wait_for(lambda: self._connected, timeout=timeout_s)

    def ping(self, timeout_s: float = 0.5) -> FirmwareInfo | None:
        """PING round trip; None when not connected or no answer."""
        if not self._connected:
            return None
        with self._lock:
            count = self._pong_count
        t0 = time.monotonic()
        if self._write(p.MsgType.PING) is None:
            return None
        with self._lock:
            ok = self._lock.wait_for(lambda: self._pong_count != count or not self._connected, timeout=timeout_s)
            pong = self._pong
        if not ok or pong is None or self._pong_count == count:
            return None
        return self._info_from(pong, time.monotonic() - t0)

    def estop(self) -> p.Telemetry | p.Nack | None:
        """Latch the emergency stop from the host."""
        return self._request(p.MsgType.ESTOP)

    def estop_reset(self) -> p.Telemetry | p.Nack | None:
        """Ask the firmware to release a latched e-stop / fault.

        Returns the reply: a Telemetry (check its state) or a Nack (e-stop input still
        pressed), None without link.
        """
        with self._lock:
            # the reset must not be followed by a stale drive heartbeat
            self._command = None
            self._command_dirty = False
        return self._request(p.MsgType.ESTOP_RESET)

    def request_status(self) -> p.Telemetry | None:
        reply = self._request(p.MsgType.GET_STATUS)
        return reply if isinstance(reply, p.Telemetry) else None

    # ---- internals ----

    def _next_seq(self) -> int:
        self._seq = (self._seq + 1) & 0xFF
        return self._seq

    def _write(self, msg_type: int, payload: bytes = b"") -> int | None:
        """Write one frame; returns its seq, None when the port is gone."""
        with self._write_lock:
            ser = self._serial
            if ser is None:
                return None
            seq = self._next_seq()
            try:
                ser.write(p.encode_frame(seq, msg_type, payload))
            except Exception as exc:  # noqa: BLE001 - any port failure means: link lost
                self._fail(f"write failed: {_one_line(exc)}")
                return None
            return seq

    def _request(self, msg_type: int, payload: bytes = b"", timeout_s: float = 0.5):
        if not self._connected:
            return None
        seq = self._write(msg_type, payload)
        if seq is None:
            return None
        with self._lock:
            self._lock.wait_for(lambda: seq in self._replies or not self._connected, timeout=timeout_s)
            return self._replies.pop(seq, None)

    def _drive_frame(self, cmd: DriveCommand | None) -> tuple[int, bytes]:
        if cmd is None or cmd.stop or not command_is_finite(cmd):
            # a NaN speed or angle clamped to the limits (min(vmax, nan) is vmax): full speed
            return p.MsgType.STOP, b""
        info = self.info
        vmax = info.max_speed_mps if info else 1.0
        smax = info.steer_max_deg if info else 30.0
        steer = max(-smax, min(smax, float(cmd.steering_deg)))
        speed = max(-vmax, min(vmax, float(cmd.speed_mps)))
        return p.MsgType.DRIVE, p.Drive(round(steer * 100), round(speed * 1000), bool(cmd.cutter_on)).encode()

    def _info_from(self, pong: p.Pong, rtt: float) -> FirmwareInfo:
        return FirmwareInfo(
            version=pong.version,
            protocol_version=pong.protocol_version,
            steering="dc" if pong.steer_mode == 1 else "servo",
            max_speed_mps=pong.max_speed_mmps / 1000.0,
            steer_max_deg=pong.steer_max_cdeg / 100.0,
            timeout_s=pong.timeout_ms / 1000.0,
            round_trip_s=rtt,
        )

    def _fail(self, message: str) -> None:
        with self._lock:
            self.last_error = f"{self.name}: {message}"
            self._connected = False
            self._lock.notify_all()
        ser, self._serial = self._serial, None
        if ser is not None:
            try:
                ser.close()
            except Exception:  # noqa: BLE001, S110 - closing a dead port may fail too
                pass

    def _open(self):
        import serial  # pyserial: optional extra wheatnav[serial]

        try:
            return serial.Serial(self.port, self.baud, timeout=0.02, write_timeout=0.5, exclusive=True)
        except (serial.SerialException, OSError) as exc:
            raise OSError(f"{_open_error(self.port, exc)}") from exc

    def _handshake(self, ser, reader: p.FrameReader) -> FirmwareInfo:
        """PING until a PONG arrives; raises OSError with the reason otherwise."""
        deadline = time.monotonic() + self.handshake_s
        received = 0
        other_frames = 0
        next_ping = 0.0
        t_sent = 0.0
        while time.monotonic() < deadline and not self._stop.is_set():
            now = time.monotonic()
            if now >= next_ping:
                seq = self._next_seq()
                ser.write(p.encode_frame(seq, p.MsgType.PING))
                t_sent, next_ping = now, now + 0.25
            data = ser.read(256)
            received += len(data)
            for frame in reader.feed(data):
                if frame.type != p.MsgType.PONG:
                    other_frames += 1
                    if frame.type == p.MsgType.TELEMETRY:
                        self._on_frame(frame)
                    continue
                try:
                    pong = p.Pong.decode(frame.payload)
                except p.ProtocolError as exc:
                    raise OSError(f"device answered with a bad PONG ({exc}): not a wheatnav motor controller") from None
                info = self._info_from(pong, time.monotonic() - t_sent)
                if pong.protocol_version != p.PROTOCOL_VERSION or pong.fw_major != self.expected_major:
                    raise OSError(
                        f"firmware version mismatch: controller runs firmware {info.version} "
                        f"(protocol {pong.protocol_version}), this host needs firmware "
                        f"{self.expected_major}.x (protocol {p.PROTOCOL_VERSION}); "
                        "flash firmware/build/wheatnav-motor-*.hex"
                    )
                return info
        if received == 0:
            raise OSError(f"no answer within {self.handshake_s:g} s (is the controller powered and the baud rate {self.baud}?)")
        if other_frames:
            raise OSError(f"no PONG within {self.handshake_s:g} s although {other_frames} frames arrived")
        raise OSError(
            f"wrong protocol: received {received} bytes but no wheatnav frame within "
            f"{self.handshake_s:g} s (another device, or a baud rate other than {self.baud}?)"
        )

    def _on_frame(self, frame: p.Frame) -> None:
        try:
            msg = p.decode_message(frame)
        except p.ProtocolError:
            return
        with self._lock:
            if isinstance(msg, p.Telemetry):
                prev = self._telemetry
                if prev is not None and msg.uptime_ms < prev.uptime_ms and msg.uptime_ms < 1000:
                    # the controller rebooted (watchdog, brown-out): it is back in its safe
                    # state and obeys the next heartbeat again
                    self.reboots += 1
                self._telemetry = msg
                self._telemetry_t = time.monotonic()
                if not isinstance(self._replies.get(msg.ack_seq), p.Nack):
                    self._replies[msg.ack_seq] = msg  # a refusal stays the answer
                if self._connected:
                    self._attempted = True  # the constructor may return: state() is meaningful
            elif isinstance(msg, p.Pong):
                # PONG carries no ack field: ping() waits for the count to change
                self._pong = msg
                self._pong_count += 1
            elif isinstance(msg, p.Nack):
                self._replies[msg.seq] = msg
            if len(self._replies) > 64:
                for k in list(self._replies)[:-16]:
                    del self._replies[k]
            self._lock.notify_all()

    def _run(self) -> None:
        while not self._stop.is_set():
            reader = p.FrameReader(stats=self.reader_stats)
            try:
                ser = self._open()
            except OSError as exc:
                self._fail(str(exc))
                self._mark_attempted()
                self._stop.wait(self.reconnect_s)
                continue
            with self._lock:
                self._telemetry = None  # nothing from an earlier connection counts
            try:
                with self._write_lock:
                    self._serial = ser
                info = self._handshake(ser, reader)
            except Exception as exc:  # noqa: BLE001 - any failure: report, close, retry later
                self._fail(_one_line(exc) if isinstance(exc, OSError) else f"link error: {_one_line(exc)}")
                self._mark_attempted()
                self._stop.wait(self.reconnect_s)
                continue
            with self._lock:
                self.info = info
                self._connected = True
                self._telemetry_t = time.monotonic()
                self.last_error = None
                self.connects += 1
                self._command_dirty = True
                self._lock.notify_all()
            self._link_loop(ser, reader)
            self._mark_attempted()
        if self._serial is not None:
            self._fail("closed")
        with self._lock:
            self._connected = False

    def _mark_attempted(self) -> None:
        with self._lock:
            self._attempted = True
            self._lock.notify_all()

    def _link_loop(self, ser, reader: p.FrameReader) -> None:
        last_sent = 0.0
        while not self._stop.is_set() and self._serial is ser:
            now = time.monotonic()
            with self._lock:
                cmd, dirty = self._command, self._command_dirty
                # a navigator calling send() in a tight loop must not flood the 115200 bit/s
                # line: new drive commands go out at most every MIN_COMMAND_INTERVAL_S,
                # a stop at once
                urgent = cmd is None or cmd.stop
                if dirty and not urgent and now - last_sent < MIN_COMMAND_INTERVAL_S:
                    dirty = False
                else:
                    self._command_dirty = False
            if dirty or now - last_sent >= self.heartbeat_s:
                msg_type, payload = self._drive_frame(cmd)
                if self._write(msg_type, payload) is None:
                    return
                last_sent = now
            try:
                data = ser.read(max(1, min(4096, ser.in_waiting)))
            except Exception as exc:  # noqa: BLE001 - unplugged adapter etc.
                self._fail(f"read failed: {_one_line(exc)}")
                return
            for frame in reader.feed(data):
                self._on_frame(frame)
            with self._lock:
                stale = time.monotonic() - self._telemetry_t > self.link_timeout_s
            if stale:
                self._fail(f"no telemetry for {self.link_timeout_s:g} s, reconnecting")
                return
            if not data:
                self._wake.wait(0.005)
                self._wake.clear()


def _open_error(port: str, exc: BaseException) -> str:
    """One line saying why ``port`` could not be opened."""
    text = str(exc)
    low = text.lower()
    code = getattr(exc, "errno", None)
    if "lock" in low or code == errno.EBUSY or "busy" in low:
        return f"serial port {port} is busy (another program has it open)"
    if code == errno.ENOENT or "no such file" in low:
        return f"cannot open serial port {port}: no such device (plugged in? see ls /dev/ttyUSB* /dev/ttyACM*)"
    if code == errno.EACCES or "permission denied" in low:
        return f"cannot open serial port {port}: permission denied (is your user in the 'dialout' group?)"
    if code == errno.EISDIR or "is a directory" in low:
        return f"cannot open serial port {port}: it is a directory"
    if "inappropriate ioctl" in low or code == errno.ENOTTY:
        return f"cannot open serial port {port}: not a serial device"
    return f"cannot open serial port {port}: {_one_line(exc)}"


def _one_line(exc: object) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__
