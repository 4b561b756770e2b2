"""MAVLink output: steer an ArduPilot Rover with the same :class:`Actuator` interface.

Commands go out as ``MANUAL_CONTROL`` messages, which ArduPilot Rover maps onto its
steering and throttle channels (``Rover/GCS_MAVLink_Rover.cpp``:
``manual_override(channel_steer, y)``, ``manual_override(channel_throttle, z)``; -1000..1000
spans the channel's RC range, 0 is centre/neutral). The vehicle must be armed and in
MANUAL mode (or another mode that takes pilot input). Mapping:

* ``y = -steering_deg / max_steer_deg * 1000`` (ArduPilot steers right for positive y;
  wheatnav's steering is positive to the left),
* ``z = speed_mps / max_speed_mps * 1000`` (negative = reverse), ``x = r = 0``,
* a stop command sends ``y = z = 0`` (straight, neutral throttle),
* with ``cutter_relay=N`` the cutter bar follows ``cutter_on`` through
  ``MAV_CMD_DO_SET_RELAY`` (relay N on/off; off on stop and on close), sent on each change
  and repeated every second.

``MANUAL_CONTROL`` is re-sent at ``rate_hz`` (ArduPilot drops an RC override after
RC_OVERRIDE_TIME, 3 s by default) and a GCS ``HEARTBEAT`` goes out every second. The vehicle's
``HEARTBEAT`` gives the link state (armed, system status) and ``VFR_HUD`` the ground speed.
"""

from __future__ import annotations

import threading
import time

from wheatnav.interfaces import STOP, ActuatorState, DriveCommand, Odometry
from wheatnav.motor.arduino import command_is_finite


class MavlinkActuator:
    """Actuator that drives an ArduPilot Rover over MAVLink (pymavlink).

    Parameters
    ----------
    connection : str
        pymavlink connection string, e.g. ``udpout:127.0.0.1:14550``, ``tcp:host:5760``,
        ``/dev/ttyACM0``.
    target_system, target_component : int
        The vehicle's MAVLink ids (ArduPilot default 1, 1).
    max_speed_mps : float
        Speed that maps to full throttle (z = 1000), m/s.
    max_steer_deg : float
        Steering angle that maps to full lock (|y| = 1000), degrees.
    rate_hz : float
        MANUAL_CONTROL send rate.
    link_timeout_s : float
        No vehicle heartbeat for this long -> NOT_CONNECTED, seconds.
    cutter_relay : int or None
        ArduPilot relay number that switches the cutter bar (None: the cutter is not driven).
    """

    def __init__(
        self,
        connection: str,
        *,
        target_system: int = 1,
        target_component: int = 1,
        max_speed_mps: float = 1.0,
        max_steer_deg: float = 30.0,
        rate_hz: float = 10.0,
        link_timeout_s: float = 3.0,
        source_system: int = 255,
        source_component: int = 190,
        cutter_relay: int | None = None,
    ):
        if max_speed_mps <= 0:
            raise ValueError(f"max_speed_mps {max_speed_mps} must be positive")
        if max_steer_deg <= 0:
            raise ValueError(f"max_steer_deg {max_steer_deg} must be positive")
        if not 0 < rate_hz <= 100:
            raise ValueError(f"rate_hz {rate_hz} must be in (0, 100]")
        self.connection = connection
        self.name = f"mavlink:{connection}"
        self.target_system = target_system
        self.target_component = target_component
        self.max_speed_mps = max_speed_mps
        self.max_steer_deg = max_steer_deg
        self.rate_hz = rate_hz
        self.link_timeout_s = link_timeout_s
        if cutter_relay is not None and cutter_relay < 0:
            raise ValueError(f"cutter_relay {cutter_relay} must be >= 0")
        self.cutter_relay = cutter_relay
        self._relay_state: bool | None = None
        self._relay_t = 0.0
        self.last_error: str | None = None
        self.sent = 0
        self._lock = threading.Lock()
        self._command: DriveCommand = STOP
        self._vehicle_hb_t: float | None = None
        self._armed = False
        self._system_status = 0
        self._vehicle_type: int | None = None
        self._groundspeed: float | None = None
        self._groundspeed_t = 0.0
        self._stop = threading.Event()
        self._wake = threading.Event()
        try:
            from pymavlink import mavutil  # optional extra wheatnav[mavlink]

            self._mavutil = mavutil
            self._conn = mavutil.mavlink_connection(
                connection, source_system=source_system, source_component=source_component, autoreconnect=True
            )
        except Exception as exc:  # noqa: BLE001 - pymavlink raises many kinds
            self._conn = None
            self.last_error = f"{self.name}: cannot open MAVLink connection: {' '.join(str(exc).split())}"
        self._thread = threading.Thread(target=self._run, name=f"wheatnav-mavlink {connection}", daemon=True)
        if self._conn is not None:
            self._thread.start()

    # ---- Actuator protocol ----

    def send(self, command: DriveCommand) -> None:
        with self._lock:
            self._command = command
        self._wake.set()

    def state(self) -> ActuatorState:
        with self._lock:
            hb, armed, status, cmd = self._vehicle_hb_t, self._armed, self._system_status, self._command
        if self._conn is None or hb is None or time.monotonic() - hb > self.link_timeout_s:
            return ActuatorState.NOT_CONNECTED
        mav = self._mavutil.mavlink
        if status == mav.MAV_STATE_EMERGENCY:
            return ActuatorState.ESTOP
        if status == mav.MAV_STATE_CRITICAL:
            return ActuatorState.FAULT
        if not armed or cmd.stop:
            return ActuatorState.STOPPED
        return ActuatorState.READY

    def odometry(self) -> Odometry | None:
        """Ground speed from VFR_HUD (signed by the throttle direction), steering as commanded."""
        with self._lock:
            gs, t, cmd = self._groundspeed, self._groundspeed_t, self._command
        if gs is None:
            return None
        sign = -1.0 if cmd.speed_mps < 0 and not cmd.stop else 1.0
        steer = 0.0 if cmd.stop else max(-self.max_steer_deg, min(self.max_steer_deg, cmd.steering_deg))
        return Odometry(t_s=t, speed_mps=sign * gs, steering_deg=steer)

    def close(self) -> None:
        """Send neutral controls a few times, then close the connection."""
        if self._stop.is_set():
            return
        with self._lock:
            self._command = STOP
        self._stop.set()
        self._wake.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        if self._conn is not None:
            try:
                for _ in range(3):
                    self._send_manual(STOP)
                self._relay_state = None
                self._send_cutter(STOP, time.monotonic())
                self._conn.close()
            except Exception:  # noqa: BLE001, S110 - the link may already be gone
                pass

    # ---- extras ----

    @property
    def vehicle_type(self) -> int | None:
        """MAV_TYPE of the vehicle that answered (10 = MAV_TYPE_GROUND_ROVER), None before."""
        return self._vehicle_type

    def wait_connected(self, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.state() != ActuatorState.NOT_CONNECTED:
                return True
            time.sleep(0.02)
        return False

    def manual_control_axes(self, command: DriveCommand) -> tuple[int, int]:
        """(y, z) of MANUAL_CONTROL for a command: steering (+right) and throttle, -1000..1000."""
        if command.stop or not command_is_finite(command):
            return 0, 0  # NaN clamped to +-1000 would be full throttle / full lock
        y = -command.steering_deg / self.max_steer_deg * 1000.0
        z = command.speed_mps / self.max_speed_mps * 1000.0
        return int(round(max(-1000.0, min(1000.0, y)))), int(round(max(-1000.0, min(1000.0, z))))

    # ---- internals ----

    def _send_manual(self, command: DriveCommand) -> None:
        y, z = self.manual_control_axes(command)
        self._conn.mav.manual_control_send(self.target_system, 0, y, z, 0, 0)
        self.sent += 1

    def _send_cutter(self, command: DriveCommand, now: float) -> None:
        if self.cutter_relay is None:
            return
        on = bool(command.cutter_on and not command.stop and command_is_finite(command))
        if on == self._relay_state and now - self._relay_t < 1.0:
            return
        mav = self._mavutil.mavlink
        self._conn.mav.command_long_send(
            self.target_system, self.target_component, mav.MAV_CMD_DO_SET_RELAY, 0,
            float(self.cutter_relay), 1.0 if on else 0.0, 0, 0, 0, 0, 0,
        )
        self._relay_state, self._relay_t = on, now

    def _send_heartbeat(self) -> None:
        mav = self._mavutil.mavlink
        self._conn.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE)

    def _handle(self, msg) -> None:
        mav = self._mavutil.mavlink
        t = msg.get_type()
        if msg.get_srcSystem() != self.target_system:
            return
        with self._lock:
            if t == "HEARTBEAT" and msg.type != mav.MAV_TYPE_GCS:
                self._vehicle_hb_t = time.monotonic()
                self._vehicle_type = msg.type
                self._armed = bool(msg.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
                self._system_status = msg.system_status
            elif t == "VFR_HUD":
                self._groundspeed = float(msg.groundspeed)
                self._groundspeed_t = time.monotonic()

    def _run(self) -> None:
        period = 1.0 / self.rate_hz
        next_manual = 0.0
        next_hb = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            try:
                if now >= next_hb:
                    self._send_heartbeat()
                    next_hb = now + 1.0
                if now >= next_manual or self._wake.is_set():
                    self._wake.clear()
                    with self._lock:
                        cmd = self._command
                    self._send_manual(cmd)
                    self._send_cutter(cmd, now)
                    next_manual = now + period
                while True:
                    msg = self._conn.recv_match(blocking=False)
                    if msg is None:
                        break
                    self._handle(msg)
                self.last_error = None if self.state() != ActuatorState.NOT_CONNECTED else (
                    f"{self.name}: no heartbeat from vehicle {self.target_system}"
                )
            except Exception as exc:  # noqa: BLE001 - keep the link thread alive
                self.last_error = f"{self.name}: {' '.join(str(exc).split())}"
            self._wake.wait(min(0.01, max(0.0, next_manual - time.monotonic())))
